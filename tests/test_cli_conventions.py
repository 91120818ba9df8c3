"""CLI conventions: an example in every command's --help, plain aligned `list`, a
report that says what it replaced, "did you mean" for scenario names."""

import pytest

from smc_mj.cli import build_parser, main

COMMANDS = (
    "validate",
    "fit",
    "check-models",
    "list",
    "run",
    "golden",
    "sweep",
    "margin",
    "tune",
    "bench",
    "report",
    "init",
    "compare",
)


@pytest.mark.parametrize("cmd", COMMANDS)
def test_every_command_help_has_an_example(cmd, capsys):
    with pytest.raises(SystemExit) as e:
        main([cmd, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "example:\n  smc-mj " + cmd in out


def test_the_parser_knows_every_command():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)


def test_list_is_plain_and_aligned(capsys):
    assert main(["list"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  ")]
    assert lines and not any("``" in ln or ":class:" in ln for ln in lines)
    starts = {len(ln) - len(ln[2:].split(maxsplit=1)[1]) for ln in lines}  # where the text begins
    assert len(starts) == 1


def test_report_says_when_it_replaces(tmp_path, capsys):
    run = tmp_path / "r"
    assert (
        main(["run", "ch2_ude2_sin", "--set", "duration=0.05", "--set", "metrics.window=[0.0,0.05]", "--out", str(run)])
        == 0
    )
    out = tmp_path / "rep.html"
    assert main(["report", str(run), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip().endswith(f"wrote {out.resolve()}")
    assert main(["report", str(run), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"replaced {out.resolve()}"


def test_a_misspelt_scenario_gets_a_suggestion(capsys):
    assert main(["run", "ch2_ude2_sinn"]) == 2
    err = capsys.readouterr().err
    assert "did you mean 'ch2_ude2_sin'" in err and len(err.strip().splitlines()) == 1


def test_the_report_is_self_contained_and_can_be_moved(tmp_path, capsys):
    """Plots inlined, the video copied beside the page, a table of contents; moving the
    page and its assets folder anywhere keeps every reference valid."""
    import re
    import shutil

    run = tmp_path / "runs" / "r"
    assert (
        main(
            [
                "run",
                "ch2_ude2_sin",
                "--set",
                "duration=0.3",
                "--set",
                "metrics.window=[0.0,0.3]",
                "--render",
                "--out",
                str(run),
            ]
        )
        == 0
    )
    out = tmp_path / "site" / "rep.html"
    assert main(["report", str(run), "--out", str(out)]) == 0
    moved = tmp_path / "sent"
    shutil.copytree(out.parent, moved)
    shutil.rmtree(tmp_path / "runs")  # the run directories are gone: the page must not need them
    page = (moved / "rep.html").read_text()
    srcs = re.findall(r'src="([^"]+)"', page)
    imgs = [s for s in srcs if s.startswith("data:image/png;base64,")]
    assert len(imgs) == 4  # states, control, sigma, estimation
    for s in srcs:
        assert s.startswith("data:") or (moved / s).is_file(), s
    assert "video" in page and (moved / "rep_assets" / "ch2_ude2_sin.mp4").stat().st_size > 1000
    toc = page.split("<nav>")[1].split("</nav>")[0]
    ids = re.findall(r'href="#(s\d+)"', toc)
    assert ids and all(f'<h2 id="{i}">' in page for i in ids)


def test_sweep_bands_cover_the_sampled_range_and_bin_in_log_space():
    import numpy as np

    from smc_mj.outputs.sweep_plots import _bands

    rng = np.random.default_rng(0)
    x = np.exp(rng.uniform(np.log(1e-4), np.log(1e-2), 200))
    y = np.log10(x) + 0.01 * rng.standard_normal(200)
    c, lo, hi, worst = _bands(x, y, log=True)
    assert c[0] == x.min() and c[-1] == x.max()
    inner = np.array(c[1:-1])
    # geometric bin centres: equally spaced in log10, a twelfth of the sampled span apart
    np.testing.assert_allclose(np.diff(np.log10(inner)), np.log10(x.max() / x.min()) / 12, rtol=1e-9)
    assert all(a <= w for a, w in zip(hi, worst, strict=True)) and all(a <= b for a, b in zip(lo, hi, strict=True))
    c_lin, *_ = _bands(x, y, log=False)
    assert c_lin[0] == x.min() and c_lin[-1] == x.max()
    np.testing.assert_allclose(np.diff(c_lin[1:-1]), (x.max() - x.min()) / 12, rtol=1e-6)


@pytest.mark.parametrize("bad", ["abc", "0,1e-4", "1.0"])
def test_validate_periods_are_checked_before_anything_runs(bad, capsys):
    assert main(["validate", "--periods", bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("smc-mj: --periods:") and "validate [" not in err  # no run started


def test_the_report_is_a_template_that_escapes_and_shows_units(tmp_path):
    """The page comes from the Jinja2 template with autoescape on: text from a run
    (a description, a disturbance label) cannot inject markup; every metric row of a run
    shows its unit and description; a metric the run lacks is not shown at all."""
    import json

    from smc_mj.outputs.report import write_report

    d = tmp_path / "r"
    d.mkdir()
    (d / "metrics.json").write_text(
        json.dumps(
            {
                "scenario": "r",
                "description": "<script>alert(1)</script> & co",
                "status": "check failed",
                "disturbances": {"<b>push</b>": "matched"},
                "metrics": {
                    "rms_sigma": 0.5,
                    "rms_u": 2.0,
                    "within_limits": True,
                    "peak_u_demand": 3.0,
                    "limit_fraction": 0.0,
                },
                "units": {
                    "rms_sigma": "m/s",
                    "rms_u": "N",
                    "within_limits": "",
                    "peak_u_demand": "N",
                    "limit_fraction": "1",
                },
                "checks": [{"check": "rms_sigma < 0.1", "passed": False, "value": 0.5}],
            }
        )
    )
    page = write_report([d], tmp_path / "rep.html").read_text()
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt; &amp; co" in page
    assert "<b>" not in page and "&lt;b&gt;push&lt;/b&gt; (matched)" in page
    assert (
        "<tr><td>rms_sigma</td><td>0.5</td><td>m/s</td><td>RMS of the sliding variable sigma over the window</td></tr>"
    ) in page
    assert "<tr><td>rms_u</td><td>2</td><td>N</td>" in page and "rms_tracking" not in page
    assert '<span class="status-check-failed">[check failed]</span>' in page
    assert '<div class="fail">rms_sigma &lt; 0.1: FAIL (0.5)</div>' in page
    assert "1 runs (0 ok, 1 check failed, 0 diverged)" in page
