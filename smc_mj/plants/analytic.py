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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb, cos, pi, radians, sin  # noqa: F401  (cos/sin used in docs)

import numpy as np

from smc_mj.errors import PlantDiverged
from smc_mj.plants.friction import Inteco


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


# --------------------------------------------------------------------------- chapter 2


@dataclass(frozen=True)
class Ch2Example:
    """The uncertain plant (2.49): ``x' = (A + dA) x + (b + db) u + b v(t)``.

    ``perturbed=False`` gives the nominal ``A, b``. The disturbance ``v`` is matched.
    """

    A: np.ndarray = field(default_factory=lambda: np.array([[0.0, 1.0], [-2.0, -3.0]]))
    b: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))
    dA: np.ndarray = field(default_factory=lambda: np.array([[0.0, 0.0], [-1.0, -2.0]]))
    db: np.ndarray = field(default_factory=lambda: np.array([0.0, -0.4]))
    perturbed: bool = True

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A + dA, b + db)`` (or the nominal pair)."""
        if self.perturbed:
            return self.A + self.dA, self.b + self.db
        return self.A, self.b

    def rhs(self, t, x, u, v=0.0):
        Ap, bp = self.matrices()
        return x @ Ap.T + np.multiply.outer(u, bp) + np.multiply.outer(np.broadcast_to(v, np.shape(u)), self.b)

    def lumped_uncertainty(self, x, u, v=0.0):
        """``e = D x + E u + v`` with ``dA = b D``, ``db = b E`` (2.2)-(2.4)."""
        D, E = self.dA[1], self.db[1]
        return (x @ D + E * u + v) if self.perturbed else np.broadcast_to(v, np.shape(u))


@dataclass(frozen=True)
class FlexibleJoint:
    """Quanser rotary flexible joint (section 2.8).

    Physical coordinates ``q = [theta, alpha]`` (hub angle, arm deflection
    relative to the hub), state ``[theta, alpha, theta', alpha']``, input the
    motor voltage ``V_m``.
    """

    K_stiff: float = 1.248  # N m / rad
    eta_m: float = 0.69
    eta_g: float = 0.9
    K_t: float = 0.00767  # N m / A
    K_m: float = 0.00767  # V s / rad (not printed; Quanser value)
    K_g: float = 70.0
    R_m: float = 2.6  # ohm
    J_eq: float = 0.00258  # kg m^2
    J_arm: float = 0.00352  # kg m^2
    B_eq: float = 0.004  # N m s / rad (not printed; reproduces F_1 = 28)

    @property
    def motor_gain(self) -> float:
        """Torque per volt at stall, ``eta_m eta_g K_t K_g / R_m`` [N m / V]."""
        return self.eta_m * self.eta_g * self.K_t * self.K_g / self.R_m

    @property
    def F1(self) -> float:
        return (self.eta_m * self.eta_g * self.K_t * self.K_m * self.K_g**2 + self.B_eq * self.R_m) / (
            self.J_eq * self.R_m
        )

    @property
    def F2(self) -> float:
        return self.motor_gain / self.J_eq

    def physical_ss(self):
        """``(A, B)`` in ``[theta, alpha, theta', alpha']``."""
        k, Je, Ja, F1, F2 = self.K_stiff, self.J_eq, self.J_arm, self.F1, self.F2
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        A[2] = [0.0, k / Je, -F1, 0.0]  # theta'' = k alpha / J_eq - F1 theta' + F2 V
        A[3] = [0.0, -k / Je - k / Ja, F1, 0.0]  # alpha'' = -k alpha/J_arm - theta''
        B = np.array([0.0, 0.0, F2, -F2])
        return A, B

    def thesis_ss(self):
        """``(A, B)`` of (2.53) in ``x = [y, y', theta, theta']``, ``y = theta + alpha``."""
        k, Je, Ja, F1, F2 = self.K_stiff, self.J_eq, self.J_arm, self.F1, self.F2
        A = np.array([[0, 1, 0, 0], [-k / Ja, 0, k / Ja, 0], [0, 0, 0, 1], [k / Je, 0, -k / Je, -F1]], dtype=float)
        return A, np.array([0.0, 0.0, 0.0, F2])

    def phase_ss(self):
        """``(A, B)`` of the phase-variable form (2.55), ``z = [y, y', y'', y''']``."""
        k, Je, Ja, F1, F2 = self.K_stiff, self.J_eq, self.J_arm, self.F1, self.F2
        A = np.eye(4, 4, 1)
        A[3] = [0.0, -k * F1 / Ja, -k * (Je + Ja) / (Je * Ja), -F1]
        return A, np.array([0.0, 0.0, 0.0, k * F2 / Ja])

    def rhs(self, t, x, u, tau_arm=0.0):
        """Physical state derivative; ``tau_arm`` is an extra torque on the arm [N m]."""
        A, B = self.physical_ss()
        dx = x @ A.T + np.multiply.outer(u, B)
        if np.any(tau_arm):
            dx[..., 3] += tau_arm / self.J_arm
        return dx


# --------------------------------------------------------------------------- chapter 3


@dataclass(frozen=True)
class Ch3Example:
    """The nonlinear example (3.79)-(3.84) (Chang and Lee, 1994).

    ``g_uncertainty`` is the amplitude of ``dg_2 = a sin x_2`` (0.1 in case 1,
    0.6 in case 2); ``disturbance_rate`` is the frequency of (3.84) (1 or 10 rad/s).
    """

    g_uncertainty: float = 0.1
    disturbance_rate: float = 1.0
    perturbed: bool = True

    @staticmethod
    def f(x):
        x1, x2 = x[..., 0], x[..., 1]
        den = 2.0 / 3.0 + np.cos(x1)
        return np.stack([x2, (2 * x2 * np.sin(x1) * x1 + np.cos(x1) * x2) / den], axis=-1)

    @staticmethod
    def g(x):
        x1 = x[..., 0]
        return np.stack([np.zeros_like(x1), 1.0 / (2.0 / 3.0 + np.cos(x1))], axis=-1)

    def rhs(self, t, x, u):
        dx = self.f(x) + self.g(x) * np.asarray(u)[..., None]
        if self.perturbed:
            x1, x2 = x[..., 0], x[..., 1]
            w = self.disturbance_rate
            dx[..., 1] += (
                0.2 * np.sin(x2) * x1
                + 0.1 * np.cos(x2) * x2
                + self.g_uncertainty * np.sin(x2) * u
                + x1**2 * np.sin(w * t)
                + x2 * np.cos(w * t)
                + 1.0
            )
        return dx


@dataclass(frozen=True)
class InvertedPendulum:
    """The pole dynamics (3.85): ``x = [angle, rate]`` [rad, rad/s], ``u`` cart force [N]."""

    m_c: float = 1.0
    m: float = 0.1
    l: float = 0.5  # noqa: E741 - the half length [m], named as in (3.85)
    g_acc: float = 9.81

    def _den(self, x1):
        return self.l * (4.0 / 3.0 - self.m * np.cos(x1) ** 2 / (self.m_c + self.m))

    def f(self, x):
        x1, x2 = x[..., 0], x[..., 1]
        num = self.g_acc * np.sin(x1) - self.m * self.l * x2**2 * np.cos(x1) * np.sin(x1) / (self.m_c + self.m)
        return np.stack([x2, num / self._den(x1)], axis=-1)

    def g(self, x):
        x1 = x[..., 0]
        return np.stack([np.zeros_like(x1), np.cos(x1) / (self.m_c + self.m) / self._den(x1)], axis=-1)

    def rhs(self, t, x, u, d=0.0):
        dx = self.f(x) + self.g(x) * np.asarray(u)[..., None]
        dx[..., 1] += d
        return dx

    def linear(self):
        """``(A, b)`` of (3.85) linearised upright."""
        den = self.l * (4.0 / 3.0 - self.m / (self.m_c + self.m))
        A = np.array([[0.0, 1.0], [self.g_acc / den, 0.0]])
        return A, np.array([0.0, 1.0 / (self.m_c + self.m) / den])


@dataclass(frozen=True)
class PerturbedPendulum:
    """The plant of section 3.8 as the thesis simulates it: (3.85) with the pole mass
    scaled (``pole_mass_scale``, +50 % there) and ``d(t) = disturbance_amplitude
    sin(2 pi disturbance_frequency t)`` [rad/s^2] added to the angle's acceleration
    (20 sin 2 pi t in case 2)."""

    pole_mass_scale: float = 1.0
    disturbance_amplitude: float = 0.0
    disturbance_frequency: float = 1.0

    def rhs(self, t, x, u):
        nom = InvertedPendulum()
        true = InvertedPendulum(m_c=nom.m_c, m=nom.m * self.pole_mass_scale, l=nom.l, g_acc=nom.g_acc)
        d = self.disturbance_amplitude * np.sin(2.0 * np.pi * self.disturbance_frequency * t)
        return true.rhs(t, x, u, d)


# --------------------------------------------------------------------------- chapter 4

_INTECO = Inteco()


#: Table 4.2 as printed (magnitudes; see the module docstring)
TABLE_4_2_PRINTED = {
    "c11": 0.0015,
    "c12": 2.5933e2,
    "c13": 0.0159,
    "c14": 0.3985,
    "c15": 13.2171,
    "c16": 132.8356,
    "c21": 0.000464,
    "c22": 75.8696,
    "c23": 0.00878,
    "c24": 3.6323,
    "c25": 3.8667,
}


@dataclass(frozen=True)
class ABSRig:
    """Inteco two-wheel ABS rig (4.62)-(4.76), Table 4.1.

    State ``[z_1, z_2, T_b]``: upper (car) wheel and lower (road) wheel speeds
    [rad/s] and the brake torque [N m]; input the brake command ``u``.
    """

    r1: float = 9.95e-2
    r2: float = 9.90e-2
    J1: float = 7.53e-3
    J2: float = 2.56e-2
    q1: float = 1.18e-4
    q2: float = 2.14e-4
    M10: float = 3.2e-3
    M20: float = 9.25e-2
    Mg: float = 19.62
    L: float = 0.370
    phi_deg: float = 65.61
    c31: float = 20.37
    b1: float = 15.264
    b2: float = -6.21
    u0: float = 0.415

    def table_4_2(self) -> dict[str, float]:
        """The constants of (4.66)-(4.67) by Table 4.2's formulas from Table 4.1's
        parameters (``s_1 = s_2 = 1``: both wheels rolling forward)."""
        r1, r2, J1, J2 = self.r1, self.r2, self.J1, self.J2
        return {
            "c11": r1 * self.q1 / J1,
            "c12": (self.M10 + self.Mg) * r1 / J1,
            "c13": -self.q1 / J1,
            "c14": -self.M10 / J1,
            "c15": r1 / J1,
            "c16": -1.0 / J1,
            "c21": -r2 * self.q1 / J2,
            "c22": (self.M10 + self.Mg) * r2 / J2,
            "c23": -self.q2 / J2,
            "c24": -self.M20 / J2,
            "c25": -r2 / J2,
        }

    def slip(self, z1, z2):
        """Wheel slip (4.69)."""
        return (self.r2 * z2 - self.r1 * z1) / (self.r2 * z2)

    def brake_target(self, u):
        """``b(u)`` of (4.74): dead zone below ``u_0``."""
        u = np.asarray(u, dtype=float)
        return np.where(u >= self.u0, self.b1 * u + self.b2, 0.0)

    #: Height of the tangential force's line above the lever's moment reference,
    #: subtracted from ``L cos(phi)``. 0 is the thesis' (4.64); ``r1`` is the rigid-body
    #: balance of the lever alone, which carries the contact force through the car
    #: wheel's axle (arm ``L cos(phi) - r1``) and the bearing torques ``T_b``, ``M_10``,
    #: ``q_1 z_1``. (4.64) adds the brake reaction *and* takes the tangential force's
    #: moment at the contact point, counting ``mu F_n r_1`` twice whenever the car wheel
    #: accelerates; MuJoCo's lever obeys the rigid-body form to 1e-3 N m.
    tangential_arm_offset: float = 0.0

    def normal_force(self, z1, z2, Tb, mu):
        """``F_n`` of (4.64) given the friction coefficient ``mu``."""
        phi = radians(self.phi_deg)
        S = np.sign(self.r2 * z2 - self.r1 * z1)
        s1 = np.sign(z1)
        return (self.Mg + s1 * Tb + s1 * self.M10 + self.q1 * z1) / (
            self.L * np.sin(phi) - S * mu * (self.L * np.cos(phi) - self.tangential_arm_offset)
        )

    def rhs(self, t, x, u, friction=_INTECO):
        z1, z2, Tb = x[..., 0], x[..., 1], x[..., 2]
        mu = friction(self.slip(z1, z2))
        S = np.sign(self.r2 * z2 - self.r1 * z1)
        s1, s2 = np.sign(z1), np.sign(z2)
        Fn = self.normal_force(z1, z2, Tb, mu)
        dz1 = (Fn * self.r1 * S * mu - self.q1 * z1 - s1 * self.M10 - s1 * Tb) / self.J1
        dz2 = (-Fn * self.r2 * S * mu - self.q2 * z2 - s2 * self.M20) / self.J2
        dTb = self.c31 * (self.brake_target(u) - Tb)
        return np.stack([dz1, dz2, dTb], axis=-1)

    def slip_rate(self, x, u, friction=_INTECO):
        """``lambda'`` (4.70) by the chain rule on (4.69) and the wheel dynamics."""
        z1, z2 = x[..., 0], x[..., 1]
        dz = self.rhs(0.0, x, u, friction)
        # lambda = 1 - r1 z1 / (r2 z2)
        return -self.r1 / self.r2 * (dz[..., 0] / z2 - z1 * dz[..., 1] / z2**2)

    def control_model(self):
        """``(A, B, C)`` of (4.81), ``x = [lambda, T_b]``, ``b = c31 b1``."""
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        return A, np.array([0.0, self.c31 * self.b1]), np.array([[1.0, 0.0]])


