"""Chapter 3's model following (3.9)-(3.21): the surface ``b^T (x - x_m)`` along ``b`` with the
k-th order UDE on the measured state ((3.29), (3.41)), or the observer-controller
(3.52)-(3.55) on an observer's ``x_hat`` (only ``observer.C`` measured). ``nominal`` picks the
analytic ``f, g`` the law inverts (``"linear"``: the view's ``A, B``). Bounded by (2.47)-(2.48)
carried over (``s b -> b^T g(x)``) with the first-order UDE, by (3.58), (3.70), (3.78) with
the observer."""

from __future__ import annotations

from typing import Literal

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.families._base import Design, Family, register
from smc_mj.families._spec import FamilySpec, ModelSpec, ObserverSpec, PositiveFloat, UDESpec


class ModelFollowingSpec(FamilySpec):
    """Model following (3.9)-(3.21): ``b`` the surface direction; ``nominal`` picks the
    analytic ``f, g`` (``"linear"``: the view's ``A, B``). With an ``observer`` it is the
    observer-controller (3.52)-(3.55) and only ``observer.C`` is measured."""

    b: list[float]
    model: ModelSpec
    k: PositiveFloat
    nominal: Literal["linear", "pendulum", "ch3"] = "linear"
    ude: UDESpec | None = None
    observer: ObserverSpec | None = None


def model_matching(c, checks, *, delta: bool) -> list:
    """Assumptions 3.1 (6.1) and 3.3 (6.3): the uncertainty matched, and the model reachable
    through the input (``A - A_m = B L``, ``b_m = B M``), on the nonlinear nominal at sample
    states around ``x0`` when the law inverts one."""
    from smc_mj.control import assumptions as asm

    A_m, b_m = checks.model[0], checks.model[1]
    out = asm.matching(checks.labels, assumption="6.1" if delta else "3.1")
    if checks.nominal is not None:
        f, g = checks.nominal
        x0 = np.asarray(checks.x0, dtype=float)
        r = np.random.default_rng(0).uniform(-1.0, 1.0, (16, x0.size))
        pts = np.vstack([x0, x0 + r * (np.abs(x0) + 1.0)])
        return out + asm.model_matching_nonlinear(f, g, A_m, np.asarray(b_m).reshape(-1), pts)
    A, Bm = checks.control_model
    return out + asm.model_matching(Bm, A - A_m, np.asarray(b_m).reshape(-1, 1), assumption="6.3" if delta else "3.3")


def observer_law_bound(built, rec, *, k: float, source_delta: str = "(6.66), (6.55)"):
    """(3.70)/(6.55): ``sigma^' = -k sigma^ + B^T J C x~`` (the law's surface is ``B^T x^``,
    (3.52)); with a continuous reference model also (3.78)'s tracking error. The
    observer-controller's composite bound, shared with the delta-domain design."""
    from smc_mj.control.design import error_system_gains, lyapunov_bound, model_following_bound, observer_sigma_bound
    from smc_mj.families._judging import LawBound, composite_bound

    def law(es):
        obs = es.obs
        b = Bo = obs.B[:, 0]
        lam1 = lambda m: lyapunov_bound(es.M, es.E, m)  # noqa: E731
        model = None
        if not es.delta:
            A_m = built.model[0]
            L_match = np.linalg.pinv(obs.B) @ (obs.A - A_m)  # Assumption 3.3: A - A_m = B L
            beta = float(b @ Bo)
            model = (A_m, Bo, L_match, k / beta)
        gains = error_system_gains(
            es.M,
            es.E,
            es.n,
            drive=b @ es.J @ es.G,
            k=k,
            model=model,
            period=es.T if es.delta else None,
            K=es.K,
            drive_y=b @ es.J,
        )
        if model is None:
            return LawBound(
                gains, source_delta, lambda m: (lam1(m), observer_sigma_bound(b, es.J, obs.C, k, lam1(m)), None)
            )

        def theorem(m):
            l3 = observer_sigma_bound(b, es.J, obs.C, k, lam1(m))
            return lam1(m), l3, model_following_bound(A_m, Bo, L_match, k=k, beta=beta, lambda1=lam1(m), lambda3=l3)

        return LawBound(gains, "(3.58), (3.70), (3.78)", theorem)

    return composite_bound(built, rec, k=k, law=law)


