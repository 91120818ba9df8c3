"""Robustness margins (smc_mj.studies.margin, smc-mj margin, golden margin guards).

The search is checked on synthetic criteria whose boundary is known exactly (no
physics), then on real scenarios: the CLI on a shortened run, and the margin's
movement under a gain change that the band must catch.
"""

from __future__ import annotations

import json
import math

import pytest

from smc_mj.cli import main
from smc_mj.errors import ConfigError
from smc_mj.scenario import load_scenario
from smc_mj.studies import margin
from smc_mj.studies.margin import Axis, Criterion, Evaluator, parse_criterion, search_1d, search_2d


def synthetic(safe):
    """An Evaluator whose runs are rows with metric ``m`` = ``safe(point)`` (1 safe, 0 not)."""
    calls = []

    def run(points):
        calls.append(len(points))
        return [{"status": "ok", "m": 1.0 if safe(p) else 0.0} for p in points]

    return Evaluator(run, Criterion(("m > 0.5",))), calls


@pytest.mark.parametrize("boundary", [1.37, 2.9, 0.61])
def test_one_field_brackets_the_known_boundary_within_tol_in_both_directions(boundary):
    ax = Axis("x", 1.0, 0.05, 3.0)
    lower = 1.0 / boundary if boundary > 1 else boundary  # a boundary below the nominal too
    ev, _ = synthetic(lambda p: lower < p["x"] < boundary if boundary > 1 else p["x"] > lower)
    got = {m.direction: m for m in search_1d([ax], ev, tol=0.01, workers=2)}
    if boundary > 1:
        up = got["up"]
        assert up.status == "found"
        assert up.safe < boundary <= up.unsafe
        assert up.unsafe - up.safe <= 0.01 * (up.unsafe - 1.0) + 1e-12
    down = got["down"]
    assert down.status == "found"
    assert down.unsafe <= lower < down.safe
    assert down.safe - down.unsafe <= 0.01 * (1.0 - down.unsafe) + 1e-12
    assert math.isclose(down.margin, 1.0 - down.safe)


def test_a_criterion_that_fails_twice_is_reported_at_its_first_failure():
    ax = Axis("x", 0.0, 0.0, 10.0)
    ev, _ = synthetic(lambda p: not (2.0 < p["x"] < 3.0))  # unsafe only between 2 and 3
    (m,) = search_1d([ax], ev, tol=0.005, coarse=8)
    assert m.status == "found" and m.safe <= 2.0 < m.unsafe <= 3.0
    assert m.unsafe - m.safe <= 0.005 * m.unsafe + 1e-12


def test_status_beyond_range_and_nominal_fails():
    ax = Axis("x", 1.0, 1.0, 2.0)
    ev, _ = synthetic(lambda p: True)
    (m,) = search_1d([ax], ev)
    assert (m.status, m.safe, m.unsafe, m.width) == ("beyond_range", 2.0, None, 0.0)
    ev, _ = synthetic(lambda p: p["x"] > 5)
    (m,) = search_1d([ax], ev)
    assert (m.status, m.margin) == ("nominal_fails", 0.0)


def test_integer_and_grid_fields_end_on_neighbouring_values():
    ev, _ = synthetic(lambda p: p["d"] <= 13)
    (m,) = search_1d([Axis("d", 0, 0, 40, integer=True)], ev, tol=1e-6)
    assert (m.safe, m.unsafe) == (13, 14) and isinstance(m.safe, int)
    ev, _ = synthetic(lambda p: p["T"] < 0.0437)
    (m,) = search_1d([Axis("T", 0.01, 0.01, 0.1, quantum=0.001)], ev, tol=1e-6)
    assert m.safe == pytest.approx(0.043) and m.unsafe == pytest.approx(0.044)


