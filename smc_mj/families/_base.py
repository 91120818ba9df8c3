"""A controller family and the registry of them.

A family is one :class:`Family` subclass in one module: its controller table (``Spec``, a
:class:`~smc_mj.families._spec.FamilySpec`), its build from that table and the plant's nominal
model (:meth:`Family.build` -> :class:`Design`), its label, its tunable fields, the
assumptions its design rests on and its theorem's bound. The harness asks the registry
(:func:`family_of`) and never names a family.

Families are found three ways, in this order: the modules of :mod:`smc_mj.families.shipped`
(each module whose name does not start with ``_``), the entry point group ``smc_mj.controllers`` of
the installed packages, and a ``"module:Class"`` reference in the scenario itself (imported on
purpose: a scenario that names code runs that code, as a ``conftest.py`` does).
"""

from __future__ import annotations

import abc
import importlib
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from smc_mj.errors import ConfigError, did_you_mean
from smc_mj.families._spec import FamilySpec

ENTRY_POINTS = "smc_mj.controllers"


@dataclass(frozen=True, kw_only=True)
class BuildContext:
    """What a family's build is given: the plant's nominal model in the scenario's view
    (``A (n, n)``, ``B (n,)`` its first input column, ``view``), the control ``period``
    [s], ``batch`` runs advanced together, the measured ``sensors`` (names, in order), the
    error prefix ``where`` and ``enforce`` (refuse an assumption the design needs before
    designing, ``assumptions = "enforce"``)."""

    view: Any
    A: Any
    B: Any
    period: float
    batch: int
    sensors: tuple[str, ...]
    where: str
    enforce: bool


@dataclass(frozen=True, kw_only=True)
class Design:
    """What a family's build gives the harness.

    ``controller``: the law (``reset(t, y, ref, **reset)``, ``update(t, y, ref) -> u (batch,
    m)``, ``telemetry`` with ``sigma``, ``e_hat``, ``x_hat``; optionally ``observer`` and
    ``surface``); ``reference``: what the scenario's reference signal drives (``"model_input"``
    the reference model's ``u_m``, ``"surface"`` the surface reference ``[r, r']``, ``None``
    nothing); ``model``: the reference model ``(A_m, b_m, x0, time_base)`` or ``None``;
    ``design``: the observer design (:func:`smc_mj.control.design.design_observer`) or
    ``None``; ``control_model``: the ``(A, B)`` the law is designed on (default the view's);
    ``nominal``: the nonlinear ``(f, g)`` of (3.5), if the law uses one; ``truth``: the
    ground truth of ``e`` when it is not the view's ``B^+(x' - A x - B u)``; ``reset``:
    keyword arguments of the controller's reset; ``observer_start``: the table holding the
    observer's ``x_hat0``/``d_hat0``; ``spec``: the table as the design completed it (a
    designed surface's ``S``), or ``None`` (unchanged)."""

    controller: Any
    reference: Literal["model_input", "surface"] | None = None
    model: tuple | None = None
    design: Any = None
    control_model: tuple | None = None
    nominal: tuple | None = None
    truth: Any = None
    reset: dict = field(default_factory=dict)
    observer_start: Any = None
    spec: FamilySpec | None = None


@dataclass(frozen=True)
class AssumptionInputs:
    """What a family's assumptions are checked on: each channel's ``labels`` (matched or
    mismatched), the reference ``model``, the ``control_model`` ``(A, B)``, the nonlinear
    ``nominal`` ``(f, g)`` or ``None``, the initial state ``x0`` and ``matched_peak()``, the
    matched disturbances' peak [input unit] (:func:`smc_mj.scenario.matched_peak`, computed
    when asked)."""

    labels: dict
    model: tuple | None
    control_model: tuple
    nominal: tuple | None
    x0: list
    matched_peak: Callable[[], float]


