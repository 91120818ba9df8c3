"""smc_mj: a validation harness for robust sliding-mode control on MuJoCo plants.

The folders are the roles, importing one way (README and docs/architecture.md): ``cli`` over
``outputs`` over ``studies`` over ``scenario`` over ``harness`` (the loop core) over
``plants`` over ``control`` (the control maths: numpy, scipy and python-control only;
MuJoCo enters through the ``smc_mj.plants`` wrappers).
"""

from importlib.metadata import PackageNotFoundError as _NotInstalled
from importlib.metadata import version as _version

from smc_mj import _moved
from smc_mj.outputs import gl as _gl  # noqa: F401  (MUJOCO_GL is chosen before mujoco loads)

_moved.install()  # the import paths from before the role folders keep working (deprecated)

try:
    __version__ = _version("smc_mj")  # one version: pyproject.toml's, through the metadata
except _NotInstalled:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"
