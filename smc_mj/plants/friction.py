"""Tyre-road adhesion curves ``mu(lambda)`` of the ABS chapter (4.86)-(4.88).

Each model is a frozen dataclass with the thesis' coefficients as defaults and a
``scale`` (the thesis' +-25 % coefficient change of case 4): ``scale``
multiplies the coefficients that set the curve's height (Inteco ``w_1..w_4``,
magic formula ``D``, Burckhardt ``c_1`` and ``c_3``), so the whole curve scales
while its shape (peak slip) is kept. Calling a model on slip ``lambda`` (any
shape, dimensionless) returns ``mu`` of the same shape. The curves are odd in
``lambda`` (a negative slip - the road wheel slower than the car wheel - gives
a negative coefficient), so a traction phase does not break them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.kernels import kernel


@dataclass(frozen=True)
class Inteco:
    """(4.68)/(4.86): ``w4 l^p / (a + l^p) + w3 l^3 + w2 l^2 + w1 l``."""

    a: float = 2.5e-4
    p: float = 2.099
    w1: float = -0.042
    w2: float = 0.29e-9
    w3: float = 0.035
    w4: float = 0.406
    scale: float = 1.0

    def __call__(self, lam):
        return self.scale * _odd(
            lambda x: self.w4 * x**self.p / (self.a + x**self.p) + self.w3 * x**3 + self.w2 * x**2 + self.w1 * x, lam
        )


@dataclass(frozen=True)
class MagicFormula:
    """Pacejka (4.87): ``D sin(C atan(B l - E (B l - atan(B l))))``.

    The thesis prints ``atan(B l - E atan(B l))``; Pacejka's formula (and the
    coefficients, whose peak is then at l ~ 0.15) is the one used.
    """

    D: float = 0.5
    C: float = 1.65
    B: float = 10.38
    E: float = 0.65663
    scale: float = 1.0

    def __call__(self, lam):
        bl = self.B * np.asarray(lam, dtype=float)
        return self.scale * self.D * np.sin(self.C * np.arctan(bl - self.E * (bl - np.arctan(bl))))


@dataclass(frozen=True)
class Burckhardt:
    """(4.88): ``c1 (1 - exp(-c2 l)) - c3 l``."""

    c1: float = 0.4004
    c2: float = 33.708
    c3: float = 0.1204
    scale: float = 1.0

    def __call__(self, lam):
        return self.scale * _odd(lambda x: self.c1 * (1.0 - np.exp(-self.c2 * x)) - self.c3 * x, lam)


def _odd(curve, lam):
    """``sign(lam) curve(|lam|)``: the curve for either sign of the slip."""
    lam = np.asarray(lam, dtype=float)
    return np.sign(lam) * curve(np.abs(lam))


FRICTION_MODELS = {"inteco": Inteco, "magic_formula": MagicFormula, "burckhardt": Burckhardt}


def kernel_layout(curve) -> tuple[int, list[float]] | None:
    """``(kind, [6 coefficients])`` of a shipped curve for the compiled ABS law
    (:func:`friction_law`: 0 Inteco ``a, p, w1, w2, w3, w4``; 1 magic formula
    ``D, C, B, E``; 2 Burckhardt ``c1, c2, c3``; zeros after), ``None`` for any other."""
    if type(curve) is Inteco:
        return 0, [curve.a, curve.p, curve.w1, curve.w2, curve.w3, curve.w4]
    if type(curve) is MagicFormula:
        return 1, [curve.D, curve.C, curve.B, curve.E, 0.0, 0.0]
    if type(curve) is Burckhardt:
        return 2, [curve.c1, curve.c2, curve.c3, 0.0, 0.0, 0.0]
    return None


def make_friction(name: str, *, scale: float = 1.0):
    """A friction model by name (``inteco``, ``magic_formula``, ``burckhardt``)."""
    if name not in FRICTION_MODELS:
        raise ConfigError(f"friction: unknown model {name!r}; valid: {', '.join(FRICTION_MODELS)}")
    if not scale > 0:
        raise ConfigError(f"friction.scale: {scale!r} must be > 0")
    return FRICTION_MODELS[name](scale=scale)


@kernel
def friction_law(lam, kind, scale, c):
    """``mu(lambda)`` of the shipped curves (the classes above), the same operations in the
    same order, for the compiled ABS law: ``kind`` and the coefficients ``c (6,)`` of
    :func:`kernel_layout`, ``scale`` the curve's."""
    if kind == 1:  # magic formula: scale D sin(C atan(B l - E (B l - atan(B l))))
        bl = c[2] * lam
        return scale * c[0] * np.sin(c[1] * np.arctan(bl - c[3] * (bl - np.arctan(bl))))
    x = abs(lam)
    if kind == 0:  # Inteco: w4 x^p / (a + x^p) + w3 x^3 + w2 x^2 + w1 x; c = a, p, w1, w2, w3, w4
        curve = c[5] * x ** c[1] / (c[0] + x ** c[1]) + c[4] * x**3.0 + c[3] * x**2 + c[2] * x
    else:  # Burckhardt: c1 (1 - exp(-c2 x)) - c3 x
        curve = c[0] * (1.0 - np.exp(-c[1] * x)) - c[2] * x
    return scale * (np.sign(lam) * curve)
