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
        from smc_mj.harness import compiled_loop

        sections.append((compiled_loop, "kernel_call", "compiled loop (kernel: all of a sample, and C)"))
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


USER_RUN_CASE = "ch3_pendulum_ude2_dist"  # the README's main job

_FLOOR = (
    "import sys, mujoco\n"
    "m = mujoco.MjModel.from_xml_path(sys.argv[1])\n"
    "d = mujoco.MjData(m)\n"
    "mujoco.mj_step(m, d, nstep=int(sys.argv[2]))\n"
)


def _bench_user_run(scenario: str = USER_RUN_CASE, *, repeats: int = 3) -> dict:
    """A run as a user runs it: ``smc-mj --quiet run SCENARIO`` as a whole process (start-up,
    imports, design, the loop, the five plots; no video), with the design store empty (a
    first run) and filled (every later one), against the run's *physics floor*: a process
    that starts Python, imports mujoco, loads the MJCF and steps the run's physics steps in
    C. Medians of ``repeats``, taken in turns; ``of_floor`` is the floor over the run."""
    import os
    import statistics
    import subprocess
    import sys
    import tempfile
    import time

    from smc_mj.scenario import load_scenario
    from smc_mj.scenario.schema import mjcf_file
    from smc_mj.shipped import models_dir

    spec, path = load_scenario(scenario)
    xml = str(models_dir() / f"{spec.model}.xml") if not spec.mjcf else str(mjcf_file(spec.model))
    import mujoco

    steps = int(round(spec.duration / mujoco.MjModel.from_xml_path(xml).opt.timestep))

    def timed(cmd, env) -> float:
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True)
        return time.perf_counter() - t0

    times: dict[str, list[float]] = {"first": [], "later": [], "floor": []}
    with tempfile.TemporaryDirectory() as tmp:
        run = [sys.executable, "-m", "smc_mj.cli", "--quiet", "run", str(path), "--out", f"{tmp}/out"]
        for i in range(repeats):
            cold = {**os.environ, "SMC_MJ_CACHE": f"{tmp}/cache{i}"}  # an empty store
            times["first"].append(timed(run, cold))
            times["later"].append(timed(run, cold))  # the same store, filled by the first
            times["floor"].append(timed([sys.executable, "-c", _FLOOR, xml, str(steps)], os.environ))
    med = {k: statistics.median(v) for k, v in times.items()}
    out = {
        "scenario": scenario,
        "physics_steps": steps,
        "seconds": med,
        "of_floor": {k: med["floor"] / med[k] for k in ("first", "later")},
    }
    print(
        f"a run as a user runs it (smc-mj --quiet run {scenario}, {steps} physics steps, medians of {repeats}): "
        f"first run {med['first']:.2f} s, later runs {med['later']:.2f} s (the designs stored), physics floor "
        f"{med['floor']:.2f} s: {out['of_floor']['first']:.2f} and {out['of_floor']['later']:.2f} of the floor"
    )
    return out
