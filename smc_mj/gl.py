"""Choose MuJoCo's OpenGL backend before mujoco is imported.

Headless machines: EGL (Mesa) first, OSMesa as the fallback. A ``MUJOCO_GL``
already in the environment is kept when its library exists. When neither
library can be found the backend is ``disable``: mujoco still imports (a
missing GL library would otherwise break ``import mujoco`` itself), every
numeric result is still produced, and rendering reports one line with the fix.
``smc_mj`` imports this module first, so it runs before any ``import mujoco``.
"""

from __future__ import annotations

import ctypes.util
import os
import sys

_LIBS = {"egl": "EGL", "osmesa": "OSMesa"}
NOTE = ""


def _available(backend: str) -> bool:
    lib = _LIBS.get(backend)
    return lib is None or ctypes.util.find_library(lib) is not None


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``); return the backend chosen."""
    global NOTE
    asked = os.environ.get("MUJOCO_GL", "").lower().strip()
    tried = [asked] if asked else []
    if asked and _available(asked):
        backend = asked
    else:
        backend = next((b for b in ("egl", "osmesa") if _available(b)), "disable")
        tried += [b for b in ("egl", "osmesa") if b not in tried]
        if asked or backend == "disable":
            NOTE = f"tried MUJOCO_GL={', '.join(tried)}; using {backend}"
    os.environ["MUJOCO_GL"] = backend
    if backend in _LIBS:
        os.environ["PYOPENGL_PLATFORM"] = backend
    return backend


#: mujoco was imported before smc_mj, with MUJOCO_GL as it was then (unset: GLFW, which
#: needs a display); the render error names this instead of blaming the GL libraries
LATE = "mujoco" in sys.modules and os.environ.get("MUJOCO_GL", "") == ""
BACKEND = choose_backend()
if LATE:
    NOTE = ("mujoco was imported before smc_mj with MUJOCO_GL unset (it then uses GLFW, which "
            "needs a display); import smc_mj first or export MUJOCO_GL=egl")