class Family(abc.ABC):
    """A controller family. Subclass it in one module, set :attr:`name` and :attr:`Spec`,
    implement :meth:`build` and :meth:`label`, and either place the module in
    :mod:`smc_mj.families.shipped` or declare it in the entry point group ``smc_mj.controllers``.

    The other hooks have defaults that claim nothing: no tunable field of its own, no
    assumption checked, no theorem bound."""

    #: the ``controller.type`` that names the family
    name: ClassVar[str]
    #: its controller table
    Spec: ClassVar[type[FamilySpec]]
    #: compared against the thesis' designs as a baseline row (``smc-mj compare``)
    baseline: ClassVar[bool] = False
    #: has a sliding variable, so a reaching time is meaningful
    sliding: ClassVar[bool] = True
    #: the time base of its observer's model: ``"delta"`` for the delta-operator design
    time_base: ClassVar[Literal["continuous", "delta"]] = "continuous"

    @abc.abstractmethod
    def build(self, spec: FamilySpec, ctx: BuildContext) -> Design:
        """The family's law and what the harness needs of it, from its table ``spec`` and
        the plant's nominal model (``ctx``)."""

    @abc.abstractmethod
    def label(self, spec: FamilySpec) -> str:
        """Its name in ``compare``'s table, the report and the run's metrics."""

    def tunable_fields(self, spec: FamilySpec) -> list[str]:
        """The ``--set`` paths of the family's own tunable fields (golden bands, margins,
        tuning); a reference model's ``wn``/``zeta`` and an observer's poles are added by
        the harness for every family that has them."""
        return []

    def assumptions(self, spec: FamilySpec, checks: AssumptionInputs) -> list:
        """The thesis' checkable assumptions of the design
        (:class:`~smc_mj.control.assumptions.Violation` list) on ``checks``."""
        return []

    def tracking_row(self, spec: FamilySpec) -> list[float] | None:
        """The row ``c`` of the tracking error ``c x - r`` when the family has no
        reference model (``None``: no tracking error)."""
        return None

    def discrete_gain(self, spec: FamilySpec) -> float | None:
        """The reaching gain of a discrete sliding condition (6.29), if any."""
        return None

    def theorem_bound(self, built, rec):
        """The theorem's bound on the run (:class:`smc_mj.harness.metrics.Bound`), or
        ``None`` where the thesis proves none for this design."""
        return None

    def theory_limit(self, built, field: str, direction: str, *, mu=None, rec=None) -> dict | None:
        """The theory's limit on ``field`` moved in ``direction`` (see
        :func:`smc_mj.scenario.theory_limit`), or ``None``."""
        return None

    def estimator_truth(self, built, rec):
        """The record as the estimator's own ground truth sees it (``rec`` itself unless
        the estimator estimates something else than the lumped ``e``)."""
        return rec


_REGISTRY: dict[str, Family] = {}
_LOADED = {"shipped": False, "entry_points": False}


def register(cls: type[Family]) -> type[Family]:
    """Class decorator: add ``cls`` to the registry under ``cls.name``. A second family of
    the same name is an error (two packages claiming one ``controller.type``); the shipped
    families are registered first, so a clash with one is found whatever the order."""
    _check_family(cls, where=f"{cls.__module__}.{cls.__qualname__}")
    _load_shipped()
    old = _REGISTRY.get(cls.name)
    if old is not None and type(old) is not cls:
        raise ConfigError(
            f"controller.type: {cls.name!r} is registered twice ({_ref(type(old))} and {_ref(cls)}); rename one family"
        )
    _REGISTRY[cls.name] = cls()
    return cls


