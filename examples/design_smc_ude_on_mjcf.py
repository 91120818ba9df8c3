"""Design a boundary-layer SMC with a first-order UDE for an MJCF plant with
python-control, run it in MuJoCo against a matched disturbance, and plot sigma and
the UDE's estimation error e - e_hat.

The plant is the mass-spring-damper of ``models/msd.xml`` taken as a new plant: its
linear model comes from MuJoCo itself (central differences of ``mj_forward``), not
from the thesis' (2.49). The sliding surface is an LQR gain of that model (python-
control's ``lqr``), scaled so that ``sigma = s_1 x + x'``; python-control then gives
the sliding dynamics' pole under the equivalent control.

    python examples/design_smc_ude_on_mjcf.py [--duration 4] [--out renders/example_design]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import control
import numpy as np

from smc_mj.control.controllers.laws import boundary_layer_smc
from smc_mj.control.design import ude_bounds
from smc_mj.control.estimators.ude import UDEParams
from smc_mj.harness.disturbances import Matched, Sine
from smc_mj.harness.runner import run_closed_loop
from smc_mj.plants.linearize import linearize
from smc_mj.plants.models import make_plant

PERIOD = 1e-4  # control period [s]: a whole multiple of the MJCF timestep, well below tau


def design(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, float]:
    """The surface ``s`` (an LQR gain scaled to ``s_2 = 1``) and the pole of the
    sliding dynamics ``x' = (I - B s / (s B)) A x`` restricted to ``sigma = 0``."""
    K, _, _ = control.lqr(control.ss(A, B, np.eye(2), 0), np.diag([400.0, 1.0]), 1.0)
    s = np.asarray(K).reshape(-1) / float(np.asarray(K).reshape(-1)[1])
    A_eq = (np.eye(2) - np.outer(B[:, 0], s) / float(s @ B[:, 0])) @ A
    poles = control.poles(control.ss(A_eq, B, np.eye(2), 0))
    sliding = float(min(poles.real))  # the other pole is 0: the sigma direction
    return s, sliding


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=4.0, help="simulated seconds")
    ap.add_argument("--out", default="renders/example_design", help="where the plot goes")
    args = ap.parse_args(argv)

    plant = make_plant("msd", control_period=PERIOD)
    view = plant.view("ch2")
    A, B = linearize(plant, view)
    s, pole = design(A, B)
    print(f"MuJoCo's model: A = {np.array2string(A, precision=3)}, B = {B[:, 0]}")
    print(f"surface s = {np.array2string(s, precision=4)}; sliding pole {pole:.4g} 1/s (= -s_1)")

    ctl = boundary_layer_smc(s, A, B[:, 0], k=5.0, rho=20.0, eps=0.02, period=PERIOD, ude=UDEParams(1e-3, 1))
    load = Matched("force", Sine(amplitude=2.0, frequency=2 * np.pi), label="load")
    rec = run_closed_loop(plant, ctl, duration=args.duration, x0=[1.0, 0.0], view="ch2", disturbances=[load])

    late = rec.t >= 0.5 * args.duration
    e_tilde = rec.e[:, 0] - rec.e_hat
    mu = 2.0 * 2 * np.pi  # |e'| <= amplitude x frequency of the load
    bound = ude_bounds(float(s @ B[:, 0]), 5.0, 1e-3, mu)[0]
    out = {
        "sliding_pole": pole,
        "bound_e_tilde": bound,
        "ub_e_tilde": float(np.max(np.abs(e_tilde[late]))),
        "rms_sigma": float(np.sqrt(np.mean(rec.sigma[late] ** 2))),
        "rms_e_tilde": float(np.sqrt(np.mean(e_tilde[late] ** 2))),
        "rms_e": float(np.sqrt(np.mean(rec.e[late, 0] ** 2))),
    }
    print(
        f"second half: rms sigma {out['rms_sigma']:.3g} m/s, rms e - e_hat {out['rms_e_tilde']:.3g} N "
        f"(the lumped uncertainty itself: rms {out['rms_e']:.3g} N)"
    )
    print(f"peak |e - e_hat| {out['ub_e_tilde']:.3g} N; the (2.47) bound for |e'| <= {mu:.3g} N/s: {bound:.3g} N")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Path(args.out).mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5), layout="constrained")
    a1.plot(rec.t, rec.sigma)
    a1.set_ylabel("sigma [m/s]")
    a2.plot(rec.t, rec.e[:, 0], label="e (MuJoCo)")
    a2.plot(rec.t, rec.e_hat, "--", label="e_hat (UDE)")
    a2.plot(rec.t, e_tilde, label="e - e_hat")
    a2.set_ylabel("[N]")
    a2.set_xlabel("t [s]")
    a2.legend(fontsize=8)
    path = Path(args.out) / "sigma_and_e_tilde.png"
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")
    return out


if __name__ == "__main__":
    main()
