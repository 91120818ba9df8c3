"""Scenario files: TOML loading with ``extends`` (tables merge recursively; a ``[controller]`` of
another ``type`` replaces the base's), ``--set a.b=value`` overrides parsed as TOML, and one-line
errors ``FILE: dotted.field: message`` naming the valid choices; the shipped scenarios' list."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Annotated, Union

from pydantic import BaseModel, ValidationError

from smc_mj.errors import ConfigError, SmcMjError, did_you_mean
from smc_mj.scenario.schema import DM_CONTROL, Scenario
from smc_mj.shipped import scenarios_dir

# ----------------------------------------------------------------------------- loading

SCENARIOS_DIR = scenarios_dir()


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _extended(path: Path, name: str) -> Path:
    """The file ``extends = name`` in ``path`` names: a path beside ``path`` or a shipped
    scenario by name (``.toml`` optional)."""
    shipped = Path(name).name  # a shipped base, by name
    for candidate in (
        path.parent / name,
        path.parent / f"{name}.toml",
        SCENARIOS_DIR / shipped,
        SCENARIOS_DIR / f"{shipped}.toml",
    ):
        if candidate.is_file():
            return candidate
    raise ConfigError(
        f"{path}: extends: {name!r} is neither a file beside it nor a shipped scenario (smc-mj list names them)"
    )


#: what to do about a scenario file that cannot be read
SCENARIO_FIX = "fix the scenario file, or give another (smc-mj list names the shipped ones)"
_PARSED: dict = {}  # (path, mtime_ns, size) -> the file's TOML tables, for the runs of a sweep


def _parsed(path: Path) -> dict:
    """A scenario file's TOML (a fresh copy; parsed once per process while the file is
    unchanged: a sweep's runs read the same files again and again)."""
    import copy

    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _PARSED:
        if len(_PARSED) > 256:
            _PARSED.clear()
        from smc_mj.inputs import read_toml

        _PARSED[key] = read_toml(path, what="scenario file", fix=SCENARIO_FIX)
    return copy.deepcopy(_PARSED[key])


def _read_toml(path: Path, seen=()) -> dict:
    if path in seen:
        raise ConfigError(f"{path}: extends: circular chain {' -> '.join(map(str, seen + (path,)))}")
    try:
        data = _parsed(path)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such scenario file") from None
    model = data.get("model")
    if isinstance(model, str) and model.endswith(".xml") and not model.startswith(DM_CONTROL):
        data["model"] = str((path.parent / model).resolve())  # beside the file that names it
    if "extends" in data:
        if not isinstance(data["extends"], str):
            raise ConfigError(f"{path}: extends: write a scenario file's path or a shipped scenario's name")
        base = _extended(path, data["extends"])
        inherited = _read_toml(base, seen + (path,))
        inherited.pop("margins", None)  # a margin guards the file that declares it, not its children
        mine, theirs = data.get("controller"), inherited.get("controller")
        if (
            isinstance(mine, dict)
            and isinstance(theirs, dict)
            and mine.get("type", theirs.get("type")) != theirs.get("type")
        ):
            # a controller of another family shares no field with the base's, and the base's
            # thesis cells and insensitive fields describe the base's controller, not this one
            inherited.pop("controller")
            inherited.pop("assumptions", None)  # the base's "warn" is about its own controller
            for key in [k for k in inherited.get("metrics", {}) if k.startswith("thesis_") or k == "insensitive"]:
                inherited["metrics"].pop(key)
        data = _merge(inherited, {k: v for k, v in data.items() if k != "extends"})
    return data


def _set(data: dict, assignment: str, where: str) -> None:
    if "=" not in assignment:
        raise ConfigError(f"{where}: --set {assignment!r}: write field.path=value")
    key, raw = assignment.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # a bare word is a string
    node = data
    parts = key.strip().split(".")
    for part in parts[:-1]:
        if isinstance(node, list):
            node = _list_item(node, part, key, where)
        else:
            node = node.setdefault(part, {})
        if not isinstance(node, (dict, list)):
            raise ConfigError(f"{where}: --set {key}: {part!r} is not a table or a list")
    if isinstance(node, list):
        _list_item(node, parts[-1], key, where)
        node[int(parts[-1])] = value
    else:
        node[parts[-1]] = value


