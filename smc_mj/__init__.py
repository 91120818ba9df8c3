"""smc_mj: a validation harness for robust sliding-mode control on MuJoCo plants.

The control maths (``surfaces``, ``estimators``, ``controllers``, ``delta``,
``design``) and the analytic plants (``plants.analytic``) import numpy, scipy and
python-control only; MuJoCo enters through ``smc_mj.plants`` wrappers.
"""

from smc_mj import gl as _gl  # noqa: F401  (MUJOCO_GL is chosen before mujoco loads)

__version__ = "0.1.0"