@register
class ModelFollowing(Family):
    name = "model_following"
    Spec = ModelFollowingSpec

    def build(self, c: ModelFollowingSpec, ctx) -> Design:
        from smc_mj.control.controllers import laws
        from smc_mj.families._common import build_observer

        A_m, b_m = c.model.matrices()
        model = (A_m, b_m, c.model.x0, "continuous")
        if c.observer is not None and c.ude is not None:
            raise ConfigError(
                f"{ctx.where}: controller: give ude (state feedback) or observer (estimated states), not both"
            )
        if c.observer is not None:
            obs, design = build_observer(c.observer, ctx.A, ctx.B, ctx)
            ctl = laws.observer_model_following(obs, A_m, b_m, k=c.k, period=ctx.period, batch=ctx.batch)
            # the law is designed on the observer's model
            return Design(
                controller=ctl,
                reference="model_input",
                model=model,
                design=design,
                control_model=(obs.A, obs.B),
                observer_start=c.observer,
            )
        if c.ude is None:
            raise ConfigError(f"{ctx.where}: controller.ude: model following needs a UDE or an observer")
        nominal = truth = None
        if c.nominal == "linear":
            nom_kw = {"A": ctx.A, "B": ctx.B}
        else:
            from smc_mj.plants import analytic

            nom = analytic.InvertedPendulum() if c.nominal == "pendulum" else analytic.Ch3Example()
            f, g = nom.f, nom.g
            nominal = (f, g)
            nom_kw = {"f": f, "g": g}
            truth = _NominalTruth(f, g, np.asarray(c.b, dtype=float))
        ude = c.ude.params()
        ctl = laws.model_following_ude(c.b, A_m, b_m, **nom_kw, k=c.k, ude=ude, period=ctx.period, batch=ctx.batch)
        return Design(controller=ctl, reference="model_input", model=model, nominal=nominal, truth=truth)

    def label(self, c: ModelFollowingSpec) -> str:
        return following_label("model-following SMC", c)

    def tunable_fields(self, c: ModelFollowingSpec) -> list[str]:
        return ["controller.k"] + (["controller.ude.tau"] if c.ude is not None else [])

    def assumptions(self, c: ModelFollowingSpec, checks) -> list:
        return model_matching(c, checks, delta=False)

    def _feedback_first_order(self, c) -> bool:
        return c.observer is None and c.ude is not None and c.ude.order == 1

    def ude_gain(self, built, rec=None) -> float:
        """``b^T g(x)`` the state-feedback law's UDE error equation sees: ``b^T B`` on a
        linear nominal, at its largest over ``rec``'s states (at ``x0`` before a run) on a
        nonlinear one."""
        b = np.asarray(built.spec.controller.b, dtype=float)
        if built.nominal is None:
            return abs(float(b @ built.view.B[:, 0]))
        X = np.atleast_2d(np.asarray(built.spec.x0 if rec is None else rec.x, dtype=float))
        return float(np.max(np.abs(np.asarray(built.nominal[1](X)) @ b)))

    def theorem_bound(self, built, rec):
        from smc_mj.families._judging import ude_bound

        c = built.spec.controller
        if self._feedback_first_order(c):
            # (3.9)-(3.29): s b -> b^T g(x), at its largest over the run's states (the thesis
            # states no ch. 3 bound for this law)
            sb = abs(self.ude_gain(built, rec))
            src = "(2.47)-(2.48) with s b -> b^T g(x)"
            return ude_bound(built, rec, sb=sb, k=c.k, tau=c.ude.tau, source=src, needs=("2.1", "3.1"))
        if c.observer is not None:
            return observer_law_bound(built, rec, k=c.k)
        return None

    def theory_limit(self, built, field, direction, *, mu=None, rec=None):
        from smc_mj.families._judging import ude_tau_limit

        c = built.spec.controller
        if not self._feedback_first_order(c):
            return None
        return ude_tau_limit(built, field, direction, sb=self.ude_gain(built, rec))


def following_label(prefix: str, c) -> str:
    """A model-following row's name: ``prefix`` and its estimator."""
    if c.observer is not None:
        return f"{prefix} + UDE observer (order {c.observer.order})"
    return f"{prefix} + UDE (order {c.ude.order})" if c.ude is not None else f"{prefix} (no UDE)"


class _NominalTruth:
    """``e`` of (3.5) on the nonlinear nominal: ``b^T (x' - f - g u) / (b^T g)``."""

    def __init__(self, f, g, b):
        self.f, self.g, self.b = f, g, b

    def __call__(self, x, xd, u):
        gb = float(self.g(x) @ self.b)
        return np.array([float((xd - self.f(x) - self.g(x) * u[0]) @ self.b) / gb])
