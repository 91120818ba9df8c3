"""The equivalent input disturbance from a run's record against closed forms (the thesis'
example (1.10)-(1.13), python-control's DC gains and frequency responses), its replay, and
on the shipped EID/DO scenarios against the matched projection."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.signal

from smc_mj.control.equivalent_input import EDGE, equivalent_input, replay_residual

T = 1e-3


def simulate(A, B, Bd, C, u, d, t):
    """The real plant ``x' = A x + B u + Bd d`` sampled every ``T`` (u held, d exact), from
    scipy on a grid ten times finer: ``y = C x`` per sample."""
    fine = 10
    tf = np.arange(len(t) * fine) * (T / fine)
    U = np.column_stack([np.repeat(u, fine), d(tf)])
    _, y, _ = scipy.signal.lsim((A, np.hstack([B, Bd]), C, np.zeros((C.shape[0], 2))), U, tf, interp=True)
    return np.asarray(y).reshape(len(tf), -1)[::fine]


def inside(eid):
    return np.isfinite(eid.d_e[:, 0])


def test_thesis_example_1_11():
    """(1.10)-(1.13): on x1' = x2 + d1, x2' = x3 + d2, x3' = u, y = x1, the EID is
    d_e = d1'' + d2' (with d1 = sin w1 t, d2 = sin w2 t: -w1^2 sin w1 t + w2 cos w2 t)."""
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, 0.0]])
    B, C = np.array([[0], [0], [1.0]]), np.array([[1.0, 0, 0]])
    w1, w2, wu = 2.0, 3.0, 1.3
    t = np.arange(0, 6, T)
    u = np.sin(wu * t)
    fine = 10
    tf = np.arange(len(t) * fine) * (T / fine)
    Bt = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0.0]])  # inputs u, d1, d2
    U = np.column_stack([np.repeat(u, fine), np.sin(w1 * tf), np.sin(w2 * tf)])
    _, y, _ = scipy.signal.lsim((A, Bt, C, np.zeros((1, 3))), U, tf, interp=True)
    eid = equivalent_input(A, B, C, period=T, u=u, y=y[::fine])
    closed = -(w1**2) * np.sin(w1 * t) + w2 * np.cos(w2 * t)
    ok = inside(eid)
    err = np.abs(eid.d_e[ok, 0] - closed[ok]).max() / np.abs(closed).max()
    assert err < 1e-3, err
    # the ends where the smoother has data on one side only are undefined, EDGE / omega_b each
    edge = int(np.ceil(EDGE / (eid.bandwidth * T)))
    assert not ok[:edge].any() and not ok[-edge:].any() and ok[edge:-edge].all()


# a stable plant with a disturbance off range(B): y = x1, d on x1' and x2'
A3 = np.array([[0, 1, 0], [0, 0, 1], [-6.0, -11.0, -6.0]])
B3 = np.array([[0], [0], [2.0]])
BD3 = np.array([[1.0], [0.5], [0.0]])
C3 = np.array([[1.0, 0, 0]])


def test_constant_disturbance_is_the_dc_gain_ratio():
    """A constant mismatched d: d_e = G_yu(0)^-1 G_yd(0) d (python-control's DC gains)."""
    d0 = 0.7
    t = np.arange(0, 5, T)
    u = 0.3 * np.sin(2.0 * t) + 0.1
    y = simulate(A3, B3, BD3, C3, u, lambda s: np.full_like(s, d0), t)
    eid = equivalent_input(A3, B3, C3, period=T, u=u, y=y)
    g_yu = control.dcgain(control.ss(A3, B3, C3, 0))
    g_yd = control.dcgain(control.ss(A3, BD3, C3, 0))
    expected = g_yd / g_yu * d0
    assert abs(expected - d0) > 0.5  # not the disturbance itself: the channel matters
    ok = inside(eid) & (t > 0.5)
    assert np.abs(eid.d_e[ok, 0] - expected).max() < 0.01 * abs(expected)


@pytest.mark.parametrize("w", [1.5, 8.0])
def test_sinusoid_is_the_frequency_response_ratio(w):
    """A sinusoidal mismatched d: d_e is d through G_yd(jw) / G_yu(jw) (python-control)."""
    t = np.arange(0, 6, T)
    u = 0.2 * np.sign(np.sin(0.7 * t))  # an input with every frequency in it
    y = simulate(A3, B3, BD3, C3, u, lambda s: np.sin(w * s), t)
    eid = equivalent_input(A3, B3, C3, period=T, u=u, y=y)
    ratio = complex(control.ss(A3, BD3, C3, 0)(1j * w)) / complex(control.ss(A3, B3, C3, 0)(1j * w))
    expected = abs(ratio) * np.sin(w * t + np.angle(ratio))
    ok = inside(eid) & (t > 1.0)
    err = np.abs(eid.d_e[ok, 0] - expected[ok]).max()
    assert err < 0.01 * abs(ratio), err


