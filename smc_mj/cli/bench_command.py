"""``smc-mj bench``: the closed loop against MuJoCo stepping, render throughput, other tools,
batches and sweeps, as ratios measured in one run; the misses flagged."""

from __future__ import annotations

import sys

from smc_mj.cli.bench_sections import BENCH_CASES, _bench_breakdown, _bench_user_run
from smc_mj.cli.common import _compiled_mode


def _bench_models(names: str) -> set[str]:
    """The models ``--models`` names (comma-separated; empty: every shipped model)."""
    from smc_mj.errors import ConfigError, did_you_mean
    from smc_mj.plants.models import plant_classes

    valid = list(plant_classes())
    asked = [n.strip() for n in names.split(",") if n.strip()]
    for n in asked:
        if n not in valid:
            raise ConfigError(
                f"bench --models: unknown model {n!r}{did_you_mean(n, valid)}; choose from {', '.join(valid)}"
            )
    return set(asked or valid)


SWEEP_CASE = "ch3_pendulum_ude1_dist"


def sweep_runs(duration: float | None) -> tuple[list[str], float]:
    """The overrides of the batch and sweep timings' runs of :data:`SWEEP_CASE` and their
    length [s]: the scenario as shipped, the runs a user sweeps (``duration`` None), or
    runs of ``duration`` judged over the whole run (a run's build and metrics weigh a
    short run more)."""
    from smc_mj.scenario import load_scenario

    if duration is None:
        return [], float(load_scenario(SWEEP_CASE)[0].duration)
    return [f"duration={duration!r}", "metrics.window=[0.0,1e9]"], float(duration)


