"""Theoretical bounds per run: margins that mean something, inside and outside."""

import pytest

from smc_mj.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario, run_metrics

SHORT = ["duration=4.0", "metrics.window=[2.0,4.0]"]


def _metrics(name, *over):
    spec, _ = load_scenario(name, overrides=[*SHORT, *over])
    b = build(spec)
    return run_metrics(b, run_closed_loop(b.plant, b.controller, **b.run_kwargs))


def test_ch2_ude_run_inside_its_bound_with_the_stated_margin():
    """(2.47)-(2.48) on msd.xml with the design's mu = 1.7 >= |e'| (measured 1.667): the
    sampled loop sits 2.8 % above the continuous-time (2.47) for e_tilde (the ZOH lag,
    allowance T/tau = 10 %) and 1 % above (2.48) for sigma."""
    m = _metrics("ch2_ude1_sin_tau1ms", "metrics.mu=1.7")
    assert m["mu"] == 1.7 and m["mu_measured"] == pytest.approx(1.667, rel=2e-3)
    assert m["margin_e_tilde"] == pytest.approx(1.028, abs=0.01)
    assert m["margin_sigma"] == pytest.approx(1.008, abs=0.01)
    assert m["within_bound"] is True


def test_a_disturbance_that_violates_the_bounds_assumption_is_flagged():
    """The same design (mu = 1.7) under sin(3t): |e'| reaches 5.0 > mu, Assumption 2.3
    with the design's mu fails, and the run leaves both bounds about threefold."""
    m = _metrics("ch2_ude1_sin_tau1ms", "metrics.mu=1.7", "disturbances.0.signal.frequency=3.0")
    assert m["mu_measured"] == pytest.approx(5.0, rel=0.01)
    assert m["margin_e_tilde"] == pytest.approx(3.05, rel=0.02) and m["margin_sigma"] > 2.0
    assert m["within_bound"] is False


def test_cli_reports_the_bound_and_its_margin(tmp_path, capsys):
    import json

    from smc_mj.cli import main
    out = tmp_path / "r"
    assert main(["run", "ch2_ude1_sin_tau1ms", *[a for s in SHORT for a in ("--set", s)],
                 "--set", "metrics.mu=1.7", "--set", "disturbances.0.signal.frequency=3.0",
                 "--out", str(out)]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "bound (2.47)-(2.48)" in ln]
    assert len(line) == 1 and "OUTSIDE" in line[0] and "declared" in line[0]
    res = json.loads((out / "metrics.json").read_text())
    assert res["bound"]["source"] == "(2.47)-(2.48)" and res["bound"]["within_bound"] is False
    assert res["bound"]["allowance"] == pytest.approx(0.1)


def test_the_peak_gain_is_the_l1_norm_of_the_impulse_response():
    """x' = -a x + v: int e^{-a t} dt = 1/a; the model of ch. 3 (double pole at -6):
    int ||e^{A_m t} B|| dt against a fine Riemann sum."""
    import numpy as np
    import scipy.linalg

    from smc_mj.design import peak_gain

    assert peak_gain([[-4.0]], [1.0]) == pytest.approx(0.25, rel=1e-9)
    A_m = np.array([[0.0, 1.0], [-36.0, -12.0]])
    t = np.linspace(0.0, 8.0, 80001)
    ref = sum(np.linalg.norm(scipy.linalg.expm(A_m * tk) @ [0.0, 1.0]) for tk in t) * (t[1] - t[0])
    assert peak_gain(A_m, [0.0, 1.0]) == pytest.approx(ref, rel=1e-3)
    from smc_mj.errors import DesignError
    with pytest.raises(DesignError, match="not Hurwitz"):
        peak_gain([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0])


def test_the_model_following_bound_of_378_inside_and_outside():
    """(3.78) on the ch. 3 example's observer-controller: with mu measured away from the
    reference's switch the run lies inside every bound; the theorem's chain (Lyapunov with
    Q = I for lambda_1, then |B^T L C| lambda_1 / k for sigma^ (3.74), then the model's
    peak gain) is loose by construction: the tracking error sits at about 1e-11 of it. The
    bound is linear in mu: declared 1e-12 of the run's |e'| it is left."""
    from smc_mj.runner import run_analytic

    spec, _ = load_scenario("ch3_example_observer")
    b = build(spec)
    rec = run_analytic(b.plant, b.controller, **b.run_kwargs)
    m = run_metrics(b, rec)
    from smc_mj.scenario import bound_for

    assert 1e-12 < m["margin_tracking"] < 1e-10 and m["within_bound"] is True
    bound = bound_for(b)
    assert bound.tracking(2.0) == pytest.approx(2 * bound.tracking(1.0), rel=1e-9)
    tiny = m["mu_measured"] * 1e-12
    spec, _ = load_scenario("ch3_example_observer", overrides=[f"metrics.mu={tiny!r}"])
    b = build(spec)
    m2 = run_metrics(b, rec)
    assert m2["bound_tracking"] == pytest.approx(m["bound_tracking"] * 1e-12, rel=1e-6)
    assert m2["margin_tracking"] > 1.0 and m2["within_bound"] is False


def test_the_state_feedback_model_following_bound_inside_outside_and_absent():
    """(2.47)-(2.48) with s b -> b^T g(x) for the pendulum's state-feedback UDE law: the
    run sits inside both (e~ at 0.97, sigma at 0.63 of them, mu measured); declared at a
    tenth of its measured |e'| the bounds shrink tenfold and the run leaves them. On the
    flexible joint b^T B = 17622 exceeds 2 k and 2 / tau, where the Lyapunov argument
    gives no bound, and none is reported."""
    from smc_mj.scenario import bound_for

    m = _metrics("ch3_pendulum_ude1_dist_state_feedback")
    assert m["margin_e_tilde"] < 1.0 + 0.1 and m["margin_sigma"] < 1.0
    assert m["within_bound"] is True
    low = _metrics("ch3_pendulum_ude1_dist_state_feedback", f"metrics.mu={m['mu_measured'] / 10!r}")
    assert low["margin_e_tilde"] == pytest.approx(10 * m["margin_e_tilde"], rel=1e-6)
    assert low["within_bound"] is False
    spec, _ = load_scenario("ch2_flexible_joint_tau1ms")
    assert bound_for(build(spec)) is None
