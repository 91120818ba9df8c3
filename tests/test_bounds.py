"""Theoretical bounds per run: margins that mean something, inside and outside."""

import numpy as np
import pytest

from smc_mj.harness.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario, run_metrics

SHORT = ["duration=4.0", "metrics.window=[2.0,4.0]"]


def _metrics(name, *over):
    spec, _ = load_scenario(name, overrides=[*SHORT, *over])
    b = build(spec)
    return run_metrics(b, run_closed_loop(b.plant, b.controller, **b.run_kwargs))


def test_ch2_ude_run_inside_its_bound_with_the_stated_margin():
    """(2.47)-(2.48) on msd.xml with the design's mu = 1.7 >= |e'| (measured 1.667): the
    sampled loop sits 2.8 % above the continuous-time (2.47) for e_tilde (the ZOH lag,
    allowance T/tau = 10 %) and at 0.92 of (2.48) for sigma, whose bound counts the
    UDE's held sigma and drift over sigma's memory (before them: 1.008)."""
    m = _metrics("ch2_ude1_sin_tau1ms", "metrics.mu=1.7")
    assert m["mu"] == 1.7 and m["mu_measured"] == pytest.approx(1.667, rel=2e-3)
    assert m["margin_e_tilde"] == pytest.approx(1.028, abs=0.01)
    assert m["margin_sigma"] == pytest.approx(0.920, abs=0.01)
    assert m["within_bound"] is True


def test_a_disturbance_that_violates_the_bounds_assumption_is_flagged():
    """The same design (mu = 1.7) under sin(3t): |e'| reaches 5.0 > mu, Assumption 2.3
    with the design's mu fails, and the run leaves both bounds, e~'s 2.8-fold."""
    m = _metrics("ch2_ude1_sin_tau1ms", "metrics.mu=1.7", "disturbances.0.signal.frequency=3.0")
    assert m["mu_measured"] == pytest.approx(5.0, rel=0.01)
    assert m["margin_e_tilde"] == pytest.approx(2.83, rel=0.02) and m["margin_sigma"] > 2.0
    assert m["within_bound"] is False


def test_cli_reports_the_bound_and_its_margin(tmp_path, capsys):
    import json

    from smc_mj.cli import main

    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                "ch2_ude1_sin_tau1ms",
                *[a for s in SHORT for a in ("--set", s)],
                "--set",
                "metrics.mu=1.7",
                "--set",
                "disturbances.0.signal.frequency=3.0",
                "--out",
                str(out),
            ]
        )
        == 1  # a disturbance faster than the declared mu: the bound is violated, the run fails
    )
    line = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  bound (2.47)-(2.48)")]
    assert len(line) == 1 and "VIOLATED" in line[0] and "declared" in line[0]
    res = json.loads((out / "metrics.json").read_text())
    assert res["bound"]["source"] == "(2.47)-(2.48)" and res["bound"]["within_bound"] is False
    assert res["bound"]["verdict"] == "violated" and res["status"] == "check failed"
    assert res["bound"]["allowance"] == pytest.approx(0.1)


def test_the_peak_gain_is_the_l1_norm_of_the_impulse_response():
    """x' = -a x + v: int e^{-a t} dt = 1/a (the trapezoid at 0.01 / |eig| is 1 + 8.3e-6);
    the model of ch. 3 (double pole at -6) and a lightly damped pair (one output, whose
    impulse response changes sign) against scipy's adaptive quadrature; a discrete pole
    0.5: sum 0.5^k = 2."""
    import numpy as np
    import scipy.integrate
    import scipy.linalg

    from smc_mj.control.design import peak_gain

    assert peak_gain([[-4.0]], [1.0]) == pytest.approx(0.25, rel=1e-5)
    A_m = np.array([[0.0, 1.0], [-36.0, -12.0]])
    ref = scipy.integrate.quad(lambda t: np.linalg.norm(scipy.linalg.expm(A_m * t) @ [0.0, 1.0]), 0.0, 8.0, limit=400)[
        0
    ]
    assert peak_gain(A_m, [0.0, 1.0]) == pytest.approx(ref, rel=1e-5)
    A = np.array([[0.0, 1.0], [-100.0, -2.0]])
    ref = scipy.integrate.quad(lambda t: abs((scipy.linalg.expm(A * t) @ [0.0, 1.0])[0]), 0.0, 40.0, limit=4000)[0]
    assert peak_gain(A, [0.0, 1.0], [[1.0, 0.0]]) == pytest.approx(ref, rel=1e-5)
    assert peak_gain([[0.5]], [1.0], discrete=True) == pytest.approx(2.0, rel=1e-12)
    from smc_mj.errors import DesignError

    with pytest.raises(DesignError, match="not Hurwitz"):
        peak_gain([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0])
    with pytest.raises(DesignError, match="not Schur"):
        peak_gain([[1.0]], [1.0], discrete=True)


