"""The documentation site builds strictly (warnings are errors) and has every page:
the chapters with the ledger's tables, the CLI reference of every command, an API
page per module, the README's quick start. (.ci/run builds it again with the videos.)"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "SMC_MJ_DOCS_VIDEOS": "0", "NO_MKDOCS_2_WARNING": "1", "DISABLE_MKDOCS_2_WARNING": "true"}
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def text(path: Path) -> str:
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", path.read_text()))


def test_every_chapter_page_has_its_scenarios_and_the_thesis_beside_ours(site):
    for ch in ("ch2", "ch3", "ch4", "ch5", "ch6", "mismatched"):
        page = text(site / "chapters" / ch / "index.html")
        assert "Scenarios" in page and "Video" in page, ch
    for ch, table in (("ch2", "table_2_2"), ("ch4", "table_4_3"), ("ch5", "table_5_2")):
        page = text(site / "chapters" / ch / "index.html")
        assert "Ours beside the thesis" in page and table in page and "within factor" in page
    assert "Guarded margins" in text(site / "chapters" / "ch6" / "index.html")
    assert "Fig." in text(site / "chapters" / "ch3" / "index.html")  # the figure cases


def test_the_cli_reference_has_every_command_and_the_api_every_module(site):
    from smc_mj.cli import build_parser

    cli = text(site / "cli" / "index.html")
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    for name in sub.choices:
        assert f"smc-mj {name}" in cli, name
    for mod in ("studies/margin", "studies/tune", "control/design", "control/controllers/smc", "plants/mujoco_plant"):
        page = site / "reference" / "smc_mj" / mod / "index.html"
        assert page.exists(), mod
    ude = text(site / "reference" / "smc_mj" / "control" / "estimators" / "ude" / "index.html")
    assert "UDEParams" in ude and "(2.23)" in ude  # the docstrings, rendered


def test_the_start_page_carries_the_readme_quick_start(site):
    import html

    readme = (ROOT / "README.md").read_text()
    start = re.sub(r"\s+", "", html.unescape(text(site / "index.html")))
    lines = re.findall(r"^pip install .*$", readme, flags=re.M)
    assert len(lines) == 2
    for line in lines:
        assert re.sub(r"\s+", "", line) in start


def test_one_version_from_the_metadata_and_the_changelog_keeps_it(capsys):
    import tomllib
    from importlib.metadata import version

    import smc_mj
    from smc_mj.cli import main

    want = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert smc_mj.__version__ == version("smc_mj") == want
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"smc-mj {want}"
    log = (ROOT / "CHANGELOG.md").read_text()
    assert "## [Unreleased]" in log and f"## [{want}]" in log


def test_the_checkers_are_configured_and_pass_on_the_control_maths():
    """ruff's rule set and mypy's files live in pyproject.toml; .ci/run and pre-commit run them."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    assert set(cfg["ruff"]["lint"]["select"]) >= {"F", "E", "W", "I", "UP", "B"}
    assert "smc_mj/control" in cfg["mypy"]["files"]
    ci = (ROOT / ".ci" / "run").read_text()
    for cmd in ("ruff check .", "ruff format --check .", "mypy", "mkdocs build --strict"):
        assert cmd in ci
    proc = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:]
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:]
