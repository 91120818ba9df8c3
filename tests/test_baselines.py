"""The baseline controllers against their references: super-twisting's finite-time
convergence within the Lyapunov bound (and its gain condition), the ESO's and the state
feedback's eigenvalues at the bandwidths, the LQR gain equal to python-control's and
scipy's Riccati solution, the integral action and the ESO rejecting a constant
disturbance; each shipped baseline scenario builds and holds its checks."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from smc_mj.control import baseline_design as bd
from smc_mj.control.controllers.adrc import ADRCController
from smc_mj.control.controllers.lqr import LQRIntegralController
from smc_mj.control.controllers.super_twisting import SuperTwistingController
from smc_mj.errors import ConfigError, DesignError
from smc_mj.plants.analytic import simulate_sampled

A2 = np.array([[0.0, 1.0], [0.0, 0.0]])  # the double integrator
B2 = np.array([0.0, 1.0])


def sta_run(k1, k2, *, a=2.0, w=3.0, x0=(1.0, 0.5), c=2.0, T=2e-4, duration=2.0):
    """The double integrator x'' = u + a sin(w t) under super-twisting on s = [c, 1]:
    sigma' = -k1 |sigma|^(1/2) sgn(sigma) + v + d with |d'| <= a w."""
    s = np.array([c, 1.0])
    ctl = SuperTwistingController(s, A2, B2, k1=k1, k2=k2, period=T)
    x0 = np.asarray(x0)
    ctl.reset(0.0, x0[None])
    tele = []

    def control_(k, t, x):
        u = ctl.update(t, x)
        tele.append(ctl.telemetry.e_hat[0])
        return u

    rhs = lambda t, x, u: np.stack([x[..., 1], u + a * np.sin(w * t)], -1)  # noqa: E731
    ts, xs, _ = simulate_sampled(rhs, x0, control_, period=T, duration=duration)
    return ts, xs[:, 0] @ s, np.array(tele), a * np.sin(w * ts)


def test_super_twisting_reaches_sigma_zero_within_the_lyapunov_bound():
    L = 2.0 * 3.0  # |d'| <= a w
    k1, k2 = bd.super_twisting_gains(L)
    assert bd.super_twisting_condition(k1, k2, L) is None
    assert k2 == 2 * L and k1 == pytest.approx((4 * L * 3 * L / L) ** 0.5)
    ts, sigma, e_hat, d = sta_run(k1, k2)
    outside = np.nonzero(np.abs(sigma) > 1e-4 * abs(sigma[0]))[0]
    t_reach = ts[outside[-1] + 1]
    bound = bd.super_twisting_time_bound(k1, k2, L, float(sigma[0]), 0.0)  # z(0) = v(0) + d(0) = 0
    assert 0.2 < t_reach <= bound  # reached (not at the start), and within the certificate
    assert bound < 40 * t_reach  # a certificate, not a vacuous number (Lyapunov bounds are conservative)
    late = ts > t_reach + 0.2
    assert np.abs(sigma[late]).max() < 1e-6  # second-order sliding: |sigma| ~ T^2 once there
    # v converges to -d: the law's estimate of the disturbance follows it to the sampling's accuracy
    assert np.abs(e_hat[late] - d[late]).max() < 5e-3 * np.abs(d).max()


def test_super_twisting_gain_condition_names_the_gain_and_too_small_a_k2_fails():
    L = 6.0
    assert "k2 = 3 must exceed the bound L = 6" in bd.super_twisting_condition(10.0, 3.0, L)
    assert "k1 = 1 is below" in bd.super_twisting_condition(1.0, 12.0, L)
    assert bd.super_twisting_time_bound(1.0, 3.0, L, 2.5, 0.0) == np.inf  # no certificate
    # k2 below the disturbance's rate bound: sigma does not converge to the sampled accuracy
    _, sigma, _, _ = sta_run(8.5, 0.5 * L)
    assert np.abs(sigma[-2000:]).max() > 1e-3
    with pytest.raises(DesignError, match="lipschitz"):
        bd.super_twisting_gains(0.0)


def test_the_eso_and_the_state_feedback_sit_at_their_bandwidths():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])  # a mass-spring-damper
    B = np.array([0.0, 2.0])
    ctl = ADRCController(A, B, [1.0, 0.0], omega_c=6.0, omega_o=30.0, period=1e-3)
    # the characteristic polynomials (repeated eigenvalues are ill-conditioned; their
    # polynomial is not): (s + 30)^3 for the ESO's error matrix, (s + 6)^2 for A - B K
    np.testing.assert_allclose(np.poly(ctl.observer.error_matrix), np.poly([-30.0] * 3), rtol=1e-9)
    np.testing.assert_allclose(np.poly(A - np.outer(B, ctl.K)), np.poly([-6.0] * 2), rtol=1e-9)
    with pytest.raises(DesignError, match="one output"):
        bd.eso_gains(A, B, np.eye(2), 30.0)


def test_adrc_and_lqr_reject_a_constant_input_disturbance():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([0.0, 2.0])
    d = 0.7
    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u + d, B)  # noqa: E731
    T = 1e-3
    adrc = ADRCController(A, B, [1.0, 0.0], omega_c=6.0, omega_o=30.0, period=T)
    adrc.reset(0.0, np.zeros((1, 1)))
    ts, xs, _ = simulate_sampled(rhs, [0.3, 0.0], lambda k, t, x: adrc.update(t, x[:, :1]), period=T, duration=4.0)
    assert abs(xs[-1, 0, 0]) < 1e-6 and adrc.telemetry.e_hat[0] == pytest.approx(d, rel=1e-5)
    lqr = LQRIntegralController(A, B, [1.0, 0.0], Q=[1.0, 0.1, 10.0], R=0.1, period=T)
    lqr.reset(0.0, np.zeros((1, 2)))
    ts, xs, _ = simulate_sampled(rhs, [0.3, 0.0], lambda k, t, x: lqr.update(t, x), period=T, duration=8.0)
    assert abs(xs[-1, 0, 0]) < 1e-5  # the integral removes the offset d would leave
    # without the integral's share the same d leaves the offset of the proportional loop
    assert abs(lqr.K_i * lqr.integral[0]) == pytest.approx(d, rel=1e-3)


def test_the_lqr_gain_is_python_controls_and_solves_scipys_riccati():
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([0.0, 2.0])
    c = np.array([1.0, 0.0])
    Q, R = np.diag([1.0, 0.1, 10.0]), 0.1
    K = bd.lqr_integral(A, B, c, Q, R)
    Aa = np.block([[A, np.zeros((2, 1))], [c[None], np.zeros((1, 1))]])
    Ba = np.append(B, 0.0)[:, None]
    np.testing.assert_allclose(K, control.lqr(Aa, Ba, Q, R)[0], rtol=1e-12)
    P = scipy.linalg.solve_continuous_are(Aa, Ba, Q, np.array([[R]]))
    np.testing.assert_allclose(K, Ba.T @ P / R, rtol=1e-8)
    # the matched-bandwidth rule: the slowest closed-loop pole lands on -omega_c
    K = bd.lqr_integral(A, B, c, bd.lqr_bandwidth_weights(A, B, c, 5.0), 1.0)
    assert -np.max(np.linalg.eigvals(Aa - Ba @ K).real) == pytest.approx(5.0, rel=1e-8)
    with pytest.raises(DesignError, match="integral is not controllable"):
        bd.lqr_integral(np.diag([-1.0, -2.0]), [1.0, 0.0], [0.0, 1.0], np.eye(3), 1.0)


def test_a_baseline_follows_the_reference_model_with_its_feedforward():
    """Model following: with no disturbance every baseline keeps x on x_m exactly when
    it starts there (the feedforward B^+ (x_m' - A x_m) carries it; A_m - A is matched)."""
    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    B = np.array([0.0, 2.0])
    A_m, b_m = np.array([[0.0, 1.0], [-100.0, -20.0]]), np.array([0.0, 100.0])
    rhs = lambda t, x, u: x @ A.T + np.multiply.outer(u, B)  # noqa: E731
    T = 1e-3
    from smc_mj.control.sampled import SampledLTI

    for ctl in (
        SuperTwistingController([10.0, 1.0], A, B, k1=5.0, k2=10.0, period=T, model=(A_m, b_m, None)),
        LQRIntegralController(A, B, [1.0, 0.0], Q=[1.0, 0.1, 1.0], R=0.1, period=T, model=(A_m, b_m, None)),
    ):
        ctl.reset(0.0, np.zeros((1, 2)))
        ts, xs, _ = simulate_sampled(
            rhs, [0.0, 0.0], lambda k, t, x, ctl=ctl: ctl.update(t, x, [np.sin(3 * t)]), period=T, duration=1.0
        )
        blk = SampledLTI(A_m, b_m[:, None], period=T)
        xm = []
        for t in ts:
            xm.append(blk.state[0].copy())
            blk.update(np.array([[np.sin(3 * t)]]))
        # the model's input is held over each period as the plant's: x follows x_m to the hold's error
        assert np.abs(xs[:, 0, 0] - np.array(xm)[:, 0]).max() < 1e-2 * np.abs(np.array(xm)[:, 0]).max()


def test_a_set_point_and_the_eso_state_source_on_the_abs_rig(tmp_path):
    """The ABS baselines hold the slip at 0.2 (a set point, not a model) from an observer
    extended by a disturbance state: the plain Luenberger estimate is biased by the wheel
    dynamics the chain model leaves out, and the law never brakes."""
    from smc_mj.scenario import build, load_scenario
    from smc_mj.studies import golden

    spec, _ = load_scenario("baseline_ch4_abs_lqr")
    ctl = build(spec).controller
    assert ctl.observer.order == 1 and list(ctl.reference.setpoint) == [0.2, 0.0]
    np.testing.assert_allclose(np.poly(ctl.observer.error_matrix), np.poly([-20.0] * 3), rtol=1e-9)
    eso = golden.metrics_of("baseline_ch4_abs_lqr", [])
    plain_file = tmp_path / "plain.toml"  # the same LQR from a plain Luenberger observer (no d_hat0)
    plain_file.write_text(
        'extends = "ch4_abs_case1_nominal.toml"\ndescription = "x"\n[controller]\ntype = "lqr"\nbandwidth = 262.2\n'
        "setpoint = [0.2, 0.0]\noutput = [1.0, 0.0]\nomega_o = 20.0\n"
    )
    plain = golden.metrics_of(str(plain_file), [])
    assert eso["rms_x1_error"] < 0.06 and eso["stopping_distance"] < 15.0
    assert plain["rms_x1_error"] > 0.19 and plain["stopping_distance"] > 60.0


def test_a_baseline_controller_refuses_what_it_cannot_do():
    with pytest.raises(ConfigError, match="s B = 0"):
        SuperTwistingController([1.0, 0.0], A2, B2, k1=1.0, k2=1.0, period=1e-3)
    with pytest.raises(ConfigError, match="sensors: the law feeds back the 2 states but 1 values"):
        ctl = SuperTwistingController([1.0, 1.0], A2, B2, k1=1.0, k2=1.0, period=1e-3)
        ctl.update(0.0, np.zeros((1, 1)))


# ----------------------------------------------------------------------------- scenarios


def _spec(tmp_path, text, name="b.toml"):
    from smc_mj.scenario import load_scenario

    f = tmp_path / name
    f.write_text(text)
    return load_scenario(f)


def test_a_baseline_scenario_replaces_the_thesis_controller_and_its_thesis_cells(tmp_path):
    from smc_mj.scenario import build, load_scenario

    spec, _ = load_scenario("baseline_ch2_msd_sta")
    assert spec.controller.type == "super_twisting" and spec.metrics.thesis_table is None
    assert spec.metrics.insensitive == {} and spec.margins == []
    thesis, _ = load_scenario("ch2_ude1_sin_tau1ms")
    assert thesis.metrics.thesis_table == "table_2_2"  # the base keeps its own
    # the plant, disturbances and perturbations are the thesis scenario's
    assert spec.perturbations == thesis.perturbations and spec.disturbances == thesis.disturbances
    k1, k2 = bd.super_twisting_gains(spec.controller.lipschitz)
    ctl = build(spec).controller
    assert (ctl.k1, ctl.k2) == (k1, k2)


def test_baseline_schemas_are_strict(tmp_path):
    head = 'extends = "ch2_ude1_sin_tau1ms.toml"\ndescription = "x"\n[controller]\n'
    with pytest.raises(ConfigError, match="give the gains k1 and k2, or lipschitz"):
        _spec(tmp_path, head + 'type = "super_twisting"\ns = [4.0, 1.0]\nk1 = 2.0\nlipschitz = 3.0\n')
    with pytest.raises(ConfigError, match="model, setpoint: follow a reference model or hold a set point"):
        _spec(
            tmp_path,
            head + 'type = "lqr"\nbandwidth = 4.0\noutput = [1.0, 0.0]\nsetpoint = [0.1, 0.0]\n'
            "model = { zeta = 1.0, wn = 4.0 }\n",
        )
    with pytest.raises(ConfigError, match="state_observer"):
        _spec(tmp_path, head + 'type = "lqr"\nbandwidth = 4.0\noutput = [1.0, 0.0]\nstate_observer = "kalman"\n')
    with pytest.raises(ConfigError, match="give the weights q"):
        _spec(tmp_path, head + 'type = "lqr"\noutput = [1.0, 0.0]\n')
    with pytest.raises(ConfigError, match="omega_o"):
        _spec(tmp_path, head + 'type = "adrc"\nomega_c = 4.0\noutput = [1.0, 0.0]\n')
    from smc_mj.scenario import build

    spec, path = _spec(tmp_path, head + 'type = "adrc"\nomega_c = 4.0\noutput = [1.0, 0.0]\nomega_o = 100.0\n')
    with pytest.raises(ConfigError, match=r"sensors: ADRC's extended-state observer measures one output"):
        build(spec, where=str(path))
    spec, path = _spec(
        tmp_path,
        'extends = "mm_ecp220_eid.toml"\ndescription = "x"\n[controller]\ntype = "lqr"\nbandwidth = 5.0\n'
        "output = [1.0, 0.0]\n",
    )
    with pytest.raises(ConfigError, match=r"the baseline needs one sensor, its row \(output\) and the observer"):
        build(spec, where=str(path))
    with pytest.raises(ConfigError, match="controller.output: 3 values"):
        spec, path = _spec(tmp_path, head + 'type = "lqr"\nbandwidth = 4.0\noutput = [1.0, 0.0, 0.0]\n')
        build(spec, where=str(path))


def test_every_shipped_baseline_joins_the_thesis_scenario_it_extends():
    from smc_mj.studies import compare

    groups = compare.shipped_groups()
    assert set(groups) == {
        "ch2_ude1_sin_tau1ms",
        "ch2_flexible_joint_tau1ms",
        "ch3_pendulum_ude2_dist",
        "ch6_ecp220_T10ms_order1",
        "mm_cartpole_eid",
        "mm_ecp220_eid",
        "mm_flexible_joint_eid",
        "ch4_abs_case1_nominal",
    }
    kinds = {g: sorted(n.rsplit("_", 1)[1] for n in v[1:] if n.startswith("baseline_")) for g, v in groups.items()}
    assert all(k == ["adrc", "lqr", "sta"] for k in kinds.values()), kinds
    assert compare.groups_of(["baseline_mm_ecp220_lqr"]) == {
        "mm_ecp220_eid": ["mm_ecp220_eid", "baseline_mm_ecp220_lqr"]
    }


def test_compare_scores_every_row_with_the_thesis_ruler(tmp_path, capsys):
    import json

    from smc_mj.cli import main
    from smc_mj.studies import golden

    out = tmp_path / "cmp"
    assert main(["-q", "compare", "mm_ecp220_eid", "--workers", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| **thesis:** SMC + EID (low-pass, order 1) (`mm_ecp220_eid`) |" in text and "super-twisting SMC" in text
    res = json.loads((out / "compare.json").read_text())
    (grp,) = res["groups"]
    rows = {r["scenario"]: r for r in grp["rows"]}
    assert list(rows) == [
        "mm_ecp220_eid",
        "mm_ecp220_smc",
        "baseline_mm_ecp220_adrc",
        "baseline_mm_ecp220_lqr",
        "baseline_mm_ecp220_sta",
    ]
    assert rows["mm_ecp220_smc"]["label"] == "SMC + observer (no estimate)"
    # the ruler is the thesis scenario's tracking output over its window: the same number
    # as each run's own rms_tracking (they share metrics.tracking_output and the window)
    for n in ("mm_ecp220_eid", "baseline_mm_ecp220_sta"):
        assert rows[n]["error"] == pytest.approx(golden.metrics_of(n, [])["rms_tracking"], rel=1e-12)
    assert rows["baseline_mm_ecp220_lqr"]["rms_e_tilde"] is None  # LQR estimates nothing
    assert rows["baseline_mm_ecp220_adrc"]["reaching_time"] is None  # no surface
    # the mismatched load: the thesis' EID wins the error column by a wide margin
    assert grp["winners"]["error"] == "mm_ecp220_eid"
    assert rows["baseline_mm_ecp220_sta"]["error"] > 20 * rows["mm_ecp220_eid"]["error"]
    assert (out / "mm_ecp220_eid.png").stat().st_size > 10_000 and "| controller |" in (out / "compare.md").read_text()
    # the report shows the comparison: the table, the winner marked, the plot inlined
    html = tmp_path / "r.html"
    assert main(["report", str(out), "--out", str(html)]) == 0
    page = html.read_text()
    assert "baselines beside the thesis" in page and "linear ADRC (baseline_mm_ecp220_adrc)" in page
    assert "thesis: SMC + EID (low-pass, order 1) (mm_ecp220_eid)" in page
    assert 'title="best"' in page and "data:image/png;base64" in page


def test_an_error_in_one_margin_search_leaves_the_owners_pool_usable():
    """A margin whose field a row lacks (a sensor's delay on a state-feedback row) is
    'not applicable' for that row, and the pool the comparison shares serves the next row
    (it used to be killed with the failing search, breaking every later row)."""
    from smc_mj.errors import ConfigError
    from smc_mj.scenario import load_scenario
    from smc_mj.studies import golden
    from smc_mj.studies.sweep import worker_pool

    spec, _ = load_scenario("ch6_ecp220_T10ms_order1")
    (delay,) = [d for d in spec.margins if d.field == "measurement.0.delay"]
    delay = delay.model_copy(update={"criterion": ["diverged"], "limit": 2})
    pool = worker_pool(2)
    try:
        with pytest.raises(ConfigError, match="drive_pos"):  # state feedback: no sensor to delay
            golden.margin_of("ch6_ecp220_T10ms_plain_smc", delay, workers=2, pool=pool)
        m = golden.margin_of("ch6_ecp220_T10ms_order1", delay, workers=2, pool=pool)
        assert m["status"] == "beyond_range" and m["margin"] == 2
    finally:
        pool.shutdown(wait=True)