def test_the_l1_gains_are_computed_once_per_design_and_handed_out_as_copies():
    """A sweep asks for one design's gains in every run: the second call is the cache's
    (same bits, no recomputation), a caller's edit of its array does not reach the next
    caller, and a design differing in one bit is computed afresh."""
    import numpy as np

    from smc_mj.control import design

    design.l1_gains.cache_clear()
    A, B, C = np.array([[0.0, 1.0], [-36.0, -12.0]]), np.array([[0.0], [1.0]]), np.eye(2)
    first = design.l1_gains(A, B, C)
    first[0, 0] = -1.0  # the caller's copy
    second = design.l1_gains(A.copy(), B.copy(), C.copy())
    info = design.l1_gains.cache_info()
    assert (info.hits, info.misses) == (1, 1)
    assert second[0, 0] > 0 and second[0, 0] == design.l1_gains(A, B, C)[0, 0]
    other = design.l1_gains(np.nextafter(A, 0.0), B, C)
    assert design.l1_gains.cache_info().misses == 2 and other[0, 0] != second[0, 0]


def test_the_l1_gain_is_reached_by_the_sign_of_the_reversed_impulse_response():
    """The composite error system of the ch. 3 example's observer (3.58), output e~: the
    input v = mu sgn h(t1 - t) drives |e~(t1)| to mu times the gain (so no smaller bound
    holds for |e'| <= mu), and the theorem's (3.67) with Q = I is 10^4 times above it."""
    import numpy as np
    import scipy.linalg

    from smc_mj.control.design import error_system_gains, lyapunov_bound
    from smc_mj.control.estimators.observers import augmented_pair

    spec, _ = load_scenario("ch3_example_observer")
    b = build(spec)
    obs = b.controller.observer
    M = b.design.error_matrix
    _, _, E = augmented_pair(obs.A, obs.B, obs.C, obs.order)
    gain = error_system_gains(M, E, 2)["e_tilde"]["mu"]
    dt, t1 = 1e-5, 0.1
    Phi = scipy.linalg.expm(M * dt)
    h, w = [], E[:, 0].copy()
    for _ in range(int(t1 / dt)):
        h.append(w[2])
        w = Phi @ w
    v = np.sign(h)[::-1]  # v(t) = sgn h(t1 - t)
    Gam = np.linalg.solve(M, Phi - np.eye(3)) @ E[:, 0]
    w = np.zeros(3)
    for vk in v:
        w = Phi @ w + Gam * vk
    assert abs(w[2]) == pytest.approx(gain, rel=2e-3)
    assert 1e4 < lyapunov_bound(M, E, 1.0) / gain < 1e5


