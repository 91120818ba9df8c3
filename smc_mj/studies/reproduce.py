"""Reproduction of the chapter 2 numerical example (2.49) on its analytic plant.

One place for the example's settings, used by ``smc-mj validate`` and the tests,
and the thesis' own figures for Tables 2.1-2.3 beside ours.

The thesis leaves these unstated; they are chosen here:

* rho = 20 (switching magnitude; |e| stays below it from x0 = [1, 0]),
* alpha = 10 1/s (modified surface (2.26), UDE runs only; the sat baseline of
  Case 1 uses the plain surface as the thesis does),
* disturbances (matched, entering as b v): sinusoidal v = sin(t); sawtooth
  v = 2 frac(t / 2) - 1 (amplitude 1, period 2 s),

(:class:`Ch2Settings`; ``smc-mj fit table_2`` searches them against the thesis' tables,
:mod:`smc_mj.studies.fit`)
* control period T = 0.1 ms, run length 6 s, RMS window t in [2 s, 6 s].

Fixed by the thesis: x0 = [1, 0], sigma = 4 x1 + x2, k = 5, eps = 0.02,
tau = 1 ms unless a table varies it.
"""

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np

from smc_mj.control.controllers.laws import boundary_layer_smc
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.plants.analytic import Ch2Example, simulate_sampled

RHO, ALPHA, K, S = 20.0, 10.0, 5.0, np.array([4.0, 1.0])
EPS, TAU = 0.02, 1e-3
PERIOD, DURATION, WINDOW = 1e-4, 6.0, (2.0, 6.0)
X0 = np.array([1.0, 0.0])
PLANT = Ch2Example()


@dataclass(frozen=True)
class Ch2Settings:
    """The settings the thesis leaves unstated for its ch. 2 example (the defaults are
    the shipped choice, above): ``rho``; ``alpha`` [1/s]; the sinusoid ``v = A sin(2 pi f
    t)`` (``sin_amplitude``, ``sin_frequency`` [Hz]); the sawtooth ``v = A (2 frac(t/P)
    - 1)`` (``saw_amplitude``, ``saw_period`` [s]); the RMS window's start [s] (it ends
    at the run's end, ``DURATION``)."""

    rho: float = RHO
    alpha: float = ALPHA
    sin_amplitude: float = 1.0
    sin_frequency: float = 1.0 / (2.0 * np.pi)
    saw_amplitude: float = 1.0
    saw_period: float = 2.0
    window_start: float = WINDOW[0]


SHIPPED = Ch2Settings()


def _per_run(settings, name: str) -> np.ndarray:
    """A setting per run of the batch ``[s0 sin, s0 saw, s1 sin, s1 saw, ...]``."""
    return np.repeat([getattr(s, name) for s in settings], 2)


class Disturbances:
    """``[sinusoidal, sawtooth]`` per settings of a batch (the batch order of :func:`run`)
    at time ``t``, held as arrays and evaluated in one vectorised expression (they are
    called at every RK4 stage of every sample)."""

    def __init__(self, settings: tuple):
        self.sin_a = np.array([s.sin_amplitude for s in settings])
        self.sin_w = np.array([2.0 * np.pi * s.sin_frequency for s in settings])
        self.saw_a = np.array([s.saw_amplitude for s in settings])
        self.saw_p = np.array([s.saw_period for s in settings])
        self.out = np.empty(2 * len(settings))

    def __call__(self, t) -> np.ndarray:
        out = self.out.copy()
        out[0::2] = self.sin_a * np.sin(self.sin_w * t)
        out[1::2] = self.saw_a * (2.0 * ((t / self.saw_p) % 1.0) - 1.0)
        return out


