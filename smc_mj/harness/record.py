"""What a run records: :class:`Record`, one array per quantity with a row per control
sample, and :class:`_Recording`, the preallocated arrays the loops fill sample by sample
(the reference loop for a batch, the compiled loop for one run)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: the implementations a run may take (:attr:`Record.path`)
PATHS = ("loop", "substeps", "reference", "batch", "reference (analytic)")


@dataclass
class Record:
    """Per-sample arrays of one run (``N`` control samples).

    ``t (N,)``, ``x (N, n)`` true state in the view, ``x_dot (N, n)``, ``x_hat (N, n)``,
    ``y (N, p)`` corrupted measurement, ``u (N, m)``, ``sigma (N,)``, ``e (N, m)``
    true lumped uncertainty, ``e_hat (N,)``, ``ref (N, q)``, and
    ``disturbances[label] (N,)``, and ``qpos (N, nq)`` for replaying the run.
    ``u`` is the applied input; ``u_demand (N, m)`` what the controller asked for
    before its actuator limits (equal to ``u`` for an ideal actuator). ``path`` names the
    implementation that ran it (:data:`PATHS`): the compiled loop, the reference loop with
    compiled physics substeps, the reference loop, on ``mujoco.batch``, or on an analytic plant.
    ``e_eid (N, m)`` and ``x_eid (N, n)``: the equivalent input disturbance of an EID/DO run
    and the nominal plant's state under it (NaN where undefined), computed from the finished
    record (:func:`smc_mj.scenario.judge.estimator_truth`); ``None`` for other runs.
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    x_hat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    sigma: np.ndarray
    e: np.ndarray
    e_hat: np.ndarray
    ref: np.ndarray
    qpos: np.ndarray
    disturbances: dict = field(default_factory=dict)
    u_demand: np.ndarray | None = None
    path: str = "reference"
    e_eid: np.ndarray | None = None
    x_eid: np.ndarray | None = None

    def __post_init__(self):
        if self.u_demand is None:
            self.u_demand = self.u

    def truncated(self, n: int) -> Record:
        """The first ``n`` samples (a run that ended early, e.g. the ABS wheel stopped)."""
        cut = {
            k: getattr(self, k)[:n]
            for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e", "e_hat", "ref", "qpos", "u_demand")
        }
        eid = {k: getattr(self, k)[:n] for k in ("e_eid", "x_eid") if getattr(self, k) is not None}
        return Record(**cut, **eid, disturbances={k: v[:n] for k, v in self.disturbances.items()}, path=self.path)

    def arrays(self) -> dict[str, np.ndarray]:
        """Flat ``name -> array`` mapping (disturbances as ``dist_<label>``)."""
        out = {
            k: getattr(self, k)
            for k in ("t", "x", "x_dot", "x_hat", "y", "u", "sigma", "e", "e_hat", "ref", "qpos", "u_demand")
        }
        out.update({k: getattr(self, k) for k in ("e_eid", "x_eid") if getattr(self, k) is not None})
        out.update({f"dist_{k}": v for k, v in self.disturbances.items()})
        return out


class _Recording:
    """The loop's per-sample arrays for ``B`` runs of ``n_steps`` samples, one vectorised
    write per sample (``T (N,)``, ``X, XD, XH (N, B, n)``, ``Y (N, B, p)``, ``U, UD, E
    (N, B, m)``, ``SIG, EH (N, B)``, ``REF (N, q)``, ``QP (N, B, nq)``, ``DIST[i][label]
    (N,)``), split into one :class:`Record` per run at the end."""

    def __init__(self, n_steps: int, B: int, n: int, p: int, m: int, q: int, nq: int, labels: list):
        self.T = np.empty(n_steps)
        self.X, self.XD = np.empty((n_steps, B, n)), np.empty((n_steps, B, n))
        self.XH = np.full((n_steps, B, n), np.nan)
        self.Y, self.U, self.E = np.empty((n_steps, B, p)), np.empty((n_steps, B, m)), np.empty((n_steps, B, m))
        self.UD = np.empty((n_steps, B, m))
        self.SIG, self.EH = np.full((n_steps, B), np.nan), np.full((n_steps, B), np.nan)
        self.REF, self.QP = np.empty((n_steps, q)), np.empty((n_steps, B, nq))
        self.DIST = [{k: np.empty(n_steps) for k in run} for run in labels]

    def records(self, upto: int, *, path: str = "reference") -> list[Record]:
        """One :class:`Record` per run of the first ``upto`` samples: copies (each run's
        rows contiguous), or for a single run the arrays themselves (a run's recording is
        its own; measured: the copies were 3 % of a 20 000-sample vehicle run)."""
        take = (lambda a: a) if self.X.shape[1] == 1 else np.copy
        return [
            Record(
                t=take(self.T[:upto]),
                x=take(self.X[:upto, i]),
                x_dot=take(self.XD[:upto, i]),
                x_hat=take(self.XH[:upto, i]),
                y=take(self.Y[:upto, i]),
                u=take(self.U[:upto, i]),
                sigma=take(self.SIG[:upto, i]),
                e=take(self.E[:upto, i]),
                e_hat=take(self.EH[:upto, i]),
                ref=take(self.REF[:upto]),
                qpos=take(self.QP[:upto, i]),
                disturbances={k: take(a[:upto]) for k, a in self.DIST[i].items()},
                u_demand=take(self.UD[:upto, i]),
                path=path,
            )
            for i in range(self.X.shape[1])
        ]
