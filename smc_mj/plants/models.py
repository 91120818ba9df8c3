"""The shipped plants by model name: :func:`make_plant` and :func:`plant_classes`, from the
registry (:mod:`smc_mj.plants.registry`: one module per plant, found by its class's
``MODEL``). :class:`~smc_mj.plants.model_plant.ModelPlant` is what they share."""

from __future__ import annotations

from smc_mj.errors import ConfigError
from smc_mj.plants.model_plant import ModelPlant, _view  # noqa: F401  (importable from here)


def plant_classes() -> dict:
    """Every shipped plant class by model name (:data:`smc_mj.plants.registry.PLANTS`)."""
    from smc_mj.plants.registry import PLANTS, plant_class

    return {name: plant_class(name) for name in PLANTS}


def make_plant(name: str, *, control_period: float, **kwargs) -> ModelPlant:
    """A shipped plant by model name."""
    plants = plant_classes()
    if name not in plants:
        raise ConfigError(f"model: unknown {name!r}; valid: {', '.join(plants)}")
    return plants[name](control_period=control_period, **kwargs)


def __getattr__(name: str):
    """A shipped plant's class by its class name (``from smc_mj.plants.models import MSD``),
    from its own module (the registry's)."""
    from smc_mj.plants.registry import PLANTS

    for module, cls in PLANTS.values():
        if cls == name:
            import importlib

            return getattr(importlib.import_module(module), cls)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
