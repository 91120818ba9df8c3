"""The shipped plants by model name, without importing them (no mujoco): where each
class lives, and its summary read from the source (``smc-mj list`` answers from this).

A shipped plant is one module of :mod:`smc_mj.plants` holding a class with a literal
``MODEL = "name"`` (its MJCF is ``models/name.xml``): the registry reads the package's
sources (:mod:`ast`) for those classes, so adding a plant is its MJCF and its module."""

from __future__ import annotations

import ast
import importlib
import importlib.util
from functools import cache
from pathlib import Path


def _discover() -> dict[str, tuple[str, str]]:
    """``model name -> (module, class)``, by name, of every class of the package's modules
    that sets ``MODEL`` to a string literal (not the empty base's)."""
    found: dict[str, tuple[str, str]] = {}
    for f in sorted(Path(__file__).parent.glob("*.py")):
        text = f.read_text(encoding="utf-8")
        if "MODEL = " not in text:
            continue
        for node in ast.parse(text).body:
            if not isinstance(node, ast.ClassDef):
                continue
            for stmt in node.body:
                if (
                    isinstance(stmt, ast.Assign)
                    and [getattr(t, "id", None) for t in stmt.targets] == ["MODEL"]
                    and isinstance(stmt.value, ast.Constant)
                    and isinstance(stmt.value.value, str)
                    and stmt.value.value
                ):
                    name = stmt.value.value
                    if name in found:
                        raise RuntimeError(f"plant {name!r} is defined twice: {found[name]} and {f.stem}.{node.name}")
                    found[name] = (f"smc_mj.plants.{f.stem}", node.name)
    return dict(sorted(found.items()))


#: model name -> (module, class); the class's own ``MODEL`` is the name
PLANTS = _discover()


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
