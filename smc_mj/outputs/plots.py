"""PNG plots of one run in the style of the thesis figures (matplotlib, Agg).

``states.png`` (states against the reference model or reference), ``control.png``,
``sigma.png``, ``estimation.png`` (e against e_hat; for an EID/DO run the equivalent input
disturbance d_e against its estimate, beside the matched projection) and, for observer runs,
``state_error.png`` (x - x_hat).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smc_mj.harness.metrics import label  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)  # the figures use constrained layout: nothing is clipped
    plt.close(fig)
    return path


def plot_run(
    arrays: dict,
    out: Path,
    *,
    state_names,
    state_units,
    input_unit: str,
    sigma_unit: str,
    model_states=None,
    title: str = "",
    set_point: float | None = None,
) -> list[Path]:
    """Write the PNGs for a run's arrays (as saved in ``trajectory.npz``); returns the paths.

    Every axis carries its unit: ``state_units`` per state, ``input_unit`` for ``u`` and
    the lumped uncertainty ``e`` (it enters as ``u_n = -e_hat``), ``sigma_unit`` for sigma
    (:func:`smc_mj.harness.metrics.metric_units`). ``set_point`` (the scenario's
    ``metrics.x1_reference`` when it declares one, e.g. the ABS slip target 0.2) is drawn
    on the first state's axis; ``title`` is wrapped to fit.
    """
    import textwrap

    out = Path(out)
    t = arrays["t"]
    paths = []
    x = arrays["x"]
    fig, axes = plt.subplots(
        x.shape[1], 1, figsize=(7, 1.8 * x.shape[1] + 0.9), sharex=True, squeeze=False, layout="constrained"
    )
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, x[:, i], label="plant", lw=1.2)
        if model_states is not None:
            ax.plot(t, model_states[:, i], "--", label="model", lw=1.0)
        if i == 0 and set_point is not None:
            ax.axhline(set_point, color="k", ls=":", lw=1.0, label=f"set point {set_point:g}")
        ax.set_ylabel(label(state_names[i], state_units[i]))
        ax.grid(alpha=0.3)
    if len(axes[0, 0].get_lines()) > 1:  # a legend only for more than one curve
        axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle("\n".join(textwrap.wrap(title or "states", 80)), fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    paths.append(_save(fig, out / "states.png"))

    for key, name, ylabel in (
        ("u", "control.png", label("u", input_unit)),
        ("sigma", "sigma.png", label("sigma", sigma_unit)),
    ):
        fig, ax = plt.subplots(figsize=(7, 2.6), layout="constrained")
        ax.plot(t, np.asarray(arrays[key]).reshape(len(t), -1)[:, 0], lw=1.0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / name))

    fig, axes = plt.subplots(2, 1, figsize=(7, 4.2), sharex=True, layout="constrained")
    e_matched = arrays["e"][:, 0]
    if "e_eid" in arrays:  # an EID/DO run: its estimate is of d_e, the matched projection is not its truth
        truth, name, hat = arrays["e_eid"][:, 0], "d_e", "d_e_hat"
        axes[0].plot(t, e_matched, color="0.65", lw=0.8, label="e = B+(x' - A x - B u) (matched projection)")
        axes[0].plot(t, truth, label="d_e (physics: the EID of the run)", lw=1.2)
    else:  # e: the lumped uncertainty the UDE / ch. 3 observers estimate
        truth, name, hat = e_matched, "e", "e_hat"
        axes[0].plot(t, truth, label="e = B+(x' - A x - B u) (MuJoCo)", lw=1.2)
    axes[0].plot(t, arrays["e_hat"], "--", label=hat, lw=1.0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_ylabel(label(name, input_unit))
    axes[1].plot(t, truth - arrays["e_hat"], lw=1.0)
    axes[1].set_ylabel(label(f"{name} - {hat}", input_unit))
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "estimation.png"))

    if np.isfinite(arrays["x_hat"]).any() and np.nanmax(np.abs(x - arrays["x_hat"])) > 0:
        fig, ax = plt.subplots(figsize=(7, 2.8), layout="constrained")
        for i in range(x.shape[1]):
            ax.plot(t, x[:, i] - arrays["x_hat"][:, i], lw=1.0, label=label(state_names[i], state_units[i]))
        ax.legend(loc="upper right", fontsize=8)
        common = set(state_units)
        ax.set_ylabel(label("x - x_hat", common.pop() if len(common) == 1 else "per state"))
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        paths.append(_save(fig, out / "state_error.png"))
    return paths
