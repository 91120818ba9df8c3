"""The vary grammar: a field and the values a sweep, a margin search or a tuning gives it.

``FIELD=SPEC`` with SPEC one of

* ``1.0,1.5,2.0`` - grid values (TOML literals, so strings and lists work too);
* ``linspace(a,b,n)`` / ``logspace(a,b,n)`` - a grid of n values (logspace: 10^a..10^b);
* ``uniform(a,b)`` / ``loguniform(a,b)`` / ``normal(mu,sd)`` - drawn ``samples`` times
  from one ``numpy.random.Generator`` seeded with ``seed``.

Grid fields form a Cartesian product; random fields add ``samples`` draws to each grid
point (:func:`expand`). A point's values become ``--set`` overrides (:func:`overrides_of`).
Here, not in :mod:`smc_mj.studies.sweep`, because a scenario file's ``margins`` use the
same grammar and :mod:`smc_mj.scenario` sits below the studies that run scenarios.
"""

from __future__ import annotations

import itertools
import json
import re
import tomllib
from dataclasses import dataclass

import numpy as np

from smc_mj.errors import ConfigError, did_you_mean

_FN = re.compile(r"^(linspace|logspace|uniform|loguniform|normal)\((.*)\)$")
RANDOM = ("uniform", "loguniform", "normal")


@dataclass(frozen=True)
class Vary:
    """One varied field: ``kind`` is ``grid`` (``values``) or a distribution (``params``)."""

    field: str
    kind: str
    values: tuple = ()
    params: tuple = ()


def _literal(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        raise ConfigError(f"--vary: {text!r} is not a TOML value") from None


_CALL = re.compile(r"^([A-Za-z_]\w*)\s*\((.*)\)$")
FUNCTIONS = ("linspace", "logspace", "uniform", "loguniform", "normal")


def _number(field: str, kind: str, text: str) -> float:
    v = _literal(text)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ConfigError(f"--vary {field}: {kind} takes finite numbers, got {text.strip()!r}")
    return float(v)


def parse_vary(text: str) -> Vary:
    """Parse ``FIELD=SPEC`` (see module docstring); every bad spec is a one-line
    :class:`~smc_mj.errors.ConfigError` naming the field and the valid forms."""
    if "=" not in text:
        raise ConfigError(f"--vary {text!r}: write FIELD=SPEC, e.g. controller.k=4.0,5.0,6.0")
    field, spec = (s.strip() for s in text.split("=", 1))
    if not field:
        raise ConfigError(f"--vary {text!r}: the field before '=' is empty")
    call = _CALL.match(spec)
    if call and call.group(1) not in FUNCTIONS:
        raise ConfigError(
            f"--vary {field}: unknown distribution {call.group(1)!r}"
            f"{did_you_mean(call.group(1), FUNCTIONS)}; valid: "
            f"{', '.join(f + '(...)' for f in FUNCTIONS)}, or values a,b,c"
        )
    m = _FN.match(spec)
    if m:
        kind = m.group(1)
        args = [_number(field, kind, a) for a in m.group(2).split(",")]
        need = 3 if kind in ("linspace", "logspace") else 2
        if len(args) != need:
            raise ConfigError(f"--vary {field}: {kind} takes {need} arguments, got {len(args)}")
        if kind in ("linspace", "logspace"):
            if not (args[2] >= 1 and float(args[2]).is_integer() and args[2] <= 100_000):
                raise ConfigError(f"--vary {field}: {kind}(a, b, n) needs a whole n in 1..100000")
            n = int(args[2])
            with np.errstate(over="ignore"):
                vals = np.linspace(args[0], args[1], n) if kind == "linspace" else np.logspace(args[0], args[1], n)
            if not np.isfinite(vals).all():
                raise ConfigError(
                    f"--vary {field}: logspace({args[0]:g}, {args[1]:g}) overflows; the arguments are exponents of 10"
                )
            return Vary(field, "grid", tuple(float(v) for v in vals))
        a, b = args
        if kind == "loguniform" and not (0 < a < b):
            raise ConfigError(f"--vary {field}: loguniform(a, b) needs 0 < a < b, got ({a:g}, {b:g})")
        if kind == "uniform" and not a < b:
            raise ConfigError(f"--vary {field}: uniform(a, b) needs a < b, got ({a:g}, {b:g})")
        if kind == "normal" and not b > 0:
            raise ConfigError(f"--vary {field}: normal(mu, sd) needs sd > 0, got sd = {b:g}")
        return Vary(field, kind, params=tuple(args))
    values = tuple(_literal(v) for v in _split(spec))
    if not values:
        raise ConfigError(
            f"--vary {field}: no values; write a,b,c or one of {', '.join(f + '(...)' for f in FUNCTIONS)}"
        )
    return Vary(field, "grid", values)


def _split(spec: str) -> list[str]:
    """Split on commas outside brackets and quotes."""
    out, depth, cur, quote = [], 0, "", None
    for ch in spec:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur)
            cur = ""
            continue
        cur += ch
    out.append(cur)
    return [s.strip() for s in out if s.strip()]


def expand(varies: list[Vary], *, samples: int = 1, seed: int = 0) -> list[dict]:
    """The sweep's points: ``field -> value`` dicts."""
    grid = [v for v in varies if v.kind == "grid"]
    rand = [v for v in varies if v.kind in RANDOM]
    rng = np.random.default_rng(seed)
    points = []
    for combo in itertools.product(*(v.values for v in grid)) if grid else [()]:
        base = {v.field: val for v, val in zip(grid, combo, strict=True)}
        if not rand:
            points.append(base)
            continue
        for _ in range(samples):
            p = dict(base)
            for v in rand:
                a, b = v.params
                if v.kind == "uniform":
                    p[v.field] = float(rng.uniform(a, b))
                elif v.kind == "loguniform":
                    p[v.field] = float(np.exp(rng.uniform(np.log(a), np.log(b))))
                else:
                    p[v.field] = float(rng.normal(a, b))
            points.append(p)
    return points


def toml_value(v) -> str:
    """A TOML literal for a plain value (number, bool, string, list, table)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise ConfigError(f"--vary: cannot write {v!r} as TOML")


def overrides_of(point: dict) -> list[str]:
    """``--set`` strings for a point (values written as TOML)."""
    return [f"{k}={toml_value(v)}" for k, v in point.items()]


def field_value(data: dict, path: str):
    """The value at a ``--set`` path (``controller.observer.poles``, ``perturbations.0.scale``)
    of a scenario's ``model_dump()``."""
    node = data
    for part in path.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node
