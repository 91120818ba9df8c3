"""What a golden record is made of: the record directories, the metrics that may carry bands, the
band rule's constants, the tunable fields of a scenario and their perturbations."""

from __future__ import annotations

import json
from pathlib import Path

from smc_mj.scenario.vary import field_value

GOLDEN_DIR = Path(__file__).resolve().parents[2] / "tests" / "golden"
FAST_DIR = GOLDEN_DIR / "fast"

#: metrics that carry bands when they move (run-quality numbers, not design inputs)
CANDIDATES = (
    "rms_sigma",
    "ub_sigma",
    "rms_tracking",
    "ub_tracking",
    "rms_e_tilde",
    "ub_e_tilde",
    "rms_x_tilde",
    "ub_x_tilde",
    "rms_e_tilde_eid",
    "ub_e_tilde_eid",
    "rms_x_tilde_eid",
    "rms_u",
    "peak_u",
    "peak_u_all",
    "initial_u",
    "chattering",
    "reaching_time",
    "rms_x1_error",
    "ub_x1_error",
    "rms_y_tilde",
    "rms_y_tilde_last",
    "ub_sigma_smooth",
    "ub_e_tilde_smooth",
    "sliding_condition_share",
    "quasi_sliding_band",
    "stopping_time",
    "stopping_distance",
    "peak_lateral_offset",
)
STEP = 0.10  # the perturbation of every tunable field
PLATFORM_RTOL = 1e-6  # relative floor: rounding across BLAS builds and machines
NOISE_FACTOR = 3.0  # the floor is this many spreads (seed runs and rounding probes)
ROUNDING = 1e-12  # the rounding probes' relative move of every tunable field
SIGNIFICANT = 2.0  # a move counts when it exceeds this many floors
BAND_FRACTION = 0.5  # the band is this fraction of the smallest significant move
BAND_RULE = (
    f"fields +-{STEP:.0%}; floor = max({NOISE_FACTOR:g} x spread of seeds and fields +-{ROUNDING:g}, "
    f"{PLATFORM_RTOL:g} |golden|, 1e-12); significant move > {SIGNIFICANT:g} floors; "
    f"band = {BAND_FRACTION:g} x smallest significant move"
)

MARGIN_BAND = 2.0  # a declared margin's band is this many widths of its final bracket

#: the default test run's golden coverage: one fast case per controller family and plant
#: (shortened runs; their own bands under tests/golden/fast/)
FAST_CASES = {
    "ch2_ude1_sin_tau1ms": ["duration=2.5", "metrics.window=[1.0,2.5]"],
    "ch2_sat_sin_eps0p2": ["duration=2.5", "metrics.window=[1.0,2.5]"],
    "ch2_flexible_joint_tau1ms": ["duration=1.5", "metrics.window=[0.5,1.5]"],
    "ch3_example_observer": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "ch3_pendulum_ude1_dist": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "ch4_abs_case1_nominal": ["duration=0.8", "metrics.window=[0.0,0.8]"],
    "ch5_steering_dlc_case1_mu0p5": ["duration=3.0", "metrics.window=[0.0,3.0]"],
    "ch6_ecp220_T10ms_order1": ["duration=3.0", "metrics.window=[1.0,3.0]"],
    "mm_cartpole_eid": ["duration=2.0", "metrics.window=[1.0,2.0]"],
    "dmc_cartpole_eid": ["duration=4.0", "metrics.window=[2.0,4.0]"],
    "baseline_mm_ecp220_sta": ["duration=5.0", "metrics.window=[2.0,5.0]"],
    "baseline_mm_ecp220_adrc": ["duration=5.0", "metrics.window=[2.0,5.0]"],
    "baseline_mm_ecp220_lqr": ["duration=5.0", "metrics.window=[2.0,5.0]"],
    "tsmc_ch2_sin_tau1ms": ["duration=2.5", "metrics.window=[1.0,2.5]"],
}


# ----------------------------------------------------------------------------- fields


def tunable_fields(spec) -> list[str]:
    """The ``--set`` paths of the tunable fields of a scenario's controller: its family's own
    (:meth:`smc_mj.families.Family.tunable_fields`; ``controller.s.0`` is the surface weight
    of the first state), then a reference model's ``wn``/``zeta`` and an observer's poles
    (``controller.observer.poles`` scales every pole) and ``tau`` where the table has them."""
    from smc_mj.families import family_of

    c = spec.controller
    out = list(family_of(c.type).tunable_fields(c))
    model = getattr(c, "model", None)
    if model is not None and getattr(model, "wn", None) is not None:
        out += ["controller.model.wn", "controller.model.zeta"]
    obs = getattr(c, "observer", None)
    if obs is not None:
        out.append("controller.observer.poles")
        if getattr(obs, "tau", None) is not None:
            out.append("controller.observer.tau")
    return out


def perturbation(spec, field: str, factor: float, *, timestep: float | None = None) -> str | None:
    """The ``--set`` override scaling ``field`` by ``factor`` (``None`` when the scaled
    value is not admissible, e.g. a control period off the MJCF timestep grid)."""
    from smc_mj.studies.sweep import toml_value

    v = field_value(spec.model_dump(), field)
    if field == "control_period":
        if timestep is None:
            return None
        n = round(v * factor / timestep)
        new = n * timestep
        if n < 1 or abs(new - v) < 0.5 * timestep:
            return None
        return f"control_period={new!r}"
    if isinstance(v, list):
        return f"{field}={toml_value([x * factor for x in v])}"
    return f"{field}={toml_value(float(v) * factor)}"


def is_stochastic(spec) -> bool:
    """True when the scenario's runs depend on its seed (noise signals, sensor noise)."""
    text = json.dumps(spec.model_dump(mode="json"))
    return '"type": "noise"' in text or any(m.noise_std > 0 for m in spec.measurement)
