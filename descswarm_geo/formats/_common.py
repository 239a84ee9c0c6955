"""Shared helpers of the format readers: error prefixes, file access, checks.

Every reader names its errors after ``where`` (the caller's file and key path,
e.g. ``maps/x.yaml: obstacles[3].occupancy``) followed by the file it reads,
or after that file alone when ``where`` is not given.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

from ..errors import MapError

__all__ = ["check_regular_file", "head", "kind", "number", "read_bytes"]


def head(path, where) -> str:
    """Prefix of every error message about ``path`` read for ``where``."""
    path = str(path)
    if where is None:
        return path
    where = str(where)
    # Callers often name the file already ("x.yaml: obstacles[3].occupancy (ros/map.yaml)").
    return where if path in where else f"{where}: {path}"


#: pseudo-file systems whose "regular files" are views of the running system, never map data
_SYSTEM_DIRS = ("/proc", "/sys", "/dev")


def check_regular_file(path, prefix: str) -> Path:
    """``path`` if it is a regular file outside /proc, /sys and /dev, else a :class:`MapError`.

    Device nodes, FIFOs and sockets are refused before they are opened (a FIFO would block,
    a device could be endless), and so are the kernel's pseudo-files, whose contents are the
    process's environment or the machine's state, never a map.
    """
    path = Path(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MapError(f"{prefix}: file not found") from None
    except OSError as exc:
        raise MapError(f"{prefix}: cannot read file: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise MapError(f"{prefix}: expected a file, got a directory")
    real = os.path.realpath(path)
    if not stat.S_ISREG(st.st_mode) or any(real == d or real.startswith(d + os.sep)
                                           for d in _SYSTEM_DIRS):
        raise MapError(f"{prefix}: not a regular file (devices, FIFOs and /proc, /sys, /dev "
                       "are not read)")
    return path


#: bytes of memory per byte of a file while it is parsed (text, lines, Python objects)
PARSE_BYTES_PER_BYTE = 16


def read_bytes(path: Path, prefix: str) -> bytes:
    """The contents of ``path``; a :class:`MapError` if it is not a readable regular file, a
    :class:`~descswarm_geo.errors.ResourceError` if parsing it could not fit in memory."""
    from ..budget import check

    path = check_regular_file(path, prefix)
    size = path.stat().st_size
    check(prefix, {f"parsing a file of {size:,} bytes": PARSE_BYTES_PER_BYTE * size})
    try:
        return path.read_bytes()
    except OSError as exc:
        raise MapError(f"{prefix}: cannot read file: {exc.strerror or exc}") from None


def kind(value) -> str:
    """What a parsed value is, for messages, without its contents: ``'a string of 12 characters'``.

    Messages about a file say what it is not, never what it holds (a file that is not a map may
    be anything, an environment or a password file): numbers, booleans and null are shown,
    strings and containers only by type and size.
    """
    if value is None or isinstance(value, (bool, int, float)):
        return f"{type(value).__name__} {value!r}"
    if isinstance(value, str):
        return f"a string of {len(value)} characters"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} items"
    if isinstance(value, dict):
        return f"a mapping of {len(value)} keys"
    return f"a value of type {type(value).__name__}"


def number(value, where: str, *, positive: bool = False, unit: tuple | None = None) -> float:
    """``value`` as a finite float (ints allowed, bools not), else a MapError.

    ``positive`` requires ``> 0``; ``unit = (lo, hi)`` requires ``lo <= value <= hi``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"{where}: expected a number, got {kind(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond the float range
        raise MapError(
            f"{where}: expected a finite number, got an integer of {len(str(value))} digits"
        ) from None
    if not math.isfinite(value):
        raise MapError(f"{where}: expected a finite number, got {value}")
    if positive and not value > 0:
        raise MapError(f"{where}: must be > 0, got {value:g}")
    if unit is not None and not unit[0] <= value <= unit[1]:
        raise MapError(f"{where}: must be in [{unit[0]:g}, {unit[1]:g}], got {value:g}")
    return value
