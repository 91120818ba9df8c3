"""MJCF-vs-analytic cross-check of every shipped plant (``smc-mj check-models``).

For each model: the finite-difference linearisation against the thesis' A, B
(2 % band), and a 2-second open-loop response against the analytic ODE
(integrated with RK4 at a tenth of the control period) within a stated band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.plants import analytic
from smc_mj.plants.linearize import linearize
from smc_mj.plants.models import ECP220, MSD, CartPole, FlexibleJoint
from smc_mj.plants.perturb import Perturbation, apply_perturbations

CH2_PERTURBED = (Perturbation("joint_stiffness", "x", value=3.0),
                 Perturbation("joint_damping", "x", value=5.0),
                 Perturbation("actuator_gear", "force", scale=0.6))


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
    _, xs, _ = analytic.simulate_sampled(rhs, np.atleast_2d(x0),
                                         lambda k, t, x: np.array([u(t)]),
                                         period=plant.control_period, duration=duration,
                                         substeps=10)
    return CheckRow(name, f"open loop {duration:g} s vs ODE", _rel(x_mj, xs[:, 0]), tol)


def run_checks() -> list[CheckRow]:
    """All cross-checks, as rows."""
    rows = []
    msd = MSD(control_period=1e-3)
    rows.append(_lin_row("msd", msd, "ch2"))
    u_msd = lambda t: np.sin(3.0 * t) + 0.5  # noqa: E731
    nominal = analytic.Ch2Example(perturbed=False)
    rows.append(_open_loop_row("msd", msd, "ch2", lambda t, x, u: nominal.rhs(t, x, u),
                               [1.0, 0.0], u_msd, 2.0, 1e-6))
    pert = MSD(control_period=1e-3)
    apply_perturbations(pert.model, CH2_PERTURBED)
    A, B = linearize(pert, pert.view())
    Ap, bp = analytic.Ch2Example().matrices()
    rows.append(CheckRow("msd + dA, db", "linearisation vs A + dA, b + db",
                         max(_rel(A, Ap), _rel(B[:, 0], bp)), 0.02))
    full = analytic.Ch2Example()
    rows.append(_open_loop_row("msd + dA, db", pert, "ch2", lambda t, x, u: full.rhs(t, x, u),
                               [1.0, 0.0], u_msd, 2.0, 1e-6))
    cp = CartPole(control_period=1e-3)
    rows.append(_lin_row("cartpole", cp, "pendulum"))
    rows.append(_lin_row("cartpole", cp, "cartpole"))
    rows.append(_open_loop_row("cartpole", cp, "pendulum", analytic.InvertedPendulum().rhs,
                               [0.2, 0.0], lambda t: 0.5 * np.sin(2.0 * t), 1.0, 1e-4))
    fj = FlexibleJoint(control_period=1e-3)
    rows.append(_lin_row("flexible_joint", fj, "thesis"))
    rows.append(_open_loop_row("flexible_joint", fj, "physical", analytic.FlexibleJoint().rhs,
                               np.zeros(4), lambda t: 2.0 * np.sin(5.0 * t), 2.0, 1e-4))
    ecp = ECP220(control_period=1e-2)
    rows.append(_lin_row("ecp220", ecp, "reflected"))
    rows.append(_open_loop_row("ecp220", ecp, "reflected", analytic.ECP220().rhs, [0.0, 1.0],
                               lambda t: 2e-3 * np.sin(2.0 * t), 2.0, 0.01))
    return rows