def run(
    inner: str,
    *,
    eps: float = EPS,
    tau: float = TAU,
    order: int = 1,
    modified: bool | None = None,
    duration: float = DURATION,
    literal_start: bool = False,
    period: float | None = None,
    settings=SHIPPED,
):
    """Both disturbances in one batch, for one :class:`Ch2Settings` or a sequence of them
    (a batch of ``2 len(settings)`` runs: ``[s0 sin, s0 saw, s1 sin, ...]``); returns a
    dict of recorded arrays. ``period`` defaults to the module's ``PERIOD`` as it is at
    the call."""
    settings = (settings,) if isinstance(settings, Ch2Settings) else tuple(settings)
    modified = inner == "ude" if modified is None else modified
    period = PERIOD if period is None else period
    one = len(settings) == 1
    rho = settings[0].rho if one else _per_run(settings, "rho")
    alpha = settings[0].alpha if one else _per_run(settings, "alpha")
    n = 2 * len(settings)
    ctl = boundary_layer_smc(
        S,
        PLANT.A,
        PLANT.b,
        k=K,
        rho=rho,
        eps=eps,
        period=period,
        inner=inner,
        ude=UDEParams(tau, order),
        alpha=alpha if modified else None,
        batch=n,
    )
    x0 = np.tile(X0, (n, 1))
    ctl.reset(0.0, x0, literal_ude_start=literal_start)
    rec = {"e_hat": [], "inside": [], "e": []}
    v_of = Disturbances(settings)

    def law(k, t, x):
        u = ctl.update(t, x)
        rec["e_hat"].append(ctl.telemetry.e_hat.copy())
        rec["inside"].append(ctl.telemetry.inside.copy())
        rec["e"].append(PLANT.lumped_uncertainty(x, u, v_of(t)))
        return u

    rhs = lambda t, x, u: PLANT.rhs(t, x, u, v_of(t))  # noqa: E731
    ts, xs, us = simulate_sampled(rhs, x0, law, period=period, duration=duration)
    out = {k: np.array(v) for k, v in rec.items()}
    out.update(t=ts, x=xs, u=us, sigma=xs @ S, window_start=_per_run(settings, "window_start"))
    return out


def rms_sigma(rec) -> np.ndarray:
    """RMS of sigma = s x over each run's window (from its ``window_start`` to the end),
    ``[sinusoidal, sawtooth]`` per settings."""
    t, sig = rec["t"], rec["sigma"]
    starts = rec.get("window_start", np.full(sig.shape[1], WINDOW[0]))
    m = (t[:, None] >= starts[None, :]) & (t[:, None] <= WINDOW[1])
    return np.sqrt(np.sum(np.where(m, sig, 0.0) ** 2, axis=0) / m.sum(axis=0))


def thesis_tables() -> dict:
    """The thesis' result tables (a copy shipped with the package)."""
    return json.loads(resources.files("smc_mj").joinpath("data/thesis_tables.json").read_text())


def ch2_tables(*, progress=None) -> dict:
    """Our Tables 2.1-2.3 beside the thesis' figures (``progress(k, n)`` after each of
    the seven runs).

    Returns ``{"table_2_1": rows, ...}`` where each row is
    ``(label, ours_sin, ours_saw, thesis_sin, thesis_saw)`` (Table 2.3: sinusoidal only),
    plus ``"orderings_hold"``: whether every ordering the thesis reports holds here.
    """
    th = thesis_tables()
    done = [0]

    def counted(*a, **kw):
        out = run(*a, **kw)
        done[0] += 1
        if progress is not None:
            progress(done[0], 7)
        return out

    t21 = [(e, *rms_sigma(counted("sat", eps=e)), s, w) for e, s, w in th["table_2_1"]["rows"]]
    t22 = [(t, *rms_sigma(counted("ude", tau=t)), s, w) for t, s, w in th["table_2_2"]["rows"]]
    ude2 = rms_sigma(counted("ude", order=2))
    t23 = [
        ("sat", t21[0][1], None, th["table_2_3"]["rows"][0][1], None),
        ("ude1", t22[0][1], None, th["table_2_3"]["rows"][1][1], None),
        ("ude2", ude2[0], None, th["table_2_3"]["rows"][2][1], None),
    ]
    grows = lambda rows: all(rows[i + 1][j] > rows[i][j] for i in range(2) for j in (1, 2))  # noqa: E731
    ranks = t23[0][1] > t23[1][1] > t23[2][1]
    return {
        "table_2_1": t21,
        "table_2_2": t22,
        "table_2_3": t23,
        "orderings_hold": bool(grows(t21) and grows(t22) and ranks),
    }


def by_period(periods, *, progress=None) -> list[tuple[float, float, float, float]]:
    """Table 2.3's three laws (sat, UDE1, UDE2; sinusoidal) at each control period ``T``
    [s]: ``(T, sat, ude1, ude2)`` RMS of sigma. Inside the layer the sampled loop's sigma
    is set by the ZOH: the UDE2 result falls in proportion to T (Table 2.3's cell is
    reproduced at the ch. 2 scenarios' T = 1e-4 s)."""
    out = []
    for i, T in enumerate(periods):
        row = [float(T)]
        for inner, order in (("sat", 1), ("ude", 1), ("ude", 2)):
            row.append(float(rms_sigma(run(inner, order=order, period=float(T)))[0]))
        out.append(tuple(row))
        if progress is not None:
            progress(i + 1, len(periods))
    return out