def _list_item(node: list, part: str, key: str, where: str):
    """``node[int(part)]`` for a dotted path through a list (``perturbations.0.scale``)."""
    if not part.isdigit() or int(part) >= len(node):
        raise ConfigError(f"{where}: --set {key}: {part!r} is not an index of a list of {len(node)} entries")
    return node[int(part)]


def scenario_path(name: str | Path) -> Path:
    """A scenario file: an existing path or a name under ``scenarios/``."""
    p = Path(name)
    if p.exists():
        return p
    cand = SCENARIOS_DIR / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if cand.exists():
        return cand
    valid = sorted(f.stem for f in SCENARIOS_DIR.glob("*.toml") if not f.stem.startswith("_"))
    raise ConfigError(f"{name}: no such scenario{did_you_mean(p.stem, valid)}; valid: {', '.join(valid)}")


def _fields_at(loc: tuple, data) -> list[str] | None:
    """The valid field names of the model at ``loc`` (a pydantic error location, whose
    discriminated unions carry the tag; under ``controller`` the table of the family that
    ``data``'s ``controller.type`` names), or ``None`` when it cannot be resolved."""
    import typing

    def models_of(ann):
        origin = typing.get_origin(ann)
        if origin is Annotated:
            return models_of(typing.get_args(ann)[0])
        if origin in (Union, getattr(__import__("types"), "UnionType", Union)):
            return [m for a in typing.get_args(ann) for m in models_of(a)]
        if origin is list:
            return [("list", m) for m in models_of(typing.get_args(ann)[0])]
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return [ann]
        return []

    cands: list = [Scenario]
    ctl = data.get("controller") if isinstance(data, dict) else None
    if loc[:1] == ("controller",) and isinstance(ctl, dict):  # the table of the family its type names
        from smc_mj.families import family_of

        try:
            cands, loc = [family_of(ctl.get("type")).Spec], loc[1:]
        except SmcMjError:
            return None
    for part in loc:
        models = [c for c in cands if isinstance(c, type)]
        lists = [c[1] for c in cands if isinstance(c, tuple)]
        if isinstance(part, int):
            cands = lists
            continue
        tagged = (
            [m for m in models if typing.get_args(m.model_fields.get("type").annotation or ()) == (part,)]
            if all("type" in m.model_fields for m in models) and len(models) > 1
            else []
        )
        if tagged:
            cands = tagged
            continue
        nxt = []
        for m in models:
            if part in m.model_fields:
                nxt += models_of(m.model_fields[part].annotation)
        if not nxt:
            return sorted(models[0].model_fields) if len(models) == 1 else None
        cands = nxt
    models = [c for c in cands if isinstance(c, type)]
    return sorted(models[0].model_fields) if len(models) == 1 else None


def _one_line(err: ValidationError, where: str, data=None) -> str:
    e = err.errors()[0]
    loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p.endswith("Spec")))
    msg = e["msg"]
    if e["type"] == "extra_forbidden":
        valid = _fields_at(tuple(e["loc"][:-1]), data)
        msg = "unknown field"
        if valid:
            msg += f"{did_you_mean(e['loc'][-1], valid)}; valid: {', '.join(valid)}"
    elif e["type"] == "union_tag_invalid":
        msg = (
            f"unknown type {e['input'].get('type') if isinstance(e['input'], dict) else e['input']!r}; "
            f"valid: {e['ctx']['expected_tags']}"
        )
    msg = msg.removeprefix("Value error, ")
    if not loc and ": " in msg:  # a whole-scenario check names its own field
        return f"{where}: {msg}"
    return f"{where}: {loc or '(top)'}: {msg}"


def load_scenario(name: str | Path, *, overrides=()) -> tuple[Scenario, Path]:
    """Read, merge ``extends``, apply ``--set`` overrides and validate a scenario."""
    path = scenario_path(name)
    data = _read_toml(path)
    for a in overrides:
        _set(data, a, str(path))
    data.pop("extends", None)
    try:
        return Scenario.model_validate(data), path
    except ValidationError as err:
        raise ConfigError(_one_line(err, str(path), data)) from None


def list_scenarios() -> list[tuple[str, str]]:
    """``(name, description)`` of every shipped scenario."""
    out = []
    for f in sorted(SCENARIOS_DIR.glob("*.toml")):
        if f.stem.startswith("_"):
            continue
        try:
            out.append((f.stem, load_scenario(f)[0].description))
        except SmcMjError as err:
            out.append((f.stem, f"INVALID: {err}"))
    return out
