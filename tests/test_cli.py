"""End-to-end tests of the smc-mj command line, through the shipped scenarios."""

import json
import subprocess
import sys

import numpy as np
import pytest

from smc_mj.cli import main
from smc_mj.scenario import build, load_scenario


def _run(name, out, *extra):
    code = main(["run", name, "--out", str(out), *extra])
    return code, json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every scenario the assertions below need, run once through the CLI."""
    root = tmp_path_factory.mktemp("runs")
    # the ch. 2 runs the report shows (the tables' orderings over all fourteen are checked
    # from the golden records below, which the slow job holds every run to)
    names = ["ch2_sat_sin_eps0p02", "ch2_ude1_sin_tau1ms", "ch2_ude2_sin"]
    names += [
        "ch3_pendulum_ude1",
        "ch3_pendulum_ude1_dist",
        "ch3_pendulum_ude2_dist",
        "ch6_ecp220_T20ms_order1",
        "ch6_ecp220_T20ms_order2",
    ]
    names += [f"mm_{m}_{c}" for m in ("cartpole", "flexible_joint", "ecp220") for c in ("smc", "eid")]
    names += ["ch3_example_observer"]  # the other ch. 3 example cases: from their records below
    out = {}
    for n in names:
        code, res = _run(n, root / n)
        out[n] = (code, res, root / n)
    return out


def _m(runs, name, key):
    return runs[name][1]["metrics"][key]


def test_every_run_wrote_its_outputs(runs):
    for name, (code, _res, d) in runs.items():
        assert code == 0, name
        for f in (
            "trajectory.npz",
            "metrics.json",
            "manifest.json",
            "states.png",
            "control.png",
            "sigma.png",
            "estimation.png",
        ):
            assert (d / f).exists(), (name, f)
        arrays = np.load(d / "trajectory.npz", allow_pickle=False)
        assert np.isfinite(arrays["x"]).all()
        assert {"t", "x", "x_hat", "y", "u", "sigma", "e", "e_hat", "ref", "qpos"} <= set(arrays.files)
        man = json.loads((d / "manifest.json").read_text())
        assert man["seed"] == 0 and len(man["scenario_sha256"]) == 64
        assert {"mujoco", "numpy", "control", "smc_mj"} <= set(man["versions"])


def _banded(name, key):
    """``(lowest, highest)`` a run of ``name`` may give for ``key`` and stay in its golden
    band (the slow job's ``smc-mj golden`` holds every shipped run to it)."""
    from smc_mj.studies import golden

    return golden.band_range(golden.load(name)["metrics"][key])


def _ordered(names, key):
    """True when every run of ``names`` inside its band gives ``key`` rising strictly
    along ``names`` (the bands do not overlap, in that order)."""
    bands = [_banded(n, key) for n in names]
    return all(hi < lo for (_, hi), (lo, _) in zip(bands[:-1], bands[1:], strict=True))


@pytest.mark.parametrize("dist", ["sin", "saw"])
def test_ch2_tables_2_1_to_2_3_orderings_hold_for_every_run_inside_the_golden_bands(runs, dist):
    """Tables 2.1-2.3's orderings in physics, for any run the golden bands admit (the
    records' values, bands that do not overlap; the slow job runs all fourteen against
    them), and for the three the report shows, run here through the CLI."""
    sat = [f"ch2_sat_{dist}_eps{e}" for e in ("0p02", "0p2", "2p0")]
    ude = [f"ch2_ude1_{dist}_tau{t}" for t in ("1ms", "10ms", "100ms")]
    assert _ordered(sat, "rms_sigma")  # Table 2.1: rises with eps
    assert _ordered(ude, "rms_sigma")  # Table 2.2: rises with tau
    assert _ordered([f"ch2_ude2_{dist}", ude[0], sat[0]], "rms_sigma")  # Table 2.3
    if dist == "sin":
        got = [_m(runs, n, "rms_sigma") for n in ("ch2_ude2_sin", "ch2_ude1_sin_tau1ms", "ch2_sat_sin_eps0p02")]
        assert got[0] < got[1] < got[2]
        for n, v in zip(("ch2_ude2_sin", "ch2_ude1_sin_tau1ms", "ch2_sat_sin_eps0p02"), got, strict=True):
            lo, hi = _banded(n, "rms_sigma")
            assert lo <= v <= hi, (n, v, lo, hi)


def test_fig_2_3_modified_surface_initial_control():
    """Fig. 2.3's kick, for any run inside the golden bands."""
    assert _banded("ch2_fig2_3_plain_surface", "initial_u")[0] > 2000
    assert _banded("ch2_fig2_3_modified_surface", "initial_u")[1] < 50


def test_ch3_pendulum_tracks_and_second_order_lowers_the_e_tilde_bound(runs):
    """The observer-controller with the angle sensed tracks (RMS 4.6 / 9.3 / 2.0 mrad
    without d, with d = 20 sin 2 pi t, with d and the second-order observer); the second
    order lowers the e_tilde bound (Fig. 3.8) 5x and the tracking error 4.6x (measured)."""
    for n, top in (("ch3_pendulum_ude1", 6e-3), ("ch3_pendulum_ude1_dist", 1.2e-2), ("ch3_pendulum_ude2_dist", 3e-3)):
        assert _m(runs, n, "rms_tracking") < top
    assert _m(runs, "ch3_pendulum_ude2_dist", "ub_e_tilde") < 0.25 * _m(runs, "ch3_pendulum_ude1_dist", "ub_e_tilde")
    assert _m(runs, "ch3_pendulum_ude2_dist", "rms_tracking") < 0.3 * _m(runs, "ch3_pendulum_ude1_dist", "rms_tracking")
    assert runs["ch3_pendulum_ude1_dist"][1]["disturbances"] == {"d": "matched"}


def test_ch3_example_cases_on_the_analytic_plant(runs):
    """Cases 1-3 track the model; the second-order UDE cuts the sigma bound by ~10x
    (Fig. 3.5); the observer-controller keeps x_tilde bounded with only x1 measured. The
    observer-controller runs here through the CLI; cases 1-3 hold for every run inside
    their golden bands (each check at both ends of its metric's band; the slow job runs
    them against the bands)."""
    from smc_mj.harness.metrics import CHECK_RE, evaluate_checks

    assert all(c["passed"] for c in runs["ch3_example_observer"][1]["checks"])
    assert _m(runs, "ch3_example_observer", "ub_x_tilde") < 0.05
    for n in ("ch3_example_case1", "ch3_example_case2_g", "ch3_example_case2_fast", "ch3_example_case3"):
        checks = load_scenario(n)[0].metrics.checks
        assert checks, n
        for end in (0, 1):
            names = {CHECK_RE.match(c).group(1) for c in checks}
            ends = {k: _banded(n, k)[end] for k in names}
            assert all(ok for _, ok, _ in evaluate_checks(ends, checks)), (n, end, ends)
    assert _banded("ch3_example_case3", "rms_sigma")[1] < 0.12 * _banded("ch3_example_case1", "rms_sigma")[0]
    assert _banded("ch3_example_case3", "ub_sigma")[1] < 0.15 * _banded("ch3_example_case1", "ub_sigma")[0]


def test_ch6_sigma_bounded_at_20ms_and_second_order_narrows_the_band(runs):
    b1 = _m(runs, "ch6_ecp220_T20ms_order1", "ub_sigma")
    b2 = _m(runs, "ch6_ecp220_T20ms_order2", "ub_sigma")
    assert np.isfinite(b1) and b2 < 0.5 * b1
    assert _m(runs, "ch6_ecp220_T20ms_order2", "rms_tracking") < 0.05


@pytest.mark.parametrize("model", ["cartpole", "flexible_joint", "ecp220"])
def test_mismatched_smc_eid_halves_the_output_error(runs, model):
    plain = _m(runs, f"mm_{model}_smc", "rms_tracking")
    eid = _m(runs, f"mm_{model}_eid", "rms_tracking")
    assert eid < 0.5 * plain
    for c in ("smc", "eid"):
        labels = runs[f"mm_{model}_{c}"][1]["disturbances"]
        assert set(labels.values()) == {"mismatched"}
    spec, path = load_scenario(f"mm_{model}_ude")  # labelled at build, without a run
    assert set(build(spec, where=str(path)).labels.values()) == {"mismatched"}


def test_report_puts_thesis_numbers_beside_ours(runs, tmp_path):
    dirs = [str(runs[n][2]) for n in ("ch2_sat_sin_eps0p02", "ch2_ude1_sin_tau1ms", "ch2_ude2_sin")]
    out = tmp_path / "report.html"
    assert main(["report", *dirs, "--out", str(out)]) == 0
    page = out.read_text()
    assert "Thesis tables beside ours" in page and "states.png" in page
    rows = {r.split("</td>")[3].split(">")[-1]: r for r in page.split("<tr>")[1:] if r.count("<td") >= 6}
    for scen, theirs in (
        ("ch2_sat_sin_eps0p02", "0.0004524"),
        ("ch2_ude1_sin_tau1ms", "0.0001926"),
        ("ch2_ude2_sin", "6.475e-05"),
    ):
        ours = f"{_m(runs, scen, 'rms_sigma'):.4g}"  # our own number, in the thesis' row
        assert f"<td>{ours}</td><td>{theirs}</td>" in rows[scen], (scen, rows[scen])


def test_list_answers_without_importing_mujoco_and_names_every_plant():
    """``smc-mj list`` reads the plants' summaries from their sources (the registry), so
    it pays for no mujoco import; the registry is every plant class, each under its own
    MODEL name, and each summary is its docstring's first line."""
    import subprocess
    import sys

    code = (
        "import io, contextlib, sys\n"
        "from smc_mj.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['list']) == 0\n"
        "print(sorted(m for m in ('mujoco', 'control', 'scipy', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    from smc_mj.plants.models import plant_classes
    from smc_mj.plants.registry import PLANTS, summaries

    classes = plant_classes()
    assert list(classes) == list(PLANTS) and all(c.MODEL == n for n, c in classes.items())
    assert summaries() == {n: c.__doc__.strip().splitlines()[0] for n, c in classes.items()}


def test_list_and_check_models(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "ch3_pendulum_ude2_dist" in out and "cartpole" in out and "INVALID" not in out
    assert len([ln for ln in out.splitlines() if ln.startswith("  ch")]) >= 60
    assert main(["check-models"]) == 0
    out = capsys.readouterr().out
    import re

    rows = [ln.split() for ln in out.splitlines() if ln.endswith(("pass", "FAIL"))]
    assert len(rows) >= 13 and all(r[-1] == "pass" for r in rows)
    for r in rows:  # every error below its tolerance, as numbers
        assert float(r[-3]) <= float(r[-2]), r
    assert re.search(r"^\d+ passed, 0 failed$", out, re.M)


def test_two_second_render_is_a_playable_mp4(tmp_path):
    from smc_mj.outputs.render import read_video_info

    code, res = _run(
        "ch3_pendulum_ude1_dist", tmp_path, "--render", "--set", "duration=2.0", "--set", "metrics.window=[0.0,2.0]"
    )
    assert code in (0, 1)  # the 6 s checks do not apply to a 2 s run
    info = read_video_info(tmp_path / "video.mp4")
    assert info["width"] == 640 and info["height"] == 480
    assert info["frames"] == res["video"]["frames"] == 60


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "smc_mj.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "body, match",
    [
        (
            'extends = "ch2_ude2_sin.toml"\nfoo = 1\n',
            r"\.toml: foo: unknown field; valid: abs, actuators, analytic, assumptions, control_period",
        ),
        ('extends = "ch2_ude2_sin.toml"\nduration = "long"\n', r"duration: Input should be a valid number"),
        (
            'extends = "ch2_ude2_sin.toml"\nmodel = "segway"\n',
            r"model: unknown 'segway'; valid: abs_rig, cartpole, ecp220, flexible_joint, msd, vehicle, "
            r"ch3_example, pendulum, or an MJCF file",
        ),
        (
            'extends = "ch2_ude2_sin.toml"\n[controller]\ntype = "pid"\n',
            r"controller\.type: unknown type 'pid'; valid: adrc, boundary_layer, delta_model_following, lqr, "
            r"model_following, smc_eid, super_twisting, terminal_smc, or 'package.module:Family'",
        ),
        (
            'extends = "ch2_ude2_sin.toml"\n[controller]\nk = -5.0\n',
            r"controller\.k: Input should be greater than 0",
        ),
        (
            'extends = "ch2_ude2_sin.toml"\n[controller.ude]\norder = 20\n',
            r"controller\.ude\.order: Input should be less than or equal to 8",
        ),
        (
            'extends = "ch2_ude2_sin.toml"\n[[disturbances]]\nchannel = "joint"\ntarget = "x"\nsignal = { type = '
            '"sinus" }\n',
            r"disturbances\.0\.signal: .*unknown signal 'sinus'; valid: constant, step",
        ),
        (
            'extends = "ch2_ude2_sin.toml"\n[metrics]\nchecks = ["rms_sigmaa < 1"]\n',
            r"unknown metric 'rms_sigmaa'; valid: rms_sigma",
        ),
        # a baseline's controller table, a shipped base named without .toml
        (
            'extends = "baseline_mm_ecp220_lqr"\n[controller]\ntype = "lqr"\nbandwidth = "x"\n',
            r"controller\.bandwidth: Input should be a valid number",
        ),
        (
            'extends = "baseline_mm_ecp220_lqr"\n[controller]\ntype = "lqr"\nbandwith = 4.0\n',
            r"controller\.bandwith: unknown field \(did you mean 'bandwidth'\?\); valid: bandwidth,",
        ),
        (
            'extends = "baseline_mm_ecp220_adrc"\n[controller]\ntype = "adrc"\nomega_o = nan\n',
            r"controller\.omega_o: Input should be a finite number",
        ),
        (
            'extends = "baseline_mm_ecp220_sta"\n[controller]\ntype = "super_twisting"\nlipschitz = -1.0\n',
            r"controller\.lipschitz: Input should be greater than 0",
        ),
        ('extends = "nope"\n', r"extends: 'nope' is neither a file beside it nor a shipped scenario"),
        ("extends = 3\n", r"extends: write a scenario file's path or a shipped scenario's name"),
        ("", r"description: Field required"),
        ("duration = = 3\n", r"not valid TOML \(Invalid value \(at line 1, column 12\)\)"),
    ],
)
def test_bad_scenarios_give_one_line_and_exit_2(tmp_path, body, match):
    import re

    f = tmp_path / "bad.toml"  # outside the package: extends finds the shipped base by name
    f.write_text(body)
    res = _cli("run", str(f), "--out", str(tmp_path / "out"))
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert re.search(match, lines[0]), lines[0]
    assert str(f) in lines[0]


@pytest.mark.parametrize(
    "args, match",
    [
        (
            ["run", "ch2_ude9"],
            r"ch2_ude9: no such scenario \(did you mean 'ch2_ude2_sin'\?\); valid: baseline_ch2_flexible_joint_adrc",
        ),
        (
            ["run", "ch2_ude2_sin", "--set", "controller.eps=-1"],
            r"controller\.eps: Input should be greater than 0",
        ),
        (
            ["run", "ch2_ude2_sin", "--set", "controller.kk=1"],
            r"controller\.kk: unknown field \(did you mean 'k'\?\); valid: alpha, eps, inner, k, ",
        ),
        (["run", "ch2_ude2_sn"], r"no such scenario \(did you mean 'ch2_ude2_sin'\?\)"),
        (["run", "ch2_ude2_sin", "--set", "x0=[1.0]"], r"x0: 1 values for the 2 states x1, x2 of view 'ch2'"),
        (
            ["run", "ch2_ude2_sin", "--set", 'perturbations=[{target = "joint_damping", name = "y", value = 1.0}]'],
            r"unknown joint 'y'; valid joints: x",
        ),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        (
            ["bench", "--models", "msd,cartpol"],
            r"bench --models: unknown model 'cartpol' \(did you mean 'cartpole'\?\); choose from abs_rig, cartpole, ",
        ),
    ],
)
def test_bad_command_lines_give_one_line_and_exit_2(tmp_path, args, match):
    import re

    if args[0] == "run":
        args = [*args, "--out", str(tmp_path)]
    res = _cli(*args)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert re.search(match, lines[0]), lines[0]


def test_failed_check_and_divergence_exit_1(tmp_path):
    code, res = _run("ch2_ude2_sin", tmp_path / "a", "--set", 'metrics.checks=["rms_sigma < 1e-12"]')
    assert code == 1 and res["checks"][0]["passed"] is False
    res = _cli(
        "run", "ch2_ude2_sin", "--out", str(tmp_path / "b"), "--set", "controller.k=1e9", "--set", 'actuators="ideal"'
    )  # ideal: a clipped actuator only bangs
    assert res.returncode == 1 and "diverged at t = " in res.stderr and "Traceback" not in res.stderr


def test_missing_gl_prints_one_line_and_still_writes_the_numbers(tmp_path):
    import os

    env = {**os.environ, "MUJOCO_GL": "disable"}
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "smc_mj.cli",
            "run",
            "ch2_ude2_sin",
            "--render",
            "--set",
            "duration=0.3",
            "--set",
            "metrics.window=[0.0,0.3]",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert res.returncode == 0, res.stderr
    skipped = [ln for ln in res.stderr.splitlines() if "render skipped" in ln]
    assert len(skipped) == 1 and "no OpenGL" in skipped[0] and "fix:" in skipped[0]
    assert (tmp_path / "metrics.json").exists() and (tmp_path / "trajectory.npz").exists()
    assert not (tmp_path / "video.mp4").exists()


def test_missing_ffmpeg_prints_one_line_and_still_writes_the_numbers(tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    def no_ffmpeg():
        raise RuntimeError("No ffmpeg exe could be found")

    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", no_ffmpeg)
    code, res = _run(
        "ch2_ude2_sin",
        tmp_path,
        "--render",
        "--set",
        "duration=0.3",
        "--set",
        "metrics.checks=[]",
        "--set",
        "metrics.window=[0.0,0.3]",
    )
    err = capsys.readouterr().err
    assert code == 0 and "video" not in res
    line = [ln for ln in err.splitlines() if "render skipped" in ln]
    assert len(line) == 1 and "no ffmpeg" in line[0] and "pip install imageio-ffmpeg" in line[0]
    assert (tmp_path / "metrics.json").exists()


@pytest.mark.slow
def test_the_bench_times_a_rows_pieces_in_rounds_each_inside_its_context():
    """best_of_each: every round times each entry once, in turn (the loop and MuJoCo's
    stepping share the host's quiet moments), prepare untimed but inside the context, and
    each entry's figure is its fastest repetition."""
    import contextlib
    import unittest.mock

    from smc_mj.cli import bench

    calls, inside = [], []
    ticks = iter([0.0, 3.0, 10.0, 11.0, 20.0, 22.0, 30.0, 30.5])  # a: 3 then 2; b: 1 then 0.5

    @contextlib.contextmanager
    def ctx():
        inside.append(True)
        yield
        inside.append(False)

    def prepare():
        calls.append("prepare b")
        assert inside[-1] is True  # built inside b's context
        return "fresh"

    with unittest.mock.patch.object(bench.time, "perf_counter", lambda: next(ticks)):
        best = bench.best_of_each(
            {"a": (lambda: calls.append("a"), None, None), "b": (lambda x: calls.append(f"b {x}"), prepare, ctx)}, 2
        )
    assert calls == ["a", "prepare b", "b fresh", "a", "prepare b", "b fresh"]
    assert best == {"a": 2.0, "b": 0.5}


@pytest.mark.parametrize(
    "models",
    [
        # the default run: a row of each compiled-loop family's law (a sampled SMC, the body
        # force of the EID row, the ABS rig's wheel forces) and one render
        pytest.param("msd,cartpole,abs_rig", id="three-models"),
        pytest.param("", id="every-model", marks=pytest.mark.slow),
    ],
)
def test_bench_reports_ratios_and_writes_json(models, tmp_path, capsys):
    """The benchmark command runs end to end; its figures are ratios measured in one
    run (no timing is asserted here)."""
    from smc_mj.cli.bench_sections import BENCH_CASES
    from smc_mj.plants.models import plant_classes

    out = tmp_path / "bench.json"
    assert main(["bench", "--steps", "300", "--sweep-duration", "0.2", "--models", models, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    asked = set(models.split(",")) if models else set(plant_classes())
    data = json.loads(out.read_text())
    rows = data["closed_loop"]
    assert {r["model"] for r in rows} == {label for label, scen in BENCH_CASES if load_scenario(scen)[0].model in asked}
    assert {r["model"] for r in data.get("render", [])} in (asked, set())  # none: GL missing here
    assert {r["control_every"] for r in rows} == {1, 10}
    assert all(r["ratio"] > 0 and r["bare_us_per_step"] > 0 for r in rows)
    tools = {t["tool"]: t for t in data["other_tools"]}
    assert {"solve_ivp", "python-control", "smc_mj (MuJoCo RK4, compiled loop)"} <= set(tools)
    assert min(t["ratio_to_smc_mj"] for t in tools.values()) == 1.0  # over the faster of ours
    assert all(t["final_error"] <= 1e-3 and t["ratio_to_smc_mj"] > 0 for t in tools.values())
    assert [b["batch"] for b in data["batch"]] == [1, 4, 16, 64] and data["sweep_run_s"] == 0.2
    costs = [b["s_per_run"] for b in data["batch"]]
    rises = any(b > a for a, b in zip(costs, costs[1:], strict=False))
    assert rises == ("target missed: the cost per run rises from batch" in printed)
    sc = data["sweep_scaling"]  # judged against what the host gives MuJoCo stepping on every core
    assert sc["ratio"] > 0 and sc["started_ratio"] > 0 and sc["host_scaling"] > 0
    assert sc["target"] == pytest.approx(0.9 * sc["host_scaling"])
    assert ("target missed: sweep scaling once started" in printed) == (sc["started_ratio"] < sc["target"])
    thr = data["sweep_throughput"]  # runs/s against cores x bare, as auto gives them and compiled
    assert set(thr["of_bare"]) == {"auto", "compiled", "compiled, started"}
    assert all(v > 0 for v in thr["of_bare"].values())
    assert thr["bare_s_per_run"] > 0
    br = data["breakdown"]["reference"]  # measured, every section of the loop accounted for
    names = {r["section"] for r in br["sections"]}
    assert {"physics (C, mj_step)", "controller", "channels", "rest"} <= names
    assert sum(r["share"] for r in br["sections"]) == pytest.approx(1.0, abs=1e-9)
    assert all(r["us_per_sample"] > 0 for r in br["sections"] if r["section"] != "rest")
    fast = {r["section"]: r for r in data["breakdown"]["compiled"]["sections"]}
    # the breakdown case (a body wrench, an EID observer) is one the compiled loop covers:
    # the kernel is a section and no per-sample Python section is: the controller's Python law
    # runs only on the first samples, checked against the compiled law (far below the kernel)
    kernel = fast["compiled loop (kernel: all of a sample, and C)"]
    assert kernel["us_per_sample"] > 0 and "compiled substeps (kernel and C)" not in fast
    assert fast.get("controller", {"share": 0.0})["share"] < kernel["share"]
    assert data["breakdown"]["speedup"] > 0
    user = data["user_run"]  # whole processes as a user runs them, against the physics floor
    assert user["scenario"] == "ch3_pendulum_ude2_dist" and user["physics_steps"] == 60000
    assert set(user["of_floor"]) == {"first", "later"} and all(v > 0 for v in user["of_floor"].values())
    assert "a run as a user runs it" in printed
    for key in ("first_call_s", "loop_first_call_s"):  # measured in fresh processes, not asserted on
        first = data["breakdown"][key]
        assert first["cached"] > 0 and first["compiling"] > 0
    # every shipped model's rows take the compiled loop, nothing left out of it
    assert all(r["compiled_path"] == "loop" and r["not_in_compiled_loop"] is None for r in rows)
    # a miss is flagged against MuJoCo stepping the run's own steps, with why the compiled
    # loop does not cover the row
    for r in rows:
        assert r["steps"] > 0 and r["run_steps_us_per_step"] > 0 and r["of_run_steps"] > 0
        flagged = f"target missed: {r['model']} control every {r['control_every']} step(s):" in printed
        assert flagged == (r["of_run_steps"] < r["target"])
        if flagged and r["not_in_compiled_loop"]:
            assert r["not_in_compiled_loop"] in printed
        cap = r["mujoco_cap"]  # measured; 1 without sensors (the truth's forward is the first step's)
        assert 0 < cap["cap"] <= 1 and cap["step_us"] > 0 and (cap["cap"] == 1) == (not r["sensors"])
        if flagged and r["sensors"] and r["compiled_path"] == "loop":
            assert f"MuJoCo's own work allows {cap['cap']:.2g}" in printed
    assert all(r["ratio_compiled"] > 0 for r in rows)
    assert "ratio_compiled" in printed
    # the render target judges the default preset's video end to end (overlay, encoding)
    for r in data.get("render", []):
        assert r["frames_per_s"] > 0 and r["encode_s_per_frame"] > 0
        if r["preset"] == "draft":
            v = r["video_frames_per_s"]
            assert v > 0 and (f"MISSES 60 frames/s by {60 / v:.2f}x" in printed) == (v < 60)


def test_the_bench_sweeps_the_scenario_as_shipped_unless_told_otherwise():
    """The sweep timings' runs are the scenario's own (6 s, judged over its window) by
    default; ``--sweep-duration`` gives runs of that length judged whole."""
    from smc_mj.cli.bench_command import SWEEP_CASE, sweep_runs
    from smc_mj.cli.parser import build_parser

    assert build_parser().parse_args(["bench"]).sweep_duration is None
    spec, _ = load_scenario(SWEEP_CASE)
    assert sweep_runs(None) == ([], 6.0) == ([], spec.duration)
    base, seconds = sweep_runs(0.5)
    short, _ = load_scenario(SWEEP_CASE, overrides=base)
    assert seconds == 0.5 and short.duration == 0.5 and short.metrics.window[0] == 0.0


@pytest.mark.parametrize("scenario", ["ch2_ude2_sin", "mm_cartpole_eid"])
def test_the_bench_replays_the_runs_own_steps(scenario, monkeypatch):
    """The bench's MuJoCo stepping of a run's steps starts each control period from the
    run's state with its inputs (ctrl, and the EID run's body force as xfrc_applied): one
    step replayed from period k is the run's state at period k + 1 (a plant at rest is
    not what a controlled run steps)."""
    import mujoco

    from smc_mj.cli import bench
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, load_scenario

    monkeypatch.setenv("SMC_MJ_COMPILED", "0")
    spec, _ = load_scenario(scenario)
    dt = build(spec).plant.timestep
    window = f"metrics.window=[0.0,{300 * dt!r}]"
    spec, _ = load_scenario(scenario, overrides=[f"control_period={dt!r}", f"duration={300 * dt!r}", window])
    b = build(spec)
    states, inputs = bench.run_periods(lambda: run_closed_loop(b.plant, b.controller, **b.run_kwargs))
    assert states.shape[0] == inputs.shape[0] == 300
    assert np.ptp(inputs[:, : b.plant.model.nu], axis=0).max() > 0  # the inputs move
    m = b.plant.model
    after = bench.replay(m, mujoco.MjData(m), states, inputs[:, None, :])
    np.testing.assert_allclose(after[:-1, 0], states[1:], rtol=1e-12, atol=1e-12)
    moved = np.abs(np.diff(states[:, 1 : 1 + m.nq], axis=0)).max()
    assert moved > 1e-6  # the plant moves: the comparison can see a wrong replay


def test_section_breakdown_times_exclusively_and_restores():
    """Nested timed calls count once, in their own section; the rest is what no section
    took; the wrapped attributes are the originals afterwards (a fake clock that each
    piece of work advances: no timing)."""
    from smc_mj.cli import bench

    now = [0.0]

    def work(seconds):
        now[0] += seconds

    class Work:
        def outer(self):
            work(2.0)
            self.inner()

        def inner(self):
            work(3.0)

    w = Work()
    original = Work.__dict__["outer"]
    spent = bench.section_breakdown(
        lambda: (w.outer(), w.inner(), work(1.0)),
        [(Work, "outer", "outer"), (Work, "inner", "inner")],
        clock=lambda: now[0],
    )
    assert spent == {"outer": 2.0, "inner": 6.0, "total": 9.0, "rest": 1.0}
    assert Work.__dict__["outer"] is original
