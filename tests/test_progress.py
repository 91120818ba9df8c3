"""Progress on the long stages (tqdm): one bar format, closed cleanly when a run ends
early, nothing on stderr with --quiet; --version from the package metadata."""

from importlib import metadata

import pytest

from smc_mj.cli import main

SHORT = ["--set", "duration=0.3", "--set", "metrics.window=[0.0,0.3]", "--set", "metrics.checks=[]"]


def test_a_run_shows_one_bar_that_ends_its_line(tmp_path, capsys):
    assert main(["run", "ch2_ude2_sin", *SHORT, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    last = err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("ch2_ude2_sin [##############################] 100.0 %"), err
    assert err.endswith("\n")


def test_a_run_that_ends_early_says_where_and_closes_its_bar(tmp_path, capsys):
    assert main(["run", "ch4_abs_case1_nominal", "--out", str(tmp_path / "b")]) == 0
    cap = capsys.readouterr()
    last = cap.err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("ch4_abs_case1_nominal (ended at 25 %) [#") and cap.err.endswith("\n"), cap.err
    assert cap.out.splitlines()[0].startswith("  rms_sigma")  # results start on their own line


def test_quiet_prints_no_bar(tmp_path, capsys):
    assert main(["--quiet", "run", "ch2_ude2_sin", *SHORT, "--out", str(tmp_path / "c")]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and "rms_sigma" in cap.out


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"smc-mj {metadata.version('smc_mj')}"
