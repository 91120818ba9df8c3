"""The layout (README, "Architecture"): the role folders, their import direction and no
import circle, checked with import-linter's contracts from pyproject.toml; a planted
violation shows that the check can fail."""

from __future__ import annotations

import ast
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROLES = ("control", "plants", "harness", "families", "scenario", "studies", "outputs", "cli")


def _lint(root: Path) -> subprocess.CompletedProcess:
    """import-linter on the package under ``root`` with the project's contracts."""
    code = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"
    return subprocess.run(
        [sys.executable, "-c", code, str(ROOT / "pyproject.toml"), "--no-cache"],
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_the_import_contracts_hold():
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout[-3000:]
    assert "5 kept, 0 broken" in res.stdout


@pytest.fixture(scope="module")
def copy_of_package(tmp_path_factory) -> Path:
    dst = tmp_path_factory.mktemp("layout")
    shutil.copytree(ROOT / "smc_mj", dst / "smc_mj", ignore=shutil.ignore_patterns("__pycache__", "*.nb?"))
    return dst


@pytest.mark.parametrize(
    "module, line, broken",
    [
        ("control/sampled.py", "import mujoco", "the control maths imports numpy"),
        ("control/surfaces.py", "from smc_mj.atomic import write_json", "the control maths imports numpy"),
        ("plants/friction.py", "from smc_mj.harness import metrics", "the plants never import"),
        ("harness/metrics.py", "from smc_mj.studies import sweep", "the roles import one way"),
        ("control/sampled.py", "from smc_mj.control import design", "no import circle"),
        ("studies/compare.py", "from smc_mj.families.shipped import lqr", "name no\nfamily"),
        ("scenario/judge.py", "from smc_mj.families.shipped.smc_eid import surface_row", "name no\nfamily"),
    ],
)
def test_a_planted_violation_breaks_its_contract(copy_of_package, module, line, broken):
    f = copy_of_package / "smc_mj" / module
    original = f.read_text()
    try:
        f.write_text(original + f"\n\ndef _planted():\n    {line}\n")
        res = _lint(copy_of_package)
        assert res.returncode != 0
        assert f"{broken}" in res.stdout and "BROKEN" in res.stdout, res.stdout[-2000:]
    finally:
        f.write_text(original)


@pytest.mark.parametrize("role", ROLES)
def test_each_role_folder_says_what_it_is_and_may_import(role):
    init = ROOT / "smc_mj" / role / "__init__.py"
    doc = ast.get_docstring(ast.parse(init.read_text())) or ""
    lines = doc.splitlines()
    assert len(lines) >= 2 and "may import" in lines[1].lower(), role  # line 1 the role, line 2 its imports
    readme = (ROOT / "README.md").read_text()
    arch = (ROOT / "docs" / "architecture.md").read_text()
    assert f"  {role}/" in readme and f"  {role}/" in arch  # the README's tree, the manual's
    assert f"**{role}/**" in arch  # and the manual's table of its modules


def test_the_readme_names_only_modules_that_exist():
    """Every module path the architecture page's tables name is a file, and every module
    of the package has a row (a row may name a folder's modules by their file names)."""
    import re

    page = (ROOT / "docs" / "architecture.md").read_text()
    arch = page[: page.index("## Conventions")]
    named = set()
    for row in (ln for ln in arch.splitlines() if ln.startswith("| `")):
        cell = row.split(" | ")[0]
        paths = re.findall(r"`(smc_mj/[\w/]+\.py)`", cell)
        folders = re.findall(r"`(smc_mj/[\w/]+/)`", cell)  # a folder's row names its modules in the text
        names = re.findall(r"`(\w+\.py)`", row if folders else cell)
        folders += [p.rsplit("/", 1)[0] + "/" for p in paths]
        named |= set(paths) | {f + n for f in folders for n in names}
    assert len(named) > 40
    missing = sorted(p for p in named if not (ROOT / p).exists())
    assert not missing, missing
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "smc_mj").rglob("*.py")}
    unnamed = sorted(p for p in modules if p not in named and not p.endswith(("__init__.py", "__main__.py")))
    assert not unnamed, unnamed  # every module has its row


