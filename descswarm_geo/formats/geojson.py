"""GeoJSON floor plans: every Polygon / MultiPolygon is one obstacle.

Accepted documents: a ``FeatureCollection``, a single ``Feature``, or a bare
geometry; ``GeometryCollection`` members are searched recursively.  Each
``Polygon`` or ``MultiPolygon`` becomes one obstacle (a MultiPolygon stays one
MultiPolygon obstacle); every other geometry type, and features whose
geometry is ``null`` or empty, are skipped and counted in
:attr:`VectorMap.skipped`.  Rings must be closed (first position equal to the
last, RFC 7946 section 3.1.6) and the polygons valid: an invalid polygon is an
error naming the feature (with shapely's reason); nothing is repaired.

Units.  Coordinates are read as longitude/latitude in degrees when

* the document has a ``crs`` member naming CRS84 or EPSG:4326
  (``urn:ogc:def:crs:OGC:1.3:CRS84``, ``urn:ogc:def:crs:EPSG::4326``,
  ``EPSG:4326``, ...; either way the order is longitude, latitude as in
  every GeoJSON file), or
* it has no ``crs`` member (RFC 7946: WGS 84 lon/lat) and every polygon
  coordinate lies within [-180, 180] x [-90, 90].

A ``crs`` naming any other system (or ``"crs": null``), or coordinates out of
lon/lat range without a ``crs``, are taken as metres in a local Cartesian
frame and used unchanged.  ``coordinates="lonlat"`` or ``"metres"`` overrides
the guess, which matters for small metric plans without a ``crs`` member:
they fit in the lon/lat ranges and would otherwise be read as degrees.

Projection.  Lon/lat is projected to a local metric frame by the
equirectangular (local tangent plane) projection about the centre
``(lon0, lat0)`` of the polygons' bounding box::

    x = N(lat0) * cos(lat0) * (lon - lon0)        (angles in radians)
    y = M(lat0) * (lat - lat0)

with the WGS 84 radii of curvature at ``lat0`` (prime vertical ``N``,
meridian ``M``) by default, or the mean Earth radius R = 6371008.8 m for
both with ``earth="sphere"``.  Its relative distance error over an extent of
half-width ``L`` is about ``tan(lat0) * L / R`` (the meridians converge;
second-order terms are ``(L / R)**2``): 8e-5 at latitude 45 degrees and
1.4e-4 at 60 degrees for L = 500 m, and below 0.1 % for any extent up to
+-1 km below latitude 80 degrees.  The sphere adds a scale error that
depends on latitude only, up to 0.56 % (the Earth is flattened; at the
Westport House plan, latitude 56.5, 0.34 % in x and 0.14 % in y), so
use it only to agree with software that uses the sphere.  Maps that straddle the antimeridian
are not supported.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MapError
from ._common import head, kind, read_bytes

__all__ = ["MEAN_EARTH_RADIUS", "TangentPlane", "VectorMap", "read_geojson"]

#: Mean Earth radius (IUGG), metres.
MEAN_EARTH_RADIUS = 6371008.8
_WGS84_A = 6378137.0
_WGS84_F = 1.0 / 298.257223563

_LONLAT_CRS = re.compile(r"(CRS:?84|EPSG(:|::|:[0-9.]*:|/[0-9.]+/)4326)$")
_POLYGONAL = ("Polygon", "MultiPolygon")
_OTHER = ("Point", "MultiPoint", "LineString", "MultiLineString")


@dataclass(frozen=True)
class TangentPlane:
    """Equirectangular projection of lon/lat about ``(lon0, lat0)``.

    Attributes
    ----------
    lon0, lat0 : float
        Centre of projection, degrees.
    metres_per_degree : tuple of float
        ``(kx, ky)``: ``x = kx * (lon - lon0)``, ``y = ky * (lat - lat0)``.
    earth : str
        ``"wgs84"`` (radii of curvature of the WGS 84 ellipsoid at ``lat0``)
        or ``"sphere"`` (mean radius 6371008.8 m).
    """

    lon0: float
    lat0: float
    metres_per_degree: tuple
    earth: str

    @classmethod
    def about(cls, lon0: float, lat0: float, *, earth: str = "wgs84") -> TangentPlane:
        """The projection centred on ``(lon0, lat0)`` degrees."""
        phi = math.radians(lat0)
        if earth == "wgs84":
            e2 = _WGS84_F * (2.0 - _WGS84_F)
            w = math.sqrt(1.0 - e2 * math.sin(phi) ** 2)
            n_radius, m_radius = _WGS84_A / w, _WGS84_A * (1.0 - e2) / w**3
        elif earth == "sphere":
            n_radius = m_radius = MEAN_EARTH_RADIUS
        else:
            raise ValueError(f"earth must be 'wgs84' or 'sphere', got {earth!r}")
        rad = math.pi / 180.0
        return cls(
            float(lon0), float(lat0), (n_radius * math.cos(phi) * rad, m_radius * rad), earth
        )

    def forward(self, lonlat) -> np.ndarray:
        """``(N, 2)`` lon/lat degrees to ``(N, 2)`` metres."""
        lonlat = np.asarray(lonlat, dtype=np.float64).reshape(-1, 2)
        kx, ky = self.metres_per_degree
        return np.column_stack([kx * (lonlat[:, 0] - self.lon0), ky * (lonlat[:, 1] - self.lat0)])

    def inverse(self, xy) -> np.ndarray:
        """``(N, 2)`` metres to ``(N, 2)`` lon/lat degrees."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        kx, ky = self.metres_per_degree
        return np.column_stack([self.lon0 + xy[:, 0] / kx, self.lat0 + xy[:, 1] / ky])

    def __str__(self) -> str:
        radius = "WGS 84 radii of curvature" if self.earth == "wgs84" else "sphere R=6371008.8 m"
        return (
            f"equirectangular tangent plane about lon0={self.lon0:.9f}, "
            f"lat0={self.lat0:.9f} ({radius})"
        )


