"""Import smc_mj before any test module imports mujoco, so that MUJOCO_GL (EGL, then
OSMesa) is chosen before mujoco picks its GL backend (see smc_mj/gl.py)."""

import smc_mj  # noqa: F401
