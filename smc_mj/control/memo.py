"""A per-process memo for pure functions of arrays: the design maths a sweep asks for
again and again (an observer's gains, a Lyapunov bound, L1 gains, a run's jump masks).

A sweep's runs share one design: every run of a 16-point sweep of a plant parameter
places the same observer poles and solves the same Lyapunov equation. :func:`memo`
computes such a function once per distinct argument and hands every caller its own
copy of the result, so a caller that writes into it changes nothing for the next.

The key is the exact bits of every argument: an array by its dtype, shape and bytes
(a BLAKE2b digest of them above :data:`DIGEST_ABOVE` bytes), a float by its hex form
(``0.0`` and ``-0.0`` differ, a NaN finds itself), containers element by element. A
call with an argument of any other kind is not memoised: it is simply made. Exceptions
are not cached (the call is made again and raises again).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

#: arrays larger than this many bytes are keyed by a 128-bit digest of their bytes
DIGEST_ABOVE = 1024


class _Unkeyable(Exception):
    """An argument :func:`exact_key` cannot key."""


def exact_key(value: Any):
    """A hashable key equal for two values exactly when their bits are (see the module)."""
    kind = type(value)
    if kind is np.ndarray:
        if value.dtype.hasobject:  # its bytes are pointers, not values
            raise _Unkeyable("an object array")
        raw = np.ascontiguousarray(value).tobytes()
        if len(raw) > DIGEST_ABOVE:
            raw = hashlib.blake2b(raw, digest_size=16).digest()
        return ("a", value.dtype.str, value.shape, raw)
    if kind is float or isinstance(value, np.floating):
        return float(value).hex()  # a str: no other kind's key is one
    if kind is tuple or kind is list:
        return (kind.__name__, *map(exact_key, value))
    if kind is bool or kind is np.bool_:
        return ("b", bool(value))
    if kind is int or isinstance(value, np.integer):
        return ("i", int(value))
    if value is None or kind is str:
        return ("s", value)
    if kind is complex or isinstance(value, np.complexfloating):
        return ("c", complex(value).real.hex(), complex(value).imag.hex())
    if kind is range:
        return ("r", value.start, value.stop, value.step)
    if kind is dict:
        return ("d", *sorted((str(k), exact_key(v)) for k, v in value.items()))
    raise _Unkeyable(kind.__name__)


def fresh(value: Any):
    """A copy of ``value`` no caller can change the stored one through: arrays copied,
    containers and dataclasses rebuilt around fresh fields, immutable scalars as they
    are, anything else deep-copied."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if value is None or isinstance(value, (bool, int, float, complex, str, np.generic)):
        return value
    if isinstance(value, (list, tuple)) and type(value) in (list, tuple):
        return type(value)(fresh(v) for v in value)
    if type(value) is dict:
        return {k: fresh(v) for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = copy.copy(value)
        for f in dataclasses.fields(value):
            object.__setattr__(out, f.name, fresh(getattr(value, f.name)))
        return out
    return copy.deepcopy(value)


class CacheInfo(NamedTuple):
    hits: int
    misses: int
    size: int
    maxsize: int


def memo(maxsize: int = 128, *, disk: bool = False) -> Callable:
    """Decorator: memoise a pure function of arrays and scalars per process, least
    recently used first out beyond ``maxsize`` entries; every call returns a copy of the
    stored result (:func:`fresh`). ``disk``: a process's miss looks in, and then writes
    to, the on-disk design store (:mod:`smc_mj.control.design_store`), so the next
    process does not compute it either. ``fn.cache_info()`` and ``fn.cache_clear()`` as
    :func:`functools.lru_cache` gives them (the disk is not cleared)."""

    def wrap(fn: Callable) -> Callable:
        store: OrderedDict = OrderedDict()
        lock = threading.Lock()
        counts = {"hits": 0, "misses": 0}
        name = f"{fn.__module__}.{fn.__qualname__}"

        def compute(key, args, kwargs):
            if not disk:
                return fn(*args, **kwargs)
            from smc_mj.control import design_store

            if not design_store.enabled():
                return fn(*args, **kwargs)
            path = design_store.path_for(name, key)
            found = design_store.load(path)
            if found is not design_store.MISSING:
                return found
            result = fn(*args, **kwargs)
            design_store.save(path, result)
            return result

        @functools.wraps(fn)
        def call(*args, **kwargs):
            try:
                key = (exact_key(args), exact_key(kwargs))
            except _Unkeyable:
                return fn(*args, **kwargs)
            with lock:
                if key in store:
                    store.move_to_end(key)
                    counts["hits"] += 1
                    return fresh(store[key])
            result = compute(key, args, kwargs)
            with lock:
                counts["misses"] += 1
                store[key] = fresh(result)
                while len(store) > maxsize:
                    store.popitem(last=False)
            return result

        def cache_info() -> CacheInfo:
            return CacheInfo(counts["hits"], counts["misses"], len(store), maxsize)

        def cache_clear() -> None:
            with lock:
                store.clear()
                counts.update(hits=0, misses=0)

        call.cache_info = cache_info  # type: ignore[attr-defined]
        call.cache_clear = cache_clear  # type: ignore[attr-defined]
        return call

    return wrap
