"""Memory and work estimates, made before anything is allocated.

Every size a map can ask for is estimated here, in exact integer arithmetic (Python ints: a
count never wraps around 2^64 or turns negative), and checked before the arrays exist:

* the grid's dense fields (:func:`grid_bytes`),
* the arrays a run records, agents x steps (:func:`record_bytes`),
* the random placement of agent groups (:func:`placement_bytes`),
* the decoding of a raster image (:func:`decode_bytes`) and the obstacle geometry a raster
  expands to (:func:`raster_geometry`, measured on the boolean raster before polygonising).

:func:`check` refuses an estimate above the memory this process may still use
(:func:`available_memory`) with a :class:`~descswarm_geo.errors.ResourceError` (CLI exit 3) that
shows the estimate part by part.  The caps on work (:data:`MAX_OBSTACLE_POLYGONS`,
:data:`MAX_OBSTACLE_VERTICES`) are :class:`~descswarm_geo.errors.MapError` (exit 2);
:data:`MAX_WORK_PER_STEP` is a :class:`~descswarm_geo.errors.SizeWarning`.  ``docs/outputs.md``,
"Limits", lists them.  The byte counts per item are measured upper bounds of this package's
own arrays, not exact figures: the point is to refuse what cannot fit, early.

This module depends only on :mod:`descswarm_geo.errors` and numpy.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from .errors import MapError, ResourceError, SizeWarning

__all__ = [
    "MAX_OBSTACLE_POLYGONS",
    "MAX_OBSTACLE_VERTICES",
    "MAX_WORK_PER_STEP",
    "RasterGeometry",
    "available_memory",
    "check",
    "check_raster",
    "check_work",
    "decode_bytes",
    "grid_bytes",
    "grid_cells",
    "placement_bytes",
    "raster_geometry",
    "record_bytes",
    "show_bytes",
]

#: Most obstacle polygons a raster (ROS occupancy image, MovingAI map) may expand to: every
#: polygon costs a few milliseconds to check and to mask on the grid (a 1000 x 1000 checkerboard
#: has 500,000 of them).  The largest shipped real maps have under 1,000.
MAX_OBSTACLE_POLYGONS = 10_000
#: Most boundary edges of the occupied cells of a raster (an upper bound of the polygons'
#: vertex count, measured before polygonising).
MAX_OBSTACLE_VERTICES = 1_000_000
#: Above this many agent-cell evaluations per step (agents x grid cells, the exact controller's
#: work and an upper bound of the fast one's) a SizeWarning says that a step may take minutes.
MAX_WORK_PER_STEP = 10**10

#: float fields per grid cell (controller, fast controller, task and metrics fields)
FIELDS_PER_CELL = 16
#: float64 arrays of shape (T, N, n) a run records: p, u_task, u_obs, u_ca, u
RECORDED_PER_AGENT = 5
#: float64 arrays of shape (T, N) a run records when some agent is a unicycle: v, omega
RECORDED_PER_AGENT_SCALAR = 2
#: float64 arrays of shape (T,) a run records: t, J_df, J_obs, J_ca, J, switched_off
RECORDED_PER_STEP = 6
#: bytes per agent of a random placement: the accepted positions, their k-d tree and the
#: state rows built from them (the candidate batches are bounded, :data:`PLACEMENT_BATCH`)
PLACEMENT_BYTES_PER_AGENT_AXIS = 64
#: candidates drawn at once by the random placement
PLACEMENT_BATCH = 1 << 16
#: bytes per pixel of decoding and classifying an image: the decoded array, the float64
#: brightness (and its colour-channel temporary), alpha, and the boolean masks
DECODE_BYTES_PER_PIXEL = 96
#: bytes per raster cell and per boundary edge of tracing the rings, and per polygon built
TRACE_BYTES_PER_CELL = 128
TRACE_BYTES_PER_EDGE = 256
BYTES_PER_POLYGON = 8192


# ------------------------------------------------------------------ memory
def _meminfo_available():
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _cgroup_available():
    """What the cgroup (v2) memory limit leaves, or None without one."""
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            limit = fh.read().strip()
        if limit == "max":
            return None
        with open("/sys/fs/cgroup/memory.current") as fh:
            used = int(fh.read().strip())
        return max(0, int(limit) - used)
    except (OSError, ValueError):
        return None


def _address_space_available():
    """What ``RLIMIT_AS`` leaves of this process's address space, or None without a limit."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return None
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        pass
    return max(0, int(soft) - used)


