"""What a sweep keeps on disk: ``results.parquet``, ``sweep.json`` and ``runs/<id>/``.

Every file is written through :mod:`descswarm_geo.fileio`: atomically
(temporary file, fsync, rename, the permissions of a plain ``open``), JSON
with its one NaN policy and ``default``.  The results table is rewritten
whole at every flush, so an interrupted sweep leaves the old or the new
complete file, never a truncated one.  See ``docs/cluster.md``, Results.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, OutputError
from ..fileio import atomic_write, json_text, make_dirs, npz_bytes, write_json, yaml_text

__all__ = [
    "LEAD_COLUMNS",
    "LOCK_FILE",
    "OWNER_FILE",
    "RESULTS_FILE",
    "SWEEP_FILE",
    "TIMING_COLUMNS",
    "concat_tables",
    "read_results",
    "read_sweep_info",
    "read_table",
    "require",
    "rows_table",
    "run_files",
    "sweep_lock",
    "table_cell",
    "write_results",
    "write_run_files",
    "write_sweep_info",
]

RESULTS_FILE = "results.parquet"
SWEEP_FILE = "sweep.json"
#: the lock a sweep holds on its directory while it reads and writes the results
LOCK_FILE = ".sweep.lock"
#: who holds the lock: ``{"pid", "host", "since", "command"}``, removed on release
OWNER_FILE = ".sweep.owner.json"
#: columns that measure wall time: they differ between otherwise identical runs
TIMING_COLUMNS = ("wall_time_s", "steps_per_s", "task_wall_s")
#: the first columns of the results table
LEAD_COLUMNS = ("id", "status", "seed")
# column order of the results table (metrics in the order of metrics.json)
_METRIC_ORDER = ("name", "steps", "t_final", "J_initial", "J_final", "J_df_final", "J_ca_final",
                 "min_obstacle_distance", "collisions", "min_pair_distance", "max_pair_distance",
                 "guard_interventions", "deadlock", "deadlock_step", "stopped", "interrupted",
                 "coverage_fraction", "gain_warning", "wall_time_s", "steps_per_s", "versions",
                 "task_wall_s")


def require(what):
    """Import the optional sweep dependencies with an error that says what to install."""
    try:
        if what == "dask":
            import distributed

            return distributed
        if what == "pandas":
            import pandas

            return pandas
        if what == "pyarrow":
            import pyarrow
            import pyarrow.parquet

            return pyarrow
        if what == "filelock":
            import filelock

            return filelock
    except ImportError as exc:
        raise ImportError(f"sweeps need dask[distributed], pandas, pyarrow and filelock ({exc}); "
                          f"install them with: pip install 'descswarm_geo[sweep]'") from None
    raise AssertionError(what)


# ------------------------------------------------------------------ cells
def table_cell(v):
    """A metric as a results-table cell: scalars as they are, the rest as one line of JSON.

    Examples
    --------
    >>> table_cell(np.int64(3)), table_cell({"numpy": "2.1", "descswarm_geo": "0.1.0"})
    (3, '{"descswarm_geo": "0.1.0", "numpy": "2.1"}')
    """
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.generic):
        return v.item()
    return json_text(v, indent=None, sort_keys=True)


def _order(columns, parameters=()):
    """A stable column order: id, status, seed, the parameters, the metrics, the rest sorted."""
    first = [c for c in LEAD_COLUMNS if c in columns]
    first += [c for c in parameters if c in columns and c not in first]
    metrics = [c for c in _METRIC_ORDER if c in columns and c not in first]
    rest = sorted(c for c in columns if c not in first and c not in metrics)
    return first + metrics + rest


# ----------------------------------------------------------------- tables
def rows_table(rows, parameters=()):
    """A pyarrow table of result rows; types inferred per column over all rows.

    Parameters
    ----------
    rows : list of dict
        ``{column: value}`` per run.
    parameters : sequence of str
        The swept key paths, placed after ``id``, ``status`` and ``seed``.

    Returns
    -------
    pyarrow.Table
        A column whose values mix types that Arrow cannot unify (a number in
        one row, text in another) is stored as text.
    """
    pa = require("pyarrow")
    names = list(dict.fromkeys(k for row in rows for k in row))
    arrays = []
    for name in names:
        values = [row.get(name) for row in rows]
        try:
            arrays.append(pa.array(values))
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            text = [None if v is None else str(v) for v in values]
            arrays.append(pa.array(text, type=pa.string()))
    table = pa.table(dict(zip(names, arrays))) if names else pa.table({})
    return table.select(_order(table.column_names, parameters))


def concat_tables(tables, parameters=()):
    """Tables with different columns and compatible types as one (null where one is missing).

    None entries are skipped; types that do not unify fall back to
    :func:`rows_table` over all rows.
    """
    pa = require("pyarrow")
    tables = [t for t in tables if t is not None]
    if len(tables) == 1:
        out = tables[0]
    else:
        try:
            out = pa.concat_tables(tables, promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            out = rows_table([r for t in tables for r in t.to_pylist()], parameters)
    return out.select(_order(out.column_names, parameters))


def read_table(path, *, reason="cannot read the results of an earlier sweep"):
    """The results table at ``path`` as a pyarrow table, for a sweep to resume from.

    Raises
    ------
    ConfigError
        The file exists but cannot be read (it is never half-written by a
        sweep, so something else wrote it).  The message names the file and
        the kind of error, never the file's content.
    """
    require("pyarrow")
    import os
    import stat

    import pyarrow.parquet as pq

    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise ConfigError(f"{path}: {reason} (not a regular file)")
        return pq.read_table(path)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
        hint = "; move it away to start afresh" if reason.startswith("cannot read the") else ""
        raise ConfigError(f"{path}: {reason} (not a valid Parquet file: {type(exc).__name__})"
                          f"{hint}") from None


def write_results(path, table):
    """Rewrite ``results.parquet`` atomically: temporary file, fsync, rename."""
    require("pyarrow")
    import pyarrow.parquet as pq

    with atomic_write(path, "wb") as fh:
        pq.write_table(table, fh)


def read_results(out_dir):
    """The results table of a sweep directory.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's ``DIR``.

    Returns
    -------
    pandas.DataFrame
        One row per run (columns as described in ``docs/cluster.md``); an
        empty frame when the directory has no results yet.
    """
    pd = require("pandas")
    path = Path(out_dir) / RESULTS_FILE
    if not path.exists():
        return pd.DataFrame(columns=list(LEAD_COLUMNS))
    df = read_table(path, reason="cannot be read").to_pandas()
    missing = [c for c in ("id", "status") if c not in df.columns]
    if missing:
        raise ConfigError(f"{path}: cannot be read (expected the columns id and status of a "
                          f"sweep's results, missing {missing})")
    return df


# ------------------------------------------------------------- sweep.json
def read_sweep_info(out_dir) -> dict:
    """``DIR/sweep.json`` (``version``, ``parameters``, ``maps``); ``{}`` if absent or bad."""
    p = Path(out_dir) / SWEEP_FILE
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def write_sweep_info(out_dir, map_path, parameters):
    """Add a sweep's map and swept keys to ``DIR/sweep.json`` (earlier ones kept, in order)."""
    info = read_sweep_info(out_dir)
    params = list(info.get("parameters", []))
    params += [p for p in parameters if p not in params]
    maps = list(info.get("maps", []))
    if map_path not in maps:
        maps.append(map_path)
    write_json(Path(out_dir) / SWEEP_FILE, {"version": 1, "parameters": params, "maps": maps})


