"""A run's arrays as a table (pandas) or as labelled arrays (xarray).

:meth:`Run.to_dataframe <descswarm_geo.rundir.Run.to_dataframe>` and
:meth:`Run.to_xarray <descswarm_geo.rundir.Run.to_xarray>` call
:func:`to_dataframe` and :func:`to_xarray` on the arrays of
``trajectory.npz``.  pandas and xarray are the ``frames`` extra
(``pip install 'descswarm_geo[frames]'``) and are imported only here, when a
table is asked for; without them the call is a
:class:`~descswarm_geo.errors.DependencyError` that names the extra.

Which array goes where is decided by its name first, then by its shape, so
arrays that later runs add (e.g. per-agent ``(T, N)`` speeds) are picked up
without a change here:

* ``(T, N, n)`` agent arrays (``p``, ``u``, ``u_task``, ...) are split into
  their components ``x``, ``y`` [, ``z``], ``heading``;
* ``(T, N)`` arrays are per agent and step;
* ``(T,)`` arrays (``J``, ``J_df``, ``J_ca`` and any other cost part) are per step;
* :data:`GRID_FIELDS` are flat ``(G,)`` grid fields, reshaped with the
  grid's shape (axis order ``"ij"``: the flat index is the C-order ravel of
  ``(i_x, i_y[, i_z])``);
* :data:`PER_OBSTACLE` arrays are ``(T, K)``, one column per obstacle;
* :data:`GRID_KEYS` describe the grid (:func:`grid_arrays`) and are not data.
"""

from __future__ import annotations

import numpy as np

from .errors import ConfigError, DependencyError, MapError
from .grid import Grid

__all__ = [
    "AXIS_ORDER",
    "GRID_FIELDS",
    "GRID_KEYS",
    "PER_OBSTACLE",
    "components",
    "grid_arrays",
    "grid_from_arrays",
    "to_dataframe",
    "to_xarray",
]

#: the keys :func:`grid_arrays` writes into ``trajectory.npz``
GRID_KEYS = (
    "grid_shape",
    "grid_lower",
    "grid_upper",
    "grid_step",
    "grid_resolution",
    "grid_axis_order",
)
#: how a flat grid field is laid out: ``field.reshape(grid_shape)[i, j(, k)]`` is the cell
#: with x index i, y index j (z index k), as ``numpy.meshgrid(..., indexing="ij")``
AXIS_ORDER = "ij"
#: flat ``(G,)`` fields on the grid
GRID_FIELDS = ("final_dstar", "final_coverage", "task_state")
#: ``(T, K)`` arrays with one column per obstacle, not per agent
PER_OBSTACLE = ("detected",)
#: ``(T, K, m + 1)`` poses of the obstacles (moving obstacles), not per agent
POSES = ("obstacle_pose",)
_AXES = ("x", "y", "z")


def _require(name):
    try:
        if name == "pandas":
            import pandas

            return pandas
        import xarray

        return xarray
    except ImportError as exc:
        raise DependencyError(
            f"{'to_dataframe' if name == 'pandas' else 'to_xarray'} needs {name} ({exc}); "
            "install the 'frames' extra: pip install 'descswarm_geo[frames]'"
        ) from None


def components(n: int) -> tuple:
    """Names of the ``n`` components of an agent state: ``("x", "y"[, "z"], "heading")``.

    Examples
    --------
    >>> components(3), components(4)
    (('x', 'y', 'heading'), ('x', 'y', 'z', 'heading'))
    """
    return (*_AXES[: n - 1], "heading")


# ------------------------------------------------------------------ the grid in the file
def grid_arrays(grid) -> dict:
    """The :data:`GRID_KEYS` of ``grid`` as written to ``trajectory.npz``.

    ``grid_shape`` (m,) int64 cells per axis; ``grid_lower``, ``grid_upper``
    (m,) the domain's corners; ``grid_step`` (m,) the cell widths
    ``(upper - lower) / shape``; ``grid_resolution`` () the requested cell
    width; ``grid_axis_order`` () the string :data:`AXIS_ORDER`.  Cell centres
    along axis a are ``lower[a] + (k + 0.5) * step[a]``.

    Examples
    --------
    >>> a = grid_arrays(Grid.from_bounds([[0, 0], [2, 1]], 0.5))
    >>> a["grid_shape"].tolist(), a["grid_step"].tolist(), str(a["grid_axis_order"])
    ([4, 2], [0.5, 0.5], 'ij')
    """
    return {
        "grid_shape": np.asarray(grid.shape, dtype=np.int64),
        "grid_lower": np.array(grid.lo, dtype=np.float64),
        "grid_upper": np.array(grid.hi, dtype=np.float64),
        "grid_step": np.array(grid.step, dtype=np.float64),
        "grid_resolution": np.asarray(grid.resolution, dtype=np.float64),
        "grid_axis_order": np.asarray(AXIS_ORDER),
    }


