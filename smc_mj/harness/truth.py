"""The ground truth of a linear nominal model other than the state view's."""

from __future__ import annotations

import numpy as np


class LinearTruth:
    """The ground truth ``e = B^+ (x' - A x - B u)`` of a linear nominal ``(A, B)`` that is
    not the view's (e.g. an observer's own model (3.43)/(4.3)), as ``truth(x, x', u)``."""

    def __init__(self, A, B):
        self.A, self.B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        self.B_pinv = np.linalg.pinv(self.B)

    def __call__(self, x, xd, u):
        return self.B_pinv @ (xd - self.A @ x - self.B @ u)

    def rows(self, X, XD, U) -> np.ndarray:
        """``e`` of every run of a batch at once: ``X, XD (B, n)``, ``U (B, m)`` -> ``(B, m)``."""
        return (XD - X @ self.A.T - U @ self.B.T) @ self.B_pinv.T