def test_replay_residual_measures_the_fit():
    """The nominal plant driven by u + d_e reproduces y; a 1 % wrong d_e does not."""
    t = np.arange(0, 5, T)
    u = 0.3 * np.sin(2.0 * t)
    y = simulate(A3, B3, BD3, C3, u, lambda s: np.sin(3.0 * s), t)
    eid = equivalent_input(A3, B3, C3, period=T, u=u, y=y)
    exact = replay_residual(A3, B3, C3, period=T, u=u, y=y, d_e=eid.d_e, x_e=eid.x_e)
    assert exact < 1e-6
    wrong = replay_residual(A3, B3, C3, period=T, u=u, y=y, d_e=1.01 * eid.d_e, x_e=eid.x_e)
    assert wrong > 1e-3


# --------------------------------------------------------------------------- on the shipped runs


def _judged(name, overrides=()):
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.scenario import build, judged, load_scenario

    built = build(load_scenario(name, overrides=list(overrides))[0])
    rec = run_closed_loop(built.plant, built.controller, **built.run_kwargs)
    m, verdict = judged(built, rec)
    return built, rec, m, verdict


@pytest.mark.parametrize(
    "name, factor",
    [
        # the disturbance acts off range(B): the EID's estimate is of d_e, the projection misleads
        ("mm_cartpole_eid", 0.2),
        ("mm_flexible_joint_eid", 0.02),
    ],
)
def test_the_eid_is_the_estimators_truth_on_mismatched_runs(name, factor):
    """Measured: cart-pole 0.074 N against d_e, 0.74 N against the projection; flexible
    joint 0.0012 against 0.26 N m. The nominal plant under u + d_e reproduces the output
    (one output, one input: exact up to omega_b)."""
    built, rec, m, verdict = _judged(name)
    assert m["rms_e_tilde_eid"] < factor * m["rms_e_tilde"], (m["rms_e_tilde_eid"], m["rms_e_tilde"])
    assert m["rms_x_tilde_eid"] < m["rms_x_tilde"]
    assert m["eid_residual"] < 1e-6
    assert rec.e_eid.shape == rec.e.shape and rec.x_eid.shape == rec.x.shape
    # the bound is judged against d_e, where nothing mismatched is left over
    assert m["mismatch_residual"] < 1e-9 and verdict.verdict == "holds"


def test_where_the_mismatch_lies_in_range_b_both_truths_agree():
    """The ECP 220's belt compliance is unmodelled, but in the nominal (rigid) model's
    coordinates x1' = x2 holds exactly, so the projection already is the EID: the
    estimator's error against either agrees within 1 %."""
    _, _, m, _ = _judged("mm_ecp220_eid")
    assert m["rms_e_tilde_eid"] == pytest.approx(m["rms_e_tilde"], rel=0.01)
    assert m["eid_residual"] < 1e-6


def test_two_outputs_one_input_give_the_least_squares_eid():
    """Ch. 5's model measures both states (C invertible, two outputs, one input): no
    input reproduces both outputs exactly, the least-squares EID leaves a residual
    (measured 1.4 % of the outputs' RMS) and the DO's error against it and against the
    projection agree within 5 % (the full-state observer sees the projection)."""
    _, _, m, _ = _judged("ch5_steering_dlc_case1_mu0p3")
    assert 1e-4 < m["eid_residual"] < 0.03
    assert m["rms_e_tilde_eid"] == pytest.approx(m["rms_e_tilde"], rel=0.05)


def test_both_loop_paths_record_the_same_eid(monkeypatch):
    """d_e is computed from the finished record, once, so the compiled loop and the
    reference path give the same EID as their records agree."""
    over = ["duration=2.0", "metrics.window=[1.0,2.0]"]
    runs = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("SMC_MJ_COMPILED", mode)
        _, rec, m, _ = _judged("mm_cartpole_eid", over)
        runs[mode] = (rec, m)
    (r0, m0), (r1, m1) = runs["0"], runs["1"]
    assert r0.path != r1.path
    ok = np.isfinite(r0.e_eid[:, 0])
    scale = np.abs(r0.e_eid[ok]).max()
    assert np.abs(r0.e_eid[ok] - r1.e_eid[ok]).max() < 1e-6 * scale
    assert m0["rms_e_tilde_eid"] == pytest.approx(m1["rms_e_tilde_eid"], rel=1e-6)
