"""The thesis' analytic models of chapters 2 and 3: the mass-spring-damper example (2.49), the
Quanser flexible joint, the chapter 3 example (3.81), the inverted pendulum (3.85) and its
perturbed variant."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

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
