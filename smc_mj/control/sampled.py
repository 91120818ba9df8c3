"""Sampled linear blocks: the one stepping mechanism every controller state uses.

A continuous-time linear system ``z' = F z + G v`` whose input ``v`` is held
constant over each control period ``T`` (zero-order hold) is advanced *exactly*
by ``z[k+1] = Phi z[k] + Gamma v[k]`` with ``Phi = e^{F T}`` and
``Gamma = int_0^T e^{F s} ds G`` (``scipy.signal.cont2discrete``, method
``"zoh"``). This is the ``time_base="continuous"`` scheme used for every
UDE filter, observer and auxiliary variable of chapters 2-5: the linear part is
never forward-Euler integrated.

A delta-operator system (chapter 6) ``delta z[k] = F z[k] + G v[k]`` with
``delta z[k] = (z[k+1] - z[k]) / T`` is advanced by ``Phi = I + T F`` and
``Gamma = T G`` (``time_base="delta"``); that recursion *is* the discrete
model, so it is exact too.

States carry a leading batch dimension: ``state`` has shape ``(batch, nz)``
and inputs ``(batch, nv)``, so many runs advance in one numpy call.
"""

from __future__ import annotations

import numpy as np

from smc_mj.control.memo import memo
from smc_mj.errors import ConfigError, check_shape
from smc_mj.kernels import kernel

TIME_BASES = ("continuous", "delta")


