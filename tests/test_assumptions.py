"""The thesis' checkable assumptions at build (smc_mj/control/assumptions.py, scenario.build): a
scenario that violates one fails to build with one line naming it, the numbers and the
fix; ``assumptions = "warn"`` builds it and carries the violation into metrics.json and
the report; every other shipped scenario builds clean."""

import json

import numpy as np
import pytest

from smc_mj.cli import main
from smc_mj.control import assumptions as asm
from smc_mj.errors import ConfigError
from smc_mj.scenario import build, list_scenarios, load_scenario

WARNED = {
    "mm_cartpole_ude": "2.1",
    "mm_ecp220_ude": "2.1",
    "mm_flexible_joint_ude": "2.1",
    "ch6_ecp220_T10ms_order1": "6.4.3",
    "ch6_ecp220_T10ms_order2": "6.4.3",
    "ch6_ecp220_T20ms_order1": "6.4.3",
    "ch6_ecp220_T20ms_order2": "6.4.3",
    "ch6_ecp220_T10ms_nominal": "6.4.3",
}


def _build(name, *overrides):
    spec, path = load_scenario(name, overrides=list(overrides))
    return build(spec, where=str(path))


def test_every_shipped_scenario_meets_its_assumptions_or_says_warn():
    for name, _ in list_scenarios():
        b = _build(name)
        got = sorted({v.assumption for v in b.violations})
        assert got == ([WARNED[name]] if name in WARNED else []), name
        assert (b.spec.assumptions == "warn") == (name in WARNED), name


def test_rho_below_the_matched_disturbance_fails_assumption_2_2():
    """ch. 2: at x = 0 the lumped uncertainty is the matched disturbance, 1 N through
    b = 1 (msd, view ch2): rho = 0.5 cannot bound it, rho = 1.01 can."""
    with pytest.raises(ConfigError) as err:
        _build("ch2_sat_sin_eps0p2", "controller.rho=0.5")
    msg = str(err.value)
    assert (
        "ch2_sat_sin_eps0p2.toml: Assumption 2.2 does not hold: rho = 0.5 is below the "
        "matched disturbance's peak |e(0, t)| = 1 " in msg
    )
    assert "set controller.rho >= 1" in msg and "\n" not in msg
    assert _build("ch2_sat_sin_eps0p2", "controller.rho=1.01").violations == []
    # a bias moves the peak: 1 + 0.5
    b = _build("ch2_sat_sin_eps0p2", "controller.rho=1.6", "disturbances.0.signal.bias=0.5")
    assert b.violations == []
    with pytest.raises(ConfigError, match=r"\|e\(0, t\)\| = 1.5 "):
        _build("ch2_sat_sin_eps0p2", "controller.rho=1.4", "disturbances.0.signal.bias=0.5")


def test_a_mismatched_disturbance_fails_assumption_2_1_unless_warned():
    with pytest.raises(
        ConfigError,
        match="Assumption 2.1 does not hold: disturbance tip_force "
        r"enters outside the input's range \(mismatched\)",
    ):
        _build("mm_cartpole_ude", 'assumptions="enforce"')
    b = _build("mm_cartpole_ude")
    assert [v.assumption for v in b.violations] == ["2.1"]


def test_an_output_with_an_invariant_zero_fails_assumption_4_1():
    """ch. 5: the yaw rate alone has the zero of the side-slip dynamics (at -0.536 for the
    nominal model at the design adhesion 0.3174; -1.689 at mu = 1)."""
    bad = ["controller.observer.C=[[0.0, 1.0]]", 'sensors=["yaw_rate"]']
    with pytest.raises(
        ConfigError,
        match=r"Assumption 4.1.3 does not hold: \(A, C, B\) has "
        "invariant zeros at -0.536, so no EID exists; measure "
        "another output",
    ):
        _build("ch5_steering_dlc_case1_mu0p5", *bad)
    b = _build("ch5_steering_dlc_case1_mu0p5", *bad, 'assumptions="warn"')
    assert [v.assumption for v in b.violations] == ["4.1.3"]


def test_a_model_outside_the_input_range_fails_assumption_3_3():
    """ch. 3: A_m must differ from the plant only where the input acts; a first row
    [0, 2] (x1' = 2 x2) is not g(x) L for the pendulum, nor B L for its linear model."""
    am = "controller.model={ A_m = [[0.0, 2.0], [-4.0, -4.0]], b_m = [0.0, 4.0] }"
    with pytest.raises(
        ConfigError,
        match=r"Assumption 3.3 does not hold: f\(x\) - A_m x is "
        r"not g\(x\) L at x = ",
    ):
        _build("ch3_pendulum_ude1_dist_state_feedback", am)
    with pytest.raises(ConfigError, match="Assumption 3.3 does not hold: A - A_m is not B L"):
        _build("ch3_pendulum_ude1", am)  # the observer's linear model
    # the same model with the plant's first row: matched
    ok = "controller.model={ A_m = [[0.0, 1.0], [-4.0, -4.0]], b_m = [0.0, 4.0] }"
    assert _build("ch3_pendulum_ude1", ok).violations == []
    assert _build("ch3_pendulum_ude1_dist_state_feedback", ok).violations == []


