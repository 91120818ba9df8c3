"""Whether the numba kernels' on-disk cache can be trusted.

numba checks a cached function against its own source file only (numba/numba#6845; #8396
would extend the check to the files it calls into), so a kernel compiled from
``_substeps.py`` that inlines a helper of ``_substeps_laws.py`` would stay in the cache,
stale, after the helper changed. Each kernel module therefore records, in its own text, the
SHA-256 of the kernel modules it calls into (``SOURCES_SHA256 = "..."``, :data:`CALLS`): a
change there makes the record wrong until it is rewritten, and rewriting it changes the
module's own file, which is what invalidates its cache. While a record does not match, the
module compiles with the cache off (:func:`cache_valid`: correct, only slower to start), and
``tests/test_compiled.py`` fails until the records are rewritten
(``python -m smc_mj.harness._substeps_sources``). Reads files only: no numba import here.
"""

from __future__ import annotations

import functools
import hashlib
import re
import sys
from pathlib import Path

#: each kernel module and the kernel modules whose code its compiled functions contain
CALLS = {"_substeps_laws": ("_substeps_c",), "_substeps": ("_substeps_c", "_substeps_laws")}
_RECORD = re.compile(r'^SOURCES_SHA256 = "([0-9a-f]*)"', re.M)


def _path(module: str) -> Path:
    return Path(__file__).with_name(f"{module}.py")


def digest(module: str) -> str:
    """The SHA-256 of the sources ``module`` calls into (:data:`CALLS`), each named."""
    h = hashlib.sha256()
    for dep in CALLS[module]:
        h.update(dep.encode() + b"\0" + _path(dep).read_bytes() + b"\0")
    return h.hexdigest()


def recorded(module: str) -> str | None:
    """The digest ``module``'s text records (``None`` where it records none)."""
    m = _RECORD.search(_path(module).read_text(encoding="utf-8"))
    return m.group(1) if m else None


@functools.cache
def cache_valid(module: str) -> bool:
    """Whether ``module``'s compiled functions may be cached on disk: its record matches the
    sources it calls into as they are now (``False`` where a source is not on disk, e.g. an
    install of compiled bytecode alone)."""
    try:
        return recorded(module) == digest(module)
    except OSError:
        return False


def rewrite() -> list[str]:
    """Every record rewritten to the sources as they are (callees first: a module's record
    covers the text of the modules it calls, records included); the modules changed."""
    changed = []
    for module in CALLS:  # ordered callees first
        path, want = _path(module), digest(module)
        text = path.read_text(encoding="utf-8")
        if _RECORD.search(text) is None:
            raise SystemExit(f"{path}: no SOURCES_SHA256 line to rewrite")
        new = _RECORD.sub(f'SOURCES_SHA256 = "{want}"', text, count=1)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed.append(module)
    cache_valid.cache_clear()
    return changed


if __name__ == "__main__":
    done = rewrite()
    print("rewrote " + ", ".join(done) if done else "records match", file=sys.stderr)
