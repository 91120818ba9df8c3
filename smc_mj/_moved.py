"""The import paths from before the role folders, kept working: ``import smc_mj.runner``
(and ``from smc_mj.scenario import ...``-style paths of every moved module) gives the
module at its new home, with a :class:`DeprecationWarning` naming it. The modules are
the same objects, not copies: ``smc_mj.runner is smc_mj.harness.runner``."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module (or package) -> its home in the role folders (docs/architecture.md)
MOVED = {
    **{f"smc_mj.{m}": f"smc_mj.control.{m}" for m in ("surfaces", "delta", "design", "sampled", "assumptions")},
    "smc_mj.baseline_design": "smc_mj.control.baseline_design",
    "smc_mj.l2_bound": "smc_mj.control.l2_bound",
    "smc_mj.controllers": "smc_mj.control.controllers",
    "smc_mj.estimators": "smc_mj.control.estimators",
    **{
        f"smc_mj.{m}": f"smc_mj.harness.{m}" for m in ("runner", "compiled", "compiled_loop", "disturbances", "metrics")
    },
    "smc_mj.plants.env": "smc_mj.harness.env",
    **{
        f"smc_mj.{m}": f"smc_mj.studies.{m}"
        for m in ("runs", "sweep", "golden", "margin", "tune", "fit", "compare", "ledger", "reproduce")
    },
    "smc_mj.crosscheck": "smc_mj.plants.crosscheck",
    **{f"smc_mj.{m}": f"smc_mj.outputs.{m}" for m in ("plots", "render", "report", "gl", "tables", "progress")},
    "smc_mj.project": "smc_mj.scenario.project",
    "smc_mj.bench": "smc_mj.cli.bench",
    "smc_mj.starter": "smc_mj.cli.starter",
}


def new_home(name: str) -> str | None:
    """The module ``name`` (an old path, or a module inside an old package) is now, or ``None``."""
    if name in MOVED:
        return MOVED[name]
    head, _, tail = name.rpartition(".")
    while head:
        if head in MOVED:
            return MOVED[head] + name[len(head) :]
        head = head.rpartition(".")[0]
    return None


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        warnings.warn(f"{spec.name} has moved to {self.target}; import it from there", DeprecationWarning, stacklevel=6)
        return importlib.import_module(self.target)  # its own name, spec and loader stay

    def exec_module(self, module) -> None:
        """Nothing: the module at its new home is imported already."""


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith("smc_mj."):
            return None
        home = new_home(fullname)
        if home is None:
            return None
        return importlib.util.spec_from_loader(fullname, _Alias(home))


def install() -> None:
    """Put the finder first on ``sys.meta_path`` (once): before the path finder, which
    would load a module inside an old package's folder a second time under the old name."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