def grid_from_arrays(arrays, *, resolved=None, file="trajectory.npz"):
    """The :class:`~descswarm_geo.grid.Grid` of a run, or None if nothing says what it was.

    From the :data:`GRID_KEYS` of ``arrays`` when they are there; else (runs
    written before they were) from ``resolved["domain"]`` (``resolved.yaml``).

    Raises
    ------
    MapError
        The grid keys are incomplete or do not describe a grid:
        ``<file>: grid_shape: expected ..., got ...``.
    """
    present = [k for k in GRID_KEYS if k in arrays]
    if not present:
        return _grid_of_resolved(resolved)
    missing = [k for k in GRID_KEYS if k not in arrays]
    if missing:
        raise MapError(f"{file}: {missing[0]}: expected all of {list(GRID_KEYS)}, got {present}")
    try:
        shape = np.asarray(arrays["grid_shape"])
        lo = np.asarray(arrays["grid_lower"], dtype=np.float64)
        hi = np.asarray(arrays["grid_upper"], dtype=np.float64)
        res = float(np.asarray(arrays["grid_resolution"], dtype=np.float64))
    except (TypeError, ValueError) as exc:
        raise MapError(f"{file}: grid_*: expected numbers, got {type(exc).__name__}") from None
    if shape.ndim != 1 or shape.shape[0] not in (2, 3) or not np.issubdtype(shape.dtype,
                                                                             np.integer):
        raise MapError(f"{file}: grid_shape: expected 2 or 3 integers, got {shape.tolist()}")
    order = str(np.asarray(arrays["grid_axis_order"]))
    if order != AXIS_ORDER:
        raise MapError(f"{file}: grid_axis_order: expected {AXIS_ORDER!r}, got {order!r}")
    try:
        grid = Grid(lo, hi, res)
    except ConfigError as exc:
        raise MapError(f"{file}: grid_lower, grid_upper, grid_resolution: {exc}") from None
    if grid.shape != tuple(int(v) for v in shape):
        raise MapError(
            f"{file}: grid_shape: expected {list(grid.shape)} for the bounds and resolution, "
            f"got {shape.tolist()}"
        )
    return grid


def _grid_of_resolved(resolved):
    domain = (resolved or {}).get("domain") if isinstance(resolved, dict) else None
    if not isinstance(domain, dict) or domain.get("bounds") is None:
        return None
    try:
        return Grid.from_bounds(domain["bounds"], domain["resolution"])
    except (ConfigError, TypeError, ValueError, KeyError):
        return None


# ------------------------------------------------------------------ tables
def _shape(arrays):
    p = np.asarray(arrays["p"])
    return (*p.shape,)


def to_dataframe(arrays):
    """The run as a long table: one row per (step, agent), time major.

    Parameters
    ----------
    arrays : dict of str to ndarray
        The contents of ``trajectory.npz`` (``t`` (T,) and ``p`` (T, N, n) at least).

    Returns
    -------
    pandas.DataFrame
        T * N rows; row ``k * N + i`` is agent i at step k.  Columns: ``step``,
        ``t``, ``agent``, the state ``x``, ``y`` [, ``z``], ``heading``, then in
        the file's order ``<key>_x`` ... ``<key>_heading`` for every other
        ``(T, N, n)`` array (``u``, ``u_task``, ``u_obs``, ``u_ca``), ``<key>``
        for every ``(T, N)`` array and, repeated on the N rows of their step,
        every ``(T,)`` array (``J_df``, ``J_ca``, ``J``).  Grid fields and
        per-obstacle arrays are not per (step, agent) and are left out (see
        :func:`to_xarray`).

    Raises
    ------
    DependencyError
        pandas is not installed (the ``frames`` extra).

    Examples
    --------
    >>> p = np.zeros((2, 3, 3)); p[1, :, 0] = [1.0, 2.0, 3.0]
    >>> df = to_dataframe({"t": np.array([0.0, 0.1]), "p": p, "J": np.array([5.0, 4.0])})
    >>> list(df.columns), df.shape
    (['step', 't', 'agent', 'x', 'y', 'heading', 'J'], (6, 7))
    >>> df["x"].tolist(), df["J"].tolist()
    ([0.0, 0.0, 0.0, 1.0, 2.0, 3.0], [5.0, 5.0, 5.0, 4.0, 4.0, 4.0])
    """
    pd = _require("pandas")
    T, N, n = _shape(arrays)
    names = components(n)
    p = np.asarray(arrays["p"])
    cols = {
        "step": np.repeat(np.arange(T, dtype=np.int64), N),
        "t": np.repeat(np.asarray(arrays["t"]), N),
        "agent": np.tile(np.arange(N, dtype=np.int64), T),
    }
    for c, name in enumerate(names):
        cols[name] = p[:, :, c].reshape(-1)
    for key, value in arrays.items():
        if (key in ("t", "p") or key in GRID_KEYS or key in GRID_FIELDS or key in PER_OBSTACLE
                or key in POSES):
            continue
        a = np.asarray(value)
        if a.shape == (T, N, n):
            for c, name in enumerate(names):
                cols[f"{key}_{name}"] = a[:, :, c].reshape(-1)
        elif a.shape == (T, N):
            cols[key] = a.reshape(-1)
        elif a.shape == (T,):
            cols[key] = np.repeat(a, N)
    return pd.DataFrame(cols)


