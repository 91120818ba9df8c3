"""Chapters 4-5's SMC with the equivalent input disturbance: ``u = u_eq - d_hat`` with the
output-tracking surface on the observer's ``x_hat`` ((4.37)/(5.34), (4.39)/(5.36)); the EID by
a low-pass filter or a DO of any order; ``observer.order = 0`` is plain SMC with a Luenberger
observer. Bounded by (4.16) with (4.61)/(5.58), against the run's own equivalent input
disturbance (:meth:`SMCWithEID.estimator_truth`)."""

from __future__ import annotations

import numpy as np
from pydantic import model_validator

from smc_mj.errors import ConfigError
from smc_mj.families._base import Design, Family, register
from smc_mj.families._spec import FamilySpec, NonNegFloat, ObserverSpec, PositiveFloat


class SMCEIDSpec(FamilySpec):
    """SMC + EID (4.39)/(5.36) on the observer's ``x_hat``; ``S`` the surface row (default
    C's first row), or ``sliding_poles``: the ``n - 1`` eigenvalues of the sliding dynamics,
    from which ``S`` is designed on the observer's ``(A, B)``
    (:func:`smc_mj.control.design.sliding_surface`). The reference signal is the surface reference
    ``r(t)``; its derivative is taken numerically. ``observer.order = 0`` is plain SMC."""

    @model_validator(mode="after")
    def _one_surface(self):
        if self.S is not None and self.sliding_poles is not None:
            raise ValueError("S, sliding_poles: give the surface row or its sliding poles, not both")
        return self

    S: list[float] | None = None
    sliding_poles: list[float] | None = None
    k_l: PositiveFloat
    k_s: NonNegFloat = 0.0
    eps: PositiveFloat = 1.0
    alpha: PositiveFloat | None = None
    observer: ObserverSpec


def surface_row(c: SMCEIDSpec) -> np.ndarray:
    """The surface row ``S`` (the designed one, or ``C``'s first row)."""
    return np.asarray(c.S if c.S is not None else c.observer.C[0], dtype=float)


@register
class SMCWithEID(Family):
    name = "smc_eid"
    Spec = SMCEIDSpec

    def build(self, c: SMCEIDSpec, ctx) -> Design:
        from smc_mj.control.controllers import laws
        from smc_mj.families._common import build_observer

        obs, design = build_observer(c.observer, ctx.A, ctx.B, ctx)
        if c.sliding_poles is not None:  # the surface designed on the observer's (A, B)
            from smc_mj.control.design import sliding_surface

            c = c.model_copy(update={"S": [float(v) for v in sliding_surface(obs.A, obs.B, c.sliding_poles)]})
        ctl = laws.smc_with_eid(
            obs, c.S, k_l=c.k_l, k_s=c.k_s, eps=c.eps, alpha=c.alpha, period=ctx.period, batch=ctx.batch
        )
        return Design(controller=ctl, reference="surface", design=design, observer_start=c.observer, spec=c)

    def label(self, c: SMCEIDSpec) -> str:
        if c.observer.order == 0:
            return "SMC + observer (no estimate)"
        return f"SMC + EID ({'DO' if c.observer.kind == 'do' else 'low-pass'}, order {c.observer.order})"

    def tunable_fields(self, c: SMCEIDSpec) -> list[str]:
        out = ["controller.k_l"]
        if c.k_s > 0:
            out += ["controller.k_s", "controller.eps"]
        if c.sliding_poles is not None:  # a designed surface: its sliding poles
            out.append("controller.sliding_poles")
        elif c.S is not None and c.S[0] != 0:  # the surface weight (a zero entry has none)
            out.append("controller.S.0")
        return out

    def tracking_row(self, c: SMCEIDSpec) -> list[float]:
        return list(surface_row(c))

    def theorem_bound(self, built, rec):
        from smc_mj.control.design import eid_layer_bound, eid_sigma_bound, error_system_gains, lyapunov_bound
        from smc_mj.families._judging import LawBound, composite_bound

        c = built.spec.controller
        S = surface_row(c)

        def law(es):
            gains = error_system_gains(es.M, es.E, es.n, drive=S @ es.J @ es.G, K=es.K, drive_y=S @ es.J)

            def theorem(m):
                lam1 = lyapunov_bound(es.M, es.E, m)
                return lam1, eid_sigma_bound(S, es.J, es.obs.C, c.k_l, c.k_s, c.eps, lam1), None

            return LawBound(
                gains,
                "(4.16), (4.61)/(5.58)",
                theorem,
                sigma=lambda drive: eid_layer_bound(drive, c.k_l, c.k_s, c.eps),
            )

        return composite_bound(built, None if rec is None else self.estimator_truth(built, rec), k=None, law=law)

    def estimator_truth(self, built, rec):
        """The record as the EID's own ground truth sees it.

        Chapter 4's EID and chapter 5's DO estimate the *equivalent input disturbance*
        ``d_e`` ((4.3)/(5.1)): the input-channel signal that gives the nominal plant ``(A,
        B, C)`` (the observer's model) the real plant's output ``C x`` under the same ``u``,
        and its state ``x_e`` (:func:`smc_mj.control.equivalent_input.equivalent_input`,
        regularised least squares over the run). This is the record with ``e -> d_e``, ``x
        -> x_e``, ``x' -> A x_e + B (u + d_e)`` (the error system (4.16) in the theorem's
        setting: nothing mismatched is left over), cut to the samples where ``d_e`` is
        defined; ``rec.e_eid``/``rec.x_eid`` keep the full arrays. Computed from the record
        once, whichever loop ran it. Plain SMC (order 0) estimates nothing: ``rec``."""
        obs = built.controller.observer
        if obs.order == 0:
            return rec
        if rec.e_eid is None:
            from smc_mj.control.equivalent_input import equivalent_input

            eid = equivalent_input(
                obs.A, obs.B, obs.C, period=built.spec.control_period, u=rec.u, y=rec.x @ obs.C.T, x0=rec.x[0]
            )
            rec.e_eid, rec.x_eid = eid.d_e, eid.x_e
        ok = np.isfinite(rec.e_eid).all(axis=1)
        if not ok.any():
            raise ConfigError(
                f"duration: {rec.t[-1] - rec.t[0]:.3g} s is too short for the equivalent input disturbance, which "
                "is undefined over its ends; run longer"
            )
        from dataclasses import replace

        same = ("t", "y", "u", "sigma", "e_hat", "ref", "qpos", "u_demand")
        cut = {k: v[ok] for k, v in rec.arrays().items() if k in same}
        x, d = rec.x_eid[ok], rec.e_eid[ok]
        return replace(
            rec,
            **cut,
            x=x,
            x_dot=x @ obs.A.T + (cut["u"] + d) @ obs.B.T,
            e=d,
            x_hat=rec.x_hat[ok],
            disturbances={k: v[ok] for k, v in rec.disturbances.items()},
            e_eid=d,
            x_eid=x,
        )
