"""MJCF plants against the thesis' analytic models."""

import numpy as np
import pytest

from smc_mj.control.controllers.openloop import OpenLoop
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants import analytic
from smc_mj.plants.linearize import linearize
from smc_mj.plants.models import ECP220, MSD, CartPole, FlexibleJoint
from smc_mj.plants.perturb import Perturbation, apply_perturbations

CH2_PERTURBED = [
    Perturbation("joint_stiffness", "x", value=3.0),
    Perturbation("joint_damping", "x", value=5.0),
    Perturbation("actuator_gear", "force", scale=0.6),
]


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b))


# ------------------------------------------------------------------ linearisations (2 %)


def test_msd_linearisation_is_249_nominal_and_perturbed():
    p = MSD(control_period=1e-3)
    A, B = linearize(p, p.view())
    np.testing.assert_allclose(A, [[0, 1], [-2, -3]], atol=1e-9)
    np.testing.assert_allclose(B[:, 0], [0, 1], atol=1e-9)
    apply_perturbations(p.model, CH2_PERTURBED)
    A, B = linearize(p, p.view())
    Ap, bp = analytic.Ch2Example().matrices()
    np.testing.assert_allclose(A, Ap, atol=1e-9)  # A + dA
    np.testing.assert_allclose(B[:, 0], bp, atol=1e-9)  # b + db


def test_flexible_joint_linearisation_matches_253_and_256():
    p = FlexibleJoint(control_period=1e-3)
    A, B = linearize(p, p.view("thesis"))
    At, Bt = analytic.FlexibleJoint().thesis_ss()
    assert _rel(A, At) < 0.02 and _rel(B[:, 0], Bt) < 0.02
    # coordinate-free: characteristic polynomial against the phase form (2.55) and the
    # printed (2.56) coefficients [28, 837, 10007]
    cp = np.poly(A)
    np.testing.assert_allclose(cp[1:4], [28.0, 837.0, 10007.0], rtol=0.02)
    # input-to-output transfer V -> y, coordinate free: C (sI - A)^-1 B at a few s
    Ap, Bp = analytic.FlexibleJoint().phase_ss()
    for s in (1j, 10j, 50j):
        g_mj = np.array([1, 0, 0, 0]) @ np.linalg.solve(s * np.eye(4) - A, B[:, 0])
        g_ph = np.array([1, 0, 0, 0]) @ np.linalg.solve(s * np.eye(4) - Ap, Bp)
        assert abs(g_mj - g_ph) / abs(g_ph) < 0.02
    # the printed B_4 = 10007 of (2.56) is not what the parameters give (see analytic.py)
    assert Bp[3] == pytest.approx(1.762e4, rel=1e-3)


def test_cartpole_linearisation_matches_385_upright():
    p = CartPole(control_period=1e-3)
    A, B = linearize(p, p.view("pendulum"))
    A2, b2 = analytic.InvertedPendulum().linear()
    assert _rel(A, A2) < 0.02 and _rel(B[:, 0], b2) < 0.02
    A4, B4 = linearize(p, p.view("cartpole"))
    assert _rel(A4, p.linear4()[0]) < 0.02 and _rel(B4[:, 0], p.linear4()[1]) < 0.02


def test_ecp220_linearisation_matches_674():
    p = ECP220(control_period=1e-2)
    A, B = linearize(p, p.view())
    ref = analytic.ECP220()
    assert ref.J_r == pytest.approx(4.63e-4, rel=1e-3)
    Aa, Ba, _ = ref.matrices()
    assert abs(A[1, 1] - Aa[1, 1]) / abs(Aa[1, 1]) < 0.02
    assert abs(B[1, 0] - Ba[1]) / Ba[1] < 0.02


def test_perturbed_pole_mass_changes_the_linearisation_as_the_analytic_model():
    p = CartPole(control_period=1e-3)
    apply_perturbations(p.model, [Perturbation("body_mass", "pole", scale=1.5)])
    A, B = linearize(p, p.view("pendulum"))
    A2, b2 = analytic.InvertedPendulum(m=0.15).linear()
    assert _rel(A, A2) < 1e-6 and _rel(B[:, 0], b2) < 1e-6


# ------------------------------------------------------------------ open-loop responses


def _analytic_run(rhs, x0, u_of_t, period, duration):
    ts, xs, _ = analytic.simulate_sampled(
        rhs, x0, lambda k, t, x: np.array([u_of_t(t)]), period=period, duration=duration, substeps=10
    )
    return xs[:, 0]


@pytest.mark.parametrize("perturbed", [False, True])
def test_msd_open_loop_matches_249(perturbed):
    """Tolerance: 1e-6 of the peak over 2 s (both integrate with RK4 at 0.1 ms)."""
    p = MSD(control_period=1e-3)
    if perturbed:
        apply_perturbations(p.model, CH2_PERTURBED)
    u = lambda t: np.sin(3.0 * t) + 0.5  # noqa: E731
    rec = run_closed_loop(p, OpenLoop(u), duration=2.0, x0=[1.0, 0.0])
    plant = analytic.Ch2Example(perturbed=perturbed)
    ref = _analytic_run(lambda t, x, uu: plant.rhs(t, x, uu), [[1.0, 0.0]], u, 1e-3, 2.0)
    assert _rel(rec.x, ref) < 1e-6