def test_the_delta_design_reports_6_3_and_the_sampling_zero_of_6_4():
    """ch. 6: the delta-domain ECP 220 with the drive position measured has a sampling
    zero near -2/T (Assumption 6.4.3 cannot hold for a sampled relative-degree-2 plant);
    a model outside the input's range adds 6.3."""
    b = _build("ch6_ecp220_T10ms_order1")
    (v,) = b.violations
    zero = float(v.what.split("zeros at ")[1].split(",")[0])
    assert zero == pytest.approx(-197.2, abs=0.05) and -2 / 0.01 < zero < 0
    assert abs(1 + 0.01 * zero) < 1  # stable in the delta domain
    b = _build("ch6_ecp220_T10ms_order1", "controller.model={ A_m = [[0.0, 2.0], [-25.0, -10.0]], b_m = [0.0, 25.0] }")
    assert {v.assumption for v in b.violations} == {"6.3", "6.4.3"}


def test_model_matching_tolerates_rounding_not_a_mismatch():
    B = np.array([[0.0], [1.0]])
    assert asm.model_matching(B, np.array([[0.0, 1e-9], [3.0, 4.0]]), [[0.0], [2.0]], assumption="3.3") == []
    (v,) = asm.model_matching(B, np.array([[0.0, 0.0], [3.0, 4.0]]), [[0.1], [2.0]], assumption="3.3")
    assert "b_m is not B M" in v.what and "0.0499" in v.what  # |0.1| / |(0.1, 2)|


def test_a_warned_run_carries_the_violation_into_metrics_json_and_the_report(tmp_path, capsys):
    out = tmp_path / "mm"
    assert main(
        ["run", "mm_cartpole_ude", "--set", "duration=0.5", "--set", "metrics.window=[0.0,0.5]", "--out", str(out)]
    ) in (0, 1)
    printed = capsys.readouterr().out
    assert "outside Assumption 2.1 does not hold: disturbance tip_force" in printed
    m = json.loads((out / "metrics.json").read_text())
    assert m["assumptions"]["mode"] == "warn"
    assert [v["assumption"] for v in m["assumptions"]["violations"]] == ["2.1"]
    assert main(["report", str(out), "--out", str(tmp_path / "r.html")]) == 0
    page = (tmp_path / "r.html").read_text()
    assert "built outside Assumption 2.1 (assumptions = warn): disturbance tip_force" in page


def test_the_assumptions_field_lists_its_choices(capsys):
    assert main(["run", "ch2_sat_sin_eps0p2", "--set", 'assumptions="maybe"']) == 2
    err = capsys.readouterr().err
    assert "assumptions" in err and "'enforce'" in err and "'warn'" in err and len(err.strip().splitlines()) == 1


def test_the_cart_position_eid_is_refused_as_assumption_4_1_before_its_design():
    """The cart's position alone has the pendulum's zeros at +-sqrt(g / l_eff): refused as
    Assumption 4.1.3 with those zeros (python-control's zeros of the same (A, B, C) as
    the reference), not as the negative filter rate the design then derives; under
    ``assumptions = "warn"`` the design's own error names the assumption too."""
    import control

    cart = ["controller.observer.C=[[1.0, 0.0, 0.0, 0.0]]", 'sensors=["cart_x"]']
    spec, _ = load_scenario("mm_cartpole_eid", overrides=cart)
    plant_zeros = np.sort(control.zeros(control.ss(*_view_matrices("mm_cartpole_eid"), [[1.0, 0, 0, 0]], 0)).real)
    assert plant_zeros.size == 2 and plant_zeros[0] == pytest.approx(-plant_zeros[1], rel=1e-9)
    z = f"{plant_zeros[0]:.4g}, {plant_zeros[1]:.4g}"
    with pytest.raises(ConfigError, match=rf"Assumption 4\.1\.3 does not hold: \(A, C, B\) has invariant zeros at {z}"):
        _build("mm_cartpole_eid", *cart)
    with pytest.raises(ConfigError, match=r"derived filter rate .*\(Assumption 4\.1\.3 does not hold"):
        _build("mm_cartpole_eid", *cart, 'assumptions="warn"')


def _view_matrices(name):
    b = _build(name)
    return b.view.A, b.view.B