# ------------------------------------------------------------- runs/<id>/
def run_files(result) -> dict:
    """The files of ``runs/<id>/`` for a finished run, serialised where the run ran (a worker).

    Returns
    -------
    dict
        ``{"trajectory.npz": bytes, "metrics.json": str}`` and
        ``"resolved.yaml"`` when the scenario has a resolved map: the same
        contents :mod:`descswarm_geo.fileio` writes for a run directory.
    """
    from ..rundir import trajectory_arrays

    files = {"trajectory.npz": npz_bytes(trajectory_arrays(result)),
             "metrics.json": json_text(result.metrics)}
    if result.scenario.resolved:
        files["resolved.yaml"] = yaml_text(result.scenario.resolved)
    return files


def write_run_files(out_dir, rid, files):
    """Write the files of :func:`run_files` to ``DIR/runs/<rid>/``, each atomically."""
    run_dir = Path(out_dir) / "runs" / rid
    for name, data in files.items():
        with atomic_write(run_dir / name, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)


# ------------------------------------------------------------------ the lock
@contextlib.contextmanager
def sweep_lock(out_dir):
    """Hold the lock of a sweep directory (``DIR/.sweep.lock``, the ``filelock`` package).

    One sweep at a time reads and rewrites ``results.parquet``: a second one
    into the same directory is refused at once, naming the holder (pid, host,
    start time and command, from ``DIR/.sweep.owner.json``).  The lock is an
    OS lock on an open file, so a sweep that dies releases it.

    Raises
    ------
    OutputError
        Another sweep holds the lock.
    """
    filelock = require("filelock")
    out = make_dirs(out_dir)
    lock = filelock.FileLock(str(out / LOCK_FILE), timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise OutputError(f"{out}: another sweep is writing to this directory ({_owner(out)}); "
                          f"wait for it to finish or choose another --out") from None
    owner = out / OWNER_FILE
    try:
        write_json(owner, {"pid": os.getpid(), "host": socket.gethostname(),
                           "since": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                           "command": " ".join(sys.argv)[:200]})
        yield out
    finally:
        with contextlib.suppress(OSError):
            owner.unlink()
        lock.release()


def _owner(out: Path) -> str:
    try:
        info = json.loads((out / OWNER_FILE).read_text())
        return (f"held by pid {int(info['pid'])} on {str(info['host'])[:64]} since "
                f"{str(info['since'])[:32]}")
    except (OSError, ValueError, KeyError, TypeError):
        return "held by a process that has not said who it is yet"
