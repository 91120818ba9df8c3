"""``smc-mj list`` and ``run``: the shipped scenarios and models, and one scenario run into its
output directory (metrics, trajectory, plots, video, checks)."""

from __future__ import annotations

import sys

from smc_mj.cli.common import _close_bar, _progress
from smc_mj.errors import ConfigError


def cmd_list(args) -> int:
    """The shipped scenarios and models."""
    from smc_mj.plants.registry import summaries
    from smc_mj.scenario import list_scenarios

    scen = list_scenarios()
    models = list(summaries().items())  # read from the sources: no mujoco import
    width = max(len(n) for n, _ in [*scen, *models]) + 2
    plain = lambda text: text.replace("``", "").replace(":class:", "").replace("`", "")  # noqa: E731
    print("scenarios:")
    for name, desc in scen:
        print(f"  {name:<{width}} {plain(desc)}")
    print("models:")
    for name, desc in models:
        print(f"  {name:<{width}} {plain(desc)}")
    return 0


def cmd_run(args) -> int:
    """Run one scenario and write its outputs (atomically: the run directory appears
    complete or not at all, and holds this run's files only)."""
    from pathlib import Path

    from smc_mj.atomic import RunDir
    from smc_mj.scenario import build, load_scenario

    overrides = list(args.set or [])
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    spec, path = load_scenario(args.scenario, overrides=overrides)
    built = build(spec, where=str(path))
    out = Path(args.out or Path("renders") / path.stem)
    rd = RunDir(out)
    with rd as tmp:
        code, lines = _run_into(tmp, args, spec, path, built, overrides)
        rd.commit()
    for line in lines:
        print(line)
    print(f"wrote {out}")
    return code


