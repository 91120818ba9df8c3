"""Outputs that are never half-written, mixed or silently shared.

* :func:`strict_json` / :func:`write_json` - JSON that any parser reads: non-finite
  floats become ``null`` (``json.dumps`` would write bare ``NaN``), numpy scalars and
  arrays plain numbers and lists; files are replaced atomically.
* :func:`write_bytes` - write to a temporary file beside the target, ``fsync``, then
  ``os.replace``: a reader (or a crash) sees the old file or the new one, never a part.
* :class:`RunDir` - one run's output directory: an exclusive lock (a second writer
  refuses at once), all files written into a temporary sibling directory, and that
  directory renamed into place only when the run is complete. A crash leaves the old
  complete directory or none; nothing stale from an earlier run survives.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from smc_mj.errors import OutputError


def plain(obj):
    """``obj`` with numpy types made plain Python and non-finite floats made ``None``."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def strict_json(obj, *, indent: int | None = 2, sort_keys: bool = False) -> str:
    """Strict JSON text of ``obj`` (see :func:`plain`); raises on anything else non-JSON."""
    return json.dumps(plain(obj), indent=indent, sort_keys=sort_keys, allow_nan=False)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temp_beside(path: Path, *, suffix: str = ".tmp") -> tuple[int, str]:
    """``(fd, name)`` of a new hidden file in ``path``'s directory, to be renamed onto
    ``path``, with the permissions a plain ``open`` would give it (``0o666`` less the
    umask; ``mkstemp``'s own ``0o600`` would leave a run's outputs unreadable to the
    others who share them)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix, dir=path.parent)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err}); choose a writable location") from None
    os.fchmod(fd, 0o666 & ~_umask())
    return fd, tmp


def write_bytes(path: Path, data: bytes) -> Path:
    """Replace ``path`` by ``data`` atomically (temporary file, fsync, rename)."""
    path = Path(path)
    fd, tmp = temp_beside(path)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)
    return path


def write_json(path: Path, obj, **kw) -> Path:
    """Write ``obj`` as strict JSON (:func:`strict_json`) to ``path`` atomically."""
    return write_bytes(path, (strict_json(obj, **kw) + "\n").encode())


def prepare_parent(path: Path, *, what: str) -> Path:
    """Create ``path``'s parent directory, or raise :class:`OutputError` in one line."""
    path = Path(path)
    parent = path.parent
    for p in (parent, *parent.parents):
        if p.exists() and not p.is_dir():
            raise OutputError(f"{what} {path}: {p} is a file, not a directory; choose another path")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(
            f"{what} {path}: cannot create {parent} ({err.strerror or err}); choose a writable location"
        ) from None
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{what} {path}: {parent} is not writable; choose a writable location")
    return parent


def remove_stale_temporaries(out: Path) -> None:
    """Delete the temporaries (:func:`temp_beside`) a killed writer left in ``out`` and its
    subdirectories; only the holder of ``out``'s :class:`DirLock` may call this."""
    for p in Path(out).rglob(".*.tmp"):
        p.unlink(missing_ok=True)


#: the descriptors of the locks this process holds (:func:`close_inherited_locks`)
_HELD: set[int] = set()


def close_inherited_locks() -> None:
    """Close, in a forked worker, the lock descriptors it inherited: an ``flock`` lasts
    while any descriptor of it is open, so a worker that outlived its parent would hold
    the parent's output directory. Closing the child's copies leaves the parent's lock."""
    for fd in list(_HELD):
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


class DirLock:
    """An exclusive, non-blocking lock on directory ``path`` (a ``.NAME.lock`` file
    beside it, kept so that no two processes can hold locks on different inodes)."""

    def __init__(self, path: Path, *, what: str = "--out"):
        self.path = Path(path)
        self.what = what
        self._fd = None

    def acquire(self) -> DirLock:
        parent = prepare_parent(self.path, what=self.what)
        lock = parent / f".{self.path.name}.lock"
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise OutputError(
                f"{self.what} {self.path}: cannot create the lock {lock} "
                f"({err.strerror or err}); choose a writable location"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(
                f"{self.what} {self.path}: another smc-mj process is writing there "
                f"(lock {lock}); wait for it or choose another --out"
            ) from None
        self._fd = fd
        _HELD.add(fd)
        return self

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            _HELD.discard(self._fd)
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


class RunDir:
    """One run's output directory, written atomically (see the module docstring).

    Use as a context manager: ``with RunDir(out) as tmp: ...write into tmp...;
    rd.commit()``. Leaving the block without :meth:`commit` discards ``tmp``.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.tmp: Path | None = None
        self._lock = DirLock(self.out)
        self.committed = False

    def __enter__(self) -> Path:
        if self.out.exists() and not self.out.is_dir():
            raise OutputError(f"--out {self.out}: is a file, not a directory; choose another path")
        self._lock.acquire()
        try:
            parent = self.out.parent
            for stale in (*parent.glob(f".{self.out.name}.tmp-*"), *parent.glob(f".{self.out.name}.old-*")):
                shutil.rmtree(stale, ignore_errors=True)  # left by a crashed run; we hold the lock
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.tmp-", dir=parent))
            self.tmp.chmod(0o777 & ~_umask())  # as mkdir makes it (mkdtemp: 0o700)
        except BaseException:
            self._lock.release()
            raise
        return self.tmp

    def commit(self) -> Path:
        """Move the finished directory into place (the old one, if any, is removed)."""
        old = None
        if self.out.exists():
            old = self.out.parent / f".{self.out.name}.old-{os.getpid()}"
            os.rename(self.out, old)
        os.rename(self.tmp, self.out)
        _fsync_dir(self.out.parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.committed = True
        return self.out

    def __exit__(self, *exc):
        try:
            if not self.committed and self.tmp is not None:
                shutil.rmtree(self.tmp, ignore_errors=True)
        finally:
            self._lock.release()