@dataclass(frozen=True, eq=False)
class VectorMap:
    """Obstacle polygons read from a vector floor plan.

    Attributes
    ----------
    polygons : tuple of shapely.Polygon or shapely.MultiPolygon
        One obstacle per polygonal geometry, in metres.
    names : tuple of str
        Per obstacle: the feature's ``properties.name``, else its
        ``properties.id``, else its top-level ``id``, else its key path
        (``features[3]``); ``[k]`` is appended for member k of a
        GeometryCollection with several members; repeats are made unique by
        appending ``#2``, ``#3``, ...
    properties : tuple of dict
        Per obstacle: the feature's ``properties`` (``{}`` if none), e.g. to
        drop a ``building_outline`` that encloses the other obstacles.
    bounds : ndarray of shape (2, 2)
        ``[[xmin, ymin], [xmax, ymax]]`` of the polygons, metres.
    projection : str
        How coordinates were turned into metres, human-readable.
    tangent_plane : TangentPlane or None
        The projection's parameters, or None if the file was in metres.
    crs : str or None
        The name given by the file's ``crs`` member, if any.
    skipped : dict of str to int
        Geometries that are not obstacles, counted by type (``"null"`` for a
        feature without geometry, ``"empty"`` for empty polygons).
    source : pathlib.Path
        The file read.
    """

    polygons: tuple
    names: tuple
    properties: tuple
    bounds: np.ndarray
    projection: str
    tangent_plane: TangentPlane | None
    crs: str | None
    skipped: dict
    source: Path


