"""Where the shipped MJCF models and scenarios are.

In the repository they are ``models/`` and ``scenarios/`` at the top level; the wheel
carries them as the data-only packages ``smc_mj.models`` and ``smc_mj.scenarios``
(``pyproject.toml`` maps the directories). An installed wheel finds them through the
import system; a source checkout (an editable install) beside the package.
"""

from __future__ import annotations

import importlib.util
from functools import cache
from pathlib import Path

from smc_mj.errors import ModelError


@cache
def _directory(package: str, top_level: str) -> Path:
    try:
        spec = importlib.util.find_spec(package)
    except ModuleNotFoundError:
        spec = None
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    here = Path(__file__).resolve().parents[1] / top_level
    if here.is_dir():
        return here
    raise ModelError(
        f"the shipped {top_level}/ are missing: neither the package {package} nor {here} exists; reinstall smc_mj"
    )


def models_dir() -> Path:
    """The directory of the shipped MJCF files."""
    return _directory("smc_mj.models", "models")


def scenarios_dir() -> Path:
    """The directory of the shipped scenario files."""
    return _directory("smc_mj.scenarios", "scenarios")
