"""Actuators as built: hardware ranges in every MJCF actuator, scenarios on hardware or
ideal actuators, the demand clipped by the controller with its estimators fed the
applied input (no wind-up), and the per-run limit metrics."""

import numpy as np
import pytest

from smc_mj.control.controllers.saturation import InputLimits
from smc_mj.errors import ConfigError
from smc_mj.harness import metrics
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants.models import make_plant, plant_classes
from smc_mj.scenario import build, load_scenario, run_metrics


@pytest.mark.parametrize("model", list(plant_classes()))
def test_every_mjcf_actuator_has_a_range(model):
    p = make_plant(model, control_period=1e-3 if model != "vehicle" else 2e-3)
    assert p.model.nu > 0 and p.model.actuator_ctrllimited.all(), model
    lo, hi = p.model.actuator_ctrlrange.T
    assert (np.isfinite(lo) & np.isfinite(hi) & (lo < hi)).all()


@pytest.mark.parametrize("model", [m for m in plant_classes() if m != "abs_rig"])
def test_every_two_way_actuator_saturates_symmetrically(model):
    """A motor's amplifier (a voltage or current limit) saturates at +-the same value, and so
    does a steering actuator; only the ABS rig's brake acts one way (its duty 0..1)."""
    p = make_plant(model, control_period=1e-3 if model != "vehicle" else 2e-3)
    lo, hi = p.model.actuator_ctrlrange.T
    np.testing.assert_allclose(lo, -hi, rtol=0, atol=1e-12, err_msg=model)
    lim = p.command_limits()
    np.testing.assert_allclose(np.asarray(lim.lo), -np.asarray(lim.hi), rtol=0, atol=1e-12, err_msg=model)


def test_abs_command_range_is_the_pwm_duty_and_maps_onto_the_ctrlrange():
    rig = make_plant("abs_rig", control_period=1e-3)
    lim = rig.command_limits()
    assert (lim.lo[0], lim.hi[0]) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert rig.ctrl_of([lim.hi[0]], time=0.0)[0] == pytest.approx(rig.model.actuator_ctrlrange[0, 1])


def test_input_limits_clip_with_a_moving_offset():
    lim = InputLimits([-0.5], [0.5], offset=lambda t: np.array([0.1 * t]))
    np.testing.assert_allclose(lim.bounds(2.0), ([-0.7], [0.3]))
    np.testing.assert_allclose(lim.clip(2.0, np.array([0.6, -0.9, 0.0])), [0.3, -0.7, 0.0])
    with pytest.raises(ConfigError, match="lo <= hi"):
        InputLimits([1.0], [0.0])


def test_limit_metrics_on_a_known_sequence():
    ud = np.array([0.0, 5.0, 12.0, -3.0, -11.5, 10.0]).reshape(-1, 1)
    m = metrics.limit_metrics(ud, -10.0, 10.0)
    assert m["peak_u_demand"] == 12.0
    assert m["limit_fraction"] == pytest.approx(2 / 6)  # 10.0 itself is inside
    assert m["limit_excess"] == pytest.approx(2.0)
    assert m["within_limits"] is False
    one_sided = metrics.limit_metrics(ud, 0.0, np.inf)
    assert one_sided["limit_fraction"] == pytest.approx(2 / 6) and one_sided["limit_excess"] == 11.5
    inside = metrics.limit_metrics(ud, -20.0, 20.0)
    assert inside["within_limits"] is True and inside["limit_excess"] == 0.0
    checks = metrics.evaluate_checks({"within_limits": False}, ["within_limits"])
    assert checks == [("within_limits", False, 0.0)]
    assert metrics.evaluate_checks({}, ["within_limits"])[0][1] is False  # absent: fails


def _fig2_3(actuators: str):
    spec, _ = load_scenario(
        "ch2_fig2_3_plain_surface", overrides=[f'actuators="{actuators}"', "duration=0.05", "metrics.window=[0.0,0.05]"]
    )
    b = build(spec)
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    return b, rec, run_metrics(b, rec)


def test_hardware_clips_the_demand_and_ideal_lifts_the_range():
    b, rec, m = _fig2_3("hardware")
    assert b.plant.model.actuator_ctrllimited.all()
    assert m["initial_u"] == pytest.approx(100.0) and m["peak_u_demand"] == pytest.approx(4018.0)
    assert np.abs(rec.u).max() <= 100.0 and not m["within_limits"]
    bi, reci, mi = _fig2_3("ideal")
    assert not bi.plant.model.actuator_ctrllimited.any()
    assert mi["initial_u"] == pytest.approx(4018.0)  # the thesis' unconstrained Fig. 2.3
    np.testing.assert_array_equal(reci.u, reci.u_demand)
    # ideal actuators still judge the demand against the hardware range
    assert not mi["within_limits"] and mi["limit_excess"] == pytest.approx(3918.0)


def test_analytic_plants_have_no_hardware():
    with pytest.raises(ConfigError, match="actuators: the analytic ch3_example has no hardware"):
        build(load_scenario("ch3_example_case1", overrides=['actuators="hardware"'])[0])
    b = build(load_scenario("ch3_example_case1")[0])
    assert b.actuators == "ideal" and b.limits is None


def test_shipped_scenarios_state_their_actuators():
    from smc_mj.scenario import list_scenarios

    for name, _ in list_scenarios():
        spec, _ = load_scenario(name)
        assert spec.actuators in ("hardware", "ideal"), name