def test_k_section_uses_the_workers_and_no_point_runs_twice():
    ax = Axis("x", 0.0, 0.0, 1.0)
    ev, calls = synthetic(lambda p: p["x"] < 0.4321)
    search_1d([ax], ev, tol=1e-3, coarse=4, workers=3)
    assert calls[0] == 5 and all(c == 3 for c in calls[1:])  # nominal + 4, then 3 a round
    keys = [Evaluator.key(r["point"]) for r in ev.rows.values()]
    assert len(keys) == len(set(keys)) == sum(calls)


def test_two_fields_trace_a_known_boundary():
    ax, ay = Axis("a", 0.5, 0.0, 1.0), Axis("b", 0.5, 0.0, 1.0)
    ev, _ = synthetic(lambda p: p["a"] + p["b"] < 1.3)  # the safe region is below a line
    reg = search_2d(ax, ay, ev, tol=0.01, coarse=6)
    assert reg.boundary
    for pt in reg.boundary:
        assert abs(pt["x"] + pt["y"] - 1.3) <= 0.011
    assert 0.7 < reg.as_dict()["safe_fraction"] < 0.9


def test_criteria_parse_and_bad_ones_are_one_line_errors():
    assert parse_criterion([], scenario_checks=["rms_u < 1"]).checks == ("rms_u < 1",)
    assert parse_criterion(["diverged"]).checks == ()
    assert parse_criterion(["checks", "within_limits"], scenario_checks=["rms_u < 1"]).checks == (
        "rms_u < 1",
        "within_limits",
    )
    crit = parse_criterion(["rms_u < 1"])
    assert crit.passes({"status": "ok", "rms_u": 0.5}) and not crit.passes({"status": "ok", "rms_u": 2})
    assert not crit.passes({"status": "diverged"})
    with pytest.raises(ConfigError, match="unknown metric 'rms_q'.*valid: rms_sigma"):
        parse_criterion(["rms_q < 1"])
    with pytest.raises(ConfigError, match="write 'metric < value'"):
        parse_criterion(["rms_u about 1"])


def test_axes_take_the_scenario_value_and_refuse_bad_ranges():
    spec, _ = load_scenario("ch3_pendulum_ude2_dist")
    ax = margin.parse_axis("perturbations.0.scale=1.0,4.0", spec)
    assert (ax.nominal, ax.lo, ax.hi, ax.directions()) == (1.5, 1.0, 4.0, ("down", "up"))
    assert margin.parse_axis("controller.k", spec).hi == pytest.approx(50.0)
    with pytest.raises(ConfigError, match="must hold the scenario's value 1.5"):
        margin.parse_axis("perturbations.0.scale=2,4", spec)
    with pytest.raises(ConfigError, match="no value there"):
        margin.parse_axis("perturbations.3.scale=1,4", spec)
    with pytest.raises(ConfigError, match="needs a number"):
        margin.parse_axis("controller.nominal=1,2", spec)
    ax = margin.parse_axis("control_period=0.0005,0.005", spec, timestep=5e-4)
    assert ax.quantum == 5e-4


