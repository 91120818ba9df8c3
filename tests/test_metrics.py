"""The ruler itself: every metric of ``smc_mj.harness.metrics`` on signals with a known answer."""

import numpy as np
import pytest

from smc_mj.errors import ConfigError
from smc_mj.harness import metrics
from smc_mj.harness.runner import Record

DT = 1e-3


def record(t, *, sigma=None, u=None, e=None, e_hat=None, x=None, x_hat=None) -> Record:
    n = len(t)
    z = np.zeros(n)
    x = np.zeros((n, 2)) if x is None else x
    return Record(
        t=t,
        x=x,
        x_dot=np.zeros_like(x),
        x_hat=x.copy() if x_hat is None else x_hat,
        y=np.zeros((n, 1)),
        u=(z if u is None else u).reshape(n, 1),
        sigma=z if sigma is None else sigma,
        e=(z if e is None else e).reshape(n, 1),
        e_hat=z if e_hat is None else e_hat,
        ref=np.zeros((n, 0)),
        qpos=np.zeros((n, 1)),
    )


T = np.arange(0.0, 4.0, DT)  # 4000 samples, the default window is [2, 4] s


def test_rms_and_bound_of_a_sine_over_whole_periods():
    A, w = 0.7, 2 * np.pi * 5
    m = metrics.compute(record(T, sigma=A * np.sin(w * T)), window=(1.0, 3.0))
    # 2001 samples (both edges inclusive): 2000 cover ten whole periods, the last is a zero
    assert m["rms_sigma"] == pytest.approx(A / np.sqrt(2) * np.sqrt(2000 / 2001), rel=1e-9)
    assert m["ub_sigma"] == pytest.approx(A, rel=1e-6)


def test_rms_of_a_ramp_over_the_default_window():
    """x1 = t over the default window [t_end/2, t_end]: RMS = sqrt((b^3 - a^3) / (3 (b - a)))."""
    x = np.c_[T, np.zeros_like(T)]
    m = metrics.compute(record(T, x=x))
    a, b = T[-1] / 2, T[-1]
    assert m["rms_x1_error"] == pytest.approx(np.sqrt((b**3 - a**3) / (3 * (b - a))), rel=1e-3)
    assert m["ub_x1_error"] == pytest.approx(b)
    m = metrics.compute(record(T, x=x), x1_reference=1.0)  # less its set point
    assert m["ub_x1_error"] == pytest.approx(b - 1.0)


def test_window_edges_are_inclusive_and_sample_exact():
    mask = metrics.window_mask(T, (1.0, 2.0))
    assert mask.sum() == 1001 and T[mask][0] == 1.0 and T[mask][-1] == pytest.approx(2.0)
    step = np.where(T >= 2.5, 1.0, 0.0)
    assert metrics.compute(record(T, sigma=step), window=(0.0, 2.499))["ub_sigma"] == 0.0
    assert metrics.compute(record(T, sigma=step), window=(0.0, 2.5))["ub_sigma"] == 1.0


def test_a_window_outside_the_run_is_an_error_not_nan():
    with pytest.raises(ConfigError, match="holds no sample of the run"):
        metrics.compute(record(T), window=(10.0, 11.0))


def test_reaching_time_of_an_exponential():
    """|sigma| = exp(-t / 0.2) enters the 5 % band of its peak at t = 0.2 ln 20 = 0.599 s."""
    m = metrics.compute(record(T, sigma=np.exp(-T / 0.2)))
    assert m["reaching_time"] == pytest.approx(0.2 * np.log(20), abs=DT)
    assert metrics.reaching_time(T, np.exp(-T / 0.2), band=0.5) == pytest.approx(0.2 * np.log(2), abs=DT)
    # a signal that leaves the band again at the end never reached it
    assert np.isnan(metrics.reaching_time(T, np.r_[np.exp(-T[:-1] / 0.2), 1.0]))


