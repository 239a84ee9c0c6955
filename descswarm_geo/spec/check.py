"""Checking a map against the spec, and the JSON Schema generated from it.

pydantic reports an error at a location such as ``("agents", 3, "position",
"descriptor", "sigma")``, with the tags of the unions it chose inserted.
:func:`validate` walks that location through the models, drops the tags and
words the error our way: ``maps/x.yaml: agents[3].descriptor.sigma: must be
> 0, got -1``, the equation appended where the key has one, the valid keys
listed on a typo.
"""

from __future__ import annotations

import types
from pathlib import Path
from typing import Annotated, Union, get_args, get_origin

from pydantic import BaseModel, Discriminator, Tag, ValidationError

from ..errors import MapError
from ..overrides import format_path
from ._types import Either, OneOfKeys, OneOfType, show
from .model import VERSION, MapSpec

__all__ = ["json_schema", "validate"]


# ---------------------------------------------------- error locations
def _unwrap(tp):
    """Strip ``Annotated`` and ``Optional``; return the type and the metadata met on the way."""
    meta = []
    while True:
        if get_origin(tp) is Annotated:
            args = get_args(tp)
            tp, meta = args[0], meta + list(args[1:])
            continue
        args = get_args(tp)
        if get_origin(tp) in (Union, types.UnionType) and type(None) in args and len(args) == 2:
            tp = next(a for a in args if a is not type(None))
            continue
        return tp, meta


def _field_type(field):
    return Annotated[(field.annotation, *field.metadata)] if field.metadata else field.annotation


def _member(union, tag):
    for arg in get_args(union):
        _, meta = _unwrap(arg)
        if any(isinstance(m, Tag) and m.tag == tag for m in meta):
            return arg
    return None


def _locate(loc):
    """Walk pydantic's error location through the models.

    Returns the key path without the union tags pydantic inserts, the model that
    holds the last key, that key's field (if the location ends on a field) and
    the metadata of the type at the location.
    """
    parts, parent, field, tp = [], None, None, MapSpec
    for item in loc:
        tp, meta = _unwrap(tp)
        if get_origin(tp) in (Union, types.UnionType) and any(
            isinstance(m, Discriminator) for m in meta
        ):
            tp = _member(tp, item)
            continue
        field = None
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            parent = tp
            parts.append(str(item))
            field = tp.model_fields.get(item) if isinstance(item, str) else None
            tp = _field_type(field) if field is not None else None
        elif get_origin(tp) in (list, tuple):
            parts.append(item)
            tp = get_args(tp)[0]
        else:
            parts.append(item)
            tp = None
    _, meta = _unwrap(tp)
    return parts, parent, field, meta


def _rule(err, parent, meta):
    """Our wording of one pydantic error: (extra key path, rule)."""
    kind, v, ctx = err["type"], err.get("input"), err.get("ctx") or {}
    if kind == "descswarm":
        return ctx.get("at", ()), ctx["rule"]
    if kind == "missing":
        return (), "missing required key"
    if kind == "extra_forbidden":
        return (), f"unknown key; expected one of {sorted(parent.model_fields) if parent else []}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return (), f"expected a mapping, got {show(v)}"
    if kind in ("union_tag_not_found", "union_tag_invalid"):
        for m in meta:
            if isinstance(m, (OneOfKeys, OneOfType, Either)):
                return m.rule(v)
    if kind in ("list_type", "tuple_type"):
        return (), f"expected a list, got {show(v)}"
    if kind == "too_short":
        return (), f"expected at least {ctx.get('min_length')} entries, got {show(v)}"
    if kind == "too_long":
        return (), f"expected at most {ctx.get('max_length')} entries, got {show(v)}"
    if kind in ("literal_error", "enum"):
        return (), f"expected one of {ctx.get('expected')}, got {show(v)}"
    return (), f"{err['msg'][:1].lower()}{err['msg'][1:]}, got {show(v)}"


def _message(err, file):
    parts, parent, field, meta = _locate(err["loc"])
    extra, rule = _rule(err, parent, meta)
    eq = (
        (field.json_schema_extra or {}).get("x-equation")
        if field is not None and not extra
        else None
    )
    if eq and "eq." not in rule and rule.startswith(("must", "missing")):
        rule = f"{rule} ({eq})"
    path = format_path([*parts, *extra])
    return f"{file}: {path}: {rule}" if path else f"{file}: {rule}"


def validate(raw, *, file="<map>", base=None) -> MapSpec:
    """Check a raw map (a dict as read from YAML) against the spec.

    Parameters
    ----------
    raw : dict
        The map, after any overrides.
    file : str
        Its file name, which every message starts with.
    base : str or Path, optional
        Directory that relative data paths are taken from (default: the
        file's directory); paths come out absolute.

    Returns
    -------
    MapSpec
        Every key checked and every default filled in.

    Raises
    ------
    MapError
        ``file: key.path: rule``, one line per mistake found.

    Examples
    --------
    >>> agent = {"position": [1, 1], "descriptor": {"type": "gaussian", "sigma": 1}}
    >>> spec = validate({"domain": {"bounds": [[0, 0], [4, 2]], "resolution": 0.5},
    ...                  "agents": [agent]})
    >>> spec.controller.weight.kind, spec.simulation.steps, spec.agents[0].heading_deg
    ('clipped', 2000, 0.0)
    >>> validate({"agents": []}, file="x.yaml")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    descswarm_geo.errors.MapError: x.yaml: agents: expected a non-empty list of agents, got ...
    """
    file = str(file)
    base = Path(file).parent if base is None else Path(base)
    try:
        return MapSpec.model_validate(
            raw, context={"base": base.absolute(), "stem": Path(file).stem}
        )
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        lines = list(dict.fromkeys(_message(e, file) for e in errors[:20]))
        raise MapError("\n".join(lines)) from None


def json_schema() -> dict:
    """The JSON Schema (draft 2020-12) of the map format, generated from :class:`MapSpec`.

    The loader checks more than a schema can say: relations between keys
    (``r < R``), referenced files, agents in free space.
    """
    schema = MapSpec.model_json_schema()
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": f"https://descswarm-geo.invalid/map-format/v{VERSION}",
        **schema,
    }