def read_geojson(
    path, *, where=None, coordinates="auto", earth="wgs84", tangent_plane=None
) -> VectorMap:
    """Read the polygons of a GeoJSON file as obstacles, in metres.

    Parameters
    ----------
    path : str or os.PathLike
        The GeoJSON file.
    where : str, optional
        Prefix of error messages (caller's file and key path); default: ``path``.
    coordinates : {"auto", "lonlat", "metres"}
        How to read coordinates; ``"auto"`` follows the rules of the module
        docstring (``crs`` member, else RFC 7946 lon/lat if in range).
    earth : {"wgs84", "sphere"}
        Earth model of the lon/lat projection (module docstring).
    tangent_plane : TangentPlane, optional
        Projection to use for lon/lat files instead of one centred on this
        file's polygons, e.g. ``read_geojson(floor).tangent_plane`` to put a
        building outline and its floors in one metric frame.

    Returns
    -------
    VectorMap

    Raises
    ------
    MapError
        Unreadable file or invalid JSON, a malformed GeoJSON object, unclosed
        or too short rings, invalid polygons (naming the feature and
        shapely's reason), lon/lat out of range, or no polygon at all.

    Examples
    --------
    >>> import json, pathlib, tempfile
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "room.geojson"
    >>> square = [[[0, 0], [4, 0], [4, 3], [0, 3], [0, 0]]]
    >>> _ = path.write_text(json.dumps({
    ...     "type": "Feature", "properties": {"name": "desk"},
    ...     "geometry": {"type": "Polygon", "coordinates": square}}))
    >>> m = read_geojson(path, coordinates="metres")
    >>> m.names, m.polygons[0].area, m.bounds.tolist()
    (('desk',), 12.0, [[0.0, 0.0], [4.0, 3.0]])
    """
    import shapely

    if coordinates not in ("auto", "lonlat", "metres"):
        raise ValueError(f"coordinates must be 'auto', 'lonlat' or 'metres', got {coordinates!r}")
    if earth not in ("wgs84", "sphere"):
        raise ValueError(f"earth must be 'wgs84' or 'sphere', got {earth!r}")
    path = Path(path)
    prefix = head(path, where)
    raw = read_bytes(path, prefix)
    try:
        _check_depth(raw, prefix)
        doc = json.loads(raw)
    except UnicodeDecodeError as exc:
        raise MapError(f"{prefix}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise MapError(
            f"{prefix}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    if not isinstance(doc, dict):
        raise MapError(f"{prefix}: expected a GeoJSON object, got {kind(doc)}")

    found = []  # (key path, geometry type, [rings of each part], properties, name)
    skipped: dict = {}
    _collect(doc, "", prefix, found, skipped, None, None)
    if not found:
        raise MapError(
            f"{prefix}: no Polygon or MultiPolygon geometry found (skipped: {skipped or 'nothing'})"
        )

    crs_name, lonlat = _units(doc, prefix, found, coordinates)
    every = np.concatenate([r for _, _, parts, _, _ in found for rings in parts for r in rings])
    plane = None
    if lonlat:
        bad = (np.abs(every[:, 0]) > 180) | (np.abs(every[:, 1]) > 90)
        if bad.any():
            raise MapError(
                f"{prefix}: coordinates: expected longitude in [-180, 180] and latitude in "
                f"[-90, 90] for a lon/lat file, got {every[bad][0].tolist()}"
            )
        lo, hi = every.min(axis=0), every.max(axis=0)
        plane = tangent_plane or TangentPlane.about(
            (lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, earth=earth
        )
        projection = str(plane)
    else:
        projection = "none: coordinates in metres" + (f" (crs {crs_name!r})" if crs_name else "")

    polygons, names, props = [], [], []
    for key, geom_type, parts, properties, name in found:
        made = []
        for rings in parts:
            rings = [plane.forward(r) if plane is not None else r for r in rings]
            made.append(shapely.Polygon(rings[0], rings[1:]))
        geom = made[0] if geom_type == "Polygon" else shapely.MultiPolygon(made)
        if not shapely.is_valid(geom):
            raise MapError(
                f"{prefix}: {key}: invalid {geom.geom_type}: {shapely.is_valid_reason(geom)}"
            )
        polygons.append(geom)
        names.append(name if name is not None else key)
        props.append(properties)
    lo = np.min([g.bounds[:2] for g in polygons], axis=0)
    hi = np.max([g.bounds[2:] for g in polygons], axis=0)
    return VectorMap(
        polygons=tuple(polygons),
        names=_unique(names),
        properties=tuple(props),
        bounds=np.array([lo, hi], dtype=np.float64),
        projection=projection,
        tangent_plane=plane,
        crs=crs_name,
        skipped=skipped,
        source=path,
    )


#: Most nesting levels of arrays and objects a GeoJSON file may have (a MultiPolygon needs 9).
MAX_JSON_DEPTH = 100
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def _check_depth(raw, prefix):
    """MapError if the JSON nests deeper than MAX_JSON_DEPTH (json.loads would hit RecursionError).

    The brackets are counted outside strings, vectorised, before anything is parsed.
    """
    data = raw if isinstance(raw, bytes) else str(raw).encode("utf-8", "surrogatepass")
    if data.count(b"[") + data.count(b"{") <= MAX_JSON_DEPTH:
        return
    bare = _JSON_STRING.sub(b'""', data)  # valid JSON strings hold no raw newline: lines are kept
    codes = np.frombuffer(bare, dtype=np.uint8)
    step = ((codes == ord("[")) | (codes == ord("{"))).astype(np.int64) - (
        (codes == ord("]")) | (codes == ord("}"))
    )
    depth = np.cumsum(step)
    if depth.size and depth.max() > MAX_JSON_DEPTH:
        at = int(np.argmax(depth > MAX_JSON_DEPTH))
        line = bare.count(b"\n", 0, at) + 1
        raise MapError(
            f"{prefix}: JSON nested deeper than {MAX_JSON_DEPTH} levels "
            f"(arrays and objects, at line {line})"
        )


def _units(doc, prefix, found, coordinates):
    """The ``crs`` name (or None) and whether coordinates are lon/lat."""
    crs_name = None
    if "crs" in doc and doc["crs"] is not None:
        crs = doc["crs"]
        props = crs.get("properties") if isinstance(crs, dict) else None
        if not isinstance(props, dict):
            raise MapError(
                f"{prefix}: crs: expected {{'type': 'name', 'properties': {{'name': ...}}}}, "
                f"got {kind(crs)}"
            )
        crs_name = str(props.get("name", props.get("href", "")))
    if coordinates != "auto":
        return crs_name, coordinates == "lonlat"
    if "crs" in doc:
        return crs_name, bool(crs_name and _LONLAT_CRS.search(crs_name.strip().upper()))
    for _, _, parts, _, _ in found:
        for rings in parts:
            for ring in rings:
                if (np.abs(ring[:, 0]) > 180).any() or (np.abs(ring[:, 1]) > 90).any():
                    return None, False
    return None, True


def _collect(obj, key, prefix, found, skipped, properties, name):
    """Append the polygonal geometries under ``obj`` (at ``key``) to ``found``."""
    at = f"{prefix}: {key}" if key else prefix
    if not isinstance(obj, dict):
        raise MapError(f"{at}: expected a GeoJSON object, got {kind(obj)}")
    kind_ = obj.get("type")
    dot = f"{key}." if key else ""
    if kind_ == "FeatureCollection":
        features = obj.get("features")
        if not isinstance(features, list):
            raise MapError(f"{at}: features: expected a list of Features, got {kind(features)}")
        for k, feature in enumerate(features):
            _collect(feature, f"{dot}features[{k}]", prefix, found, skipped, None, None)
    elif kind_ == "Feature":
        props = obj.get("properties")
        if props is not None and not isinstance(props, dict):
            raise MapError(f"{at}: properties: expected an object or null, got {kind(props)}")
        props = props or {}
        label = None
        for candidate in (props.get("name"), props.get("id"), obj.get("id")):
            if candidate is not None and str(candidate).strip():
                label = str(candidate)
                break
        if label is None:
            label = key or "feature"
        geometry = obj.get("geometry", None)
        if geometry is None:
            skipped["null"] = skipped.get("null", 0) + 1
            return
        _collect(geometry, f"{dot}geometry", prefix, found, skipped, props, label)
    elif kind_ == "GeometryCollection":
        members = obj.get("geometries")
        if not isinstance(members, list):
            raise MapError(f"{at}: geometries: expected a list of geometries, got {kind(members)}")
        for k, member in enumerate(members):
            sub = f"{dot}geometries[{k}]"
            # Several polygons under one feature are told apart by their index.
            sub_name = name if name is None else (name if len(members) == 1 else f"{name}[{k}]")
            _collect(member, sub, prefix, found, skipped, properties, sub_name)
    elif kind_ in _POLYGONAL:
        coords = obj.get("coordinates")
        where_ = f"{at}: coordinates"
        if kind_ == "Polygon":
            parts = [] if coords == [] else [_polygon(coords, where_)]
        else:
            if not isinstance(coords, list):
                raise MapError(f"{where_}: expected a list of polygons, got {kind(coords)}")
            parts = [_polygon(p, f"{where_}[{k}]") for k, p in enumerate(coords) if p != []]
        if not parts:
            skipped["empty"] = skipped.get("empty", 0) + 1
            return
        found.append((key or "geometry", kind_, parts, dict(properties or {}), name))
    elif kind_ in _OTHER:
        skipped[kind_] = skipped.get(kind_, 0) + 1
    else:
        raise MapError(
            f"{at}: type: expected a GeoJSON type (FeatureCollection, Feature, Polygon, ...), "
            f"got {kind(kind_)}"
        )


def _polygon(coords, where):
    """Rings of one GeoJSON polygon as ``(n, 2)`` arrays, checked."""
    if not isinstance(coords, list) or not coords:
        raise MapError(f"{where}: expected a non-empty list of linear rings, got {kind(coords)}")
    rings = []
    for k, ring in enumerate(coords):
        at = f"{where}[{k}]"
        if not isinstance(ring, list) or not all(isinstance(p, list) for p in ring):
            raise MapError(f"{at}: expected a list of positions [x, y], got {kind(ring)}")
        if any(len(p) < 2 for p in ring):
            raise MapError(f"{at}: every position needs at least 2 numbers [x, y]")
        try:
            array = np.array([p[:2] for p in ring], dtype=np.float64)
        except (TypeError, ValueError):
            raise MapError(f"{at}: expected numeric positions, got {kind(ring)}") from None
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for p in ring for v in p[:2]):
            raise MapError(f"{at}: expected numeric positions, got {kind(ring)}")
        if not np.isfinite(array).all():
            raise MapError(f"{at}: positions must be finite numbers")
        if len(array) < 4:
            raise MapError(
                f"{at}: a linear ring needs at least 4 positions (closed), got {len(array)}"
            )
        if not np.array_equal(array[0], array[-1]):
            raise MapError(
                f"{at}: ring is not closed: first position {array[0].tolist()} differs from "
                f"last {array[-1].tolist()}"
            )
        rings.append(array)
    return rings


def _unique(names):
    """``names`` with repeats renamed ``name#2``, ``name#3``, ..."""
    seen: dict = {}
    taken = set(names)
    out = []
    for name in names:
        count = seen.get(name, 0) + 1
        seen[name] = count
        if count == 1:
            out.append(name)
            continue
        candidate = f"{name}#{count}"
        while candidate in taken:
            count += 1
            candidate = f"{name}#{count}"
        seen[name] = count
        taken.add(candidate)
        out.append(candidate)
    return tuple(out)
