"""JSON Schema (draft 2020-12) of the map format, version 1.

The loader (:mod:`descswarm_geo.mapfile`) is the authority: it checks
everything here and more (ranges between keys such as ``r < R``, files that
must exist, agents that start inside obstacles).  A test validates every
shipped map against this schema, so the two cannot drift apart silently.
"""

from __future__ import annotations

__all__ = ["json_schema"]

_NUM = {"type": "number"}
_POS = {"type": "number", "exclusiveMinimum": 0}
_NONNEG = {"type": "number", "minimum": 0}
_P2 = {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2}
_P3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}
_PT = {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 3}
_RING = {"type": "array", "items": _P2, "minItems": 3}


def _obj(props, required=()):
    return {"type": "object", "properties": props, "required": list(required), "additionalProperties": False}


def _shapes():
    circle = _obj({"center": _P2, "radius": _POS}, ["center", "radius"])
    box = _obj({"min": _PT, "max": _PT}, ["min", "max"])
    sphere = _obj({"center": _P3, "radius": _POS}, ["center", "radius"])
    return circle, box, sphere


def _region(extra=None):
    circle, box, sphere = _shapes()
    extra = extra or {}
    return {
        "oneOf": [
            _obj({"polygon": _RING, "holes": {"type": "array", "items": _RING}, **extra}, ["polygon", *extra]),
            _obj({"circle": circle, **extra}, ["circle", *extra]),
            _obj({"box": box, **extra}, ["box", *extra]),
            _obj({"sphere": sphere, **extra}, ["sphere", *extra]),
        ]
    }


def nullable(s):
    return {"oneOf": [{"type": "null"}, s]}


def json_schema() -> dict:
    """The schema as a dict (``descswarm schema`` prints it)."""
    circle, box, sphere = _shapes()
    common = {"name": {"type": "string"}, "known": {"type": "boolean"}}
    path = {"type": "string", "minLength": 1}
    obstacle = {
        "oneOf": [
            _obj({"polygon": _RING, "holes": {"type": "array", "items": _RING}, **common}, ["polygon"]),
            _obj({"circle": circle, **common}, ["circle"]),
            _obj({"box": box, **common}, ["box"]),
            _obj({"sphere": sphere, **common}, ["sphere"]),
            _obj({"geojson": path, "select": {"type": "object"}, "exclude": {"type": "object"}, **common},
                 ["geojson"]),
            _obj({"occupancy": path, **common}, ["occupancy"]),
            _obj({"movingai": path, "cell_size": _POS, **common}, ["movingai"]),
            _obj({"mesh": path, "scale": _POS, "translate": _P3, **common}, ["mesh"]),
        ]
    }
    descriptor = {
        "oneOf": [
            _obj({"type": {"const": "gaussian"}, "peak": _POS, "sigma": _POS}, ["type", "sigma"]),
            _obj({"type": {"const": "sigmoid"}, "peak": _POS, "range": _POS, "steepness": _POS},
                 ["type", "range", "steepness"]),
            _obj({"type": {"const": "sigmoid_fov"}, "peak": _POS, "range": _POS, "steepness": _POS,
                  "fov_deg": {"type": "number", "exclusiveMinimum": 0, "maximum": 360},
                  "angular_steepness": _POS},
                 ["type", "range", "steepness", "fov_deg", "angular_steepness"]),
        ]
    }
    agent = {
        "oneOf": [
            _obj({"position": _PT, "heading_deg": _NUM, "descriptor": descriptor}, ["position", "descriptor"]),
            _obj({
                "random": _obj({"count": {"type": "integer", "minimum": 1}, "region": _region(),
                                "seed": {"type": "integer", "minimum": 0},
                                "sweep_seed": {"type": "integer"}}, ["count", "region"]),
                "heading_deg": _NUM,
                "descriptor": descriptor,
            }, ["random", "descriptor"]),
        ]
    }
    demand = {"oneOf": [_NONNEG, {"type": "array", "minItems": 1, "items": _region({"value": _NONNEG})}]}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://descswarm-geo.invalid/map-format/v1",
        "title": "descswarm_geo map file, version 1",
        "type": "object",
        "additionalProperties": False,
        "required": ["agents"],
        "properties": {
            "version": {"const": 1},
            "name": {"type": "string", "minLength": 1},
            "domain": _obj({
                "bounds": {"type": "array", "items": _PT, "minItems": 2, "maxItems": 2},
                "resolution": _POS,
                "importance": _POS,
            }),
            "obstacles": nullable({"type": "array", "items": obstacle}),
            "task": _obj({"type": {"enum": ["static", "effective", "dynamic"]}, "demand": demand,
                          "decay": _NONNEG}),
            "agents": {"type": "array", "minItems": 1, "items": agent},
            "controller": _obj({
                "beta": _POS,
                "weight": _obj({"kind": {"enum": ["quadratic", "positive", "clipped"]}, "floor": _NONNEG}),
                "obstacle": nullable(_obj({"r": _NONNEG, "R": _POS, "M": _POS,
                                           "barrier": {"enum": ["paper", "capped"]}}, ["r", "R"])),
                "collision": nullable(_obj({"omega": _POS, "r": _NONNEG, "R": _POS, "D": _POS, "d": _POS,
                                            "M": _POS, "alpha": nullable(_POS),
                                            "barrier": {"enum": ["paper", "capped"]}})),
            }),
            "sensing": _obj({"detection": {"type": "boolean"}, "threshold": _POS,
                             "occlusion": {"type": "boolean"}}),
            "simulation": _obj({
                "dt": _POS,
                "steps": {"type": "integer", "minimum": 0},
                "max_speed": nullable(_POS),
                "guard": {"type": "boolean"},
                "stop_when": _obj({"cost_below": nullable(_NUM), "speed_below": nullable(_POS),
                                   "patience": {"type": "integer", "minimum": 1}}),
            }),
        },
    }