# --------------------------------------------------------------------------- chapter 5


@dataclass(frozen=True)
class Bicycle:
    """Single-track vehicle (5.59)-(5.78), Table 5.1. State ``[beta, psi']``, input ``delta``."""

    m: float = 1430.0
    J: float = 2430.0
    l_f: float = 1.1
    l_r: float = 1.4
    C_f: float = 40000.0
    C_r: float = 42503.0
    a_f: float = 0.75
    a_r: float = 0.75

    def matrices(self, v_x: float, mu: float = 1.0):
        """``(A, B, C, D)`` of (5.76) at speed ``v_x`` [m/s] and adhesion ``mu``."""
        m, J, lf, lr = self.m, self.J, self.l_f, self.l_r
        Cf, Cr = mu * self.C_f, mu * self.C_r
        A = np.array(
            [
                [(-Cf - Cr) / (m * v_x), (-lf * Cf + lr * Cr) / (m * v_x**2) - 1.0],
                [(-lf * Cf + lr * Cr) / J, (-(lf**2) * Cf - lr**2 * Cr) / (J * v_x)],
            ]
        )
        B = np.array([Cf / (m * v_x), lf * Cf / J])
        C = np.array([[(-Cf - Cr) / m, (-lf * Cf + lr * Cr) / (m * v_x)], [0.0, 1.0]])
        D = np.array([Cf / m, 0.0])
        return A, B, C, D

    def understeer(self, mu: float = 1.0) -> float:
        """``K_u`` of (5.78) [s^2/m] with the cornering stiffnesses at adhesion ``mu``."""
        wheelbase = self.l_f + self.l_r
        Cf, Cr = mu * self.C_f, mu * self.C_r
        return self.m * (self.l_r * Cr - self.l_f * Cf) / (wheelbase * Cf * Cr)

    def reference_yaw_rate(self, delta, v_x: float, *, mu: float = 1.0):
        """``psi'_d = v_x delta / (l + K_u v_x^2)`` (5.77), with ``beta_d = 0`` and ``K_u``
        at adhesion ``mu``."""
        return v_x * np.asarray(delta) / (self.l_f + self.l_r + self.understeer(mu) * v_x**2)

    def rhs(self, t, x, u, v_x: float = 40.0, mu: float = 1.0, F_w=0.0, l_w: float = 0.0):
        """Linear-tyre single-track dynamics with a lateral wind force ``F_w`` at ``l_w``."""
        A, B, *_ = self.matrices(v_x, mu)
        dx = x @ A.T + np.multiply.outer(u, B)
        dx[..., 0] -= F_w / (self.m * v_x)
        dx[..., 1] += l_w * F_w / self.J
        return dx


