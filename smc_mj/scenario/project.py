"""A user's own regression suite: ``[tool.smc-mj]`` in their ``pyproject.toml``.

::

    [tool.smc-mj]
    scenarios = ["scenarios"]     # directories (or files) of scenario TOML files
    golden_dir = "golden"         # where their golden records live
    seeds = [101, 102, 103]       # optional: the seeds a stochastic scenario's noise floor
                                  # is measured over (default: its own seed + 1 and + 2)

Paths are relative to the ``pyproject.toml``. ``smc-mj golden`` with no scenarios uses
them (else the shipped scenarios and ``tests/golden/``), and the pytest plugin
(:mod:`smc_mj.pytest_plugin`) collects the scenario files under them as tests. Files
starting with ``_`` are bases for ``extends``, not scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from smc_mj.errors import ConfigError

KEYS = ("scenarios", "golden_dir", "seeds")


@dataclass(frozen=True)
class Project:
    """A project's configuration: its ``root`` (where ``pyproject.toml`` is), its scenario
    paths and its golden directory (absolute), and the seeds over which ``golden --update``
    measures a stochastic scenario's seed-to-seed spread (``None``: the default two)."""

    root: Path
    scenarios: tuple[Path, ...]
    golden_dir: Path
    seeds: tuple[int, ...] | None = None

    def scenario_files(self) -> list[Path]:
        """The scenario files under the project's paths; a path that does not exist is a
        one-line error naming the ``pyproject.toml`` that lists it."""
        for p in self.scenarios:
            if not p.exists():
                raise ConfigError(
                    f"{self.root / 'pyproject.toml'}: [tool.smc-mj] scenarios: {p} does not exist; "
                    "fix the path or create it"
                )
        return scenario_files(self.scenarios)


def find(start: Path | None = None) -> Project | None:
    """The ``[tool.smc-mj]`` of the nearest ``pyproject.toml`` at or above ``start``
    (default: the working directory), or ``None`` when that file has none."""
    here = Path(start or Path.cwd()).resolve()
    for d in (here, *here.parents):
        f = d / "pyproject.toml"
        if f.is_file():
            return load(f)
    return None


def load(path: Path) -> Project | None:
    """The ``[tool.smc-mj]`` table of ``path`` (``None`` without one); unknown keys and
    wrong types are one-line errors naming the file and the key."""
    from smc_mj.inputs import read_toml

    data = read_toml(path, what="project file", fix="fix its [tool.smc-mj] table, or run from another directory")
    tool = data.get("tool", {})
    table = tool.get("smc-mj") if isinstance(tool, dict) else None
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [tool.smc-mj]: a table of {', '.join(KEYS)}")
    for k in table:
        if k not in KEYS:
            raise ConfigError(f"{path}: [tool.smc-mj] {k}: unknown key; valid: {', '.join(KEYS)}")
    scen = table.get("scenarios", ["scenarios"])
    if not (isinstance(scen, list) and all(isinstance(s, str) for s in scen) and scen):
        raise ConfigError(f'{path}: [tool.smc-mj] scenarios: a list of paths, e.g. ["scenarios"]')
    gold = table.get("golden_dir", "golden")
    if not isinstance(gold, str):
        raise ConfigError(f'{path}: [tool.smc-mj] golden_dir: a path, e.g. "golden"')
    seeds = table.get("seeds")
    if seeds is not None and not (
        isinstance(seeds, list)
        and len(seeds) >= 1
        and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in seeds)
        and len(set(seeds)) == len(seeds)
    ):
        raise ConfigError(f"{path}: [tool.smc-mj] seeds: a list of distinct seeds >= 0, e.g. [101, 102, 103]")
    root = Path(path).resolve().parent
    return Project(root, tuple(root / s for s in scen), root / gold, None if seeds is None else tuple(seeds))


def scenario_files(paths) -> list[Path]:
    """The scenario files among ``paths``: files as given, directories' ``*.toml`` (not
    ``_*`` bases), sorted; a path that does not exist is a one-line error."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(f for f in p.glob("*.toml") if not f.name.startswith("_"))
        elif p.is_file():
            out.append(p)
        else:
            raise ConfigError(f"{p}: no such scenario file or directory")
    return out