@memo(maxsize=256, disk=True)
def discretize(F, G, period: float, time_base: str) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(Phi, Gamma)`` advancing ``(F, G)`` by one period.

    Args:
      F: ``(nz, nz)`` state matrix (continuous time or delta domain).
      G: ``(nz, nv)`` input matrix.
      period: control period ``T`` [s], > 0.
      time_base: ``"continuous"`` (exact ZOH) or ``"delta"``.
    """
    import scipy.signal

    F = np.atleast_2d(np.asarray(F, dtype=float))
    nz = F.shape[0]
    G = check_shape("G", np.asarray(G, dtype=float).reshape(nz, -1), (nz, None))
    if not period > 0:
        raise ConfigError(f"period: must be > 0 s, got {period!r}")
    if time_base == "continuous":
        nv = G.shape[1]
        try:
            with np.errstate(over="raise", invalid="raise"):
                phi, gamma, *_ = scipy.signal.cont2discrete(
                    (F, G, np.zeros((1, nz)), np.zeros((1, nv))), period, method="zoh"
                )
        except FloatingPointError:
            raise ConfigError(
                f"period: exp(F T) overflows at T = {period!r} s (largest |eigenvalue| "
                f"{np.abs(np.linalg.eigvals(F)).max():.3g}); shorten the period or check F"
            ) from None
        return np.asarray(phi), np.asarray(gamma)
    if time_base == "delta":
        return np.eye(nz) + period * F, period * G
    raise ConfigError(f"time_base: unknown {time_base!r}; valid: {', '.join(TIME_BASES)}")


class SampledLTI:
    """State of a sampled linear block, advanced once per control period.

    Args:
      F: ``(nz, nz)`` state matrix.
      G: ``(nz, nv)`` input matrix.
      period: control period ``T`` [s].
      time_base: ``"continuous"`` or ``"delta"`` (see module docstring).
      batch: number of runs advanced together.
    """

    def __init__(self, F, G, *, period: float, time_base: str = "continuous", batch: int = 1):
        phi, gamma = discretize(F, G, period, time_base)
        self.period = float(period)
        self.time_base = time_base
        self.nz, self.nv = gamma.shape
        self.batch = int(batch)
        if self.batch < 1:
            raise ConfigError(f"batch: must be >= 1, got {batch!r}")
        self.phi, self.gamma = phi, gamma
        # One matmul per step: [z, v] @ [Phi^T; Gamma^T], into preallocated buffers.
        self._stacked = np.vstack([phi.T, gamma.T])
        self._buf = np.zeros((self.batch, self.nz + self.nv))
        self.state = np.zeros((self.batch, self.nz))

    def reset(self, z0=None) -> None:
        """Set the state; ``z0`` is ``(nz,)``, ``(batch, nz)`` or ``None`` (zeros)."""
        if z0 is None:
            self.state[...] = 0.0
        else:
            z0 = np.asarray(z0, dtype=float)
            if z0.shape not in ((self.nz,), (self.batch, self.nz)):
                raise ConfigError(f"z0: expected shape ({self.nz},) or ({self.batch}, {self.nz}), got {z0.shape}")
            self.state[...] = z0

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(state (nz,), stacked (nz + nv, nz))`` of a one-run block for
        :func:`block_advance`: its own state row (advanced in place) and ``[Phi; Gamma]^T``."""
        return self.state[0], self._stacked

    def update(self, v) -> np.ndarray:
        """Advance one period with input ``v`` ``(batch, nv)`` held; return the new state."""
        self._buf[:, : self.nz] = self.state
        self._buf[:, self.nz :] = v
        np.matmul(self._buf, self._stacked, out=self.state)
        return self.state

    def responses(self, v, *, chunk: int = 64) -> np.ndarray:
        """The states before each input of a whole input sequence, from the current
        state (which is left as it is): ``out[k] = z[k]`` with ``z[0]`` the state and
        ``z[k+1] = Phi z[k] + Gamma v[k]`` for ``v`` ``(N, nv)`` (batch 1); ``(N, nz)``.

        :meth:`update` sample by sample, in a few matrix products: the inputs cut into
        chunks of ``chunk`` samples, each chunk's forced response
        ``sum_j Phi^(i-1-j) Gamma v[c + j]`` is one product with a block Toeplitz matrix
        of the powers of ``Phi``, and only the chunks' first states are a recursion (the
        same sums as the recursion, grouped otherwise: agreement to rounding, ~1e-15
        relative).
        """
        if self.batch != 1:
            raise ConfigError(f"responses: a batch-1 block only (batch is {self.batch})")
        v = check_shape("v", np.asarray(v, dtype=float).reshape(len(v), -1), (None, self.nv))
        n, nz, nv = len(v), self.nz, self.nv
        length = max(1, min(int(chunk), n))
        powers, forced_of, end_of = _chunk_operators(self.phi, self.gamma, length)
        chunks = -(-n // length)
        vs = np.zeros((chunks * length, nv))
        vs[:n] = v
        vs = vs.reshape(chunks, length * nv)
        forced = (vs @ forced_of.T).reshape(chunks, length, nz)
        ends = vs @ end_of.T  # (chunks, nz)
        starts = np.empty((chunks, nz))
        z = self.state[0].copy()
        for c in range(chunks):
            starts[c] = z
            z = powers[length] @ z + ends[c]
        free = np.matmul(powers[:length], starts.T).transpose(2, 0, 1)  # Phi^i z[c], (chunks, length, nz)
        return (free + forced).reshape(chunks * length, nz)[:n]


@memo(maxsize=64)
def _chunk_operators(phi, gamma, length: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:meth:`SampledLTI.responses`' products for chunks of ``length`` samples of ``(phi,
    gamma)``: the powers ``Phi^0 .. Phi^length`` ``(length + 1, nz, nz)``, the forced
    response's block Toeplitz matrix ``(length nz, length nv)`` and a chunk's end state
    from its inputs ``(nz, length nv)`` (a sweep's runs share one model: built once)."""
    nz, nv = gamma.shape
    powers = np.empty((length + 1, nz, nz))  # Phi^0 .. Phi^length
    powers[0] = np.eye(nz)
    for i in range(length):
        powers[i + 1] = phi @ powers[i]
    taps = powers[:length] @ gamma  # Phi^i Gamma, (length, nz, nv)
    lag = np.arange(length)[:, None] - 1 - np.arange(length)[None, :]  # i - 1 - j
    toeplitz = np.where((lag >= 0)[..., None, None], taps[np.maximum(lag, 0)], 0.0)  # (i, j, nz, nv)
    forced_of = toeplitz.transpose(0, 2, 1, 3).reshape(length * nz, length * nv)
    end_of = taps[::-1].transpose(1, 0, 2).reshape(nz, length * nv)  # a chunk's end state
    return powers, forced_of, end_of


@kernel.inline
def block_advance(state, stacked, buf):
    """:meth:`SampledLTI.update` of one run in numba's subset: ``state (nz,)`` advanced in
    place to ``[state, v] @ stacked``, with the input ``v`` already in ``buf[nz:]`` (``buf``
    ``(nz + nv,)`` scratch; the product summed in order)."""
    nz = state.size
    for i in range(nz):
        buf[i] = state[i]
    for j in range(nz):
        acc = 0.0
        for i in range(buf.size):
            acc += buf[i] * stacked[i, j]
        state[j] = acc
