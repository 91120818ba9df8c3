"""The project's own exceptions.

Every error that reaches a user is one of these. Their messages are one line
that names the offending file or object, the field, and the fix, so the CLI can
print ``str(err)`` and exit with its ``exit_code``: 2 bad input or environment, 1 a
run failed (diverged), 130 interrupted.
"""

from __future__ import annotations


class SmcMjError(Exception):
    """Base class of every smc_mj error."""

    exit_code = 2


class ConfigError(SmcMjError, ValueError):
    """A parameter, scenario field or registry name is invalid."""


class ShapeError(ConfigError):
    """An array does not have the shape a component expects."""


class DesignError(ConfigError):
    """A control design step is impossible (e.g. an EID does not exist)."""


class NotStable(DesignError):
    """An error system a theorem bounds is not stable (not Hurwitz, or not Schur in
    discrete time), so the theorem gives no bound."""


class ModelError(SmcMjError):
    """An MJCF model is malformed, or a name does not exist in it."""


class OutputError(SmcMjError):
    """An output path cannot be written (a file where a directory is wanted, no
    permission, another run holding it, an existing sweep of another definition)."""


class EnvironmentProblem(SmcMjError):
    """The machine lacks something a command needs (GL, ffmpeg, a display)."""


class Interrupted(SmcMjError):
    """The user interrupted a command (Ctrl-C); the message says what was kept."""

    exit_code = 130


class PlantDiverged(SmcMjError):
    """The simulation produced NaN/Inf or MuJoCo raised a warning.

    Attributes:
      time: simulation time [s] at which the divergence was detected.
      joint: name of the first offending joint (or ``None`` if unknown).
    """

    exit_code = 1

    def __init__(self, message: str, *, time: float, joint: str | None = None):
        super().__init__(message)
        self.time = float(time)
        self.joint = joint
        #: the samples recorded up to the divergence (a :class:`smc_mj.harness.runner.Record`), set
        #: by the runner so the outputs of a diverged run still show how it got there
        self.record = None


def check_shape(name: str, array, expected: tuple[int | None, ...]):
    """Return ``array`` as float ndarray after checking its shape.

    ``None`` in ``expected`` matches any size. Raises :class:`ShapeError`
    naming the array, the expected and the actual shape.
    """
    import numpy as np

    arr = np.asarray(array, dtype=float)
    ok = arr.ndim == len(expected) and all(e is None or e == s for e, s in zip(expected, arr.shape, strict=True))
    if not ok:
        want = "(" + ", ".join("any" if e is None else str(e) for e in expected) + ")"
        raise ShapeError(f"{name}: expected shape {want}, got {arr.shape}")
    return arr


def did_you_mean(word: str, choices) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or ``""``."""
    import difflib

    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""
