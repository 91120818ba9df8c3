"""Choose MuJoCo's OpenGL backend before mujoco is imported.

Headless machines: EGL (Mesa) first, OSMesa as the fallback. An explicit
``MUJOCO_GL`` in the environment is respected. Import this module before any
``import mujoco`` (the plant package does).
"""

from __future__ import annotations

import ctypes.util
import os


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) if unset; return the backend."""
    backend = os.environ.get("MUJOCO_GL")
    if not backend:
        if ctypes.util.find_library("EGL"):
            backend = "egl"
        elif ctypes.util.find_library("OSMesa"):
            backend = "osmesa"
        else:
            backend = "egl"  # rendering will report one clear line if it fails
        os.environ["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


BACKEND = choose_backend()
