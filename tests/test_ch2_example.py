"""Chapter 2 example (2.49): the orderings of Tables 2.1-2.3 and bumpless switching."""

import numpy as np
import pytest

from smc_mj.control.design import ude_bounds
from smc_mj.studies import reproduce as ex

TABLE_2_1_EPS = (ex.EPS, 0.2, 2.0)


@pytest.fixture(scope="module")
def baseline():
    # Table 2.1's three layers in one batch ([eps0 sin, eps0 saw, eps1 sin, ...]: the
    # shipped eps = 0.02 is its first pair; per-run layers are tested in test_fit.py)
    eps = np.repeat(TABLE_2_1_EPS, 2)
    sat_eps = ex.run("sat", eps=eps, settings=(ex.SHIPPED,) * len(TABLE_2_1_EPS))
    return {"sat_eps": sat_eps, "ude1": ex.run("ude", order=1), "ude2": ex.run("ude", order=2)}


def test_table_2_3_ranking(baseline):
    r = {k: ex.rms_sigma(v) for k, v in baseline.items() if k != "sat_eps"}
    r["sat"] = ex.rms_sigma(baseline["sat_eps"])[:2]
    for i in (0, 1):  # sinusoidal and sawtooth
        assert r["sat"][i] > r["ude1"][i] > r["ude2"][i]
    # the sinusoidal improvements are substantial, as in Table 2.3 (2.3x and 3x there)
    assert r["sat"][0] / r["ude1"][0] > 2.0
    assert r["ude1"][0] / r["ude2"][0] > 3.0


def test_table_2_1_sat_rms_grows_with_eps(baseline):
    r = ex.rms_sigma(baseline["sat_eps"]).reshape(len(TABLE_2_1_EPS), 2)  # rows eps, columns sin, saw
    assert np.all(np.diff(r, axis=0) > 0), r


def test_table_2_2_ude_rms_grows_with_tau(baseline):
    r = [ex.rms_sigma(baseline["ude1"])] + [ex.rms_sigma(ex.run("ude", tau=t)) for t in (0.01, 0.1)]
    r = np.array(r)
    assert np.all(np.diff(r, axis=0) > 0), r


@pytest.mark.slow
def test_the_sampled_loop_leaves_2_47_by_a_margin_that_shrinks_with_the_period(baseline, monkeypatch):
    """(2.47): |e_tilde| <= mu / (1/tau - |sb|/2), mu = sup |e'| measured in the run (the
    sinusoidal e is smooth). (2.47) is proved for the continuous-time loop and is barely
    above the exact bound tau mu of the decoupled (2.24); the sampled UDE lags by a
    fraction of a period, so the run truly leaves it: by 1.8 % at T/tau = 0.1 and by a
    fifth of that at T/tau = 0.02. Sigma follows: 2.8 % above (2.48) at T/tau = 0.1,
    inside it at 0.02. The bounds are computed right; the excess is sampling."""

    def margins(rec, period):
        m = rec["t"] >= ex.WINDOW[0]
        e = rec["e"][:, 0]
        mu = np.max(np.abs(np.diff(e[m]) / period))
        bound_e, bound_sigma = ude_bounds(1.0, ex.K, ex.TAU, mu)
        return (np.abs(e - rec["e_hat"][:, 0])[m].max() / bound_e, np.abs(rec["sigma"][m, 0]).max() / bound_sigma)

    e1, s1 = margins(baseline["ude1"], ex.PERIOD)
    assert 1.01 < e1 < 1.025 and 1.0 < s1 < 1.04
    monkeypatch.setattr(ex, "PERIOD", 2e-5)
    e2, s2 = margins(ex.run("ude", order=1, duration=3.0), 2e-5)
    assert 1.0 < e2 and (e2 - 1) < 0.25 * (e1 - 1) and s2 < 1.0


def test_modified_surface_removes_the_initial_control_kick():
    """Fig. 2.3: the UDE law (2.23) on the plain surface starts with -sigma(0)/tau; on
    the modified surface (2.31) sigma*(0) = 0. (The layer is made wide so that the UDE
    law acts from t = 0, as in the figure.)"""
    plain = ex.run("ude", eps=1e6, modified=False, duration=0.05, literal_start=True)
    modified = ex.run("ude", eps=1e6, modified=True, duration=0.05, literal_start=True)
    sigma0 = ex.S @ ex.X0
    assert abs(plain["u"][0, 0]) > 0.5 * sigma0 / ex.TAU  # thousands
    assert abs(modified["u"][0, 0]) < 50.0
    assert np.abs(modified["u"][:, 0]).max() < 0.05 * np.abs(plain["u"][:, 0]).max()


def test_bumpless_entry_into_the_boundary_layer():
    """Plain surface, UDE inside the layer: sigma(0) = 4 starts outside. The UDE state
    runs during reaching, so at entry e_hat already equals e and the control jumps by
    exactly the thesis law's own step rho sgn(sigma) - e (bound: 5 % of rho); the
    literal closed form (2.38), integrating sigma during reaching, would jump by
    (sigma + k int sigma)/tau, over 50 times more."""
    rec = ex.run("ude", modified=False, duration=1.0)
    inside = rec["inside"][:, 0]
    k = int(np.argmax(inside))
    assert k > 0 and not inside[k - 1]
    jump = rec["u"][k, 0] - rec["u"][k - 1, 0]
    e_entry = rec["e"][k - 1, 0]
    expected = ex.RHO * np.sign(rec["sigma"][k - 1, 0]) - e_entry
    assert abs(jump - expected) < 0.05 * ex.RHO
    # e_hat tracked e up to entry and is itself continuous there (e jumps by E * jump,
    # since e = D x + E u + v contains the input)
    assert abs(rec["e_hat"][k - 1, 0] - e_entry) < 0.05 * ex.RHO
    assert abs(rec["e_hat"][k, 0] - rec["e_hat"][k - 1, 0]) < 0.01 * ex.RHO
    # the literal closed form's estimate at entry
    sig = rec["sigma"][: k + 1, 0]
    literal = (sig[-1] + ex.K * np.sum(sig[:-1]) * ex.PERIOD) / ex.TAU
    assert abs(literal) > 50 * abs(jump)
    # after entry the controller stays in the layer (no wind-up exit)
    assert inside[k:].all()


@pytest.mark.slow  # four 6 s runs at T = 1e-3 and 1e-4 (about 16 s)
def test_table_2_3_by_period_ude2_scales_with_the_sample_period():
    """Issue 12 item 4: inside the layer the sampled loop's sigma is set by the ZOH; sat
    does not depend on T, the first-order UDE a little, the second-order UDE in proportion
    to T (measured: 1.38e-4 at 1e-3 s, 1.17e-5 at 1e-4 s)."""
    from smc_mj.studies import reproduce

    (T1, sat1, u11, u21), (T2, sat2, u12, u22) = reproduce.by_period([1e-3, 1e-4])
    assert sat1 == pytest.approx(sat2, rel=1e-4)
    assert 1.2 < u11 / u12 < 1.8
    assert 8 < u21 / u22 < 15
    assert u22 == pytest.approx(1.1654e-5, rel=1e-3)
    assert sat1 > u11 > u21 and sat2 > u12 > u22
