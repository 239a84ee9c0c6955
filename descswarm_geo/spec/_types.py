"""The building blocks of the map spec: value types whose checks speak our wording.

Each type is a pydantic annotation that carries its rule twice, from one
declaration: a ``BeforeValidator`` that raises the message we show
(``must be > 0, got -1``) and the constraint that goes into the JSON Schema
(``exclusiveMinimum: 0``).  The unions (shapes chosen by their key,
descriptors by their ``type``) carry a marker that tells
:mod:`descswarm_geo.spec.check` how to word a mapping that fits none.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import annotated_types as at
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Strict,
    Tag,
)
from pydantic_core import PydanticCustomError

from ..limits import (
    MAX_COORD,
    MAX_COUNT,
    MAX_GAIN,
    MAX_LENGTH,
    MAX_SEED,
    MAX_STEPS,
    MAX_TIME,
    MIN_GAIN,
    MIN_LENGTH,
    MIN_TIME,
)

__all__ = [
    "Bool",
    "BoundedCount",
    "Coordinate",
    "Count",
    "DataPath",
    "Duration",
    "Either",
    "Filter",
    "Gain",
    "Holes",
    "Length",
    "Name",
    "NonNeg",
    "NonNegGain",
    "NonNegInt",
    "NonNegLength",
    "Number",
    "OneOfKeys",
    "OneOfType",
    "Point",
    "Point2",
    "Point3",
    "Positive",
    "Ring",
    "Seed",
    "Spec",
    "Steps",
    "Text",
    "by_key",
    "by_type",
    "choice",
    "default_of",
    "fail",
    "key",
    "list_of",
    "number",
    "section",
    "show",
]


# -------------------------------------------------------------- messages
def show(v) -> str:
    """How a wrong value appears in a message: ``'big'``, ``a list of 2``, ``a mapping``."""
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, (list, tuple)):
        return f"a list of {len(v)}"
    if v is None:
        return "nothing (null)"
    return repr(v)


def fail(rule, at=()):
    """The error a validator raises: ``rule`` in our wording, ``at`` a key path below the check."""
    return PydanticCustomError("descswarm", "{rule}", {"rule": rule, "at": tuple(at)})


def default_of(cls, name):
    """The default of field ``name`` of dataclass ``cls`` (the one place it is declared)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.default_factory() if f.default is dataclasses.MISSING else f.default
    raise AttributeError(name)


def key(default=..., doc="", *, eq=None, **kw):
    """A map key: its default (``...``: required), what it means and its equation."""
    extra = {"x-equation": eq} if eq else None
    text = f"{doc} ({eq})" if eq else doc
    if callable(default) and isinstance(default, type):
        return Field(default_factory=default, description=text, json_schema_extra=extra, **kw)
    return Field(default, description=text, json_schema_extra=extra, **kw)


# ------------------------------------------------------------ scalar types
def _yaml_number_hint(v) -> str:
    """Why a number the user wrote arrived as text: YAML 1.1 (PyYAML) reads an exponent as a
    float only with a decimal point and a signed exponent, so ``1e-3`` is the string '1e-3'."""
    if not isinstance(v, str) or len(v) > 40:
        return ""
    try:
        float(v.replace("_", ""))
    except ValueError:
        return ""
    if any(c in v for c in "eE"):
        return " (YAML reads an exponent as a number only with a decimal point and a sign: " \
            "write e.g. 1.0e-3 or 2.0e+5)"
    return ""


