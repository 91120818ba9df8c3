"""The benchmark's cases, its measured per-section breakdown of one loop, and the kernels' first
calls in fresh processes (``smc-mj bench``)."""

from __future__ import annotations

import sys

from smc_mj.cli.common import _compiled_mode

BENCH_CASES = (
    ("msd", "ch2_ude2_sin"),
    ("cartpole", "ch3_pendulum_ude2_dist"),
    ("flexible_joint", "ch2_flexible_joint_tau1ms"),
    ("ecp220", "ch6_ecp220_T10ms_order2"),
    ("cartpole (EID)", "mm_cartpole_eid"),
    ("abs_rig", "ch4_abs_case1_nominal"),
    ("vehicle", "ch5_steering_slc_case1_mu0p5"),
)
BREAKDOWN_CASE = "mm_cartpole_eid"  # the body force written before every physics step


def _bench_breakdown(nstep: int) -> dict:
    """Where :data:`BREAKDOWN_CASE`'s loop (control every 10 physics steps) spends its time,
    measured (:func:`smc_mj.cli.bench.section_breakdown`), in us per control sample, on the
    reference path and on the compiled path (:mod:`smc_mj.harness.compiled_loop` where it covers
    the run, else :mod:`smc_mj.harness.compiled`'s substeps)."""
    from smc_mj.harness import compiled

    out = {}
    for mode, label in (("0", "reference"), ("1", "compiled")):
        if mode == "1" and not compiled.available():
            print("smc-mj: compiled substeps unavailable here (numba did not load)", file=sys.stderr)
            continue
        with _compiled_mode(mode):
            out[label] = _bench_sections(nstep, label)
    if "compiled" in out:
        ref, fast = out["reference"]["us_per_sample"], out["compiled"]["us_per_sample"]
        out["speedup"] = ref / fast
        out["first_call_s"] = {"cached": _kernel_first_call(cold=False), "compiling": _kernel_first_call(cold=True)}
        out["loop_first_call_s"] = {
            "cached": _kernel_first_call(cold=False, kernel="loop"),
            "compiling": _kernel_first_call(cold=True, kernel="loop"),
        }
        print(
            f"compiled: {ref:.0f} -> {fast:.0f} us per sample ({ref / fast:.2f}x); "
            f"the substeps kernel's first call in a process {out['first_call_s']['cached']:.2f} s with the "
            f"on-disk cache, {out['first_call_s']['compiling']:.2f} s compiling (a first run "
            f"after an install); the compiled loop's first run {out['loop_first_call_s']['cached']:.2f} s "
            f"cached, {out['loop_first_call_s']['compiling']:.2f} s compiling"
        )
    return out


_FIRST_CALLS = {
    # the compiled substeps' first period (the breakdown case's channels)
    "substeps": (
        "import numpy as np\n"
        "from smc_mj.scenario import build, load_scenario\n"
        "from smc_mj.harness.disturbances import DisturbanceSet\n"
        f"b = build(load_scenario({BREAKDOWN_CASE!r})[0])\n"
        "d = DisturbanceSet(b.plant, list(b.run_kwargs['disturbances']), rng=np.random.default_rng(0))\n"
        "d.set_state(np.zeros((1, 4)))\n"
        "t = time.perf_counter()\n"
        "from smc_mj.harness.compiled import CompiledSubsteps\n"
        "CompiledSubsteps(b.plant, d).step(0.0)\n"
    ),
    # the compiled loop's first run (ten samples of the ch. 2 example)
    "loop": (
        "import os\n"
        "os.environ['SMC_MJ_COMPILED'] = '1'\n"
        "from smc_mj.harness.runner import run_closed_loop\n"
        "from smc_mj.scenario import build, load_scenario\n"
        "b = build(load_scenario('ch2_ude2_sin', overrides=['duration=1e-3', 'metrics.window=[0.0,1e-3]'])[0])\n"
        "t = time.perf_counter()\n"
        "run_closed_loop(b.plant, b.controller, **b.run_kwargs)\n"
    ),
}


def _kernel_first_call(*, cold: bool, kernel: str = "substeps") -> float:
    """Seconds a compiled ``kernel``'s first call (:data:`_FIRST_CALLS`) takes in a fresh
    process (numba's import, the kernel's load or, ``cold``, its compilation into an empty
    cache)."""
    import os
    import subprocess
    import tempfile

    code = "import time\n" + _FIRST_CALLS[kernel] + "print(time.perf_counter() - t)\n"
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, **({"NUMBA_CACHE_DIR": tmp} if cold else {})}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def _bench_sections(nstep: int, label: str) -> dict:
    import mujoco

    from smc_mj.cli import bench
    from smc_mj.control.controllers.smc import SlidingModeController
    from smc_mj.harness import compiled
    from smc_mj.harness.compiled import CompiledSubsteps
    from smc_mj.harness.disturbances import DisturbanceSet
    from smc_mj.harness.runner import _MujocoBackend, run_closed_loop
    from smc_mj.plants.mujoco_plant import MujocoPlant
    from smc_mj.scenario import build, load_scenario

    spec, _ = load_scenario(BREAKDOWN_CASE)
    dt = build(spec).plant.timestep
    spec, _ = load_scenario(BREAKDOWN_CASE, overrides=[f"control_period={10 * dt!r}"])
    built = build(spec)
    samples = max(nstep // 10, 1)
    sections = [
        (mujoco, "mj_step", "physics (C, mj_step)"),
        (mujoco, "mj_forward", "truth and sensors (C, mj_forward)"),
        (SlidingModeController, "update", "controller"),
        (DisturbanceSet, "write_control", "channels"),
        (DisturbanceSet, "apply_forces", "channels"),
        (MujocoPlant, "step", "substep loop (Python)"),
        (MujocoPlant, "check", "divergence check"),
        (_MujocoBackend, "apply", "ground truth (Python)"),
        (_MujocoBackend, "measure", "measurement (Python)"),
        (CompiledSubsteps, "step", "compiled substeps (kernel and C)"),
    ]
    if compiled.available():
        import smc_mj.harness._substeps as kernels

        sections.append((kernels, "run_sample_loop", "compiled loop (kernel: all of a sample, and C)"))
    run_closed_loop(built.plant, built.controller, **{**built.run_kwargs, "duration": 10 * dt})
    spent = bench.section_breakdown(
        lambda: run_closed_loop(built.plant, built.controller, **{**built.run_kwargs, "duration": samples * 10 * dt}),
        sections,
    )
    total = spent["total"]
    rows = [
        {"section": k, "us_per_sample": 1e6 * v / samples, "share": v / total}
        for k, v in sorted(spent.items(), key=lambda kv: -kv[1])
        if k != "total"
    ]
    print(
        f"where the time goes, {BREAKDOWN_CASE} (control every 10 physics steps, {label} "
        f"path, {1e6 * total / samples:.0f} us per sample, measured):"
    )
    print(bench.table(rows, ["section", "us_per_sample", "share"]))
    return {
        "scenario": BREAKDOWN_CASE,
        "control_every": 10,
        "samples": samples,
        "path": label,
        "us_per_sample": 1e6 * total / samples,
        "sections": rows,
    }