def test_the_observer_controller_bounds_inside_outside_and_below_the_theorems():
    """(3.58), (3.70), (3.78) as L1 gains on the ch. 3 example's observer-controller, with
    mu measured away from the reference's switch and judged 0.05 s after it: e~, sigma^
    and the model-following error sit at 0.36, 0.12 and 0.14 of their bounds; the
    theorem's own chain (Lyapunov with Q = I, then |B^T J C| lambda_1 / k, then the
    model's peak gain) gives bounds 10^3 to 10^10 times larger (kept as
    bound_*_theorem). The held measurement and input (hold_y, hold_u) enter; the plant's
    uncertainty is matched (no residual). Declared at 1e-6 of the measured |e'|, mu's
    part of the bounds shrinks and the run leaves sigma^'s and the tracking bound."""
    from smc_mj.harness.runner import run_analytic
    from smc_mj.scenario import bound_for

    spec, _ = load_scenario("ch3_example_observer")
    b = build(spec)
    rec = run_analytic(b.plant, b.controller, **b.run_kwargs)
    m = run_metrics(b, rec)
    assert m["margin_e_tilde"] == pytest.approx(0.360, rel=0.02)
    assert m["margin_sigma"] == pytest.approx(0.116, rel=0.02)
    assert m["margin_tracking"] == pytest.approx(0.138, rel=0.02)
    assert m["within_bound"] is True
    assert m["mismatch_residual"] < 1e-10 and m["hold_y"] > 0 and m["hold_u"] > 0
    for key, lo, hi in (("e_tilde", 1e3, 1e5), ("sigma", 1e8, 1e10), ("tracking", 1e9, 1e11)):
        assert lo < m[f"bound_{key}_theorem"] / m[f"bound_{key}"] < hi, key
    bound = bound_for(b)  # before a run: mu's part alone, linear in mu
    assert bound.tracking(2.0) == pytest.approx(2 * bound.tracking(1.0), rel=1e-9)
    tiny = m["mu_measured"] * 1e-6
    spec, _ = load_scenario("ch3_example_observer", overrides=[f"metrics.mu={tiny!r}"])
    b = build(spec)
    m2 = run_metrics(b, rec)
    # sigma^'s and the tracking bound are mu's almost wholly: both are left; e~'s is
    # mostly the held measurement's worst case through the chain's large gains (22.6 of
    # 34.8), which the run's smooth hold never comes near
    assert m2["bound_sigma"] < 0.1 * m["bound_sigma"] and m2["margin_sigma"] > 1.0
    assert m2["bound_tracking"] < 0.1 * m["bound_tracking"] and m2["margin_tracking"] > 1.0
    assert m2["bound_e_tilde"] == pytest.approx(22.6, rel=0.02)
    # judged from 2 s, the initial model mismatch (x(0) - x_m(0) = 1) decays at the model's
    # rate 6/s to e^-12, still above so small a bound: the ultimate bound cannot speak yet
    from smc_mj.scenario import judged

    _, v = judged(b, rec)
    assert m2["within_bound"] is None and v.verdict == "not applicable" and "the tracking error" in v.reasons[0]


def test_the_mismatched_residual_is_zero_when_matched_and_counted_when_not():
    """The pendulum's view [angle, rate] with B = [0, b] is matched: x' - A x - B (u + e)
    vanishes to rounding. The ABS rig's is not (4.33 in the window): it enters the
    bounds, and without it (mu's channel alone) they shrink."""
    from smc_mj.scenario import bound_for, bound_inputs

    b = build(load_scenario("ch3_pendulum_ude1_dist", overrides=SHORT)[0])
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    assert bound_inputs(b, rec, b.controller.observer)["residual"] < 1e-9
    b = build(load_scenario("ch4_abs_case2_mass_p20")[0])
    rec = run_closed_loop(b.plant, b.controller, **b.run_kwargs)
    peaks = bound_inputs(b, rec, b.controller.observer)
    assert peaks["residual"] == pytest.approx(4.33, rel=0.01)
    # ... against the matched projection; the EID's bound is judged against its own truth
    # (:func:`smc_mj.scenario.estimator_truth`), where the nominal plant under u + d_e
    # leaves nothing over: the theorem's setting
    m = run_metrics(b, rec)
    assert bound_for(b, rec).inputs["residual"] < 1e-9 and m["mismatch_residual"] < 1e-9
    assert m["margin_e_tilde"] < 1.0 and m["within_bound"] is True


@pytest.mark.slow  # three pendulum runs at T, T/2, T/4 (about 2 min)
def test_the_pendulums_model_following_bound_is_left_by_sampling_and_regained_as_t_falls():
    """The pendulum with the second-order observer (poles -150 .. -300) at T = 0.5 ms: the
    sampled loop's model-following error exceeds the continuous-time (3.78) 1.9-fold,
    beyond the allowance T max|eig| = 0.15 (the observer's chain moves e^ within a period
    while u holds e^_k: an O(T) effect the continuous error system does not have); at
    T / 2 and T / 4 the run is inside (0.92, 0.67), the limit the theorem describes."""
    from smc_mj.harness.runner import run_analytic

    margins = []
    for T in (5e-4, 2.5e-4, 1.25e-4):
        b = build(load_scenario("ch3_pendulum_ude2_dist_analytic", overrides=[f"control_period={T!r}"])[0])
        m = run_metrics(b, run_analytic(b.plant, b.controller, **b.run_kwargs))
        margins.append(m["margin_tracking"])
        assert m["margin_e_tilde"] < 0.1 and m["margin_sigma"] < 0.7
    assert margins[0] == pytest.approx(1.94, rel=0.03)
    assert margins[1] == pytest.approx(0.917, rel=0.03)
    assert margins[2] == pytest.approx(0.673, rel=0.03)


