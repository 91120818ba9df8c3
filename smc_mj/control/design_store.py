"""The design maths kept on disk between processes: a scenario run a second time designs
nothing (no pole placement, discretisation, Lyapunov solution or L1 gain is computed again),
and so imports neither python-control nor ``scipy.signal``.

A result is stored under ``cache_dir()/design/<function>/<digest>.npz``, where the digest is
BLAKE2b of the call's exact key (:func:`smc_mj.control.memo.exact_key`: the arguments' bits)
and of :func:`code_digest`, the sources of the whole ``smc_mj.control`` package and the
versions of numpy, scipy and python-control: any change of the maths or of the libraries it
calls is a miss. The file is arrays and a JSON description of how they nest (tuples, lists,
dicts, ``None``, numbers, strings, and the dataclasses of ``smc_mj`` modules, rebuilt by
their fields): no pickle. A file that cannot be read is a miss, and is written again.
``SMC_MJ_DESIGN_CACHE=0`` turns the store off.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ENV = "SMC_MJ_DESIGN_CACHE"


def cache_dir() -> Path:
    """smc_mj's cache: ``$SMC_MJ_CACHE``, else ``$XDG_CACHE_HOME/smc_mj``, else
    ``~/.cache/smc_mj`` (the designs here, MuJoCo's linearisations beside them)."""
    if os.environ.get("SMC_MJ_CACHE"):
        return Path(os.environ["SMC_MJ_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "smc_mj"


def enabled() -> bool:
    return os.environ.get(ENV, "1") != "0"


@functools.cache
def code_digest() -> str:
    """BLAKE2b of the control package's sources and the numeric libraries' versions."""
    from importlib import metadata

    h = hashlib.blake2b(digest_size=16)
    root = Path(__file__).resolve().parent
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    for dist in ("numpy", "scipy", "control"):
        try:
            h.update(f"{dist}={metadata.version(dist)}".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{dist}=none".encode())
    return h.hexdigest()


def path_for(name: str, key) -> Path:
    """Where the result of ``name`` (a function's qualified name) for ``key`` is kept."""
    digest = hashlib.blake2b(repr((code_digest(), key)).encode(), digest_size=16).hexdigest()
    return cache_dir() / "design" / name / f"{digest}.npz"


class _NotStorable(Exception):
    """A value :func:`_encode` cannot write."""


def _encode(value: Any, arrays: dict[str, np.ndarray]):
    """The JSON description of ``value``, its arrays added to ``arrays``."""
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise _NotStorable("an object array")
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"t": "array", "k": name}
    if value is None or isinstance(value, (bool, str)):
        return {"t": "v", "v": value}
    if isinstance(value, (int, np.integer)):
        return {"t": "int", "v": int(value)}
    if isinstance(value, (float, np.floating)):
        return {"t": "float", "v": float(value).hex()}
    if isinstance(value, (complex, np.complexfloating)):
        return {"t": "complex", "v": [complex(value).real.hex(), complex(value).imag.hex()]}
    if type(value) in (tuple, list):
        return {"t": type(value).__name__, "v": [_encode(v, arrays) for v in value]}
    if type(value) is dict and all(isinstance(k, str) for k in value):
        return {"t": "dict", "v": {k: _encode(v, arrays) for k, v in value.items()}}
    if dataclasses.is_dataclass(value) and not isinstance(value, type) and type(value).__module__.startswith("smc_mj."):
        fields = {f.name: _encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value)}
        return {"t": "dataclass", "cls": f"{type(value).__module__}:{type(value).__qualname__}", "v": fields}
    raise _NotStorable(type(value).__name__)


def _decode(desc, arrays) -> Any:
    t = desc["t"]
    if t == "array":
        return np.array(arrays[desc["k"]])
    if t == "v":
        return desc["v"]
    if t == "int":
        return int(desc["v"])
    if t == "float":
        return float.fromhex(desc["v"])
    if t == "complex":
        return complex(float.fromhex(desc["v"][0]), float.fromhex(desc["v"][1]))
    if t in ("tuple", "list"):
        items = [_decode(v, arrays) for v in desc["v"]]
        return tuple(items) if t == "tuple" else items
    if t == "dict":
        return {k: _decode(v, arrays) for k, v in desc["v"].items()}
    if t == "dataclass":
        module, _, qualname = desc["cls"].partition(":")
        if not module.startswith("smc_mj."):
            raise ValueError(desc["cls"])
        cls: Any = importlib.import_module(module)
        for part in qualname.split("."):
            cls = getattr(cls, part)
        if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
            raise ValueError(desc["cls"])
        out = object.__new__(cls)
        for name, v in desc["v"].items():
            object.__setattr__(out, name, _decode(v, arrays))
        return out
    raise ValueError(t)


MISSING = object()


def load(path: Path):
    """The stored result at ``path``, or :data:`MISSING` (absent or unreadable)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        return _decode(json.loads(str(arrays.pop("__structure__"))), arrays)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, ImportError, EOFError):
        return MISSING


def save(path: Path, value) -> None:
    """Write ``value`` at ``path`` atomically (a value that cannot be stored is not)."""
    arrays: dict[str, np.ndarray] = {}
    try:
        structure = json.dumps(_encode(value, arrays))
    except _NotStorable:
        return
    buf = io.BytesIO()
    arrays["__structure__"] = np.array(structure)
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(buf.getvalue())
        os.replace(tmp, path)
    except OSError:  # a read-only or full cache: the result is simply not kept
        pass