def test_chattering_index_is_total_variation_per_second():
    """A +-1 square wave switching every 10 ms varies by 2 per switch: 200 / s; a 1 Hz
    sine of amplitude 1 varies by 4 per period: 4 / s."""
    square = np.where((T // 0.01) % 2 == 0, 1.0, -1.0)
    assert metrics.compute(record(T, u=square))["chattering"] == pytest.approx(200, rel=0.01)
    assert metrics.compute(record(T, u=np.sin(2 * np.pi * T)))["chattering"] == pytest.approx(4, rel=0.01)


def test_control_metrics_rms_peak_and_initial():
    u = 3.0 + np.sin(2 * np.pi * T)
    u[0] = -9.0
    m = metrics.compute(record(T, u=u))
    assert m["rms_u"] == pytest.approx(np.sqrt(9 + 0.5), rel=1e-4)
    assert m["peak_u"] == pytest.approx(4.0, rel=1e-6)
    assert m["peak_u_all"] == 9.0 and m["initial_u"] == 9.0


def test_e_tilde_and_x_tilde_norms():
    e = np.sin(T)
    m = metrics.compute(record(T, e=e, e_hat=e - 0.25))
    assert m["rms_e_tilde"] == pytest.approx(0.25) and m["ub_e_tilde"] == pytest.approx(0.25)
    x = np.zeros((len(T), 2))
    m = metrics.compute(record(T, x=x, x_hat=x + [0.3, 0.4]))
    assert m["rms_x_tilde"] == pytest.approx(0.5) and m["ub_x_tilde"] == pytest.approx(0.5)


def test_mu_estimate_margins_and_within_bound():
    """e = a sin(w t): mu of order 1 is max |e'| = a w (finite differences); the bound
    callables receive it; margins are ub / bound and within_bound allows the stated
    sampling allowance; a declared mu replaces the measured one."""
    a, w = 2.0, 3.0
    e = a * np.sin(w * T)
    sigma = 0.05 * np.cos(w * T)
    seen = {}

    def bound(mu):
        seen["mu"] = mu
        return 0.1

    b = metrics.Bound(1, bound, lambda mu: 0.1, allowance=0.02)
    m = metrics.compute(record(T, e=e, e_hat=e - 0.1, sigma=sigma), bound=b)
    assert seen["mu"] == pytest.approx(a * w, rel=1e-4) and m["mu"] == m["mu_measured"] == seen["mu"]
    assert m["bound_e_tilde"] == 0.1 and m["margin_e_tilde"] == pytest.approx(1.0)
    assert m["margin_sigma"] == pytest.approx(0.5, rel=1e-6) and m["within_bound"] is True
    m = metrics.compute(record(T, e=e, e_hat=e - 0.101, sigma=sigma), bound=b)
    assert m["margin_e_tilde"] == pytest.approx(1.01) and m["within_bound"] is True  # in allowance
    m = metrics.compute(record(T, e=e, e_hat=e - 0.103, sigma=sigma), bound=b)
    assert m["within_bound"] is False
    m = metrics.compute(record(T, e=e, e_hat=e - 0.05, sigma=4 * sigma), bound=b)
    assert m["margin_sigma"] == pytest.approx(2.0, rel=1e-6) and m["within_bound"] is False
    m = metrics.compute(record(T, e=e, e_hat=e), bound=metrics.Bound(2, lambda mu: mu))
    assert m["mu"] == pytest.approx(a * w**2, rel=1e-3) and np.isnan(m["bound_sigma"])
    m = metrics.compute(record(T, e=e, e_hat=e), bound=metrics.Bound(1, lambda mu: mu, mu=1.5))
    assert m["mu"] == 1.5 and m["mu_measured"] == pytest.approx(a * w, rel=1e-4)


def test_nan_samples_are_left_out_of_rms_and_bound():
    s = np.sin(2 * np.pi * T)
    s[::2] = np.nan
    m = metrics.compute(record(T, sigma=s), window=(1.0, 3.0))
    assert m["rms_sigma"] == pytest.approx(np.sqrt(0.5), rel=1e-3)
    assert m["ub_sigma"] == pytest.approx(1.0, rel=1e-3)
    m = metrics.compute(record(T, sigma=np.full(len(T), np.nan)))
    assert np.isnan(m["rms_sigma"]) and np.isnan(m["ub_sigma"])


def test_checks():
    res = metrics.evaluate_checks(
        {"rms_sigma": 1e-3, "ub_sigma": float("nan")}, ["rms_sigma < 2e-3", "rms_sigma >= 2e-3", "ub_sigma < 1"]
    )
    assert [ok for _, ok, _ in res] == [True, False, False]  # NaN never passes


def test_the_smooth_bounds_leave_out_the_settling_after_a_reference_jump():
    """A square reference switching at t = 1 s: the samples in [1, 1 + settle) are out of
    the *_smooth bounds; a sine reference has no jump, so they equal the plain bounds."""
    from smc_mj.harness.metrics import away_from_jumps

    t = np.arange(0.0, 2.0, 1e-3)
    square = np.where(t < 1.0, 1.0, -1.0).reshape(-1, 1)
    keep = away_from_jumps(t, square, 0.05)
    assert np.array_equal(~keep, (t >= 1.0 - 1e-12) & (t < 1.05 - 1e-12))
    assert away_from_jumps(t, np.sin(3 * t).reshape(-1, 1), 0.05).all()
    assert away_from_jumps(t, np.empty((t.size, 0)), 0.05).all()
    rec = record(t, sigma=np.where((t >= 1.0) & (t < 1.01), 5.0, 0.1))
    rec.ref = square
    m = metrics.compute(rec, window=(0.5, 2.0))
    assert m["ub_sigma"] == 5.0 and m["ub_sigma_smooth"] == pytest.approx(0.1)


def test_the_discrete_sliding_condition_on_a_sequence():
    """(6.18): s_(k+1) = a s_k holds the condition for -1 < a < 1 at every sample (band
    0); a = -1.2 overshoots more each sample and fails at every one (band = max |s|);
    a = 1.05 moves away from the surface."""
    from smc_mj.harness.metrics import discrete_sliding

    T = 0.01
    keep = np.ones(50, bool)
    for a, share in ((0.5, 1.0), (-0.9, 1.0), (-1.2, 0.0), (1.05, 0.0)):
        s = 0.3 * a ** np.arange(50)
        got_share, band = discrete_sliding(s, T, keep)
        assert got_share == share, a
        assert band == (0.0 if share == 1.0 else pytest.approx(np.max(np.abs(s[:-1])))), a
    # a sequence that holds the condition outside |s| < 0.01 and chatters inside it
    s = np.concatenate([0.5 * 0.5 ** np.arange(6), 0.008 * (-1.0) ** np.arange(20)])
    share, band = discrete_sliding(s, T, np.ones(s.size, bool))
    assert band == pytest.approx(0.008) and 0 < share < 1


def test_mu_is_measured_away_from_the_jumps_of_e_and_the_jumps_are_counted():
    """A sawtooth e of slope 2/s returning every second: the measured mu of order 1 is its
    slope (2), not the return's 2 / DT; the window [2, 4] holds two returns (e_jumps = 2);
    a square reference's switch leaves its settle out of mu too."""
    e = 2.0 * (T % 1.0)
    m = metrics.compute(record(T, e=e, e_hat=e), bound=metrics.Bound(1, lambda mu: mu))
    assert m["mu_measured"] == pytest.approx(2.0, rel=1e-6) and m["e_jumps"] == 2
    smooth = metrics.compute(record(T, e=np.sin(T), e_hat=np.sin(T)), bound=metrics.Bound(1, lambda mu: mu))
    assert smooth["e_jumps"] == 0
    rec = record(T, e=3.0 * np.where(T < 3.0, 0.0, 1.0) + np.sin(T))  # e jumps with the reference
    rec.ref = np.where(T < 3.0, 1.0, -1.0).reshape(-1, 1)
    m = metrics.compute(rec, bound=metrics.Bound(1, lambda mu: mu))
    assert m["mu_measured"] == pytest.approx(1.0, abs=1e-3)  # max |cos| in the window


def test_the_report_and_the_golden_bands_select_registered_metrics_once_each():
    """The report's run table (SHOWN) and the golden bands' candidates (CANDIDATES) are
    selections of the metrics registry: a misspelt name would hide a metric silently."""
    from smc_mj.harness.metric_info import BOOLEAN_METRICS, METRICS
    from smc_mj.outputs.report_parts import SHOWN
    from smc_mj.studies.golden_fields import CANDIDATES

    for chosen in (SHOWN, CANDIDATES):
        assert [k for k in chosen if k not in METRICS] == []
        assert len(set(chosen)) == len(chosen)
    assert not set(CANDIDATES) & set(BOOLEAN_METRICS)  # bands are on numbers


def test_sliding_gain_margin_is_K_T_over_2():
    """(6.29)'s K < 2/T as a margin below 1: K T / 2 with T the sample spacing; NaN for a
    run with no discrete gain (not a delta-domain law)."""
    t = np.arange(0.0, 1.0, 0.01)
    m = metrics.compute(record(t, sigma=0.3 * 0.5 ** np.arange(t.size)), discrete_gain=40.0)
    assert m["sliding_gain_margin"] == pytest.approx(40.0 * 0.01 / 2.0, rel=1e-12)
    assert m["sliding_condition_share"] == 1.0 and m["quasi_sliding_band"] == 0.0
    m = metrics.compute(record(t, sigma=0.3 * 0.5 ** np.arange(t.size)))
    assert np.isnan(m["sliding_gain_margin"]) and np.isnan(m["sliding_condition_share"])


def test_limit_metrics_of_a_sine_past_an_asymmetric_range():
    """u_d = 30 sin(2 pi t) against [-5, 20]: the peak demand is 30, the excess the larger
    of 30 - 20 (above) and 30 - 5 (below) = 25, the share of time outside is where
    sin > 2/3 or sin < -1/6, 1 - (arcsin(2/3) + arcsin(1/6)) / pi over whole periods."""
    t = np.arange(0.0, 4.0, 1e-4)
    ud = (30.0 * np.sin(2 * np.pi * t)).reshape(-1, 1)
    lo, hi = np.full_like(ud, -5.0), np.full_like(ud, 20.0)
    m = metrics.limit_metrics(ud, lo, hi)
    assert m["peak_u_demand"] == pytest.approx(30.0, rel=1e-9)
    assert m["limit_excess"] == pytest.approx(25.0, rel=1e-6)
    share = 1.0 - (np.arcsin(2 / 3) + np.arcsin(1 / 6)) / np.pi
    assert m["limit_fraction"] == pytest.approx(share, abs=2e-4) and m["within_limits"] is False
    # only above the range: the excess is the upper side's
    m = metrics.limit_metrics(ud, np.full_like(ud, -np.inf), hi)
    assert m["limit_excess"] == pytest.approx(10.0, rel=1e-6)
    inside = metrics.limit_metrics(0.5 * ud, np.full_like(ud, -20.0), hi)
    assert inside["limit_excess"] == 0.0 and inside["limit_fraction"] == 0.0 and inside["within_limits"] is True
    rec = record(t, u=np.clip(ud[:, 0], -5, 20))
    rec.u_demand = ud
    m = metrics.compute(rec, limits=(lo, hi))
    assert m["limit_excess"] == pytest.approx(25.0, rel=1e-6) and m["peak_u_all"] == pytest.approx(20.0)


def test_tracking_output_error_and_the_plants_own_metrics():
    """The tracking error, y - C x_hat (all outputs as a norm, and the last alone) and a
    plant's own results pass through as given."""
    w = 2 * np.pi
    track = 0.2 * np.sin(w * T)
    y_tilde = np.c_[0.3 * np.ones_like(T), 0.4 * np.ones_like(T)]
    m = metrics.compute(
        record(T), window=(1.0, 3.0), tracking=track, y_tilde=y_tilde, plant_metrics={"stopping_distance": 12.5}
    )
    assert m["rms_tracking"] == pytest.approx(0.2 / np.sqrt(2) * np.sqrt(2000 / 2001), rel=1e-9)
    assert m["ub_tracking"] == pytest.approx(0.2, rel=1e-6)
    assert m["rms_y_tilde"] == pytest.approx(0.5) and m["rms_y_tilde_last"] == pytest.approx(0.4)
    assert m["stopping_distance"] == 12.5 and np.isnan(m["stopping_time"])
    m = metrics.compute(record(T))
    assert np.isnan(m["rms_tracking"]) and np.isnan(m["rms_y_tilde"])


def test_every_bound_metric_of_a_run_with_all_three_bounds():
    """e = sin t (mu = 1 measured), a tracking bound and a theorem chain: each bound is
    its callable at mu, each margin the judged peak over it, the theorem's chain and the
    error system's other inputs recorded as given."""
    e = np.sin(T)
    sigma = 0.02 * np.cos(T)
    track = 0.01 * np.cos(T)
    b = metrics.Bound(
        1,
        lambda mu: 0.2 * mu,
        sigma=lambda mu: 0.04 * mu,
        tracking=lambda mu: 0.05 * mu,
        theorem=lambda mu: (1.0 * mu, 2.0 * mu, 3.0 * mu),
        inputs={"residual": 0.7, "hold_y": 0.8, "hold_u": 0.9, "hold_sigma": 0.6, "hold_drift": 0.5},
    )
    m = metrics.compute(record(T, e=e, e_hat=e - 0.05, sigma=sigma), tracking=track, bound=b)
    assert m["mu"] == pytest.approx(1.0, rel=1e-5)
    assert m["bound_e_tilde"] == pytest.approx(0.2, rel=1e-5) and m["margin_e_tilde"] == pytest.approx(0.25, rel=1e-5)
    peak_sigma = 0.02 * np.max(np.abs(np.cos(T[T >= 2.0])))
    assert m["bound_sigma"] == pytest.approx(0.04, rel=1e-5)
    assert m["margin_sigma"] == pytest.approx(peak_sigma / 0.04, rel=1e-5)
    assert m["bound_tracking"] == pytest.approx(0.05, rel=1e-5)
    assert m["margin_tracking"] == pytest.approx(peak_sigma / 2 / 0.05, rel=1e-5)
    assert (m["bound_e_tilde_theorem"], m["bound_sigma_theorem"], m["bound_tracking_theorem"]) == pytest.approx(
        (1.0, 2.0, 3.0), rel=1e-5
    )
    assert (m["mismatch_residual"], m["hold_y"], m["hold_u"]) == (0.7, 0.8, 0.9)
    assert (m["hold_sigma"], m["hold_drift"]) == (0.6, 0.5)
    assert m["within_bound"] is True and m["e_jumps"] == 0
    assert m["ub_e_tilde_smooth"] == pytest.approx(0.05)
    m = metrics.compute(record(T, e=e, e_hat=e - 0.05, sigma=sigma), tracking=10 * track, bound=b)
    assert m["margin_tracking"] == pytest.approx(10 * peak_sigma / 2 / 0.05, rel=1e-5) and m["within_bound"] is False


def test_every_registered_metric_is_asserted_by_a_closed_form_test_here():
    """A metric added to the registry without a closed-form check here fails this test."""
    from pathlib import Path

    from smc_mj.harness.metric_info import METRICS

    text = Path(__file__).read_text()
    shared = ("steer_rate_limited", "peak_lateral_offset")  # the vehicle's own: tests/test_abs_and_steering.py
    missing = [k for k in METRICS if f'"{k}"' not in text and k not in shared]
    assert missing == []


def test_the_sigma_bound_takes_mu_over_its_own_longer_memory():
    """e' = 3 before t = 1.5 s and 1 after (e continuous): over the window [2, 4] and e~'s
    memory (5 / 1000 s) "mu" is 1; sigma decays at 2/s, its memory (2.5 s) reaches back to
    the steeper stretch, so "mu_long" (the sigma bound's) is 3."""
    e = np.where(T < 1.5, 3.0 * T, 4.5 + (T - 1.5))
    bound = metrics.Bound(1, lambda mu: mu, lambda mu: 10.0 * mu, decay={"e_tilde": 1000.0, "sigma": 2.0})
    m = metrics.compute(record(T, e=e, e_hat=e - 0.5, sigma=np.full_like(T, 5.0)), bound=bound, window=(2.0, 4.0))
    assert m["mu"] == pytest.approx(1.0, rel=1e-9) and m["mu_long"] == pytest.approx(3.0, rel=1e-9)
    assert m["bound_e_tilde"] == pytest.approx(1.0) and m["bound_sigma"] == pytest.approx(30.0)
    assert bound.memory() == pytest.approx(metrics.MEMORY / 2.0)


def test_the_eid_metrics_of_a_run_with_a_known_equivalent_input():
    """The ECP 220's nominal model x1' = x2, x2' = -a x2 + b u, y = x1, with a constant
    d on x1' (off range(B)): y matches the nominal plant driven by u + d_e with
    d_e = a d / b (from G_yd / G_yu = (s + a) / b), its state x_e = [x1, x2 + d]. With
    e_hat = 0 and x_hat = x: "rms_e_tilde_eid" = "ub_e_tilde_eid" = |a d / b|,
    "rms_x_tilde_eid" = "ub_x_tilde_eid" = |d|, "eid_residual" ~ 0."""
    import scipy.signal

    from smc_mj.scenario import build, judged, load_scenario

    built = build(load_scenario("mm_ecp220_eid")[0])
    obs = built.controller.observer
    a, b = -obs.A[1, 1], obs.B[1, 0]
    period, d = built.spec.control_period, 0.3
    t = np.arange(0.0, built.spec.duration, period)
    u = 1e-4 * np.sin(2.0 * t)
    x0 = np.array([0.5, 0.0])
    fine = 20
    tf = np.arange(len(t) * fine) * (period / fine)
    A, Bt = obs.A, np.array([[0.0, 1.0], [b, 0.0]])  # inputs u, d
    _, _, xf = scipy.signal.lsim(
        (A, Bt, np.eye(2), np.zeros((2, 2))), np.column_stack([np.repeat(u, fine), np.full_like(tf, d)]), tf, X0=x0
    )
    x = xf[::fine]
    n = len(t)
    rec = Record(
        t=t,
        x=x,
        x_dot=x @ A.T + np.outer(u, obs.B[:, 0]) + np.array([d, 0.0]),
        x_hat=x.copy(),
        y=x[:, :1],
        u=u.reshape(n, 1),
        sigma=np.zeros(n),
        e=np.zeros((n, 1)),
        e_hat=np.zeros(n),
        ref=np.zeros((n, 2)),
        qpos=np.zeros((n, 1)),
    )
    m, _ = judged(built, rec)
    assert m["rms_e_tilde_eid"] == pytest.approx(a * d / b, rel=1e-3)
    assert m["ub_e_tilde_eid"] == pytest.approx(a * d / b, rel=1e-3)
    assert m["rms_x_tilde_eid"] == pytest.approx(d, rel=1e-3)
    assert m["ub_x_tilde_eid"] == pytest.approx(d, rel=1e-3)
    assert m["eid_residual"] < 1e-6