def test_the_state_feedback_model_following_bound_inside_outside_and_absent():
    """(2.47)-(2.48) with s b -> b^T g(x) for the pendulum's state-feedback UDE law: the
    run sits inside both (mu measured); declared at a tenth of its measured |e'| the
    bounds' mu part shrinks tenfold (the held signals' part stays) and the run leaves
    them. On the
    flexible joint b^T B = 17622 exceeds 2 k and 2 / tau, where the Lyapunov argument
    gives no bound, and none is reported."""
    from smc_mj.scenario import bound_for

    m = _metrics("ch3_pendulum_ude1_dist_state_feedback")
    assert m["margin_e_tilde"] < 1.0 + 0.1 and m["margin_sigma"] < 1.0
    assert m["within_bound"] is True
    low = _metrics("ch3_pendulum_ude1_dist_state_feedback", f"metrics.mu={m['mu_measured'] / 10!r}")
    b = build(load_scenario("ch3_pendulum_ude1_dist_state_feedback")[0])
    bound = bound_for(b, run_closed_loop(b.plant, b.controller, **b.run_kwargs))
    held = bound.e_tilde(0.0)
    assert held > 0 and low["bound_e_tilde"] - held == pytest.approx((m["bound_e_tilde"] - held) / 10, rel=1e-4)
    assert low["margin_e_tilde"] > 5.0 and low["within_bound"] is False
    spec, _ = load_scenario("ch2_flexible_joint_tau1ms")
    assert bound_for(build(spec)) is None


def test_the_delta_observer_controllers_bounds_inside_and_outside():
    """(6.66) with (6.55) as sums of the delta-domain error system (I + T F)^k on the
    ECP 220 at T = 10 ms: e~ and sigma^ sit at 0.97 and 0.79 of their bounds, the delta
    model's residual (the MuJoCo plant against (A_delta, B_delta) with the recorded e)
    counted; the theorem's (6.71) with Q = I is 10^5 times above. Declared at a tenth of
    the measured delta e, the run leaves both."""
    m = _metrics("ch6_ecp220_T10ms_order1")
    assert m["margin_e_tilde"] == pytest.approx(0.969, abs=0.01)
    assert m["margin_sigma"] == pytest.approx(0.79, abs=0.03)
    assert m["within_bound"] is True and m["mismatch_residual"] > 0 and m["hold_u"] == 0
    assert 1e4 < m["bound_e_tilde_theorem"] / m["bound_e_tilde"] < 1e7
    low = _metrics("ch6_ecp220_T10ms_order1", f"metrics.mu={m['mu_measured'] / 10!r}")
    assert low["margin_e_tilde"] > 1.0 and low["margin_sigma"] > 1.0
    assert low["within_bound"] is False


def test_ude_bounds_are_the_thesis_2_47_and_2_48_written_out():
    """(2.47) ``|e~| <= mu / (1/tau - |sb|/2)``, (2.48) ``|sigma| <= |sb| mu / (k (1/tau -
    |sb|/2))``, evaluated by hand: sb = -2, k = 5, tau = 10 ms, mu = 3 gives a gap of 99."""
    from smc_mj.control.bounds import ude_bounds
    from smc_mj.errors import NotStable

    e_b, s_b = ude_bounds(-2.0, 5.0, 0.01, 3.0)
    assert e_b == pytest.approx(3.0 / 99.0, rel=1e-12)
    assert s_b == pytest.approx(6.0 / 495.0, rel=1e-12)
    with pytest.raises(NotStable):  # 1/tau = 1 = |sb|/2: no bound
        ude_bounds(2.0, 5.0, 1.0, 3.0)


def test_the_sliding_surface_places_the_sliding_poles_and_has_sb_one():
    """Ackermann's surface for a chain of integrators x''' = u: on S x = 0 with S B = 1 the
    equivalent control leaves ``(I - B S) A``, whose eigenvalues are 0 and the poles; for
    the triple integrator ``S`` is the monic polynomial of the poles ``[p1 p2, -(p1 + p2),
    1]`` (written by hand for -2, -3: ``[6, 5, 1]``), and a scaled B keeps S B = 1."""
    from smc_mj.control.bounds import sliding_surface

    A = np.diag([1.0, 1.0], k=1)
    B = np.array([0.0, 0.0, 2.0])
    S = sliding_surface(A, B, [-2.0, -3.0])
    np.testing.assert_allclose(S, np.array([6.0, 5.0, 1.0]) / 2.0, rtol=1e-12)
    assert float(S @ B) == pytest.approx(1.0, rel=1e-12)
    eq = (np.eye(3) - np.outer(B, S)) @ A
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(eq).real), [-3.0, -2.0, 0.0], atol=1e-9)