def _run_into(out, args, spec, path, built, overrides) -> tuple[int, list[str]]:
    """Run ``built`` and write every output into the directory ``out``; return the exit
    code and the summary lines to print once the directory is in place."""
    import hashlib
    from importlib import metadata

    import numpy as np

    from smc_mj.atomic import strict_json, write_json
    from smc_mj.errors import ModelError, PlantDiverged
    from smc_mj.harness import metrics as metrics_mod
    from smc_mj.harness.runner import run_analytic, run_closed_loop
    from smc_mj.outputs.plots import plot_run
    from smc_mj.scenario import model_states, run_units

    manifest = {
        "scenario": str(path),
        "scenario_sha256": hashlib.sha256(
            strict_json(spec.model_dump(mode="json"), indent=None, sort_keys=True).encode()
        ).hexdigest(),
        "seed": spec.seed,
        "overrides": overrides,
        "versions": {p: metadata.version(p) for p in ("smc_mj", "mujoco", "numpy", "control", "scipy", "dm-control")},
        "gl_backend": None,
        "ffmpeg": None,
        "disturbance_labels": built.labels,
        "plant": "analytic" if built.analytic else "mujoco",
    }
    controller = {"type": built.spec.controller.type, "label": built.family.label(built.spec.controller)}
    manifest["controller"] = controller
    result = {
        "scenario": path.stem,
        "description": spec.description,
        "controller": controller,
        "status": "ok",
        "disturbances": built.labels,
        "thesis": {
            "table": spec.metrics.thesis_table,
            "row": spec.metrics.thesis_row,
            "column": spec.metrics.thesis_column,
            "metric": spec.metrics.thesis_metric,
            "columns": spec.metrics.thesis_columns,
        },
        "actuators": actuator_summary(built),
        "assumptions": {"mode": spec.assumptions, "violations": [v.as_dict() for v in built.violations]},
    }
    diverged = None
    try:
        run = run_analytic if built.analytic else run_closed_loop
        rec = run(built.plant, built.controller, progress=_progress(path.stem), **built.run_kwargs)
    except PlantDiverged as err:
        diverged, rec = err, err.record
    except (ConfigError, ModelError) as err:  # the design met a condition it cannot handle
        _close_bar()
        raise type(err)(f"{path}: {err}") from None
    _close_bar()
    lines = []
    if rec is not None:
        manifest["loop_path"] = rec.path  # which implementation ran it (Record.path)
    from smc_mj.scenario import bound_for

    bnd = bound_for(built, rec)  # once: metrics and report
    units = run_units(built, bnd)
    arrays = rec.arrays() if rec is not None else None
    xm = model_states(built, rec.t, rec.ref) if rec is not None else None
    if xm is not None:
        arrays["x_model"] = xm
    if arrays is not None:
        np.savez(out / "trajectory.npz", **arrays)
        if args.format:
            from smc_mj.outputs.tables import write_record

            write_record(arrays, out, args.format, state_names=tuple(built.view.names))
        mt = spec.metrics
        plot_run(
            arrays,
            out,
            state_names=built.view.names,
            state_units=built.view.units,
            input_unit=units["rms_u"],
            sigma_unit=units["rms_sigma"],
            model_states=xm,
            title=spec.description,
            set_point=mt.x1_reference if "x1_reference" in mt.model_fields_set else None,
        )
    if diverged is not None:
        print(f"smc-mj: {diverged}", file=sys.stderr)
        result.update(
            status="diverged",
            metrics={},
            checks=[],
            diverged={"time": diverged.time, "joint": diverged.joint, "message": str(diverged)},
        )
        manifest["status"] = "diverged"
        write_json(out / "metrics.json", result)
        write_json(out / "manifest.json", manifest)
        return 1, lines
    from smc_mj.scenario import checks_of, judged

    with np.errstate(all="ignore"):
        m, verdict = judged(built, rec, bound=bnd)
    checks = checks_of(built, m, verdict)
    result["metrics"] = metrics_mod.applicable(m)  # NaN: the metric does not apply to the run
    result["units"] = {k: units[k] for k in result["metrics"] if k in units}
    result["checks"] = [{"check": c, "passed": ok, "value": v} for c, ok, v in checks]
    if bnd is not None:
        result["bound"] = {
            "source": bnd.source,
            "order": bnd.order,
            "allowance": bnd.allowance,
            "mu": "declared" if bnd.mu is not None else "measured",
            "margin_e_tilde": m["margin_e_tilde"],
            "margin_sigma": m["margin_sigma"],
            "margin_tracking": m["margin_tracking"],
            "inputs": dict(bnd.inputs),
            "within_bound": m["within_bound"],
            **({} if verdict is None else verdict.as_dict()),
        }
    if not all(ok for _, ok, _ in checks):
        result["status"] = "check failed"
    if args.render and built.analytic:
        print(f"smc-mj: render skipped: {spec.model} is an analytic model with nothing to show", file=sys.stderr)
    elif args.render:
        from smc_mj.outputs import gl
        from smc_mj.outputs.render import RenderUnavailable, force_arrows, render_run

        manifest["gl_backend"] = gl.BACKEND
        if gl.NOTE and not gl.BLOCKED:
            print(f"smc-mj: note: {gl.NOTE}", file=sys.stderr)
            manifest["gl_note"] = gl.NOTE
        forces = force_arrows(built.plant, built.run_kwargs["disturbances"])
        try:
            result["video"] = render_run(
                built.plant,
                arrays,
                out / "video.mp4",
                forces=forces,
                label=f"render {path.stem}",
                units={"sigma": units["rms_sigma"], "u": units["rms_u"]},
                preset=args.render_quality,
                **built.plant.render_options(arrays),
            )
            from smc_mj.outputs.render import ffmpeg_path

            manifest["ffmpeg"] = ffmpeg_path()
        except RenderUnavailable as err:
            print(f"smc-mj: render skipped: {err}", file=sys.stderr)
            manifest["render"] = f"skipped: {err}"
            manifest["gl_backend"] = None
    write_json(out / "metrics.json", result)
    manifest["status"] = result["status"]
    write_json(out / "manifest.json", manifest)
    eid = "rms_e_tilde_eid" in result["metrics"]  # the EID's own truth first, the projection named
    shown = ("rms_sigma", "ub_sigma", "rms_tracking", "rms_e_tilde_eid", "ub_e_tilde_eid", "eid_residual")
    for k in shown + ("rms_e_tilde", "ub_e_tilde", "rms_u", "initial_u", "chattering"):
        if k in result["metrics"]:
            note = "  (matched projection B+(x' - A x - B u))" if eid and k in ("rms_e_tilde", "ub_e_tilde") else ""
            lines.append(f"  {k:<15} {metrics_mod.with_unit(m[k], units[k])}{note}")
    if bnd is not None:
        sig = f", |sigma| {m['margin_sigma']:.3g}" if np.isfinite(m["margin_sigma"]) else ""
        if np.isfinite(m["margin_tracking"]):
            sig += f", tracking {m['margin_tracking']:.3g}"
        said = verdict.line() if verdict is not None else ""
        if verdict is not None and verdict.verdict == "violated":
            said = _red(said + ("" if spec.metrics.bounds == "enforce" else ' (bounds = "report": fails nothing)'))
        lines.append(
            f"  bound {bnd.source}: |{'d_e - d_e_hat' if eid else 'e~'}| at {m['margin_e_tilde']:.3g}{sig} "
            "of the bound "
            f"(mu {m['mu']:.3g}, {'declared' if bnd.mu is not None else 'measured'}): {said}"
        )
    if m.get("within_limits") is not None:
        act = result["actuators"]
        lines.append(
            f"  actuators {act['mode']}: demand peak "
            f"{metrics_mod.with_unit(m['peak_u_demand'], units['rms_u'])} in range "
            f"{act['range']}: {'within' if m['within_limits'] else 'OUTSIDE'} "
            f"({100 * m['limit_fraction']:.3g} % of samples past the limit)"
        )
    for c, ok, v in checks:
        lines.append(f"  check {c:<28} {'pass' if ok else 'FAIL'} ({v:.4g})")
    for v in built.violations:  # assumptions = "warn": built outside them on purpose
        lines.append(f"  outside {v.line()}")
    return (0 if all(ok for _, ok, _ in checks) else 1), lines


def actuator_summary(built) -> dict:
    """``mode`` (hardware / ideal), the driven ``actuators`` and their hardware ``range``
    in command space (``[lo, hi]`` per input, ``None`` for a free side or no hardware)."""
    import numpy as np

    lim = built.limits
    rng = (
        None
        if lim is None
        else [
            [None if not np.isfinite(a) else float(a), None if not np.isfinite(b) else float(b)]
            for a, b in zip(lim.lo, lim.hi, strict=True)
        ]
    )
    return {
        "mode": built.actuators,
        "names": list(lim.names) if lim is not None else [],
        "range": rng,
        "moves_with_driver": bool(lim is not None and lim.offset is not None),
    }


def _red(text: str) -> str:
    """``text`` in red on a terminal (ANSI), plain when the output is piped."""
    return f"\033[31m{text}\033[0m" if sys.stdout.isatty() else text
