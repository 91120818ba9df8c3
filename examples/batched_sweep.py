"""A batched robustness sweep from Python: the chapter 3 pendulum's pole mass drawn 16
times from uniform(1.0, 2.5), the runs advanced together on ``mujoco.batch`` in chunks
(one per worker), the table read back and its worst case printed.

The same machinery as ``smc-mj sweep`` (resumable: run it twice and the second call
finds every run done).

    python examples/batched_sweep.py [--duration 6] [--samples 16] [--out renders/example_sweep]
"""

from __future__ import annotations

import argparse
import os

from smc_mj.studies import sweep
from smc_mj.studies.runs import sweep_batch_worker, sweep_worker

SCENARIO = "ch3_pendulum_ude1_dist"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated seconds per run")
    ap.add_argument("--samples", type=int, default=16, help="pole-mass draws")
    ap.add_argument("--out", default="renders/example_sweep", help="the sweep directory")
    args = ap.parse_args(argv)
    points = sweep.expand([sweep.parse_vary("perturbations.0.scale=uniform(1.0,2.5)")], samples=args.samples, seed=0)
    base = [f"duration={args.duration!r}", f"metrics.window=[{args.duration / 3!r},{args.duration!r}]"]
    workers = min(2, os.cpu_count() or 1)
    table = sweep.run_sweep(
        sweep_worker,
        SCENARIO,
        points,
        out=args.out,
        workers=workers,
        base_overrides=base,
        batch=-(-len(points) // workers),  # one mujoco.batch chunk per worker
        batch_worker=sweep_batch_worker,
    )
    rows = sweep.read_table(table)
    ok = [r for r in rows if r["status"] == "ok"]
    worst = max(ok, key=lambda r: float(r["rms_tracking"]))
    print(
        f"{len(rows)} runs, {len(ok)} ok; worst rms tracking {float(worst['rms_tracking']):.4g} rad at pole-mass "
        f"scale {float(worst['in:perturbations.0.scale']):.3f}"
    )
    print(f"wrote {table}")
    return {
        "runs": len(rows),
        "ok": len(ok),
        "worst": float(worst["rms_tracking"]),
        "worst_scale": float(worst["in:perturbations.0.scale"]),
    }


if __name__ == "__main__":
    main()
