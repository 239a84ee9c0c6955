"""MovingAI grid maps (``.map``, the pathfinding / MAPF benchmark format).

A file is a header, then the line ``map``, then ``height`` rows of ``width``
characters::

    type octile
    height 4
    width 6
    map
    ..@@..
    ......

Header lines (``type``, ``height``, ``width``) may come in any order; ``type``
may be absent, ``height`` and ``width`` are required.  Lines end in LF or
CRLF.  Terrain: ``@ O T W`` (out of bounds, out of bounds, trees, water) are
blocked, ``. G S`` (ground, ground, swamp) are free; any other character is an
error.  Row 0 is the top of the map (MovingAI's y grows downward), so it maps
to the highest y; the map's lower-left corner is at (0, 0) and a cell is
``cell_size`` metres.  A MovingAI cell ``(x, y)`` (as in ``.scen`` files)
therefore has its centre at ``((x + 0.5) * cell_size, (H - y - 0.5) * cell_size)``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..budget import check_raster
from ..errors import MapError
from ..limits import MAX_LENGTH, MIN_LENGTH
from ._common import head, number, read_bytes
from .raster import RasterMap, occupancy_to_polygons, raster_extent

__all__ = ["BLOCKED", "FREE", "read_movingai"]

#: Terrain characters that block motion.
BLOCKED = "@OTW"
#: Terrain characters that are free.
FREE = ".GS"

_HEADER_KEYS = ("type", "height", "width")


def read_movingai(path, *, cell_size=1.0, where=None, simplify=True) -> RasterMap:
    """Read a MovingAI ``.map`` file into obstacle polygons.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.map`` file.
    cell_size : float
        Side of a cell in metres, > 0.
    where : str, optional
        Prefix of error messages (caller's file and key path); default: ``path``.
    simplify : bool
        Simplify the polygons by at most half a cell (default), see
        :func:`~descswarm_geo.formats.raster.occupancy_to_polygons`.

    Returns
    -------
    RasterMap
        ``origin = (0.0, 0.0, 0.0)``, ``resolution = cell_size``; ``occupied``
        marks ``@ O T W`` cells, ``free`` marks ``. G S``, ``unknown`` is all
        False.

    Raises
    ------
    MapError
        Unreadable file, a missing or malformed header line, rows that do not
        match ``height`` and ``width``, or an unknown terrain character (the
        message names the line and column, both from 1).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "tiny.map"
    >>> _ = path.write_bytes(b"height 2\\r\\nwidth 3\\r\\nmap\\r\\n.@@\\r\\n..T\\r\\n")
    >>> m = read_movingai(path, cell_size=0.5)
    >>> m.occupied.tolist()
    [[False, True, True], [False, False, True]]
    >>> [p.bounds for p in m.polygons]
    [(0.5, 0.0, 1.5, 1.0)]
    """
    path = Path(path)
    prefix = head(path, where)
    cell_size = number(
        cell_size, f"{prefix}: cell_size", positive=True, unit=(MIN_LENGTH, MAX_LENGTH)
    )
    text = read_bytes(path, prefix).decode("latin-1")
    lines = text.split("\n")
    lines = [line.removesuffix("\r") for line in lines]

    header: dict = {}
    row_start = None
    for k, line in enumerate(lines):
        words = line.split()
        if not words:
            continue
        key = words[0].lower()
        if key == "map" and len(words) == 1:
            row_start = k + 1
            break
        if key not in _HEADER_KEYS or len(words) != 2:
            raise MapError(
                f"{prefix}: line {k + 1}: expected a header line 'type <name>', "
                f"'height <rows>', 'width <columns>' or 'map', got a line of {len(words)} "
                f"word{'' if len(words) == 1 else 's'}"
            )
        if key in header:
            raise MapError(f"{prefix}: line {k + 1}: header '{key}' given twice")
        if key != "type":
            try:
                value = int(words[1])
            except ValueError:
                value = 0
            if value <= 0:
                raise MapError(f"{prefix}: line {k + 1}: {key}: expected a positive integer")
            header[key] = value
        else:
            header[key] = words[1]
    if row_start is None:
        raise MapError(f"{prefix}: no 'map' line: expected the header to end with a line 'map'")
    for key in ("height", "width"):
        if key not in header:
            raise MapError(f"{prefix}: header: required line '{key} <n>' is missing")
    height, width = header["height"], header["width"]

    rows = lines[row_start:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise MapError(
            f"{prefix}: line {row_start + 1}: expected {height} map rows (header 'height'), "
            f"got {len(rows)}"
        )
    for r, row in enumerate(rows):
        if len(row) != width:
            raise MapError(
                f"{prefix}: line {row_start + r + 1}: expected {width} characters "
                f"(header 'width'), got {len(row)}"
            )
    grid = np.frombuffer("".join(rows).encode("latin-1"), dtype=np.uint8).reshape(height, width)
    blocked = np.isin(grid, np.frombuffer(BLOCKED.encode(), dtype=np.uint8))
    free = np.isin(grid, np.frombuffer(FREE.encode(), dtype=np.uint8))
    bad = ~(blocked | free)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise MapError(
            f"{prefix}: line {row_start + r + 1}, column {c + 1}: unknown terrain character "
            f"{chr(grid[r, c])!r}, expected one of '{BLOCKED}' (blocked) or '{FREE}' (free)"
        )
    check_raster(blocked, prefix)  # before polygonising: the geometry it expands to
    polygons = occupancy_to_polygons(blocked, resolution=cell_size, simplify=simplify)
    return RasterMap(
        polygons=tuple(polygons),
        bounds=raster_extent(blocked.shape, resolution=cell_size),
        resolution=cell_size,
        origin=(0.0, 0.0, 0.0),
        occupied=blocked,
        free=free,
        unknown=np.zeros_like(blocked),
        source=path,
    )