def available_memory() -> int:
    """Bytes this process may still allocate: the least of the machine's available memory
    (``MemAvailable``), what a cgroup memory limit leaves and what an address-space limit
    (``ulimit -v``, ``RLIMIT_AS``) leaves.  ``2**62`` when none of them can be read."""
    have = [v for v in (_meminfo_available(), _cgroup_available(), _address_space_available())
            if v is not None]
    return min(have) if have else 1 << 62


def show_bytes(n: int) -> str:
    """``n`` bytes for a message: ``'12.3 GiB'``, ``'4.0 MiB'``; exact for huge counts.

    Examples
    --------
    >>> show_bytes(3 * 2**30), show_bytes(10**40)
    ('3.0 GiB', '9.09e+27 TiB')
    """
    n = int(n)
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            value = n // size if n > 2**900 else n / size  # int / int overflows a float there
            return f"{value:.3g} {unit}" if value >= 1e5 else f"{value:.1f} {unit}"
    return f"{n} B"


def check(where: str, parts: dict, *, advice: str = "") -> int:
    """Refuse ``parts`` (``{what: bytes}``) if their sum exceeds :func:`available_memory`.

    Returns the total.  The :class:`~descswarm_geo.errors.ResourceError` names ``where``, the
    total and each part: ``x.yaml: needs about 61.0 GiB (random placement 60.0 GiB, grid fields
    1.0 GiB), more than the 22.0 GiB available; lower random.count``.

    Examples
    --------
    >>> check("m.yaml", {"grid fields": 1024})
    1024
    """
    total = sum(int(v) for v in parts.values())
    have = available_memory()
    if total > have:
        shown = ", ".join(f"{k} {show_bytes(v)}" for k, v in parts.items() if v)
        raise ResourceError(
            f"{where}: needs about {show_bytes(total)} ({shown}), more than the "
            f"{show_bytes(have)} available" + (f"; {advice}" if advice else "")
        )
    return total


# ---------------------------------------------------------------- the parts
def grid_cells(lo, hi, resolution) -> tuple:
    """Cells per axis of the grid rule ``n_a = max(1, round((hi_a - lo_a) / h))``, Python ints.

    Exact for any finite input (no int64 wraparound); the same rule as
    :class:`~descswarm_geo.grid.Grid`.

    Examples
    --------
    >>> grid_cells([0, 0], [2, 1], 0.5)
    (4, 2)
    >>> nx, ny, nz = grid_cells([-1e9] * 3, [1e9] * 3, 1e-9)
    >>> nx * ny * nz > 2**64
    True
    """
    h = float(resolution)
    return tuple(max(1, round((float(b) - float(a)) / h)) for a, b in zip(lo, hi))


def grid_bytes(cells: int) -> int:
    """Bytes of the dense float64 fields over ``cells`` grid cells."""
    return FIELDS_PER_CELL * 8 * int(cells)


def record_bytes(n_agents: int, n_state: int, steps: int, n_detected: int = 0) -> int:
    """Bytes of the arrays a run of ``steps`` steps records (``docs/outputs.md``): five
    ``(T, N, n)`` arrays, two ``(T, N)`` ones (``v``, ``omega``: counted whatever the agents'
    kinematics, an upper bound), six ``(T,)`` ones and, with detection, ``detected`` ``(T, K)``."""
    T = int(steps) + 1
    N = int(n_agents)
    per_state = (
        RECORDED_PER_AGENT * N * int(n_state) + RECORDED_PER_AGENT_SCALAR * N + RECORDED_PER_STEP
    )
    return 8 * T * (per_state + int(n_detected))