# --------------------------------------------------------------------------- chapter 6


@dataclass(frozen=True)
class ECP220:
    """ECP 220 industrial plant emulator (6.72)-(6.83), Table 6.1."""

    C1: float = 0.004  # N m s/rad, at the drive (see module notes)
    C2: float = 0.005  # N m s/rad, at the load
    n_pd: int = 72
    n_pl: int = 18
    J_dd: float = 4e-4
    m_wd: float = 0.0
    r_wd: float = 0.0
    J_wd0: float = 0.0
    J_pd: float = 5.5e-4
    J_pl: float = 0.03e-4
    J_pbl: float = 0.31e-4
    J_dl: float = 65e-4
    m_wl: float = 2.0
    r_wl: float = 0.1
    r_wl0: float = 0.025
    k_hw: float = 5.81

    @property
    def gr(self) -> float:
        return 6.0 * self.n_pd / self.n_pl

    @property
    def gr_prime(self) -> float:
        return self.n_pd / 12.0

    @property
    def J_d(self) -> float:
        return self.J_dd + self.m_wd * self.r_wd**2 + self.J_wd0

    @property
    def J_p(self) -> float:
        return self.J_pd + self.J_pl + self.J_pbl

    @property
    def J_wl0(self) -> float:
        return 0.5 * self.m_wl * self.r_wl0**2

    @property
    def J_l(self) -> float:
        return self.J_dl + self.m_wl * self.r_wl**2 + self.J_wl0

    @property
    def J_r(self) -> float:
        return self.J_d + self.J_p / self.gr_prime**2 + self.J_l / self.gr**2

    @property
    def C_r(self) -> float:
        return self.C1 + self.C2 / self.gr**2

    def matrices(self):
        """``(A, B, C)`` of (6.74)-(6.75)."""
        A = np.array([[0.0, 1.0], [0.0, -self.C_r / self.J_r]])
        return A, np.array([0.0, self.k_hw / self.J_r]), np.array([[1.0, 0.0]])

    def rhs(self, t, x, u):
        A, B, _ = self.matrices()
        return x @ A.T + np.multiply.outer(u, B)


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