def to_xarray(arrays, *, grid=None, file="trajectory.npz"):
    """The run as an :class:`xarray.Dataset` with dims ``time``, ``agent`` and the grid's axes.

    Parameters
    ----------
    arrays : dict of str to ndarray
        The contents of ``trajectory.npz``.
    grid : Grid, optional
        The run's grid (:func:`grid_from_arrays`); without it grid fields keep
        their flat dim ``cell``.
    file : str or os.PathLike, optional
        Named in error messages.

    Returns
    -------
    xarray.Dataset
        Coordinates ``time`` (= ``t``), ``step`` (on ``time``), ``agent``
        (0 .. N-1), the cell centres ``x``, ``y`` [, ``z``] and, with
        per-obstacle arrays, ``obstacle`` (0 .. K-1).  Variables:
        ``<key>_x`` ... ``<key>_heading`` (time, agent) for every ``(T, N, n)``
        array (``p_x``, ``p_y``, ``p_heading``, ``u_x``, ...); ``(T, N)``
        arrays as (time, agent); ``(T,)`` arrays as (time,); ``detected`` as
        (time, obstacle); the grid fields as (x, y[, z]).  ``attrs`` hold the
        grid's ``grid_lower``, ``grid_upper``, ``grid_step`` and
        ``grid_resolution`` (lists, as in :func:`grid_arrays`).

    Raises
    ------
    DependencyError
        xarray is not installed (the ``frames`` extra).
    MapError
        A grid field does not have the grid's G cells.
    """
    xr = _require("xarray")
    T, N, n = _shape(arrays)
    names = components(n)
    coords = {
        "time": ("time", np.asarray(arrays["t"])),
        "step": ("time", np.arange(T, dtype=np.int64)),
        "agent": ("agent", np.arange(N, dtype=np.int64)),
    }
    attrs = {}
    axes = ("cell",)
    if grid is not None:
        axes = _AXES[: grid.dim]
        for a, name in enumerate(axes):
            coords[name] = (name, grid.axis_centres(a))
        attrs = {
            "grid_lower": grid.lo.tolist(),
            "grid_upper": grid.hi.tolist(),
            "grid_step": grid.step.tolist(),
            "grid_resolution": float(grid.resolution),
            "grid_axis_order": AXIS_ORDER,
        }
    data = {}
    for key, value in arrays.items():
        if key in ("t",) or key in GRID_KEYS:
            continue
        a = np.asarray(value)
        if key in GRID_FIELDS:
            if grid is not None:
                if a.shape != (grid.size,):
                    raise MapError(
                        f"{file}: {key}: expected shape ({grid.size},) for the grid "
                        f"{list(grid.shape)}, got {a.shape}"
                    )
                a = a.reshape(grid.shape)
            data[key] = (axes if a.ndim == len(axes) else _generic(key, a)), a
        elif key in POSES and a.ndim == 3 and a.shape[0] == T:
            coords.setdefault("obstacle", ("obstacle", np.arange(a.shape[1], dtype=np.int64)))
            data[key] = ("time", "obstacle", "pose"), a
        elif key in PER_OBSTACLE and a.ndim == 2 and a.shape[0] == T:
            coords.setdefault("obstacle", ("obstacle", np.arange(a.shape[1], dtype=np.int64)))
            data[key] = ("time", "obstacle"), a
        elif a.shape == (T, N, n):
            for c, name in enumerate(names):
                data[f"{key}_{name}"] = ("time", "agent"), a[:, :, c]
        elif a.shape == (T, N):
            data[key] = ("time", "agent"), a
        elif a.shape == (T,):
            data[key] = ("time",), a
        else:
            data[key] = _generic(key, a), a
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _generic(key, a):
    """Dims of an array no rule above places: ``<key>_dim0``, ``<key>_dim1``, ..."""
    return tuple(f"{key}_dim{i}" for i in range(a.ndim))