def test_flexible_joint_open_loop_matches_the_linear_model():
    p = FlexibleJoint(control_period=1e-3)
    u = lambda t: 2.0 * np.sin(5.0 * t)  # noqa: E731
    rec = run_closed_loop(p, OpenLoop(u), duration=2.0, x0=np.zeros(4), view="physical")
    ref = _analytic_run(analytic.FlexibleJoint().rhs, np.zeros((1, 4)), u, 1e-3, 2.0)
    assert _rel(rec.x, ref) < 1e-4


def test_cartpole_pole_matches_the_nonlinear_385_at_large_angles():
    """The pole falls from 0.2 rad through the horizontal: (3.85) is exact for a free cart."""
    p = CartPole(control_period=1e-3)
    u = lambda t: 0.5 * np.sin(2.0 * t)  # noqa: E731
    rec = run_closed_loop(p, OpenLoop(u), duration=1.0, x0=[0.2, 0.0], view="pendulum")
    ref = _analytic_run(analytic.InvertedPendulum().rhs, [[0.2, 0.0]], u, 1e-3, 1.0)
    assert np.max(np.abs(rec.x[:, 0])) > 1.5  # it really fell
    assert _rel(rec.x, ref) < 1e-4


def test_ecp220_open_loop_matches_674():
    """Rigid belts are near-hard equality constraints: tolerance 1 % of the peak."""
    p = ECP220(control_period=1e-2)
    u = lambda t: 2e-3 * np.sin(2.0 * t)  # noqa: E731
    rec = run_closed_loop(p, OpenLoop(u), duration=2.0, x0=[0.0, 1.0])
    ref = _analytic_run(analytic.ECP220().rhs, [[0.0, 1.0]], u, 1e-2, 2.0)
    assert _rel(rec.x, ref) < 0.01


def test_runner_records_the_true_lumped_uncertainty():
    """e = B^+ (x' - A x - B u) from MuJoCo equals (2.2)-(2.4)'s e = D x + E u + v."""
    from smc_mj.control.controllers.laws import boundary_layer_smc
    from smc_mj.control.estimators.ude import UDEParams
    from smc_mj.harness.disturbances import JointForce, build_signal

    p = MSD(control_period=1e-3)
    apply_perturbations(p.model, CH2_PERTURBED)
    v = p.view()
    ctl = boundary_layer_smc(
        [4.0, 1.0], v.A, v.B[:, 0], k=5.0, rho=20.0, eps=0.02, period=1e-3, ude=UDEParams(1e-2, 2), alpha=10.0
    )
    rec = run_closed_loop(
        p, ctl, duration=2.0, x0=[1.0, 0.0], disturbances=[JointForce("x", build_signal({"type": "sine"}), label="v")]
    )
    e_ref = analytic.Ch2Example().lumped_uncertainty(rec.x, rec.u[:, 0], rec.disturbances["v"])
    np.testing.assert_allclose(rec.e[:, 0], e_ref, rtol=1e-9, atol=1e-9)
    # and the estimator is scored against it: the UDE converges after the transient
    late = rec.t >= 1.0
    assert np.abs(rec.e[late, 0] - rec.e_hat[late]).max() < 0.05


def test_table_4_2_disagrees_with_table_4_1_where_the_docstring_says():
    """Table 4.2 prints magnitudes, and c13, c14, c21, c23, c24 differ from Table 4.1's
    parameters beyond the printed digits; c22 is M_g r2/J2 without M_10."""
    from smc_mj.plants.analytic import TABLE_4_2_PRINTED, ABSRig

    ours = ABSRig().table_4_2()
    assert sorted(k for k, v in ours.items() if v < 0) == ["c13", "c14", "c16", "c21", "c23", "c24", "c25"]
    off = {k: TABLE_4_2_PRINTED[k] / abs(v) - 1 for k, v in ours.items()}
    # c11 is printed to 2 digits (0.0015 for 0.00156); the rest to 4-6
    beyond = sorted(k for k, d in off.items() if abs(d) > 5e-4 and k != "c11")
    assert beyond == ["c13", "c14", "c21", "c23", "c24"]
    assert off["c14"] == pytest.approx(-0.0623, abs=5e-4)
    assert off["c23"] == pytest.approx(0.0503, abs=5e-4)
    r = ABSRig()
    assert TABLE_4_2_PRINTED["c22"] == pytest.approx(r.Mg * r.r2 / r.J2, rel=1e-4)
    assert abs(off["c22"]) > 2e-4  # not with the M_10 of its formula