def _ref(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


def _check_family(obj, *, where: str) -> None:
    if not (isinstance(obj, type) and issubclass(obj, Family)):
        raise ConfigError(f"controller.type: {where} is not a controller family (a subclass of smc_mj.families.Family)")
    spec = getattr(obj, "Spec", None)
    if not (isinstance(getattr(obj, "name", None), str) and isinstance(spec, type) and issubclass(spec, FamilySpec)):
        raise ConfigError(
            f"controller.type: {where} needs a name (str) and a Spec (a subclass of smc_mj.families.FamilySpec)"
        )
    missing = sorted(getattr(obj, "__abstractmethods__", ()))
    if missing:
        raise ConfigError(f"controller.type: {where} does not define {', '.join(missing)}; a family needs both")


def _load_shipped() -> None:
    if _LOADED["shipped"]:
        return
    _LOADED["shipped"] = True
    pkg = importlib.import_module("smc_mj.families.shipped")  # by name: found, not depended on

    for mod in pkgutil.iter_modules(pkg.__path__):
        if not mod.name.startswith("_"):
            importlib.import_module(f"{pkg.__name__}.{mod.name}")


def _load_entry_points() -> None:
    if _LOADED["entry_points"]:
        return
    _LOADED["entry_points"] = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        try:
            obj = ep.load()
        except Exception as err:  # a broken plugin names itself, not a traceback
            raise ConfigError(
                f"entry point {ep.name} = {ep.value!r} ({ENTRY_POINTS}): cannot be loaded ({type(err).__name__}: "
                f"{err}); fix or uninstall its package"
            ) from None
        _check_family(obj, where=f"entry point {ep.name} = {ep.value!r}")
        if obj.name != ep.name:
            raise ConfigError(
                f"entry point {ep.name} = {ep.value!r} ({ENTRY_POINTS}): the family's name is {obj.name!r}; "
                "name the entry point after it"
            )
        register(obj)  # another family of that name: the error naming both


def registered() -> list[str]:
    """The names of every registered family (shipped and installed), sorted."""
    _load_shipped()
    _load_entry_points()
    return sorted(_REGISTRY)


def family_of(type_name: str) -> Family:
    """The family a ``controller.type`` names: a registered name, or ``"module:Class"``
    (the module imported, the class registered under that reference). An unknown name
    lists the registered ones; a reference that does not import or is not a family is
    one line naming it."""
    if not isinstance(type_name, str):
        raise ConfigError(f"controller.type: must be a string, got {type(type_name).__name__}")
    if ":" in type_name:
        return _by_reference(type_name)
    _load_shipped()
    if type_name not in _REGISTRY:
        _load_entry_points()
    fam = _REGISTRY.get(type_name)
    if fam is None:
        names = sorted(_REGISTRY)
        raise ConfigError(
            f"controller.type: unknown type {type_name!r}{did_you_mean(type_name, names)}; valid: "
            f"{', '.join(names)}, or 'package.module:Family' for a family outside the package"
        )
    return fam


def _by_reference(ref: str) -> Family:
    mod_name, _, attr = ref.partition(":")
    if not mod_name or not attr:
        raise ConfigError(f"controller.type: {ref!r} must be 'package.module:Family'")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as err:
        raise ConfigError(
            f"controller.type: cannot import module {mod_name!r} ({err}); install its package or put it on PYTHONPATH"
        ) from None
    except Exception as err:  # the user's module fails as it runs: name it, not a traceback
        raise ConfigError(
            f"controller.type: importing module {mod_name!r} fails ({type(err).__name__}: {' '.join(str(err).split())})"
        ) from None
    obj = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            valid = sorted(
                k for k, v in vars(mod).items() if isinstance(v, type) and issubclass(v, Family) and v is not Family
            )
            raise ConfigError(
                f"controller.type: module {mod_name!r} has no attribute {attr!r}"
                + (f"; its families: {', '.join(valid)}" if valid else "")
            )
        obj = getattr(obj, part)
    _check_family(obj, where=f"{ref!r}")
    register(obj)  # known by its name from now on; another family of that name is an error
    return _REGISTRY[obj.name]


def validate_spec(value) -> FamilySpec:
    """A controller table validated by its family's ``Spec`` (a pydantic before-validator:
    a ValueError becomes the field's one line)."""
    from pydantic_core import InitErrorDetails, PydanticCustomError, ValidationError

    if isinstance(value, FamilySpec):
        return value
    if not isinstance(value, dict):
        raise ValueError("must be a table with the family's type (controller.type) and its fields")
    try:
        if "type" not in value:
            raise ConfigError(f"controller.type: missing; valid: {', '.join(registered())}")
        fam = family_of(value["type"])
    except ConfigError as err:
        msg = str(err).removeprefix("controller.type: ")
        error = PydanticCustomError("family", "{msg}", {"msg": msg})
        detail = InitErrorDetails(type=error, loc=("type",), input=value.get("type"))
        raise ValidationError.from_exception_data("controller", [detail]) from None
    return fam.Spec.model_validate(value)
