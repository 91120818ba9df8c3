"""The signals of the disturbance channels and references: constants, steps, pulses, sines,
squares, sawtooths, chirps, seeded noise, state feedback, sums and products, each a numpy
function of time (and of the state for :class:`State`); :func:`build_signal` from a spec."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from smc_mj.errors import ConfigError

# ----------------------------------------------------------------------------- signals


class Signal:
    """Base of all signals: ``__call__(t, x)``; ``bind(rng)`` draws any randomness. ``t``
    may be an array of times: the value is each time's, element by element (or one value
    for all), as the compiled substeps evaluate a control period at once."""

    kind: ClassVar[str] = ""
    vectorised: ClassVar[bool] = True  # what a plain ``t -> value`` callable may not be

    @property
    def reads_state(self) -> bool:
        """Whether the value depends on the sampled state ``x`` (else on time alone)."""
        return False

    def __call__(self, t: float, x=None):  # pragma: no cover - interface
        raise TypeError(f"{type(self).__name__} does not define a value")

    def bind(self, rng: np.random.Generator) -> Signal:
        """A copy with its random parameters drawn from ``rng`` (identity if none)."""
        return self


@dataclass(frozen=True)
class Constant(Signal):
    kind: ClassVar[str] = "constant"
    value: float = 0.0

    def __call__(self, t, x=None):
        return self.value


@dataclass(frozen=True)
class Step(Signal):
    """``before`` until ``time`` [s], ``after`` from then on."""

    kind: ClassVar[str] = "step"
    time: float = 0.0
    after: float = 1.0
    before: float = 0.0

    def __call__(self, t, x=None):
        if isinstance(t, np.ndarray):
            return np.where(t >= self.time, self.after, self.before)
        return self.after if t >= self.time else self.before


@dataclass(frozen=True)
class Pulse(Signal):
    """``amplitude`` on ``[start, start + width)``, else 0."""

    kind: ClassVar[str] = "pulse"
    start: float = 0.0
    width: float = 1.0
    amplitude: float = 1.0

    def __call__(self, t, x=None):
        if isinstance(t, np.ndarray):
            return np.where((self.start <= t) & (t < self.start + self.width), self.amplitude, 0.0)
        return self.amplitude if self.start <= t < self.start + self.width else 0.0


@dataclass(frozen=True)
class Sine(Signal):
    """``bias + amplitude sin(frequency t + phase)``."""

    kind: ClassVar[str] = "sine"
    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    bias: float = 0.0

    def __call__(self, t, x=None):
        return self.bias + self.amplitude * np.sin(self.frequency * t + self.phase)


@dataclass(frozen=True)
class Square(Sine):
    """``bias + amplitude sgn(sin(frequency t + phase))`` (+amplitude at the zero crossing)."""

    kind: ClassVar[str] = "square"

    def __call__(self, t, x=None):
        s = np.sin(self.frequency * t + self.phase)
        if isinstance(t, np.ndarray):
            return self.bias + np.where(s >= 0, self.amplitude, -self.amplitude)
        return self.bias + (self.amplitude if s >= 0 else -self.amplitude)


@dataclass(frozen=True)
class Sawtooth(Signal):
    """Rises linearly from ``-amplitude`` to ``+amplitude`` over each ``period`` [s]."""

    kind: ClassVar[str] = "sawtooth"
    amplitude: float = 1.0
    period: float = 1.0
    bias: float = 0.0

    def __call__(self, t, x=None):
        return self.bias + self.amplitude * (2.0 * ((t / self.period) % 1.0) - 1.0)


@dataclass(frozen=True)
class Chirp(Signal):
    """Linear chirp: frequency from ``f0`` to ``f1`` [rad/s] over ``duration`` [s]."""

    kind: ClassVar[str] = "chirp"
    amplitude: float = 1.0
    f0: float = 0.1
    f1: float = 10.0
    duration: float = 10.0

    def __call__(self, t, x=None):
        array = isinstance(t, np.ndarray)
        tc = np.minimum(t, self.duration) if array else min(t, self.duration)
        phase = self.f0 * tc + 0.5 * (self.f1 - self.f0) / self.duration * tc**2
        phase += self.f1 * (np.maximum(t - self.duration, 0.0) if array else max(t - self.duration, 0.0))
        return self.amplitude * np.sin(phase)


@dataclass(frozen=True)
class Noise(Signal):
    """Seeded band-limited noise: a multisine of ``components`` frequencies drawn
    uniformly in ``[f_low, f_high]`` rad/s with random phases, scaled to ``rms``.
    Exactly band-limited and evaluable at any time; randomness from :meth:`bind`."""

    kind: ClassVar[str] = "noise"
    rms: float = 1.0
    f_low: float = 0.1
    f_high: float = 50.0
    components: int = 64
    freqs: tuple = field(default=(), repr=False)
    phases: tuple = field(default=(), repr=False)

    def bind(self, rng):
        f = rng.uniform(self.f_low, self.f_high, self.components)
        ph = rng.uniform(0.0, 2 * np.pi, self.components)
        return dataclasses.replace(self, freqs=tuple(f), phases=tuple(ph))

    def __call__(self, t, x=None):
        if not self.freqs:
            raise ConfigError("noise: the signal was not bound to the run's random generator")
        amp = self.rms * np.sqrt(2.0 / self.components)
        if isinstance(t, np.ndarray):  # an array of times: the same sum for each, over the last axis
            return amp * np.sum(np.sin(np.asarray(t)[..., None] * np.asarray(self.freqs) + self.phases), axis=-1)
        return amp * float(np.sum(np.sin(np.asarray(self.freqs) * t + np.asarray(self.phases))))


@dataclass(frozen=True)
class State(Signal):
    """``x[index] ** power`` of the state in the scenario's view."""

    kind: ClassVar[str] = "state"
    index: int = 0
    power: float = 1.0

    @property
    def reads_state(self) -> bool:
        return True

    def __call__(self, t, x=None):
        if x is None:
            raise ConfigError("state: this channel has no state to read")
        v = np.asarray(x)[..., self.index]
        return v if self.power == 1 else v**self.power