def test_bad_margin_commands_exit_2_in_one_line_before_any_run(capsys):
    for argv, msg in (
        (["--vary", "perturbations.0.scale=0.5,1"], "must hold the scenario's value"),
        (["--vary", "controller.k=0,10"], "not a valid scenario"),
        (["--vary", "controller.k", "--criterion", "rms_q < 2"], "unknown metric"),
        (["--vary", "controller.k", "--tol", "2"], "--tol"),
        (["--vary", "a=1,2", "--vary", "b=1,2", "--vary", "c=1,2"], "one or two"),
    ):
        assert main(["margin", "ch3_pendulum_ude2_dist", *argv, "--out", "/tmp/never"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err, err


def test_the_cli_writes_the_margin_and_its_plot(tmp_path, capsys):
    """A shortened pendulum run: the disturbance amplitude's margin under the tracking
    check, bracketed to 2 % of the range, with the runs that bracket it."""
    out = tmp_path / "m"
    rc = main(
        [
            "-q",
            "margin",
            "ch3_pendulum_ude2_dist",
            "--set",
            "duration=3.0",
            "--set",
            "metrics.window=[2.0,3.0]",
            "--vary",
            "disturbances.0.signal.amplitude=0.9021739130434783,9",
            "--criterion",
            "rms_tracking < 3e-3",
            "--tol",
            "0.02",
            "--coarse",
            "4",
            "--workers",
            "2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    rec = json.loads((out / "margin.json").read_text())
    (m,) = rec["margins"]
    assert m["status"] == "found" and m["direction"] == "up"
    assert m["safe_run"]["rms_tracking"] < 3e-3 <= m["unsafe_run"]["rms_tracking"]
    assert m["bracket"] <= 0.02 * (m["unsafe"] - m["nominal"]) + 1e-12
    assert (out / "margin.png").stat().st_size > 10_000
    assert "disturbances.0.signal.amplitude up" in capsys.readouterr().out


@pytest.mark.slow  # measures two declared margins twice (about 70 s)
def test_declared_margins_are_recorded_with_bands_that_a_weakened_observer_leaves(capsys):
    """mm_ecp220_eid: its amplitude margin, re-measured as shipped, equals the record
    (runs are bit-identical); with the EID's observer poles 20 % slower the margin
    shrinks past its band, and smc-mj golden says so and fails."""
    from smc_mj.studies import golden

    n = "mm_ecp220_eid"
    spec, _ = load_scenario(n)
    rec = golden.load(n)["margins"]
    assert set(rec) == {"disturbances.0.signal.amplitude:up"}
    (m,) = rec.values()
    assert m["status"] == "found" and golden.margin_band(m) < 0.05 * m["margin"]
    now = golden.margins_of(n, spec, workers=2)
    assert now[next(iter(rec))]["margin"] == m["margin"]
    assert all(ok for *_, ok in golden.compare_margins(now, rec))
    weak = golden.perturbation(spec, "controller.observer.poles", 0.8)
    assert main(["-q", "golden", n, "--set", weak, "--workers", "2"]) == 1
    out = capsys.readouterr().out
    assert "margins SHRANK" in out and "margin disturbances.0.signal.amplitude:up" in out


def test_every_guarded_scenario_declares_what_the_issue_asks():
    from smc_mj.studies import golden

    want = {
        "ch3_pendulum_ude2_dist": {"perturbations.0.scale:up", "disturbances.0.signal.amplitude:up"},
        "ch4_abs_case1_nominal": {"abs.mass_change:up", "abs.mass_change:down", "abs.friction_scale:down"},
        "ch5_steering_dlc_case1_mu0p5": {"vehicle.mu:down"},
        "ch6_ecp220_T10ms_order1": {"control_period:up", "measurement.0.delay:up"},
        "mm_cartpole_eid": {"disturbances.0.signal.amplitude:up"},
        "mm_ecp220_eid": {"disturbances.0.signal.amplitude:up"},
        "mm_flexible_joint_eid": {"disturbances.0.signal.amplitude:up"},
        "ch2_ude1_sin_tau1ms": {"controller.ude.tau:up"},
    }
    for n, keys in want.items():
        spec, _ = load_scenario(n)
        assert {d.key for d in spec.margins} == keys, n
        rec = golden.load(n)["margins"]
        assert set(rec) == keys, n
        for key, m in rec.items():
            assert m["status"] in ("found", "beyond_range"), (n, key)
            assert golden.margin_band(m) <= 0.1 * m["margin"] + 1e-12, (n, key)
    # children do not inherit a margin
    assert load_scenario("ch3_pendulum_ude2_dist_encoder")[0].margins == []
    # the theory's limits sit beside two of them, and the physics agrees with them
    ch6 = golden.load("ch6_ecp220_T10ms_order1")["margins"]["control_period:up"]
    assert ch6["theory"][0]["limit"] == pytest.approx(2 / 30)
    assert abs(ch6["safe"] - 2 / 30) < 2e-3  # the delta circle of section 6.6, in physics
    ch2 = golden.load("ch2_ude1_sin_tau1ms")["margins"]["controller.ude.tau:up"]
    assert ch2["theory"][0]["limit"] <= ch2["safe"] < 1.2 * ch2["theory"][0]["limit"]


@pytest.mark.slow  # two two-field searches and a report (about 40 s)
def test_two_fields_from_the_cli_and_the_report_draws_both_kinds(tmp_path):
    """The UDE's tau against the reaching gain k on a shortened (2.49): the safe region's
    boundary points each sit between a safe and an unsafe run; the report shows it."""
    out = tmp_path / "region"
    rc = main(
        [
            "-q",
            "margin",
            "ch2_ude1_sin_tau1ms",
            "--set",
            "duration=1.0",
            "--set",
            "metrics.window=[0.5,1.0]",
            "--vary",
            "controller.ude.tau=0.001,0.2",
            "--vary",
            "controller.k=1,10",
            "--criterion",
            "ub_e_tilde < 1",
            "--coarse",
            "3",
            "--tol",
            "0.2",
            "--workers",
            "2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    rec = json.loads((out / "margin.json").read_text())
    reg = rec["region"]
    assert reg["fields"] == ["controller.ude.tau", "controller.k"] and len(reg["x"]) == 3
    assert reg["boundary"] and 0 < reg["safe_fraction"] < 1
    runs = {json.dumps(r["point"], sort_keys=True): r["safe"] for r in rec["runs"]}
    for b in reg["boundary"]:
        other = "controller.k" if b["along"] == "controller.ude.tau" else "controller.ude.tau"
        fixed = b["y"] if other == "controller.k" else b["x"]

        def key(v, b=b, other=other, fixed=fixed):
            return json.dumps({b["along"]: v, other: fixed}, sort_keys=True)

        assert runs[key(b["safe"])] is True and runs[key(b["unsafe"])] is False
    from smc_mj.outputs.report import write_report

    one = tmp_path / "one"
    assert (
        main(
            [
                "-q",
                "margin",
                "ch2_ude1_sin_tau1ms",
                "--set",
                "duration=1.0",
                "--set",
                "metrics.window=[0.5,1.0]",
                "--vary",
                "controller.ude.tau=0.001,0.2",
                "--criterion",
                "ub_e_tilde < 1",
                "--coarse",
                "3",
                "--tol",
                "0.1",
                "--workers",
                "2",
                "--out",
                str(one),
            ]
        )
        == 0
    )
    html = write_report([out, one], tmp_path / "r.html").read_text()
    assert html.count("margins: ch2_ude1_sin_tau1ms") == 4  # two sections: contents + heading
    assert "(2.48): the sigma bound inside the layer" in html  # the theory's limit, as a tooltip
    assert html.count("data:image/png;base64") >= 2


@pytest.mark.slow  # a local Dask cluster beside the process pool (about 25 s)
def test_a_margin_on_dask_equals_the_local_one(tmp_path):
    """The same search on a Dask cluster gives the same record (same runs, same bracket),
    and a batchable field's runs go through mujoco.batch chunks."""
    from distributed import LocalCluster

    argv = [
        "-q",
        "margin",
        "ch3_pendulum_ude1_dist",
        "--set",
        "duration=1.0",
        "--set",
        "metrics.window=[0.5,1.0]",
        "--vary",
        "perturbations.0.scale=0.1,1.5",
        "--criterion",
        "within_limits",
        "--coarse",
        "3",
        "--tol",
        "0.05",
    ]
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        assert (
            main([*argv, "--backend", "dask", "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "d")])
            == 0
        )
    assert main([*argv, "--workers", "2", "--out", str(tmp_path / "l")]) == 0
    dask, local = (json.loads((tmp_path / x / "margin.json").read_text()) for x in "dl")
    assert dask["margins"][0]["status"] == "found"
    assert dask["margins"][0]["safe"] == local["margins"][0]["safe"]
    assert [r["rms_tracking"] for r in dask["runs"]] == [r["rms_tracking"] for r in local["runs"]]
