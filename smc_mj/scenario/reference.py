"""The controller's reference ``t -> ref`` from a scenario: the surface's ``[y_d, y_d']``
(its rate a central difference), the model-following surface's input ``u_m``, or the
plant's own (the vehicle's desired yaw rate (5.77)); with ``.many`` where the reference can
be evaluated at a run's sample times at once (what the compiled loop takes)."""

from __future__ import annotations

import numpy as np

from smc_mj.scenario.schema import Scenario


def reference_fn(spec: Scenario, kind: str, plant=None):
    """The controller's reference ``t -> ref``. With no ``reference`` table a plant that
    defines its own (the vehicle's desired yaw rate (5.77)) supplies it."""
    plant_ref = getattr(plant, "reference", None)
    if spec.reference is None and not (kind == "surface" and plant_ref is not None):
        if kind != "surface":
            return None

        def no_reference(t):
            return np.zeros((1, 2))

        # at a run's sample times at once (N, 2): the compiled loop would otherwise call it
        # per sample in Python (measured: a third of the EID cart-pole's run at every step)
        no_reference.many = lambda t: np.zeros((np.shape(t)[0], 2))
        return no_reference
    sig = spec.reference.build() if spec.reference is not None else (lambda t, x=None: plant_ref(t))
    # the signal at a run's sample times at once (N,), where it takes arrays: the plant's
    # own reference, or a vectorised signal of time alone
    at_once = None
    if spec.reference is None and hasattr(plant, "references"):
        at_once = plant.references
    elif getattr(sig, "vectorised", False) and not getattr(sig, "reads_state", True):
        at_once = lambda t: np.broadcast_to(np.asarray(sig(t, None), dtype=float), t.shape)  # noqa: E731
    if kind == "model_input":

        def model_input(t):
            return np.array([float(sig(t))])

        if at_once is not None:  # (N, 1), as surface_ref.many
            model_input.many = lambda t: at_once(t)[:, None]
        return model_input
    h = 1e-6

    def surface_ref(t):
        return np.array(
            [[float(sig(t)), (float(sig(t + h)) - float(sig(max(t - h, 0.0)))) / (t + h - max(t - h, 0.0))]]
        )

    if at_once is not None:  # (N, 2)

        def many(t):
            lo = np.maximum(t - h, 0.0)
            return np.stack([at_once(t), (at_once(t + h) - at_once(lo)) / (t + h - lo)], axis=1)

        surface_ref.many = many
    return surface_ref
