"""The thesis' analytic models of chapters 4 to 6: the Inteco ABS rig (4.62)-(4.64), the bicycle
model (5.76) and the ECP 220 (6.76)."""

from __future__ import annotations

from dataclasses import dataclass
from math import radians

import numpy as np

from smc_mj.plants.friction import Inteco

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
