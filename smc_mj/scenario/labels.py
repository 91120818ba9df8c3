"""A scenario's checks and labels at build time: the thesis' assumptions on its design, its
dimensions, and each disturbance channel's label, matched or mismatched, from its direction."""

from __future__ import annotations

import copy

import numpy as np

from smc_mj.errors import ConfigError
from smc_mj.families import MAX_DIM, AssumptionInputs, check_vector
from smc_mj.scenario.schema import Scenario


def check_assumptions(
    spec: Scenario, family, view, ctl, channels, directions, labels, *, model, control_model, nominal=None
) -> list:
    """The thesis' checkable assumptions that apply to the scenario's controller
    (:mod:`smc_mj.control.assumptions`): the family's own (:meth:`smc_mj.families.Family.
    assumptions`: 2.1 and 2.2 for the boundary-layer SMC of ch. 2, 3.1 and 3.3 for model
    following, 6.1 and 6.3 for the delta-operator design), then 4.1 (6.4 in the delta domain)
    for every EID observer. ``control_model``: the ``(A, B)`` the law is designed on
    (delta-domain for ch. 6); ``nominal``: the nonlinear ``(f, g)`` of (3.5) if used."""
    from smc_mj.control import assumptions as asm

    checks = AssumptionInputs(
        labels=labels,
        model=model,
        control_model=control_model,
        nominal=nominal,
        x0=spec.x0,
        matched_peak=lambda: matched_peak(spec, view, channels, directions, labels),
    )
    out = list(family.assumptions(spec.controller, checks))
    obs = getattr(ctl, "observer", None)
    if obs is not None and obs.order >= 1:
        out += asm.eid_existence(obs.A, obs.B, obs.C, assumption="6.4" if family.time_base == "delta" else "4.1")
    return out


def matched_peak(spec: Scenario, view, channels, directions, labels) -> float:
    """``max_t |e(0, t)|`` [input unit]: the matched disturbances' peak as the control
    model sees it (``B^+`` of each channel's direction times its signal at ``x = 0``,
    sampled at the control period). Channels with noise (unbounded) are left out."""
    from smc_mj.harness.disturbances import Noise

    Bp = np.linalg.pinv(view.B)
    t = np.arange(0.0, spec.duration + 0.5 * spec.control_period, spec.control_period)
    total = np.zeros(t.size)
    x = np.zeros(len(view.names))
    for ch in channels:
        if labels.get(ch.label) != "matched" or _contains(ch.signal, Noise):
            continue
        gain = float((Bp @ directions[ch.label])[0])
        sig = ch.signal.bind(np.random.default_rng(spec.seed))
        try:  # the signals written with numpy take the whole time grid at once
            values = np.broadcast_to(np.asarray(sig(t, x), dtype=float), t.shape)
        except (ValueError, TypeError):  # a scalar-only signal (pulse, step)
            values = np.array([float(sig(tk, x)) for tk in t])
        total += gain * values
    return float(np.max(np.abs(total))) if t.size else 0.0


def _contains(signal, kind) -> bool:
    if isinstance(signal, kind):
        return True
    return any(_contains(p, kind) for p in getattr(signal, "terms", ()))


def _check_dimensions(spec: Scenario, view, where: str) -> None:
    """Every vector and matrix of the controller against the view's state dimension."""
    n = len(view.names)
    states = f"the {n} states {', '.join(view.names)} of view {view.name!r}"
    c = spec.controller
    for field in ("s", "b", "S", "output", "setpoint", "x_hat0"):
        check_vector(where, f"controller.{field}", getattr(c, field, None), n, states)
    model = getattr(c, "model", None)
    if model is not None:
        if model.A_m is not None:
            check_vector(where, "controller.model.A_m", model.A_m, n, states)
        check_vector(where, "controller.model.x0", model.x0, n, states)
    o = getattr(c, "observer", None)
    if o is not None:
        if len(o.C[0]) != n:
            raise ConfigError(f"{where}: controller.observer.C: {len(o.C[0])} columns for {states}")
        if o.A is not None:
            check_vector(where, "controller.observer.A", o.A, n, states)
        for field in ("B", "x_hat0"):
            check_vector(where, f"controller.observer.{field}", getattr(o, field), n, states)
        if len(o.poles) > MAX_DIM:
            raise ConfigError(f"{where}: controller.observer.poles: {len(o.poles)} poles; at most {MAX_DIM}")
        if len(spec.sensors) not in (0, len(o.C)):
            raise ConfigError(
                f"{where}: sensors: {len(spec.sensors)} sensors for the {len(o.C)} "
                "rows of controller.observer.C (one sensor per row, in order)"
            )


def classify_disturbances(plant, view, channels, *, x0=None) -> dict[str, str]:
    """Label each disturbance matched or mismatched *relative to the control model*:
    its input direction in the view (:func:`disturbance_directions`) against range(B).
    A disturbance with no direct effect on the view's ``x'`` (it acts through dynamics
    the model leaves out) is mismatched."""
    return {k: _label(view, v) for k, v in disturbance_directions(plant, view, channels, x0=x0).items()}


def _label(view, direction) -> str:
    """ "matched" when the direction lies in range(B) (to rounding), else "mismatched"."""
    from smc_mj.control.assumptions import range_residual

    if not np.linalg.norm(direction) > 0:
        return "mismatched"
    return "matched" if range_residual(view.B, direction) <= 1e-6 else "mismatched"


def disturbance_directions(plant, view, channels, *, x0=None) -> dict[str, np.ndarray]:
    """Each channel's input direction in the view: the change of ``x'`` a unit value of
    its signal causes in MuJoCo (at the view's origin, or the plant's state at ``x0``
    for a nonlinear view)."""
    import mujoco

    from smc_mj.harness.disturbances import DisturbanceSet

    out = {}
    for ch in channels:
        if hasattr(view, "Sq"):
            d = mujoco.MjData(plant.model)
            d.qpos[:], d.qvel[:] = view.lift(np.zeros(len(view.names)))
        else:  # a nonlinear view: the plant's own initial state at x0
            plant.reset_view(np.zeros(len(view.names)) if x0 is None else x0)
            d = copy.copy(plant.data)
            d.qfrc_applied[:], d.xfrc_applied[:] = 0.0, 0.0  # the channel's effect alone
        unit = type(ch)(**{**ch.__dict__, "signal": _Unit()})
        ds = DisturbanceSet(plant, [unit], rng=np.random.default_rng(0))
        ds.set_state(np.zeros((1, len(view.names))))
        mujoco.mj_forward(plant.model, d)
        base = view.rate(d).copy()
        ds.write_control(d, 0.0, np.zeros(len(plant.act_ids)))
        ds.apply_forces(d)
        mujoco.mj_forward(plant.model, d)
        out[ch.label] = view.rate(d) - base
    return out


class _Unit:
    """A unit signal for probing a channel's input direction."""

    def bind(self, rng):
        return self

    def __call__(self, t, x=None):
        return 1.0
