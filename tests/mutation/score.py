"""The mutation score: apply each curated mutation of ``mutations.toml`` to a temporary
copy of the project and require the default suite to fail on it.

Per mutation only the tests that execute the mutated line run (coverage contexts of one
traced run of the mutations' test pools, as mutmut selects them), stopping at the first
failure; a mutation in code coverage cannot trace (numba kernels, MJCF files) runs its
whole pool; a mutated numba kernel has its source records rewritten, as its author would
(so that the suite meets the mutated law, not a stale-record check). Prints the score and
the survivors; exits 1 on any survivor.

    python tests/mutation/score.py [--only ID ...] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LIST = Path(__file__).with_name("mutations.toml")
IGNORED = (".git", "renders", "site", "__pycache__", ".hypothesis", ".pytest_cache", "*.egg-info", ".ruff_cache")


@dataclass(frozen=True)
class Mutation:
    id: str
    file: str
    find: str
    replace: str
    pool: tuple[str, ...]
    traced: bool = True

    def line(self, text: str) -> int:
        """The 1-based line of the (single) occurrence of ``find`` in ``text``."""
        return text[: text.index(self.find)].count("\n") + 1


def load(path: Path = LIST) -> list[Mutation]:
    """The mutations, each checked: ``find`` occurs exactly once and differs from ``replace``."""
    muts = []
    for m in tomllib.loads(path.read_text())["mutation"]:
        mut = Mutation(**{**m, "pool": tuple(m["pool"])})
        text = (ROOT / mut.file).read_text()
        if text.count(mut.find) != 1 or mut.find == mut.replace:
            raise SystemExit(f"{path}: mutation {mut.id}: 'find' must occur exactly once in {mut.file}")
        muts.append(mut)
    ids = [m.id for m in muts]
    if len(set(ids)) != len(ids):
        raise SystemExit(f"{path}: mutation ids repeat")
    return muts


def _copy(dest: Path) -> None:
    """The project in ``dest``, its ``smc_mj.models``/``smc_mj.scenarios`` resolving to the
    copy's ``models/`` and ``scenarios/`` (so an MJCF mutation is what the copy loads)."""
    shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(*IGNORED), symlinks=True)
    for data in ("models", "scenarios"):
        link = dest / "smc_mj" / data
        if not link.exists():
            link.symlink_to(dest / data, target_is_directory=True)


def _pytest(copy: Path, env: dict, *args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:cacheprovider", "-m", "not slow", *args]
    return subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)


def _coverage_map(copy: Path, env: dict, muts: list[Mutation]) -> dict[str, list[str]]:
    """``mutation id -> the test node ids that execute its line`` (traced mutations only)."""
    from coverage import CoverageData

    pools = sorted({p for m in muts if m.traced for p in m.pool})
    if not pools:
        return {}
    data_file = copy / ".coverage.mutation"
    res = _pytest(
        copy,
        {**env, "COVERAGE_FILE": str(data_file)},
        "-n",
        "2",
        "--cov=smc_mj",
        "--cov-context=test",
        "--cov-report=",
        *pools,
    )
    if res.returncode not in (0, 1):
        raise SystemExit(f"the traced run of the pools failed to run (rc {res.returncode}):\n{res.stdout[-3000:]}")
    cov = CoverageData(basename=str(data_file))
    cov.read()
    out = {}
    for m in muts:
        if not m.traced:
            continue
        path = str((copy / m.file).resolve())
        by_line = cov.contexts_by_lineno(path)
        line = m.line((copy / m.file).read_text())
        nodes = sorted({c.split("|")[0] for c in by_line.get(line, []) if c})
        out[m.id] = [n for n in nodes if any(n.startswith(p.split("::")[0]) for p in m.pool)]
    return out


def run(muts: list[Mutation], *, keep: Path | None = None) -> int:
    tmp = Path(tempfile.mkdtemp(prefix="smc_mj_mutation_")) if keep is None else keep
    copy = tmp / "project"
    if not copy.exists():
        _copy(copy)
    env = {
        **os.environ,
        "PYTHONPATH": str(copy),
        "NUMBA_CACHE_DIR": str(tmp / "numba"),
        "SMC_MJ_CACHE": str(tmp / "cache"),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    t0 = time.monotonic()
    selected = _coverage_map(copy, env, muts)
    print(f"mutation score: {len(muts)} mutations; tests selected by coverage in {time.monotonic() - t0:.0f} s")
    survivors = []
    try:
        for m in muts:
            target = copy / m.file
            original = target.read_text()
            tests = list(m.pool) if not m.traced else selected.get(m.id, [])
            if not tests:
                survivors.append((m, "no test of its pool executes the mutated line"))
                print(f"  SURVIVED {m.id}: no test of its pool executes {m.file}:{m.line(original)}")
                continue
            target.write_text(original.replace(m.find, m.replace))
            t1 = time.monotonic()
            try:
                res = _pytest(copy, env, "-n0", "-x", *tests)
            finally:
                target.write_text(original)
            took = time.monotonic() - t1
            if res.returncode == 1:
                failed = next((ln for ln in res.stdout.splitlines() if ln.startswith("FAILED")), "a test failed")
                print(f"  killed   {m.id} ({len(tests)} tests selected, {took:.0f} s): {failed[:150]}")
            else:
                survivors.append((m, f"pytest rc {res.returncode}"))
                print(f"  SURVIVED {m.id} ({len(tests)} tests, rc {res.returncode}): {res.stdout[-400:]}")
    finally:
        if keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    killed = len(muts) - len(survivors)
    print(f"mutation score: {killed}/{len(muts)} = {100.0 * killed / len(muts):.0f} % killed")
    for m, why in survivors:
        print(f"survivor: {m.id} ({m.file}): {why}")
    return 1 if survivors else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="the mutation ids to run (default: all)")
    ap.add_argument("--keep", type=Path, help="work in (and keep) this directory")
    args = ap.parse_args(argv)
    muts = load()
    if args.only:
        unknown = sorted(set(args.only) - {m.id for m in muts})
        if unknown:
            raise SystemExit(f"--only: unknown {unknown}; valid: {', '.join(m.id for m in muts)}")
        muts = [m for m in muts if m.id in args.only]
    return run(muts, keep=args.keep)


if __name__ == "__main__":
    sys.exit(main())
