"""A theorem bound's verdict on one run: *holds*, *not applicable* or *violated*.

A bound is *not applicable* when the run is outside the theorem's class, decided from the
scenario and the run's inputs, never from the bounded quantities themselves:

* an assumption the bound's derivation rests on does not hold (the scenario runs with
  ``assumptions = "warn"``: a mismatched disturbance against (2.47)-(2.48));
* the control period is beyond what the continuous-time result allows: the sampling
  allowance (``T / tau``, ``T max|eig(M)|``) is 1 or more, an excess as large as the bound;
* the window starts before the run's initial errors can have decayed to their bounds:
  an *ultimate* bound speaks once the transient from ``|q(0)|`` (``q``: e~, sigma, the
  tracking error) has died out, which at the slowest rate ``gamma`` of the part of the
  error system ``q`` depends on takes ``ln(|q(0)| / bound) / gamma``.

The theorems bound ``e``'s ``j``-th derivative (Assumption 2.3), which a jump of ``e`` or
of the reference does not have: the bound is judged on the window's samples at least
``settle`` after every jump (:func:`smc_mj.harness.measures.judged_mask`), where what the
jump left has decayed. Otherwise the bound *holds* when every margin (measured peak / bound) is at most
``1 + allowance`` and is *violated* else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the three verdicts, in the order of severity
VERDICTS = ("holds", "not applicable", "violated")


@dataclass(frozen=True)
class BoundVerdict:
    """The verdict, the bound's equations and, for *not applicable*, each reason."""

    verdict: str
    source: str
    reasons: tuple[str, ...] = ()

    def line(self) -> str:
        """One line for the console and the report."""
        head = {"holds": "holds", "not applicable": "not applicable", "violated": "VIOLATED"}[self.verdict]
        return head + (f": {'; '.join(self.reasons)}" if self.reasons else "")

    def as_dict(self) -> dict:
        return {"verdict": self.verdict, "source": self.source, "reasons": list(self.reasons)}


def judge(metrics: dict, bound, record, *, window, tracking=None) -> BoundVerdict | None:
    """The verdict of ``bound`` (:class:`~smc_mj.harness.metrics.Bound`, or ``None``: no
    verdict) on a run whose metrics (:func:`~smc_mj.harness.metrics.compute`) are
    ``metrics``; ``window`` is the scenario's ``(t0, t1)`` or ``None`` (the whole run);
    ``tracking`` the tracking error per sample ``(N,)`` the bound's ``tracking`` part
    bounds, if any."""
    if bound is None or not math.isfinite(metrics.get("margin_e_tilde", math.nan)):
        return None
    reasons = list(bound.assumptions)
    late = _transient(metrics, bound, record, window, tracking)
    if late:
        reasons.append(late)
    if reasons:
        return BoundVerdict("not applicable", bound.source, tuple(reasons))
    inside = metrics.get("within_bound")
    return BoundVerdict("holds" if inside else "violated", bound.source)


def _transient(metrics: dict, bound, record, window, tracking) -> str | None:
    """The reason the window starts inside the initial transient, or ``None``: for each
    bounded error ``q`` (``e~``, ``sigma``, the tracking error) whose start ``|q(0)|``
    exceeds its bound ``b``, the transient lasts ``ln(|q(0)| / b) / gamma`` at the error
    system's slowest rate ``gamma`` (:attr:`Bound.decay`)."""
    t = record.t
    n = len(t)
    starts = {
        "e~": float(record.e[0, 0]) - float(np.asarray(record.e_hat).reshape(n, -1)[0, 0]),
        "sigma": float(np.asarray(record.sigma).reshape(n, -1)[0, 0]),
        "the tracking error": math.nan if tracking is None else float(np.asarray(tracking).reshape(-1)[0]),
    }
    keys = {"e~": "e_tilde", "sigma": "sigma", "the tracking error": "tracking"}
    worst = None
    for name, q0 in starts.items():
        b = float(metrics.get(f"bound_{keys[name]}", math.nan))
        rate = float(bound.decay.get(keys[name], math.nan))
        if math.isfinite(q0) and math.isfinite(b) and b > 0 and abs(q0) > b and rate > 0:
            settle = math.log(abs(q0) / b) / rate
            if worst is None or settle > worst[0]:
                worst = (settle, name, abs(q0), b, rate)
    if worst is None:
        return None
    settle, name, q0, b, rate = worst
    begin = float(t[0]) if window is None else max(float(window[0]), float(t[0]))
    if begin >= float(t[0]) + settle:
        return None
    return (
        f"the window starts at t = {begin:.4g} s, before the initial |{name}| = {q0:.4g} can have decayed to "
        f"its bound {b:.4g} (ln({q0 / b:.3g}) / {rate:.4g}/s = {settle:.3g} s): an ultimate bound "
        "speaks after the transient"
    )