def cmd_bench(args) -> int:
    """Closed-loop throughput against bare C stepping, and render throughput, in one run."""
    from pathlib import Path

    import numpy as np

    from smc_mj.cli import bench
    from smc_mj.harness import compiled_cover
    from smc_mj.harness.runner import run_closed_loop
    from smc_mj.plants.timers import timers_off
    from smc_mj.scenario import build, load_scenario
    from smc_mj.studies.runs import sweep_batch_worker, sweep_worker

    models = _bench_models(args.models)
    rows = []
    for label, scen in BENCH_CASES:
        spec, path = load_scenario(scen)
        if spec.model not in models:
            continue
        dt = build(spec).plant.timestep
        for every, key in ((10, "every_10"), (1, "every_1")):
            spec, _ = load_scenario(scen, overrides=[f"control_period={every * dt!r}"])
            nstep = int(args.steps)
            duration = nstep * dt
            built = build(spec)
            kwargs = {**built.run_kwargs, "duration": duration}

            def loop(b, kwargs=kwargs):
                run_closed_loop(b.plant, b.controller, **{**kwargs, "x0": b.run_kwargs["x0"]})

            def fresh(spec=spec):
                return build(spec)  # a fresh plant and controller for every repetition, not timed

            with _compiled_mode("1"):
                path, why = compiled_cover.path_for(built)
            # MuJoCo stepping the run's own steps: its states and inputs, taken from the
            # reference path (the ABS rig's run ends when the wheel stops: its steps)
            with _compiled_mode("0"):
                states, inputs = bench.run_periods(lambda: loop(fresh()))
            steps = len(states) * every
            # best of 9 each, in rounds: on a noisy machine a row's figure is its quietest
            # repetition, and the loop and MuJoCo's stepping share the quiet moments
            model = built.plant.model
            t = bench.best_of_each(
                {
                    "loop": (loop, fresh, None),  # as a run gets it (SMC_MJ_COMPILED=auto)
                    "fast": (loop, fresh, lambda: _compiled_mode("1")),  # the compiled paths wherever they apply
                    "bare": (bench.bare_stepper(model, nstep), None, timers_off),
                    "replay": (bench.replay_stepper(model, states, inputs, every), None, timers_off),
                },
                9,  # (5 rounds left a row 0.81 one run in six, its quiet moments unshared)
            )
            t_loop, t_fast, t_bare, t_replay = t["loop"], t["fast"], t["bare"], t["replay"]
            sensors = bool(built.run_kwargs.get("sensors"))
            cap = bench.forward_cap(built.plant.model, every, sensors=sensors)
            ratio, ratio_c = t_bare / t_loop * steps / nstep, t_bare / t_fast * steps / nstep
            of_run = t_replay / min(t_loop, t_fast)
            rows.append(
                {
                    "model": label,
                    "scenario": scen,
                    "control_every": every,
                    "steps": steps,
                    "loop_us_per_step": 1e6 * t_loop / steps,
                    "compiled_us_per_step": 1e6 * t_fast / steps,
                    "bare_us_per_step": 1e6 * t_bare / nstep,
                    "run_steps_us_per_step": 1e6 * t_replay / steps,
                    "ratio": ratio,
                    "ratio_compiled": ratio_c,
                    "of_run_steps": of_run,
                    "compiled_path": path,
                    "not_in_compiled_loop": why,
                    "sensors": sensors,
                    "mujoco_cap": cap,  # what MuJoCo's own work per sample allows, measured
                    "target": bench.TARGETS[key],
                    "shortfall": max(bench.TARGETS[key] / of_run, 1.0),
                }
            )
    print(
        "bare: MuJoCo stepping the model at rest (qpos0, zero input); run_steps: MuJoCo stepping "
        "the run's own steps (each period from the run's state with its inputs held, mujoco.rollout); "
        "ratio: bare against the loop as a run of this length gets it (SMC_MJ_COMPILED=auto); "
        "ratio_compiled: with SMC_MJ_COMPILED=1 (the compiled path named, where it applies); "
        "of_run_steps: run_steps against the faster of the two, which the target judges; "
        "shortfall: the target over of_run_steps"
    )
    print(
        bench.table(
            rows,
            [
                "model",
                "control_every",
                "loop_us_per_step",
                "compiled_us_per_step",
                "bare_us_per_step",
                "run_steps_us_per_step",
                "ratio",
                "ratio_compiled",
                "of_run_steps",
                "compiled_path",
                "target",
                "shortfall",
            ],
        )
    )
    result = {"closed_loop": rows, "breakdown": _bench_breakdown(int(args.steps)), "user_run": _bench_user_run()}
    try:
        from smc_mj.plants.models import make_plant, plant_classes

        result["render"] = []
        for model in [m for m in plant_classes() if m in models]:  # both presets; target: 60 fps
            for preset in ("draft", "report"):
                mjm = make_plant(model, control_period=1e-2).model
                r = bench.render_throughput(mjm, frames=30, preset=preset)
                video = ""
                if preset == "draft":  # the default: the target judges the video as --render makes it
                    r["video_frames_per_s"] = v = bench.video_throughput(mjm, preset=preset)
                    miss = f"  MISSES 60 frames/s by {60 / v:.2f}x" if v < 60 else ""
                    video = f"; a video end to end (overlay, encoded as rendered) {v:6.1f} frames/s{miss}"
                result["render"].append({"model": model, **r})
                print(
                    f"render 640x480 {model:<15} {preset:<6}: {r['frames_per_s']:6.1f} frames/s, "
                    f"encode {1e3 * r['encode_s_per_frame']:.2f} ms/frame, one after the other "
                    f"{r['total_frames_per_s']:6.1f} frames/s{video}"
                )
    except Exception as err:  # noqa: BLE001 - reported, the numbers above stand
        print(f"smc-mj: render benchmark skipped: {' '.join(str(err).split())}", file=sys.stderr)
    # the same sampled loop on the analytic plant with other tools, at matched accuracy
    # RK4 at 10 us (100 steps a sample): within round-off of 1 us at every sample, at a
    # tenth of its cost
    ref = bench.sampled_loop("rk4", 1e-5)
    spec, _ = load_scenario(
        "ch2_ude1_sin_tau1ms",
        overrides=[
            f"control_period={bench.CH2_LOOP['period']!r}",
            f"duration={bench.CH2_LOOP['duration']!r}",
            f"metrics.window=[0.0,{bench.CH2_LOOP['duration']!r}]",
            f"controller.ude.tau={bench.CH2_LOOP['tau']!r}",
        ],
    )
    holder = {}

    def ours(b):
        holder["rec"] = run_closed_loop(b.plant, b.controller, **b.run_kwargs)

    def fresh_ch2():
        return build(spec)  # the MJCF load and the design are not timed (the other tools have neither)

    tools = []
    for label, mode in (("smc_mj (MuJoCo RK4, auto)", "auto"), ("smc_mj (MuJoCo RK4, compiled loop)", "1")):
        with _compiled_mode(mode):
            wall = bench.best_of(ours, 2, prepare=fresh_ch2)
        err = float(np.max(np.abs(holder["rec"].x - ref)))
        tools.append({"tool": label, "tolerance": None, "final_error": err, "wall_s": wall})
    t_ours = min(r["wall_s"] for r in tools)
    for tool in ("solve_ivp", "python-control"):
        tools.append(bench.matched_accuracy(tool, ref))
    for r in tools:
        r["ratio_to_smc_mj"] = r["wall_s"] / t_ours
    print(
        "sampled ch. 2 loop, 2 s at T = 1 ms, all within 1e-3 of an RK4 reference at every sample "
        "(ratio_to_smc_mj: wall time over the faster of ours):"
    )
    print(bench.table(tools, ["tool", "tolerance", "final_error", "wall_s", "ratio_to_smc_mj"]))
    result["other_tools"] = tools
    for r in tools[2:]:
        if r["ratio_to_smc_mj"] < 1.0:
            print(f"target missed: {r['tool']} runs the sampled loop faster ({r['ratio_to_smc_mj']:.2f} of our time)")
    # per-run cost against batch size (mujoco.batch), and process-pool scaling
    import os
    import tempfile
    import time as _time

    from smc_mj.studies import sweep as sweep_mod

    base, sweep_s = sweep_runs(args.sweep_duration)
    sizes = (1, 4, 16, 64)  # the cost per run should fall up to 64

    # on mujoco.batch, the batched path (the compiled loop runs each run alone); best of 2
    # in rounds (one timing of each let the host's noise put 64 above 16 one run in two)
    def batch_of(size: int):
        overrides = [[*base, f"perturbations.0.scale={1.0 + 0.01 * i!r}"] for i in range(size)]
        return lambda: sweep_batch_worker(SWEEP_CASE, overrides, [None] * size)

    t_batch = bench.best_of_each({size: (batch_of(size), None, lambda: _compiled_mode("0")) for size in sizes}, 2)
    per_run = [{"batch": size, "s_per_run": t_batch[size] / size} for size in sizes]
    for r in per_run:
        r["relative_to_batch_1"] = r["s_per_run"] / per_run[0]["s_per_run"]
    print(f"per-run cost against batch size ({SWEEP_CASE}, runs of {sweep_s:g} s, on mujoco.batch, the batched path):")
    print(bench.table(per_run, ["batch", "s_per_run", "relative_to_batch_1"]))
    scaling = {}
    # 16 runs: each worker pays its start-up (imports, the kernels loaded) once, as a real sweep
    # does; over 8 that one-off cost weighed more (1.72x on 2 workers against 1.99x over 16)
    points = [{"perturbations.0.scale": 1.0 + 0.05 * i} for i in range(16)]

    def timed_sweep(workers: int) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = _time.perf_counter()
            sweep_mod.run_sweep(sweep_worker, SWEEP_CASE, points, out=Path(tmp), workers=workers, base_overrides=base)
            return _time.perf_counter() - t0

    jobs = [(SWEEP_CASE, [*base, *sweep_mod.overrides_of(p)], None, p) for p in points]

    def started_sweep(workers: int) -> float:
        """The same runs on a pool whose workers have started (imports, the kernels loaded:
        paid once per worker, which weighs a 16-run sweep but not a long one); the best of
        5 (one 0.6 s timing followed the host: 0.77-0.88 of the target's measure, and with
        3 one run in four of unchanged code gave 0.66 where the others gave 0.83-0.90)."""
        pool = sweep_mod.worker_pool(workers)
        try:
            sweep_mod.dispatch(jobs, sweep_worker, None, SWEEP_CASE, lambda p, r: None, pool=pool)
            return bench.best_of(
                lambda: sweep_mod.dispatch(jobs, sweep_worker, None, SWEEP_CASE, lambda p, r: None, pool=pool),
                5,
            )
        finally:
            pool.shutdown(wait=True)

    started = {}
    for w in (1, os.cpu_count() or 1):
        scaling[w] = timed_sweep(w)
        started[w] = started_sweep(w)
    ws = sorted(scaling)
    ratio_w = scaling[ws[0]] / scaling[ws[-1]]
    ratio_started = started[ws[0]] / started[ws[-1]]
    cores = ws[-1]
    # what the host gives: MuJoCo stepping a run's own steps on every core at once
    spec_s, _ = load_scenario(SWEEP_CASE, overrides=base)
    built_s = build(spec_s)
    with _compiled_mode("0"):  # MuJoCo stepping a run's own steps, as the rows above
        states, inputs = bench.run_periods(
            lambda: run_closed_loop(built_s.plant, built_s.controller, **built_s.run_kwargs)
        )
    every_s = built_s.plant.substeps
    host = bench.host_scaling(built_s.plant.model, states, inputs, every_s, cores)
    scale_target = 0.9 * host
    print(
        f"sweep of {len(points)} runs of {sweep_s:g} s: {scaling[ws[0]]:.2f} s on 1 worker, {scaling[cores]:.2f} s on "
        f"{cores}: scaling {ratio_w:.2f}x with the workers' start-up; once started {started[ws[0]]:.2f} s, "
        f"{started[cores]:.2f} s: {ratio_started:.2f}x (target 0.9 of the host's own {host:.2f}x, MuJoCo stepping "
        f"a run's steps on {cores} threads at once against one: {scale_target:.2f}x once started)"
    )
    result["batch"] = per_run
    result["sweep_run_s"] = sweep_s
    result["sweep_scaling"] = {
        "seconds": scaling,
        "ratio": ratio_w,
        "started_seconds": started,
        "started_ratio": ratio_started,
        "host_scaling": host,
        "target": scale_target,
    }
    # runs/s against cores x bare stepping (target >= 0.8): the same 16 runs on every
    # core, as auto gives them and with the compiled loop (each run one per process)
    t_bare_run = bench.replay_stepping_time(built_s.plant.model, states, inputs, every_s)
    throughput = {"auto": scaling[cores]}
    with _compiled_mode("1"):
        throughput["compiled"] = timed_sweep(cores)
        throughput["compiled, started"] = started_sweep(cores)
    of_bare = {k: len(points) * t_bare_run / (cores * t) for k, t in throughput.items()}
    print(
        f"sweep of {len(points)} runs on {cores} workers against {cores} x MuJoCo stepping a run's steps "
        f"({t_bare_run:.3g} s a run): "
        + ", ".join(f"{k} {throughput[k]:.2f} s, {of_bare[k]:.2f}" for k in throughput)
        + " (target 0.8 once started)"
    )
    result["sweep_throughput"] = {"seconds": throughput, "bare_s_per_run": t_bare_run, "of_bare": of_bare}
    from smc_mj.harness.compiled_cover import AUTO_MIN_SAMPLES

    for r in rows:
        best = r["of_run_steps"]
        where = f"{r['model']} control every {r['control_every']} step(s)"
        if best < r["target"]:
            why = f"; not in the compiled loop: {r['not_in_compiled_loop']}" if r["not_in_compiled_loop"] else ""
            cap = ""
            c = r["mujoco_cap"]
            if r["compiled_path"] == "loop" and r["sensors"]:
                cap = (
                    f"; what caps it: MuJoCo's own work allows {c['cap']:.2g} (per sample, "
                    f"{r['control_every']} step(s) of {c['step_us']:.3g} us whose first starts from the "
                    f"sensors' forward pass, and the stages ctrl and the forces reach once u is known, again: "
                    f"{c['skip_us']:.3g} us), the rest is the loop's own work"
                )
            print(
                f"target missed: {where}: {best:.3g} of MuJoCo stepping the run's steps "
                f"({r['compiled_path']} path; {r['ratio_compiled']:.3g} of bare at rest) < {r['target']} "
                f"(x{r['shortfall']:.2f} short){why}{cap}"
            )
        elif r["ratio"] < r["ratio_compiled"] * 0.9:
            print(
                f"note: {where}: {r['ratio']:.3g} of bare as a run of {args.steps // r['control_every']} samples "
                f"gets it (auto takes the compiled loop from {AUTO_MIN_SAMPLES} samples, where loading it pays "
                f"off); {r['ratio_compiled']:.3g} with SMC_MJ_COMPILED=1"
            )
    if max(of_bare.values()) < 0.8:
        print(
            f"target missed: sweep runs/s {max(of_bare.values()):.2f} of {cores} x MuJoCo stepping a run's steps < 0.8 "
            f"(x{0.8 / max(of_bare.values()):.2f} short)"
        )
    for prev, r in zip(per_run, per_run[1:], strict=False):
        if r["s_per_run"] > prev["s_per_run"]:
            print(
                f"target missed: the cost per run rises from batch {prev['batch']} to {r['batch']} "
                f"(x{r['s_per_run'] / prev['s_per_run']:.2f})"
            )
    if ratio_started < scale_target:
        print(
            f"target missed: sweep scaling once started {ratio_started:.2f}x < {scale_target:.2f}x, 0.9 of the "
            f"host's own {host:.2f}x on {cores} cores (x{scale_target / ratio_started:.2f} short)"
        )
    from smc_mj.atomic import prepare_parent, write_json

    out = Path(args.out)
    prepare_parent(out, what="bench --out")
    write_json(out, result)
    print(f"wrote {out}")
    return 0
