"""The thesis' nominal analytic plants as plain ODE right-hand sides (numpy only).

Controllers are designed on these models and the MuJoCo plants are checked
against them. Every model is a frozen dataclass of parameters (SI units) with
``rhs(t, x, u, ...)`` taking batched ``x`` ``(batch, n)`` and ``u`` ``(batch,)``
and, where the thesis gives one, the linear model ``(A, B, C)``.

Discrepancies found in the printed equations (the physics here follows the
derivation, and each is tested):

* Flexible joint (2.50)-(2.56): ``F_2`` must contain the gearbox ratio ``K_g``
  (torque = ``eta_m eta_g K_t K_g V_m / R_m``), not ``K_m``; the ``A`` of (2.54)
  puts ``F_3`` in its last row, but (2.53) (and the physics) has
  ``K_stiff/J_eq``; (2.56) prints ``B_4 = 10007``, which is the ``A_42`` entry
  again: from the parameters ``B_4 = K_stiff F_2 / J_arm = 1.762e4``. ``B_eq``
  is not printed; 0.004 N m s/rad reproduces ``F_1 = 28`` (and ``A_42 = -10007``,
  ``A_43 = -837``). ``K_m`` is not printed; the Quanser value 0.00767 V s/rad is used.
  Both assumed values are the Quanser SRV02 user manual's (``B_eq`` 0.004 N m s/rad at
  the load, ``K_m`` 0.00767 V s/rad back-EMF), the servo the rotary flexible joint
  module mounts on.
* ABS Table 4.2 against Table 4.1 (:data:`TABLE_4_2_PRINTED`, :meth:`ABSRig.table_4_2`):
  the table prints magnitudes (the signs of its own formulas for ``c_13``, ``c_14``,
  ``c_16``, ``c_21``, ``c_23``, ``c_24``, ``c_25`` dropped), and beyond rounding ``c_14``
  (0.3985 for ``M_10/J_1`` = 0.4250, -6.2 %), ``c_23`` (0.00878 for 0.00836, +5.0 %),
  ``c_21`` (+1.7 %), ``c_13`` (+1.5 %) and ``c_24`` (+0.53 %) disagree with Table 4.1's
  parameters; ``c_22`` (75.8696) is ``M_g r_2 / J_2`` without the ``M_10`` its formula has
  (75.8742; with it 75.8866). The model uses Table 4.1's parameters and (4.62)-(4.64).
* ECP 220 (6.76): ``C_r = C_1 + C_2 gr^-2`` reflects ``C_2`` through the gear
  train, so ``C_2`` acts at the load disk and ``C_1`` at the drive (Table 6.1
  swaps the labels); it evaluates to 4.0087e-3, printed as 4.08e-3.
* Bicycle (5.76): ``C_12`` must read ``(-l_f C_f + l_r C_r)/(m v_x)``
  (``a_y = v_x (beta' + psi')``); the slip-angle signs of (5.61)-(5.63) are
  inconsistent with (5.76), which is the standard model and is used.
* Chapter 3 example (3.81): ``g`` is read as ``[0, 1/(2/3 + cos x_1)]``, the
  denominator of ``f``.

The models are :mod:`smc_mj.plants.analytic_ch2_3` and :mod:`smc_mj.plants.analytic_ch4_6`;
here the sampled loop, the linear views and the analytic plants, and every model's name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.errors import PlantDiverged
from smc_mj.plants.analytic_ch2_3 import Ch2Example, Ch3Example, FlexibleJoint, InvertedPendulum, PerturbedPendulum  # noqa: F401
from smc_mj.plants.analytic_ch4_6 import _INTECO, ECP220, TABLE_4_2_PRINTED, ABSRig, Bicycle  # noqa: F401


def rk4_step(rhs, t: float, x, u, dt: float, *args):
    """One classical Runge-Kutta step of ``x' = rhs(t, x, u, *args)`` with ``u`` held."""
    k1 = rhs(t, x, u, *args)
    k2 = rhs(t + dt / 2, x + dt / 2 * k1, u, *args)
    k3 = rhs(t + dt / 2, x + dt / 2 * k2, u, *args)
    k4 = rhs(t + dt, x + dt * k3, u, *args)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def simulate_sampled(rhs, x0, controller, *, period: float, duration: float, substeps: int = 1, t0: float = 0.0):
    """Reference sampled-data simulation of an analytic plant.

    ``controller(k, t, x) -> u`` is called once per period and its output held
    (ZOH) over ``substeps`` RK4 steps. Returns ``(t (N,), x (N, batch, n), u (N, batch))``
    with the state at each sample and the control applied from it.
    """
    x = np.atleast_2d(np.asarray(x0, dtype=float)).copy()
    n_steps = int(round(duration / period))
    ts = t0 + period * np.arange(n_steps)
    xs = np.empty((n_steps,) + x.shape)
    us = np.empty((n_steps, x.shape[0]))
    h = period / substeps
    for k, t in enumerate(ts):
        xs[k] = x
        u = np.broadcast_to(controller(k, t, x), (x.shape[0],))
        us[k] = u
        for j in range(substeps):
            x = rk4_step(rhs, t + j * h, x, u, h)
    return ts, xs, us