def placement_bytes(count: int, dim: int) -> int:
    """Bytes of placing ``count`` agents at random in ``dim`` dimensions (positions, their
    k-d tree, the candidate batches)."""
    batch = PLACEMENT_BATCH * (dim + 2) * 8 * 4
    return PLACEMENT_BYTES_PER_AGENT_AXIS * (dim + 1) * int(count) + (batch if count else 0)


def decode_bytes(width: int, height: int) -> int:
    """Bytes of decoding a ``width x height`` image and classifying its pixels."""
    return DECODE_BYTES_PER_PIXEL * int(width) * int(height)


class RasterGeometry:
    """What polygonising a boolean raster will produce, measured without doing it.

    Attributes
    ----------
    cells : int
        ``H * W``.
    edges : int
        Cell edges between an occupied and a free cell (the map's border counts as free): an
        upper bound of the polygons' vertex count.
    polygons : int
        4-connected occupied regions, one polygon each.
    """

    def __init__(self, cells, edges, polygons):
        self.cells, self.edges, self.polygons = int(cells), int(edges), int(polygons)

    @property
    def bytes(self) -> int:
        """Bytes of tracing the rings and building the polygons and their obstacle set."""
        return (TRACE_BYTES_PER_CELL * self.cells + TRACE_BYTES_PER_EDGE * self.edges
                + BYTES_PER_POLYGON * self.polygons)


def raster_geometry(occupied) -> RasterGeometry:
    """Measure the geometry of the ``(H, W)`` boolean raster ``occupied`` (numpy, linear time).

    Examples
    --------
    >>> board = np.indices((4, 4)).sum(axis=0) % 2 == 1
    >>> g = raster_geometry(board)
    >>> g.edges, g.polygons
    (32, 8)
    """
    from scipy import ndimage

    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 2 or occ.size == 0 or not occ.any():
        return RasterGeometry(occ.size, 0, 0)
    # rows and columns where the occupancy changes, the border included
    rows = np.count_nonzero(occ[1:] != occ[:-1]) + np.count_nonzero(occ[0]) + np.count_nonzero(
        occ[-1])
    cols = np.count_nonzero(occ[:, 1:] != occ[:, :-1]) + np.count_nonzero(
        occ[:, 0]) + np.count_nonzero(occ[:, -1])
    _, regions = ndimage.label(occ)  # 4-connectivity, as the polygonising
    return RasterGeometry(occ.size, int(rows) + int(cols), int(regions))


def check_raster(occupied, prefix: str) -> RasterGeometry:
    """Refuse a raster whose geometry exceeds the caps (MapError) or the memory (ResourceError).

    Called by the raster readers before :func:`~descswarm_geo.formats.raster.occupancy_to_polygons`.
    """
    g = raster_geometry(occupied)
    shape = " x ".join(map(str, np.shape(occupied)))
    if g.polygons > MAX_OBSTACLE_POLYGONS or g.edges > MAX_OBSTACLE_VERTICES:
        raise MapError(
            f"{prefix}: the {shape} raster expands to {g.polygons:,} obstacle polygons with up to "
            f"{g.edges:,} vertices, more than the {MAX_OBSTACLE_POLYGONS:,} polygons and "
            f"{MAX_OBSTACLE_VERTICES:,} vertices a map may have (about {show_bytes(g.bytes)}); "
            "use a coarser raster or remove isolated occupied cells"
        )
    check(prefix, {"obstacle geometry": g.bytes}, advice="use a coarser raster")
    return g


def check_work(where: str, n_agents: int, cells: int) -> int:
    """Warn (:class:`~descswarm_geo.errors.SizeWarning`) above :data:`MAX_WORK_PER_STEP`."""
    work = int(n_agents) * int(cells)
    if work > MAX_WORK_PER_STEP:
        warnings.warn(
            f"{where}: {n_agents:,} agents x {cells:,} grid cells = {work:.3g} agent-cell "
            f"evaluations per step, above {MAX_WORK_PER_STEP:.0e}: a step may take minutes",
            SizeWarning,
            stacklevel=2,
        )
    return work

