"""The shipped plants by model name, without importing them (no mujoco): where each
class lives, and its summary read from the source (``smc-mj list`` answers from this)."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from functools import cache

# model name -> (module, class); the class's own ``MODEL`` must be the same name
PLANTS = {
    "msd": ("smc_mj.plants.models", "MSD"),
    "cartpole": ("smc_mj.plants.models", "CartPole"),
    "flexible_joint": ("smc_mj.plants.models", "FlexibleJoint"),
    "ecp220": ("smc_mj.plants.models", "ECP220"),
    "abs_rig": ("smc_mj.plants.abs_rig", "ABSRigPlant"),
    "vehicle": ("smc_mj.plants.vehicle", "VehiclePlant"),
}


def plant_class(name: str):
    """The class of model ``name`` (imports its module, and so mujoco)."""
    module, cls = PLANTS[name]
    return getattr(importlib.import_module(module), cls)


@cache
def summaries() -> dict[str, str]:
    """``model name -> first line of its class docstring``, parsed from the source files
    (:mod:`ast`), so nothing is imported."""
    docs: dict[str, str] = {}
    trees: dict[str, ast.Module] = {}
    for name, (module, cls) in PLANTS.items():
        if module not in trees:
            origin = importlib.util.find_spec(module).origin
            with open(origin, encoding="utf-8") as fh:
                trees[module] = ast.parse(fh.read())
        node = next(n for n in trees[module].body if isinstance(n, ast.ClassDef) and n.name == cls)
        docs[name] = (ast.get_docstring(node) or "").strip().splitlines()[0]
    return docs