def number(*, gt=None, ge=None, le=None, integer=False):
    """A number (never a boolean or a string), finite, in a range; integers may be written 3.0."""
    def check(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise fail(f"expected a number, got {show(v)}{_yaml_number_hint(v)}")
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            raise fail(f"must be finite, got {show(v) if len(str(v)) < 40 else 'a huge integer'}")
        if integer and x != int(x):
            raise fail(f"must be an integer, got {v}")
        if integer and isinstance(v, int):
            x = v  # compare exactly: 2**63 - 1 is not a float
        if gt is not None and le is not None and ge is None and not gt < x <= le:
            raise fail(f"must be in ({gt:g}, {le:g}], got {v}")
        if gt is not None and not x > gt:
            raise fail(f"must be > {gt:g}, got {v}")
        if ge is not None and not x >= ge:
            raise fail(f"must be >= {ge:g}, got {v}")
        if le is not None and not x <= le:
            raise fail(f"must be <= {le if isinstance(le, int) else format(le, 'g')}, got {v}")
        return int(v) if integer and isinstance(v, int) else (int(x) if integer else x)

    bounds = [b for b in (None if gt is None else at.Gt(gt), None if ge is None else at.Ge(ge),
                          None if le is None else at.Le(le)) if b is not None]
    return Annotated[(int if integer else float, BeforeValidator(check), Strict(), *bounds)]


Number = number()
Positive = number(gt=0)
NonNeg = number(ge=0)
Count = number(gt=0, integer=True)
NonNegInt = number(ge=0, integer=True)
# the numeric domains (descswarm_geo.limits): ranges where the maths stays finite
Coordinate = number(ge=-MAX_COORD, le=MAX_COORD)
Length = number(gt=0, ge=MIN_LENGTH, le=MAX_LENGTH)
NonNegLength = number(ge=0, le=MAX_LENGTH)
Gain = number(gt=0, ge=MIN_GAIN, le=MAX_GAIN)
NonNegGain = number(ge=0, le=MAX_GAIN)
Duration = number(gt=0, ge=MIN_TIME, le=MAX_TIME)
Steps = number(ge=0, le=MAX_STEPS, integer=True)
BoundedCount = number(gt=0, ge=1, le=MAX_COUNT, integer=True)
Seed = number(ge=0, le=MAX_SEED, integer=True)


def _check_bool(v):
    if not isinstance(v, bool):
        raise fail(f"expected true or false, got {show(v)}")
    return v


def _check_text(v):
    if not isinstance(v, str):
        raise fail(f"expected a string, got {show(v)}")
    return v


def _check_name(v):
    if not isinstance(v, str) or not v:
        raise fail(f"expected a non-empty string, got {show(v)}")
    return v


Bool = Annotated[bool, BeforeValidator(_check_bool), Strict()]
Text = Annotated[str, BeforeValidator(_check_text)]
Name = Annotated[str, BeforeValidator(_check_name), at.MinLen(1)]


def choice(*options):
    """One of ``options`` (strings)."""
    def check(v):
        if not isinstance(v, str) or v not in options:
            raise fail(f"expected one of {sorted(options)}, got {show(v)}")
        return v

    return Annotated[Literal[options], BeforeValidator(check)]


def _check_path(v):
    if not isinstance(v, str) or not v:
        raise fail(f"expected a file path, got {show(v)}")
    return v


def _resolve_path(v, info):
    """Relative to the map file's directory (``context["base"]``); stored absolute."""
    base = Path((info.context or {}).get("base", "."))
    p = Path(v)
    if not p.is_absolute():
        p = base / p
    p = Path(os.path.abspath(p))
    try:
        exists, is_file = p.exists(), p.is_file()
    except (OSError, ValueError):
        exists = is_file = False
    if not exists:
        raise fail(f"file not found: {p}")
    if not is_file:
        raise fail(f"not a file: {p}")
    return str(p)


DataPath = Annotated[str, BeforeValidator(_check_path), AfterValidator(_resolve_path), at.MinLen(1)]


def list_of(what, *, nonempty=False):
    def check(v):
        if not isinstance(v, (list, tuple)) or (nonempty and not v):
            kind = "a non-empty list" if nonempty else "a list"
            raise fail(f"expected {kind} of {what}, got {show(v)}")
        return list(v)

    return BeforeValidator(check)


def point(sizes, form):
    def check(v):
        if not isinstance(v, (list, tuple)) or len(v) not in sizes:
            raise fail(f"expected a point {form}, got {show(v)}")
        return list(v)

    return Annotated[list[Coordinate], BeforeValidator(check), at.Len(min(sizes), max(sizes))]


Point = point((2, 3), "[x, y] or [x, y, z]")
Point2 = point((2,), "[x, y]")
Point3 = point((3,), "[x, y, z]")


def _check_ring(v):
    if not isinstance(v, (list, tuple)):
        raise fail(f"expected a list of [x, y] points, got {show(v)}")
    try:
        distinct = {tuple(p) if isinstance(p, (list, tuple)) else p for p in v}
    except TypeError:  # a point that is no point: its own check says so
        return list(v)
    if len(distinct) < 3:
        raise fail(f"ring needs at least 3 distinct points, got {len(distinct)}")
    return list(v)


Ring = Annotated[list[Point2], BeforeValidator(_check_ring), at.MinLen(3)]
Holes = Annotated[list[Ring], list_of("rings")]


def _check_filter(v):
    if not isinstance(v, dict) or not v:
        raise fail(f"expected a mapping property: [values...], got {show(v)}")
    return v


Filter = Annotated[dict[str, Any], BeforeValidator(_check_filter)]


# --------------------------------------------------------------- unions
@dataclasses.dataclass(frozen=True)
class OneOfKeys:
    """A union chosen by which of ``keys`` the mapping has."""

    keys: tuple

    def rule(self, v):
        if not isinstance(v, dict):
            return (), f"expected a mapping with one of {list(self.keys)}, got {show(v)}"
        found = [k for k in self.keys if k in v]
        return (), f"expected exactly one of {list(self.keys)}, got {found or sorted(map(str, v))}"


@dataclasses.dataclass(frozen=True)
class OneOfType:
    """A union chosen by the value of ``field``."""

    field: str
    tags: tuple

    def rule(self, v):
        if not isinstance(v, dict):
            return (), f"expected a mapping with a {self.field}, got {show(v)}"
        return (self.field,), f"expected one of {sorted(self.tags)}, got {show(v.get(self.field))}"


@dataclasses.dataclass(frozen=True)
class Either:
    """A union of a few kinds of value, described as ``expected``."""

    expected: str

    def rule(self, v):
        return (), f"expected {self.expected}, got {show(v)}"


def by_key(**members):
    """The member whose key the mapping has (exactly one of them)."""
    keys = tuple(members)

    def tag(v):
        if isinstance(v, BaseModel):
            return v.kind
        if isinstance(v, dict):
            found = [k for k in keys if k in v]
            if len(found) == 1:
                return found[0]
        return None

    union = Union[tuple(Annotated[m, Tag(k)] for k, m in members.items())]  # noqa: UP007
    return Annotated[union, Discriminator(tag), OneOfKeys(keys)]


def by_type(**members):
    """The member named by the mapping's ``type``."""

    def tag(v):
        if isinstance(v, BaseModel):
            return v.type
        t = v.get("type") if isinstance(v, dict) else None
        return t if isinstance(t, str) else None

    union = Union[tuple(Annotated[m, Tag(k)] for k, m in members.items())]  # noqa: UP007
    return Annotated[union, Discriminator(tag), OneOfType("type", tuple(members))]


def section(model):
    """A section that may be left out or null: its keys then take their defaults."""
    return Annotated[model | None, AfterValidator(lambda v: model() if v is None else v)]


class Spec(BaseModel):
    model_config = ConfigDict(extra="forbid")
