"""The map format, declared once (pydantic models), and everything generated from it.

* :mod:`~descswarm_geo.spec.model`: one model per section, one field per key
  (type, default, range, equation);
* :mod:`~descswarm_geo.spec.check`: :func:`validate` (our messages) and
  :func:`json_schema` (``descswarm schema``);
* :mod:`~descswarm_geo.spec._types`: the value types and unions the models use.

``MapSpec.model_dump()`` of a checked map is what ``resolved.yaml`` records.
"""

from ._types import show
from .check import json_schema, validate
from .model import VERSION, FixedAgent, MapSpec, RandomGroup

__all__ = ["VERSION", "FixedAgent", "MapSpec", "RandomGroup", "json_schema", "show", "validate"]