@dataclass(frozen=True)
class Sum(Signal):
    kind: ClassVar[str] = "sum"
    terms: tuple = ()

    @property
    def reads_state(self) -> bool:
        return any(term.reads_state for term in self.terms)

    def bind(self, rng):
        return dataclasses.replace(self, terms=tuple(s.bind(rng) for s in self.terms))

    def __call__(self, t, x=None):
        out = 0.0
        for s in self.terms:
            out = out + s(t, x)
        return out


@dataclass(frozen=True)
class Product(Sum):
    kind: ClassVar[str] = "product"

    def __call__(self, t, x=None):
        out = 1.0
        for s in self.terms:
            out = out * s(t, x)
        return out


SIGNALS: dict[str, type[Signal]] = {
    c.kind: c for c in (Constant, Step, Pulse, Sine, Square, Sawtooth, Chirp, Noise, State, Sum, Product)
}
_HIDDEN = {"freqs", "phases"}


def build_signal(spec, *, where: str = "signal") -> Signal:
    """A signal from plain data ``{"type": ..., fields...}`` (nested for sum/product)."""
    if isinstance(spec, Signal):
        return spec
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return Constant(float(spec))
    if not isinstance(spec, dict) or "type" not in spec:
        raise ConfigError(f"{where}: a signal is a table with a 'type'; valid types: {', '.join(SIGNALS)}")
    kind = spec["type"]
    if kind not in SIGNALS:
        raise ConfigError(f"{where}.type: unknown signal {kind!r}; valid: {', '.join(SIGNALS)}")
    cls = SIGNALS[kind]
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in _HIDDEN}
    kwargs = {}
    for key, val in spec.items():
        if key == "type":
            continue
        if key not in fields:
            raise ConfigError(
                f"{where}.{key}: unknown field of signal {kind!r}; valid: {', '.join(fields) or '(none)'}"
            )
        if key == "terms":
            if not isinstance(val, (list, tuple)) or not val:
                raise ConfigError(f"{where}.terms: a non-empty list of signals")
            val = tuple(build_signal(v, where=f"{where}.terms[{i}]") for i, v in enumerate(val))
        elif isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ConfigError(f"{where}.{key}: must be a number, got {val!r}")
        elif not math.isfinite(val):
            raise ConfigError(f"{where}.{key}: must be a finite number, got {val!r}")
        kwargs[key] = val
    if kind == "noise" and not (
        1 <= kwargs.get("components", 1) <= 4096 and float(kwargs.get("components", 1)).is_integer()
    ):
        raise ConfigError(f"{where}.components: must be a whole number in 1..4096")
    if "components" in kwargs:
        kwargs["components"] = int(kwargs["components"])
    if kind in ("sawtooth",) and kwargs.get("period", 1.0) <= 0:
        raise ConfigError(f"{where}.period: must be > 0 s")
    return cls(**kwargs)
