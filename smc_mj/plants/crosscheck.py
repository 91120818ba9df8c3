"""MJCF-vs-analytic cross-check of every shipped plant (``smc-mj check-models``).

For each model: the finite-difference linearisation against the thesis' A, B
(2 % band), and a 2-second open-loop response against the analytic ODE
(integrated with RK4 at a tenth of the control period) within a stated band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.plants import analytic
from smc_mj.plants.cartpole import CartPole
from smc_mj.plants.ecp220 import ECP220
from smc_mj.plants.flexible_joint import FlexibleJoint
from smc_mj.plants.linearize import linearize
from smc_mj.plants.msd import MSD
from smc_mj.plants.perturb import Perturbation, apply_perturbations

CH2_PERTURBED = (
    Perturbation("joint_stiffness", "x", value=3.0),
    Perturbation("joint_damping", "x", value=5.0),
    Perturbation("actuator_gear", "force", scale=0.6),
)


@dataclass(frozen=True)
class CheckRow:
    model: str
    check: str
    error: float
    tolerance: float

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)


def _rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


def _lin_row(name, plant, view, tol=0.02):
    A, B = linearize(plant, plant.view(view))
    v = plant.view(view)
    return CheckRow(name, f"linearisation {v.name} vs A, B", max(_rel(A, v.A), _rel(B, v.B)), tol)


def open_loop(plant, view: str, x0, u, duration: float) -> np.ndarray:
    """The view state at each control sample under the open-loop input ``u(t)`` (ZOH)."""
    v = plant.view(view)
    plant.reset_view(x0, view)
    n = int(round(duration / plant.control_period))
    xs = np.empty((n, len(v.names)))
    for k in range(n):
        xs[k] = v.state(plant.data)
        plant.set_control([u(plant.time)])
        plant.step()
    return xs


def _open_loop_row(name, plant, view, rhs, x0, u, duration, tol):
    x_mj = open_loop(plant, view, x0, u, duration)
    _, xs, _ = analytic.simulate_sampled(
        rhs,
        np.atleast_2d(x0),
        lambda k, t, x: np.array([u(t)]),
        period=plant.control_period,
        duration=duration,
        substeps=10,
    )
    return CheckRow(name, f"open loop {duration:g} s vs ODE", _rel(x_mj, xs[:, 0]), tol)


def abs_open_loop(plant, u_of, seconds: float) -> np.ndarray:
    """Brake the ABS rig open loop with ``u_of(t)``: per control period
    ``[z_1, z_2, T_b, F_n]`` ``(N, 4)``."""
    plant.reset_view([0.0, 0.0])
    write = plant.force_callback()
    out = []
    for k in range(int(round(seconds / plant.control_period))):
        plant.set_control([u_of(k * plant.control_period)])
        plant.step(write)
        out.append((*plant.speeds(plant.data), plant.data.act[plant.act_adr], plant.normal_force))
    return np.array(out)


def abs_comparison(seconds: float = 0.8):
    """The MuJoCo rig against (4.62)-(4.74) (RK4, lever arm of the rigid-body balance) under
    ``u = 0.55 + 0.2 sin 6t``: ``(mujoco (N, 4), analytic [z1, z2, T_b] (N, 3), slip of
    each (N,), (N,))``."""
    from smc_mj.plants.abs_rig import ABSRigPlant

    plant = ABSRigPlant(control_period=1e-3)
    u_of = lambda t: 0.55 + 0.2 * np.sin(6 * t)  # noqa: E731  (slip rises to ~0.3 and back)
    mj = abs_open_loop(plant, u_of, seconds)
    ref = analytic.ABSRig(tangential_arm_offset=plant.r1)
    z2 = plant.options.initial_rpm * np.pi / 30
    x = np.array([[plant.r2 * z2 / plant.r1, z2, 0.0]])
    traj = []
    for k in range(len(mj)):
        t = k * 1e-3
        for j in range(10):
            x = analytic.rk4_step(ref.rhs, t + j * 1e-4, x, np.array([u_of(t)]), 1e-4)
        traj.append(x[0].copy())
    traj = np.array(traj)
    return mj, traj, 1 - plant.r1 * mj[:, 0] / (plant.r2 * mj[:, 1]), ref.slip(traj[:, 0], traj[:, 1])


def run_checks() -> list[CheckRow]:
    """All cross-checks, as rows."""
    rows = []
    msd = MSD(control_period=1e-3)
    rows.append(_lin_row("msd", msd, "ch2"))
    u_msd = lambda t: np.sin(3.0 * t) + 0.5  # noqa: E731
    nominal = analytic.Ch2Example(perturbed=False)
    rows.append(_open_loop_row("msd", msd, "ch2", lambda t, x, u: nominal.rhs(t, x, u), [1.0, 0.0], u_msd, 2.0, 1e-6))
    pert = MSD(control_period=1e-3)
    apply_perturbations(pert.model, CH2_PERTURBED)
    A, B = linearize(pert, pert.view())
    Ap, bp = analytic.Ch2Example().matrices()
    rows.append(CheckRow("msd + dA, db", "linearisation vs A + dA, b + db", max(_rel(A, Ap), _rel(B[:, 0], bp)), 0.02))
    full = analytic.Ch2Example()
    rows.append(
        _open_loop_row("msd + dA, db", pert, "ch2", lambda t, x, u: full.rhs(t, x, u), [1.0, 0.0], u_msd, 2.0, 1e-6)
    )
    cp = CartPole(control_period=1e-3)
    rows.append(_lin_row("cartpole", cp, "pendulum"))
    rows.append(_lin_row("cartpole", cp, "cartpole"))
    rows.append(
        _open_loop_row(
            "cartpole",
            cp,
            "pendulum",
            analytic.InvertedPendulum().rhs,
            [0.2, 0.0],
            lambda t: 0.5 * np.sin(2.0 * t),
            1.0,
            1e-4,
        )
    )
    fj = FlexibleJoint(control_period=1e-3)
    rows.append(_lin_row("flexible_joint", fj, "thesis"))
    rows.append(
        _open_loop_row(
            "flexible_joint",
            fj,
            "physical",
            analytic.FlexibleJoint().rhs,
            np.zeros(4),
            lambda t: 2.0 * np.sin(5.0 * t),
            2.0,
            1e-4,
        )
    )
    ecp = ECP220(control_period=1e-2)
    rows.append(_lin_row("ecp220", ecp, "reflected"))
    rows.append(
        _open_loop_row(
            "ecp220", ecp, "reflected", analytic.ECP220().rhs, [0.0, 1.0], lambda t: 2e-3 * np.sin(2.0 * t), 2.0, 0.01
        )
    )
    from smc_mj.plants.vehicle import VehiclePlant

    car = VehiclePlant(control_period=2e-3)
    A, B = linearize(car, car.view())
    At, Bt, _, _ = analytic.Bicycle().matrices(40.0, 1.0)
    rows.append(CheckRow("vehicle", "linearisation vs (5.76) at 40 m/s", max(_rel(A, At), _rel(B[:, 0], Bt)), 1e-6))
    _, _, slip_mj, slip_ref = abs_comparison()
    rows.append(
        CheckRow("abs_rig", "open-loop slip vs (4.62)-(4.74), 0.8 s", float(np.max(np.abs(slip_mj - slip_ref))), 1e-3)
    )
    return rows