# --------------------------------------------------------------------------- sampled plant


@dataclass(frozen=True)
class LinearView:
    """Names, units and the nominal linear ``(A, B)`` of an analytic plant's state."""

    name: str
    names: tuple
    A: np.ndarray
    B: np.ndarray
    units: tuple = ()
    input_units: tuple = ()


class AnalyticPlant:
    """An analytic model stepped at a control period with ZOH input (RK4 substeps).

    Args:
      model: an object with ``rhs(t, x, u)`` on batched ``x`` ``(1, n)`` and ``u`` ``(1,)``.
      names: state names; units: their units; input_unit: the input's.
      A, B: the nominal linear model in these coordinates (``B`` ``(n, 1)``).
      control_period: [s]; substeps: RK4 steps per period.
    """

    def __init__(self, model, *, names, units, input_unit: str, A, B, control_period: float, substeps: int = 10):
        self.model = model
        self._view = LinearView(
            "analytic",
            tuple(names),
            np.asarray(A, dtype=float),
            np.asarray(B, dtype=float).reshape(len(names), -1),
            units=tuple(units),
            input_units=(input_unit,),
        )
        self.control_period, self.substeps = float(control_period), int(substeps)
        self.time, self.x = 0.0, np.zeros(len(names))

    def view(self, name=None) -> LinearView:
        return self._view

    def reset(self, x0) -> None:
        self.time, self.x = 0.0, np.array(x0, dtype=float)

    def rate(self, u) -> np.ndarray:
        return self.model.rhs(self.time, self.x[None], np.atleast_1d(u))[0]

    def step(self, u) -> None:
        h = self.control_period / self.substeps
        x = self.x[None]
        u = np.atleast_1d(u)
        with np.errstate(over="ignore", invalid="ignore"):  # a blow-up is PlantDiverged below
            for j in range(self.substeps):
                x = rk4_step(self.model.rhs, self.time + j * h, x, u, h)
        self.x = x[0]
        self.time += self.control_period
        if not np.all(np.isfinite(self.x)):
            raise PlantDiverged(f"analytic plant diverged at t = {self.time:.6g} s", time=self.time, joint=None)


def pendulum_plant(
    *,
    control_period: float,
    pole_mass_scale: float = 1.0,
    disturbance_amplitude: float = 0.0,
    disturbance_frequency: float = 1.0,
    substeps: int = 5,
) -> AnalyticPlant:
    """Section 3.8's pendulum (3.85) as a sampled plant (:class:`PerturbedPendulum`), the
    analytic twin of ``cartpole.xml``'s ``"pendulum"`` view; its nominal linear model is
    (3.85) linearised upright with the nominal masses."""
    A, b = InvertedPendulum().linear()
    return AnalyticPlant(
        PerturbedPendulum(pole_mass_scale, disturbance_amplitude, disturbance_frequency),
        names=("angle", "rate"),
        units=("rad", "rad/s"),
        input_unit="N",
        A=A,
        B=b,
        control_period=control_period,
        substeps=substeps,
    )


def ch3_example_plant(
    *, control_period: float, g_uncertainty: float = 0.1, disturbance_rate: float = 1.0, perturbed: bool = True
) -> AnalyticPlant:
    """The chapter 3 example (3.79)-(3.84) as a sampled plant; its nominal linear model
    is the linearisation of ``f, g`` at the origin."""
    A = np.array([[0.0, 1.0], [0.0, 0.6]])
    B = np.array([0.0, 0.6])
    return AnalyticPlant(
        Ch3Example(g_uncertainty=g_uncertainty, disturbance_rate=disturbance_rate, perturbed=perturbed),
        names=("x1", "x2"),
        units=("1", "1/s"),
        input_unit="1",
        A=A,
        B=B,
        control_period=control_period,
        substeps=2,
    )
