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
VALID = ("egl", "osmesa", "glfw", "disable")
NOTE = ""
#: why rendering cannot work as asked (an invalid MUJOCO_GL, GLFW without a display);
#: rendering refuses with this one line instead of failing inside mujoco
BLOCKED = ""


def _available(backend: str) -> bool:
    lib = _LIBS.get(backend)
    return lib is None or ctypes.util.find_library(lib) is not None


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``); return the backend chosen.

    An invalid value would make ``import mujoco`` itself raise, so the backend falls
    back to one that imports and :data:`BLOCKED` says what was wrong; a missing
    library falls back to the next backend and :data:`NOTE` says so."""
    global NOTE, BLOCKED
    asked = os.environ.get("MUJOCO_GL", "").lower().strip()
    fallback = next((b for b in ("egl", "osmesa") if _available(b)), "disable")
    if asked and asked not in VALID:
        BLOCKED = (
            f"MUJOCO_GL={asked!r} is not a backend; valid: {', '.join(VALID)} "
            "(fix: unset MUJOCO_GL or export MUJOCO_GL=egl)"
        )
        backend = fallback
    elif asked == "glfw" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        BLOCKED = (
            "MUJOCO_GL=glfw needs a display and DISPLAY is not set (a headless machine); "
            "fix: unset MUJOCO_GL or export MUJOCO_GL=egl"
        )
        backend = fallback
    elif asked and _available(asked):
        backend = asked
    else:
        backend = fallback
        if asked and asked != backend:
            NOTE = f"MUJOCO_GL={asked}: lib{_LIBS.get(asked, asked)} not found; rendering with {backend} instead"
        elif backend == "disable":
            NOTE = "tried MUJOCO_GL=egl, osmesa; neither library was found"
    os.environ["MUJOCO_GL"] = backend
    if backend in _LIBS:
        os.environ["PYOPENGL_PLATFORM"] = backend
    return backend


#: mujoco was imported before smc_mj, with MUJOCO_GL as it was then (unset: GLFW, which
#: needs a display); the render error names this instead of blaming the GL libraries
LATE = "mujoco" in sys.modules and os.environ.get("MUJOCO_GL", "") == ""
BACKEND = choose_backend()
if LATE:
    NOTE = (
        "mujoco was imported before smc_mj with MUJOCO_GL unset (it then uses GLFW, which "
        "needs a display); import smc_mj first or export MUJOCO_GL=egl"
    )
