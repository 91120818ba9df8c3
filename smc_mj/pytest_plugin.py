"""The pytest plugin: a user's scenario files as their regression suite.

Installed with the package (a ``pytest11`` entry point), it does nothing unless the
``pyproject.toml`` of the test run's root has ``[tool.smc-mj]`` (:mod:`smc_mj.scenario.project`).
Then every scenario file under its ``scenarios`` paths is a test item named after the
file (so ``-k`` selects scenarios by name):

* ``NAME`` runs the scenario once and fails when a ``[metrics] checks`` entry fails, the
  plant diverges, or a banded metric leaves its golden band (``golden_dir``), with a
  table of metric, value, band and golden value;
* ``NAME[robustness]`` (when the scenario has a ``[robustness]`` table) runs its
  ``samples`` draws of ``vary`` and fails when a ``worst_case`` check fails on any run,
  with the worst value of each check and where it was.

``--smc-update-golden`` measures the bands again (every tunable field +-10 %, as
``smc-mj golden --update``) instead of checking them. JUnit XML (``--junitxml``) and
parallel runs (``-n``, pytest-xdist) are pytest's own.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("smc-mj", "smc_mj scenario tests")
    group.addoption(
        "--smc-update-golden",
        action="store_true",
        help="measure the golden bands of the collected scenarios again instead of checking them",
    )


def _project(config):
    if not hasattr(config, "_smc_project"):
        from smc_mj.scenario import project

        config._smc_project = project.find(config.rootpath)
    return config._smc_project


def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix != ".toml" or file_path.name.startswith("_") or file_path.name == "pyproject.toml":
        return None
    proj = _project(parent.config)
    if proj is None:
        return None
    path = file_path.resolve()
    for root in proj.scenarios:
        root = root.resolve()
        if path == root or (root.is_dir() and root in path.parents):
            return ScenarioFile.from_parent(parent, path=file_path)
    return None


class ScenarioFailure(Exception):
    """A scenario test's failure: the lines of its table."""


class ScenarioFile(pytest.File):
    def collect(self):
        from smc_mj.scenario import load_scenario

        spec, _ = load_scenario(self.path)
        yield ScenarioItem.from_parent(self, name=self.path.stem, kind="run")
        if spec.robustness is not None:
            yield ScenarioItem.from_parent(self, name=f"{self.path.stem}[robustness]", kind="robustness")


class ScenarioItem(pytest.Item):
    def __init__(self, *, kind: str, **kw):
        super().__init__(**kw)
        self.kind = kind

    def runtest(self):
        proj = _project(self.config)
        scenario = str(self.path)
        if self.kind == "robustness":
            return self._robustness(scenario)
        if self.config.getoption("smc_update_golden"):
            return self._update(scenario, proj)
        from smc_mj.harness.metrics import evaluate_checks
        from smc_mj.scenario import load_scenario
        from smc_mj.studies import golden
        from smc_mj.studies.runs import sweep_worker

        spec, _ = load_scenario(scenario)
        row = sweep_worker(scenario, [], None)
        if row["status"] != "ok":
            raise ScenarioFailure([f"{self.name}: {row['status']}: {row['reason']}"])
        lines = []
        for check, ok, value in evaluate_checks(row, spec.metrics.checks):
            if not ok:
                lines.append(f"check {check!r} failed: {value:.6g}")
        if row.get("bound_verdict") == "violated" and spec.metrics.bounds == "enforce":
            lines.append('the theorem bound is VIOLATED (margins in the row; [metrics] bounds = "report" to report it)')
        rec = golden.load(scenario, proj.golden_dir)
        rows = golden.compare(row, rec)
        out = [r for r in rows if not r[3]]
        if out:
            lines.append(f"{len(out)} of {len(rows)} banded metrics out of their golden bands:")
            lines += golden.band_table(rows, rec)
        if lines:
            raise ScenarioFailure([f"{self.name}:", *lines])

    def _update(self, scenario: str, proj) -> None:
        from smc_mj.studies import golden

        # pytest -n is the parallelism
        golden.update(scenario, workers=1, directory=proj.golden_dir, seeds=proj.seeds)

    def _robustness(self, scenario: str) -> None:
        from smc_mj.harness.metrics import evaluate_checks
        from smc_mj.scenario import load_scenario
        from smc_mj.studies import sweep
        from smc_mj.studies.runs import sweep_worker

        spec, _ = load_scenario(scenario)
        rb = spec.robustness
        points = sweep.expand([sweep.parse_vary(v) for v in rb.vary], samples=rb.samples, seed=rb.seed)
        from smc_mj.errors import ConfigError

        try:  # a field that does not exist is one line, not one failure per run
            load_scenario(scenario, overrides=sweep.overrides_of(points[0]))
        except ConfigError as err:
            raise ScenarioFailure([f"{self.name}: robustness.vary: {err}"]) from None
        worst: dict[str, tuple[float, dict]] = {}
        bad = []
        for p in points:
            row = sweep_worker(scenario, sweep.overrides_of(p), None)
            if row["status"] != "ok":
                bad.append(f"  {row['status']} at {p}: {row['reason']}")
                continue
            for check, ok, value in evaluate_checks(row, rb.worst_case):
                lower = ">" in check  # a lower bound: its worst case is the smallest value
                if not ok and (check not in worst or (value < worst[check][0] if lower else value > worst[check][0])):
                    worst[check] = (value, p)
        if worst or bad:
            lines = [f"{self.name}: the worst case of {len(points)} runs fails"]
            lines += [f"  {c!r}: {v:.6g} at {p}" for c, (v, p) in worst.items()]
            raise ScenarioFailure(lines + bad)

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailure):
            return "\n".join(excinfo.value.args[0])
        from smc_mj.errors import SmcMjError

        if isinstance(excinfo.value, SmcMjError):
            return f"{self.name}: {excinfo.value}"
        return super().repr_failure(excinfo, style=style)

    def reportinfo(self):
        return self.path, None, f"scenario {self.name}"
