"""Scenario files: the schema, loading (``extends``, ``--set``), the build of a run, the labels.
May import families/, harness/, plants/, control/ and the top-level helpers; never studies/, outputs/ or cli/.

A scenario (TOML data, validated with pydantic, ``extra="forbid"``: :mod:`.schema`;
the controller's table is its family's, :mod:`smc_mj.families`) names a model and state view,
the initial state, the control period, the reference, the controller and its estimator, the disturbances per
channel, measurement corruption, parameter perturbations, the duration, the
seed and the metric checks. ``extends = "base.toml"`` merges a base file
(tables merge recursively, lists and values are replaced; a ``[controller]`` of another
``type`` replaces the base's whole table and drops its ``metrics.thesis_*`` cells,
``metrics.insensitive`` and ``assumptions``); ``--set a.b=value``
overrides a dotted field, with the value parsed as TOML. Every error is one
line ``FILE: dotted.field: message`` that names the valid choices.

:func:`build` (:mod:`.build`) turns a validated scenario into the plant, the controller and
the keyword arguments of :func:`smc_mj.harness.runner.run_closed_loop`; :mod:`.labels`
checks it and labels its channels, :mod:`.judge` measures a run of it, :mod:`.files` loads
it. Every name stays importable from ``smc_mj.scenario``.
"""

from smc_mj.errors import did_you_mean  # noqa: F401  (importable from here too)
from smc_mj.families import (  # noqa: F401
    MAX_DIM,
    BaselineCommon,
    ModelSpec,
    NonNegFloat,
    ObserverSpec,
    PositiveFloat,
    Strict,
    UDESpec,
    Vec3,
    check_vector,
)
from smc_mj.scenario.build import (  # noqa: F401
    Built,
    build,
    refuse,
)
from smc_mj.scenario.fields import SignalSpec, valid_checks  # noqa: F401
from smc_mj.scenario.files import (  # noqa: F401
    SCENARIO_FIX,
    SCENARIOS_DIR,
    _read_toml,
    list_scenarios,
    load_scenario,
    scenario_path,
)
from smc_mj.scenario.judge import (  # noqa: F401
    bound_for,
    bound_inputs,
    checks_of,
    eid_residual,
    estimator_truth,
    judged,
    model_states,
    run_metrics,
    run_units,
    theorem_bound,
    theory_limit,
    tracking_error,
    ude_hold_inputs,
)
from smc_mj.scenario.labels import (  # noqa: F401
    check_assumptions,
    classify_disturbances,
    disturbance_directions,
    matched_peak,
)
from smc_mj.scenario.schema import (  # noqa: F401
    ANALYTIC_FIELDS,
    ANALYTIC_MODELS,
    DM_CONTROL,
    MAX_SAMPLES,
    PLANT_OPTIONS,
    SHIPPED_MODELS,
    ABSSpec,
    AnalyticSpec,
    ControllerSpec,
    CorruptionSpec,
    DisturbanceSpec,
    ManoeuvreSpec,
    MarginSpec,
    MetricsSpec,
    MJCFSpec,
    PerturbationSpec,
    RobustnessSpec,
    Scenario,
    VariantSpec,
    VehicleSpec,
    is_mjcf_file,
    mjcf_file,
)
