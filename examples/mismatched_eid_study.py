"""A mismatched-disturbance study with the EID: the arm torque on the Quanser flexible
joint enters where the motor cannot act directly, so plain SMC and a UDE on the
surface leave a tracking error that the EID (chapter 4's equivalent input disturbance,
estimated by a first-order low-pass filter) removes; then the EID's error as the
disturbance grows.

It uses the library's scenario API (the same files ``smc-mj run`` reads), with the
disturbance's amplitude as an override.

    python examples/mismatched_eid_study.py [--duration 6]
"""

from __future__ import annotations

import argparse

from smc_mj.harness.runner import run_closed_loop
from smc_mj.scenario import build, load_scenario, run_metrics

CASES = ("mm_flexible_joint_smc", "mm_flexible_joint_ude", "mm_flexible_joint_eid")


def metrics(name: str, duration: float, extra=()) -> tuple[dict, str]:
    """The metrics of one scenario shortened to ``duration`` (scored over its second
    half), and the unit of its input."""
    spec, path = load_scenario(
        name, overrides=[f"duration={duration!r}", f"metrics.window=[{duration / 2!r},{duration!r}]", *extra]
    )
    built = build(spec, where=str(path))
    rec = run_closed_loop(built.plant, built.controller, **built.run_kwargs)
    return run_metrics(built, rec), built.view.input_units[0]


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=6.0, help="simulated seconds per run")
    args = ap.parse_args(argv)
    out: dict = {"controllers": {}, "amplitudes": {}}
    print(f"{'controller':<24} {'rms tracking [rad]':>20} {'rms u':>14}")
    for name in CASES:
        m, unit = metrics(name, args.duration)
        out["controllers"][name] = m["rms_tracking"]
        print(f"{name:<24} {m['rms_tracking']:>20.4g} {m['rms_u']:>10.4g} {unit:<3}")
    print("\nSMC + EID as the mismatched torque grows:")
    for scale in (0.5, 1.0, 2.0):
        amp = 0.01 * scale  # the shipped amplitude is 0.01 N m
        m, _ = metrics(CASES[-1], args.duration, [f"disturbances.0.signal.amplitude={amp!r}"])
        out["amplitudes"][amp] = m["rms_tracking"]
        print(f"  amplitude {amp:.3g} N m: rms tracking {m['rms_tracking']:.4g} rad")
    return out


if __name__ == "__main__":
    main()
