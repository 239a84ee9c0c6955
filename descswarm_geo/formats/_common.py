"""Shared helpers of the format readers: error prefixes, file access, checks.

Every reader names its errors after ``where`` (the caller's file and key path,
e.g. ``maps/x.yaml: obstacles[3].occupancy``) followed by the file it reads,
or after that file alone when ``where`` is not given.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import MapError

__all__ = ["head", "kind", "number", "read_bytes"]


def head(path, where) -> str:
    """Prefix of every error message about ``path`` read for ``where``."""
    path = str(path)
    if where is None:
        return path
    where = str(where)
    # Callers often name the file already ("x.yaml: obstacles[3].occupancy (ros/map.yaml)").
    return where if path in where else f"{where}: {path}"


def read_bytes(path: Path, prefix: str) -> bytes:
    """The contents of ``path``; a :class:`MapError` if it cannot be read."""
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise MapError(f"{prefix}: file not found") from None
    except IsADirectoryError:
        raise MapError(f"{prefix}: expected a file, got a directory") from None
    except OSError as exc:
        raise MapError(f"{prefix}: cannot read file: {exc.strerror or exc}") from exc


def kind(value) -> str:
    """Short description of a parsed value for messages: ``'list [1, 2]'``."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{type(value).__name__} {text}"


def number(value, where: str, *, positive: bool = False, unit: tuple | None = None) -> float:
    """``value`` as a finite float (ints allowed, bools not), else a MapError.

    ``positive`` requires ``> 0``; ``unit = (lo, hi)`` requires ``lo <= value <= hi``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{where}: expected a number, got {kind(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise MapError(f"{where}: expected a finite number, got {value}")
    if positive and not value > 0:
        raise MapError(f"{where}: must be > 0, got {value:g}")
    if unit is not None and not unit[0] <= value <= unit[1]:
        raise MapError(f"{where}: must be in [{unit[0]:g}, {unit[1]:g}], got {value:g}")
    return value
