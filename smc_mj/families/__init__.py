"""Controller families: one module per family, its table, build, label, fields, bounds.
May import harness/, plants/, control/ and the top-level helpers; never scenario/, studies/, outputs/ or cli/.

Each family module owns its scenario table, its build from the plant's nominal model, its
label, its tunable fields, its assumptions and its theorem's bound; the scenarios, studies and
outputs ask the registry (:func:`family_of`) and name no family.

A family outside the package is a :class:`Family` subclass in any importable module, named in a
scenario as ``controller.type = "package.module:Family"`` or declared by its package in the
entry point group ``smc_mj.controllers`` (``name = "package.module:Family"``, the entry
point's name the family's :attr:`Family.name`)."""

from smc_mj.families._base import (  # noqa: F401
    ENTRY_POINTS,
    AssumptionInputs,
    BuildContext,
    Design,
    Family,
    family_of,
    register,
    registered,
    validate_spec,
)
from smc_mj.families._spec import (  # noqa: F401
    MAX_DIM,
    BaselineCommon,
    FamilySpec,
    ModelSpec,
    NonNegFloat,
    ObserverSpec,
    PositiveFloat,
    Strict,
    UDESpec,
    Vec3,
    check_vector,
)