PULSE_END, TAU, LIMIT = 2.5, 0.01, 100.0


def _windup_run(tmp_path, estimator_input):
    """Ch. 2's msd on the UDE law alone (eps = 1e6, tau = 10 ms) with a -90 N push on
    2..2.5 s: the plant (gear 0.6) can give at most 60 N, so the demand saturates."""
    f = tmp_path / "push.toml"
    f.write_text("""extends = "ch2_fig2_3_modified_surface.toml"
description = "anti-windup probe"
# the -90 N push is beyond rho on purpose (Assumption 2.2): it must saturate the input
assumptions = "warn"
duration = 3.2
[controller]
ude = { tau = 0.01, order = 1 }
literal_start = false
[[disturbances]]
channel = "joint"
target = "x"
label = "v"
signal = { type = "sine", amplitude = 1.0, frequency = 1.0 }
[[disturbances]]
channel = "joint"
target = "x"
label = "push"
signal = { type = "pulse", start = 2.0, width = 0.5, amplitude = -90.0 }
[metrics]
window = [0.5, 3.2]
checks = []
""")
    b = build(load_scenario(f)[0])
    b.controller.estimator_input = estimator_input
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    t, ud = rec.t, rec.u_demand[:, 0]
    sat = np.abs(ud) > LIMIT + 1e-9
    k = np.searchsorted(t, PULSE_END + 10 * TAU)
    return {
        "released": float(t[sat].max()),
        "peak_demand": float(np.abs(ud).max()),
        "e_tilde_10tau": float(abs(rec.e[k, 0] - rec.e_hat[k])),
        "sigma_overshoot": float(rec.sigma[t > PULSE_END].max()),
        "peak_applied": float(np.abs(rec.u[:, 0]).max()),
    }


def test_the_ude_fed_the_applied_input_does_not_wind_up(tmp_path):
    good = _windup_run(tmp_path, "applied")
    naive = _windup_run(tmp_path, "demanded")
    assert good["peak_applied"] == naive["peak_applied"] == pytest.approx(LIMIT)
    # as built: the limit releases within 3 tau of the push's end and the estimate has
    # recovered 10 tau after it (measured 0.18 from 15 at the release)
    assert good["released"] - PULSE_END < 3 * TAU
    assert good["e_tilde_10tau"] < 0.5
    assert good["sigma_overshoot"] < 0.0  # sigma comes back from one side
    # the naive realisation (the demand in the estimator) winds up: its estimate runs
    # off while the limit binds (measured |e~| 2578 at 10 tau), the demand peaks >10x
    # higher (2923 vs 180), the limit holds 0.4 s past the push and sigma overshoots
    assert naive["e_tilde_10tau"] > 1000 * good["e_tilde_10tau"]
    assert naive["peak_demand"] > 10 * good["peak_demand"]
    assert naive["released"] - PULSE_END > 0.3
    assert naive["sigma_overshoot"] > 5.0


def test_a_huge_gain_on_hardware_actuators_bangs_instead_of_diverging():
    spec, _ = load_scenario(
        "ch2_ude2_sin", overrides=["controller.k=1e9", "duration=0.05", "metrics.window=[0.0,0.05]"]
    )
    b = build(spec)
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)  # ideal: PlantDiverged
    m = run_metrics(b, rec)
    assert np.abs(rec.u).max() == pytest.approx(100.0) and np.isfinite(rec.x).all()
    assert m["limit_fraction"] > 0.5 and not m["within_limits"]


def test_report_puts_each_run_beside_the_thesis_claim(tmp_path, capsys):
    from smc_mj.cli import main

    short = ["--set", "duration=0.05", "--set", "metrics.window=[0.0,0.05]"]
    for name in ("ch2_fig2_3_plain_surface", "ch2_fig2_3_modified_surface"):
        assert main(["run", name, *short, "--out", str(tmp_path / name)]) == 0
    assert (
        main(
            [
                "report",
                str(tmp_path / "ch2_fig2_3_plain_surface"),
                str(tmp_path / "ch2_fig2_3_modified_surface"),
                "--out",
                str(tmp_path / "r.html"),
            ]
        )
        == 0
    )
    page = (tmp_path / "r.html").read_text()
    table = page.split("Control within limits")[2].split("</table>")[0]  # [1]: the contents
    rows = {r.split("</td><td>")[2]: r for r in table.split("<tr><td>")[1:]}
    plain, modified = rows["ch2_fig2_3_plain_surface"], rows["ch2_fig2_3_modified_surface"]
    assert "ideal" in plain and "[-100, 100]" in plain and "4018" in plain and ">exceeds<" in plain
    assert "hardware" in modified and ">within<" in modified and "Fig. 2.3" in modified
    out = capsys.readouterr().out
    assert "actuators ideal: demand peak 4018 N in range [[-100.0, 100.0]]: OUTSIDE" in out


def test_ideal_actuators_lift_the_steering_rate_limit_too():
    from smc_mj.scenario import build, load_scenario

    hw = build(load_scenario("ch5_steering_dlc_case1_mu0p5")[0])
    ideal = build(load_scenario("ch5_steering_dlc_case1_mu0p5", overrides=['actuators="ideal"'])[0])
    assert hw.plant.steer_rate_max == 1.0 and ideal.plant.steer_rate_max == np.inf
    assert not ideal.plant.model.actuator_ctrllimited.any()
