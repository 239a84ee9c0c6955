"""ROS map_server occupancy maps (a YAML file naming a PGM or PNG image).

The YAML keys follow ROS 1 map_server and ROS 2 Nav2 ``nav2_map_server``:

``image`` (required)
    Image file, absolute or relative to the YAML file's folder.
``resolution`` (required)
    Cell side in metres, > 0.
``origin`` (required)
    ``[x, y, yaw]``: position of the lower-left corner of the lower-left
    pixel and counter-clockwise rotation of the map about it (radians).
    Integers are accepted; a non-zero yaw is honoured (the polygons are
    rotated), unlike much of the ROS stack, which ignores it.
``negate`` (required)
    ``0``/``1`` or ``false``/``true``: if set, white means occupied.
``occupied_thresh``, ``free_thresh`` (required)
    Numbers in [0, 1] with ``free_thresh <= occupied_thresh``.
``mode`` (optional)
    ``trinary`` (default), ``scale`` or ``raw``.

Other keys are ignored.  Each pixel is reduced to a brightness ``shade`` in
[0, 1] as ``nav2_map_server`` does (``map_io.cpp``): the mean of its colour
channels (grey images: the grey value) divided by the maximum value, so an
RGB image is averaged, not weighted by luminance.  Then, by mode:

* ``trinary``: ``p = 1 - shade`` (``p = shade`` if ``negate``); an image with
  an alpha channel averages the alpha in with the colours first (Nav2 keeps
  that for compatibility).  Occupied if ``p > occupied_thresh``, free if
  ``p < free_thresh``, unknown otherwise.
* ``scale``: as trinary, but alpha is not averaged in; any pixel that is not
  fully opaque is unknown.  Cells with ``free_thresh <= p <= occupied_thresh``
  (Nav2 gives them graded costs 0..100) are neither occupied nor free here:
  they land in ``unknown``.
* ``raw``: the pixel value ``v = round(255 * shade)`` is the occupancy in
  percent, as in Nav2: ``p = v / 100`` for ``v <= 100``, unknown for
  ``v > 100``; ``negate`` is ignored (Nav2 ignores it too).  The thresholds
  then classify ``p`` as above.

Only occupied cells become obstacle polygons (one per 4-connected region,
see :func:`~descswarm_geo.formats.raster.occupancy_to_polygons`); the free and
unknown masks are returned for the caller to use (e.g. as the coverage
domain).  Row 0 of the image is the top of the map.

Images: PGM (binary ``P5``, 8 or 16 bit, and ASCII ``P2``, comments
allowed; ``P2`` is parsed here, the rest by Pillow), PNG (grey, grey+alpha,
RGB, RGBA, palette) and whatever else Pillow opens.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..budget import check, check_raster, decode_bytes
from ..errors import MapError
from ..limits import MAX_COORD, MAX_LENGTH, MIN_LENGTH
from ._common import head, kind, number, read_bytes
from .raster import RasterMap, occupancy_to_polygons, raster_extent

__all__ = ["read_ros_map"]

_MODES = ("trinary", "scale", "raw")
_REQUIRED = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_MAGIC = (
    (b"\x89PNG", "PNG"),
    (b"P5", "binary PGM"),
    (b"P2", "ASCII PGM"),
    (b"P6", "binary PPM"),
    (b"BM", "BMP"),
    (b"\xff\xd8", "JPEG"),
)


def read_ros_map(yaml_path, *, where=None, simplify=True) -> RasterMap:
    """Read a ROS map_server map (YAML + image) into obstacle polygons.

    Parameters
    ----------
    yaml_path : str or os.PathLike
        The map_server YAML file.
    where : str, optional
        Prefix of error messages (the caller's file and key path, e.g.
        ``"maps/x.yaml: obstacles[3].occupancy"``); default: ``yaml_path``.
        Messages read ``<where>: <yaml_path>: <key>: <what was expected>, got
        <what came>`` (``<yaml_path>`` is left out if ``where`` contains it).
    simplify : bool
        Simplify the polygons by at most half a cell (default), see
        :func:`~descswarm_geo.formats.raster.occupancy_to_polygons`.

    Returns
    -------
    RasterMap
        Polygons in the map frame (metres), the map bounds, the resolution,
        the origin ``(x, y, yaw)`` and the occupied / free / unknown masks
        (row 0 = top of the image).

    Raises
    ------
    MapError
        Unreadable or malformed YAML, a missing or wrong-typed key, a
        threshold outside [0, 1], a missing, truncated or unreadable image.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (folder / "m.pgm").write_bytes(b"P2 3 2 255  0 205 254  0 0 254")
    >>> _ = (folder / "m.yaml").write_text(
    ...     "image: m.pgm\\nresolution: 0.5\\norigin: [-1, 0, 0]\\nnegate: 0\\n"
    ...     "occupied_thresh: 0.65\\nfree_thresh: 0.196\\n")
    >>> m = read_ros_map(folder / "m.yaml")
    >>> m.occupied.tolist(), m.unknown.tolist()
    ([[True, False, False], [True, True, False]], [[False, True, False], [False, False, False]])
    >>> m.bounds.tolist(), [p.area for p in m.polygons]
    ([[-1.0, 0.0], [0.5, 1.0]], [0.75])
    """
    import yaml

    from ..safeyaml import load

    yaml_path = Path(yaml_path)
    prefix = head(yaml_path, where)
    text = read_bytes(yaml_path, prefix)
    try:
        doc = load(text, where=prefix)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise MapError(f"{prefix}: invalid YAML{at}: {problem}") from None
    if not isinstance(doc, dict):
        raise MapError(f"{prefix}: expected a mapping of map_server keys, got {kind(doc)}")
    missing = [key for key in _REQUIRED if key not in doc]
    if missing:
        raise MapError(
            f"{prefix}: {missing[0]}: required key is missing "
            f"(map_server needs {', '.join(_REQUIRED)}; got keys {sorted(map(str, doc))})"
        )

    image = doc["image"]
    if not isinstance(image, str) or not image.strip():
        raise MapError(f"{prefix}: image: expected a non-empty file name, got {kind(image)}")
    resolution = number(doc["resolution"], f"{prefix}: resolution", positive=True,
                        unit=(MIN_LENGTH, MAX_LENGTH))
    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapError(f"{prefix}: origin: expected [x, y, yaw] (3 numbers), got {kind(origin)}")
    origin = tuple(number(v, f"{prefix}: origin[{k}]", unit=(-MAX_COORD, MAX_COORD))
                   for k, v in enumerate(origin))
    negate = doc["negate"]
    if isinstance(negate, bool):
        pass
    elif isinstance(negate, int) and negate in (0, 1):
        negate = bool(negate)
    else:
        raise MapError(f"{prefix}: negate: expected 0, 1, true or false, got {kind(negate)}")
    occ_th = number(doc["occupied_thresh"], f"{prefix}: occupied_thresh", unit=(0.0, 1.0))
    free_th = number(doc["free_thresh"], f"{prefix}: free_thresh", unit=(0.0, 1.0))
    if free_th > occ_th:
        raise MapError(
            f"{prefix}: free_thresh: must be <= occupied_thresh ({occ_th:g}), got {free_th:g}"
        )
    mode = doc.get("mode", "trinary")
    if mode not in _MODES:
        raise MapError(f"{prefix}: mode: expected one of {', '.join(_MODES)}, got {kind(mode)}")

    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    image_prefix = f"{prefix}: image: {image_path}"
    if not image_path.is_file():
        raise MapError(f"{image_prefix}: image file not found")
    shade, alpha = _read_shade(image_path, image_prefix)
    occupied, free = _classify(
        shade, alpha, mode=mode, negate=negate, occ_th=occ_th, free_th=free_th
    )
    unknown = ~(occupied | free)
    check_raster(occupied, image_prefix)  # before polygonising: the geometry it expands to
    polygons = occupancy_to_polygons(
        occupied, resolution=resolution, origin=origin[:2], yaw=origin[2], simplify=simplify
    )
    return RasterMap(
        polygons=tuple(polygons),
        bounds=raster_extent(
            occupied.shape, resolution=resolution, origin=origin[:2], yaw=origin[2]
        ),
        resolution=resolution,
        origin=origin,
        occupied=occupied,
        free=free,
        unknown=unknown,
        source=yaml_path,
    )


def _classify(shade, alpha, *, mode, negate, occ_th, free_th):
    """Occupied and free masks from brightness (and alpha), as nav2 map_io."""
    if mode == "raw":
        value = np.rint(shade * 255.0)
        known = value <= 100
        p = np.where(known, value / 100.0, 0.0)
        return known & (p > occ_th), known & (p < free_th)
    opaque = np.ones(shade.shape, dtype=bool)
    if alpha is not None:
        if mode == "trinary":
            shade = (3.0 * shade + alpha) / 4.0
        else:
            opaque = alpha >= 1.0
    p = shade if negate else 1.0 - shade
    return opaque & (p > occ_th), opaque & (p < free_th)


def _read_shade(path: Path, prefix: str):
    """Brightness in [0, 1] (mean of colour channels) and alpha (or None)."""
    data = read_bytes(path, prefix)
    if not data:
        raise MapError(f"{prefix}: image file is empty")
    from PIL import Image, UnidentifiedImageError

    try:
        img = Image.open(io.BytesIO(data))  # reads the header only
        width, height = img.size
        check(prefix, {f"decoding {width:,} x {height:,} pixels": decode_bytes(width, height)},
              advice="use a smaller image")
        img.load()
    except UnidentifiedImageError:
        known = next((name for magic, name in _MAGIC if data.startswith(magic)), None)
        if known is not None:
            raise MapError(f"{prefix}: cannot decode image: truncated or corrupt {known}") from None
        raise MapError(
            f"{prefix}: not an image: expected PGM (magic P5 or P2) or PNG, and the file "
            f"({len(data)} bytes) starts with neither"
        ) from None
    except (OSError, ValueError, SyntaxError, EOFError):
        # the decoder's own message can quote the file's bytes: say what it is not instead
        known = next((name for magic, name in _MAGIC if data.startswith(magic)), "image")
        raise MapError(f"{prefix}: cannot decode image: truncated or corrupt {known} "
                       f"({len(data)} bytes)") from None
    except Image.DecompressionBombError as exc:
        raise MapError(f"{prefix}: image too large ({exc})") from None
    mode = img.mode
    if mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    elif mode == "PA":
        img = img.convert("RGBA")
    elif mode == "1":
        img = img.convert("L")
    elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
        img = img.convert("RGB")
    mode = img.mode
    array = np.asarray(img)
    if mode == "L":
        return array / 255.0, None
    if mode == "LA":
        return array[..., 0] / 255.0, array[..., 1] / 255.0
    if mode == "RGB":
        return array.mean(axis=-1) / 255.0, None
    if mode == "RGBA":
        return array[..., :3].mean(axis=-1) / 255.0, array[..., 3] / 255.0
    if mode == "I" or mode.startswith("I;16"):
        array = np.asarray(array, dtype=np.float64)
        if array.min() < 0 or array.max() > 65535:
            raise MapError(f"{prefix}: integer image values outside 0..65535")
        return array / 65535.0, None
    raise MapError(f"{prefix}: unsupported image mode {mode!r} (expected grey, RGB or RGBA)")