def test_the_old_import_paths_give_the_moved_modules_with_a_warning():
    """``from smc_mj.runner import run_closed_loop`` and the rest of the paths from before the
    role folders keep working: the same module objects, each with a DeprecationWarning
    naming the new home; a path that never existed is still an ImportError."""
    from smc_mj._moved import MOVED

    code = (
        "import importlib, sys, warnings\n"
        "from smc_mj._moved import MOVED\n"
        "bad = []\n"
        "for old, new in sorted(MOVED.items()):\n"
        "    with warnings.catch_warnings(record=True) as w:\n"
        "        warnings.simplefilter('always')\n"
        "        m = importlib.import_module(old)\n"
        "    if m is not importlib.import_module(new) or not any(new in str(x.message) for x in w):\n"
        "        bad.append(old)\n"
        "from smc_mj.controllers.smc import SlidingModeController\n"
        "from smc_mj.control.controllers.smc import SlidingModeController as S\n"
        "assert SlidingModeController is S\n"
        "from smc_mj.runner import run_closed_loop\n"
        "try:\n"
        "    import smc_mj.nothing_here\n"
        "    bad.append('smc_mj.nothing_here')\n"
        "except ImportError:\n"
        "    pass\n"
        "print(bad)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.strip() == "[]"
    assert len(MOVED) >= 30
    for new in MOVED.values():  # every new home is a module of the package
        parts = new.split(".")
        assert (ROOT.joinpath(*parts).with_suffix(".py")).exists() or (ROOT.joinpath(*parts) / "__init__.py").exists()


#: each module split in parts (issue 15) and the parts carved out of it
SPLITS = {
    "smc_mj.harness.metrics": ("metric_info", "measures"),
    "smc_mj.harness.compiled_loop": ("compiled_cover",),
    "smc_mj.harness.disturbances": ("signals",),
    "smc_mj.harness.runner": ("backends", "record", "truth"),
    "smc_mj.control.design": ("bounds",),
    "smc_mj.plants.vehicle": ("vehicle_options",),
    "smc_mj.plants.analytic": ("analytic_ch2_3", "analytic_ch4_6"),
    "smc_mj.scenario": ("schema", "fields", "files", "build", "labels", "judge"),
    "smc_mj.scenario.build": ("reference",),
    "smc_mj.studies.sweep": ("smc_mj.scenario.vary",),
    "smc_mj.studies.compare": ("compare_table",),
    "smc_mj.studies.tune": ("tune_plan",),
    "smc_mj.studies.golden": ("golden_fields", "golden_bands"),
    "smc_mj.studies.fit": ("fit_common", "fit_tables"),
    "smc_mj.studies.margin": ("margin_search",),
    "smc_mj.outputs.report": ("report_parts", "report_sections", "sweep_plots"),
}


@pytest.mark.parametrize("original", sorted(SPLITS))
def test_a_split_module_still_gives_every_name_that_moved_out_of_it(original):
    """Users reach names where they were: every public name a part defines is the same
    object from the module it was split from."""
    import importlib

    orig = importlib.import_module(original)
    package = original if original == "smc_mj.scenario" else original.rpartition(".")[0]
    for part in SPLITS[original]:
        mod = importlib.import_module(part if part.startswith("smc_mj.") else f"{package}.{part}")
        tree = ast.parse(Path(mod.__file__).read_text())
        names = [n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))]
        names += [t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)]
        public = [n for n in names if not n.startswith("_")]
        assert public, part
        missing = [n for n in public if getattr(orig, n, None) is not getattr(mod, n)]
        assert missing == [], f"{original} lost {missing} of {part}"
