"""An open-loop "controller": ``u = signal(t)``; for cross-checks and excitation."""

from __future__ import annotations

import numpy as np


class OpenLoop:
    """Applies ``u(t)`` (a callable ``t -> u`` of shape ``(m,)`` or scalar), ignoring ``y``."""

    def __init__(self, u_of_t):
        self.u_of_t = u_of_t
        self.telemetry = None

    def reset(self, t0: float, y0=None, ref0=None) -> None:
        """Nothing to reset: the input is a function of time only."""

    def update(self, t: float, y=None, ref=None) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.u_of_t(t), dtype=float))
