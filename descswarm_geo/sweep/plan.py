"""Parameter sweeps and Monte Carlo studies on Dask.

A sweep is the Cartesian product of a few map keys, each over a list of
values, and of a list of seeds (which re-draw every ``random`` agent
placement).  Every combination is one *run*: a task that loads the map with
its overrides, simulates it without plots or progress bar, and returns one
row of ``results.parquet``:

* ``id``: the first 16 hex digits of the SHA-256 of the canonical JSON of
  the map after the overrides, the seed and ``steps`` (see :func:`run_id`).
  Identical runs get identical ids, whatever the map file is called or which
  sweep asked for them.
* ``status``: ``"ok"``, or the error text (a combination the overrides made
  invalid gives its :class:`~descswarm_geo.errors.MapError` message; anything
  else ``"TypeName: message"``).  One bad run never stops the sweep.
* ``seed`` and one column per swept key path (``controller.beta``).
* every key of ``metrics.json``; nested values (``versions``) are stored as
  JSON strings.  ``task_wall_s`` is the task's wall time, load included.

Runs go to a Dask cluster: a :class:`~distributed.LocalCluster` of worker
processes by default, any running scheduler when given its address, or the
caller's own :class:`~distributed.Client`.  Results are written as tasks
finish, in batches, by rewriting ``DIR/results.parquet`` atomically
(temporary file, fsync, rename), so an interrupted sweep leaves either the old
or the new complete file, never a truncated one.  Rerunning the same sweep
with the same ``DIR`` skips every id already there (resume), and a row is
never written twice.  A worker that dies is replaced by its nanny and Dask
reruns the tasks it held.

Dask, pandas and pyarrow are the ``sweep`` extra
(``pip install descswarm_geo[sweep]``); they are imported only when a sweep
runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import itertools
import json
import math
import os
import re
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DescswarmError, MapError

__all__ = [
    "KEY_METRICS",
    "RESULTS_FILE",
    "TIMING_COLUMNS",
    "Run",
    "cli_report",
    "cli_sweep",
    "parse_grid",
    "parse_seeds",
    "parse_values",
    "plan",
    "read_results",
    "report",
    "run_id",
    "run_task",
    "sweep",
]

RESULTS_FILE = "results.parquet"
SWEEP_FILE = "sweep.json"
#: columns that measure wall time: they differ between otherwise identical runs
TIMING_COLUMNS = ("wall_time_s", "steps_per_s", "task_wall_s")
#: metrics summarised and plotted by :func:`report` (those present in the results)
KEY_METRICS = ("J_final", "min_obstacle_distance", "min_pair_distance", "collisions",
               "guard_interventions", "deadlock", "coverage_fraction")
# column order of the results table (metrics in the order of metrics.json)
_LEAD = ("id", "status", "seed")
_METRIC_ORDER = ("name", "steps", "t_final", "J_initial", "J_final", "J_df_final", "J_ca_final",
                 "min_obstacle_distance", "collisions", "min_pair_distance", "max_pair_distance",
                 "guard_interventions", "deadlock", "deadlock_step", "stopped", "interrupted",
                 "coverage_fraction", "gain_warning", "wall_time_s", "steps_per_s", "versions",
                 "task_wall_s")


def _require(what):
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
    except ImportError as exc:
        raise ImportError(f"sweeps need dask[distributed], pandas and pyarrow ({exc}); "
                          f"install them with: pip install 'descswarm_geo[sweep]'") from None
    raise AssertionError(what)


# ------------------------------------------------------------------ parsing
def _split_top(text):
    """Split on commas outside brackets, braces and quotes."""
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]


_RANGE = re.compile(r"^([^:\[\]{}]+):([^:\[\]{}]+):([^:\[\]{}]+)$")


def _number(s):
    try:
        return int(s)
    except ValueError:
        return float(s)


def _tidy(x):
    """Round a linspace value to 12 significant digits (0.30000000000000004 -> 0.3)."""
    return float(f"{x:.12g}")


def parse_values(text, *, key="value"):
    """The values of one ``--set`` option: a list, ranges, or both.

    Parameters
    ----------
    text : str
        Comma-separated values, each parsed as YAML (``0.5,1,2``,
        ``clipped,quadratic``, ``[1, 2],[3, 4]``), or ranges ``LO:HI:N`` of N
        evenly spaced values from LO to HI inclusive.  Ranges of integers
        with an integer step give integers.
    key : str
        The key path, for error messages.

    Returns
    -------
    list
        The values in the order given.

    Raises
    ------
    ConfigError
        An empty value or a malformed range.

    Examples
    --------
    >>> parse_values("0.1:0.5:5")
    [0.1, 0.2, 0.3, 0.4, 0.5]
    >>> parse_values("1,2.5,clipped,[1, 2]")
    [1, 2.5, 'clipped', [1, 2]]
    >>> parse_values("0:10:3")
    [0, 5, 10]
    """
    import yaml

    out = []
    for piece in _split_top(str(text)):
        if not piece:
            raise ConfigError(f"--set {key}={text}: empty value (expected V1,V2,... or LO:HI:N)")
        m = _RANGE.match(piece)
        if m:
            try:
                lo, hi, n = (_number(g.strip()) for g in m.groups())
            except ValueError:
                m = None
        if m:
            if not isinstance(n, int) or n < 1:
                raise ConfigError(f"--set {key}={text}: range {piece}: N must be an integer >= 1, "
                                  f"got {m.group(3)}")
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ConfigError(f"--set {key}={text}: range {piece}: LO and HI must be finite")
            if n == 1:
                out.append(lo)
            elif isinstance(lo, int) and isinstance(hi, int) and (hi - lo) % (n - 1) == 0:
                step = (hi - lo) // (n - 1)
                out.extend(lo + i * step for i in range(n))
            else:
                out.extend(_tidy(v) for v in np.linspace(float(lo), float(hi), n))
            continue
        try:
            out.append(yaml.safe_load(piece))
        except yaml.YAMLError:
            out.append(piece)
    return out


def parse_grid(items) -> dict:
    """The swept keys and their values, from ``--set`` options or a mapping.

    Parameters
    ----------
    items : list of str or dict
        ``["controller.beta=0.5,1,2", "controller.collision.alpha=0.1:1:10"]``
        (see :func:`parse_values`), or ``{key path: values}`` where values is
        a list, an array, a range, a single value or a string in the
        ``--set`` syntax.

    Returns
    -------
    dict
        ``{key path: list of values}`` in the order given.

    Examples
    --------
    >>> parse_grid(["controller.beta=0.5,1", "sensing.detection=true"])
    {'controller.beta': [0.5, 1], 'sensing.detection': [True]}
    >>> parse_grid({"controller.beta": np.array([1.0, 2.0]), "task.type": "static"})
    {'controller.beta': [1.0, 2.0], 'task.type': ['static']}
    """
    grid = {}
    if items is None:
        return grid
    if isinstance(items, dict):
        for key, values in items.items():
            key = str(key).strip()
            if not key:
                raise ConfigError("grid: empty key path")
            if isinstance(values, str):
                values = parse_values(values, key=key)
            elif isinstance(values, (list, tuple, range, np.ndarray)):
                values = [v.item() if isinstance(v, np.generic) else v for v in values]
            else:
                values = [values.item() if isinstance(values, np.generic) else values]
            if not values:
                raise ConfigError(f"grid: {key}: no values")
            grid[key] = values
        return grid
    if isinstance(items, str):
        items = [items]
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item}: expected KEY.PATH=V1,V2,... or KEY.PATH=LO:HI:N")
        key, text = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"--set {item}: empty key path")
        if key in grid:
            raise ConfigError(f"--set {item}: {key} is set twice; give all its values in one --set")
        grid[key] = parse_values(text, key=key)
    return grid


def parse_seeds(seeds) -> list:
    """The seeds of a sweep.

    Parameters
    ----------
    seeds : str, int, iterable of int or None
        ``"0..99"`` (inclusive), ``"1,2,3"``, ``"0..9,20"``, one integer, an
        iterable of integers, or None for the map's own seeds.

    Returns
    -------
    list of int, or [None]
        Seeds >= 0, duplicates removed, order kept.

    Examples
    --------
    >>> parse_seeds("0..3")
    [0, 1, 2, 3]
    >>> parse_seeds("5,1..2")
    [5, 1, 2]
    >>> parse_seeds(None)
    [None]
    """
    if seeds is None or (isinstance(seeds, (list, tuple)) and list(seeds) == [None]):
        return [None]
    out = []
    if isinstance(seeds, str):
        for piece in _split_top(seeds):
            m = re.fullmatch(r"(-?\d+)\s*\.\.\s*(-?\d+)", piece)
            if m:
                a, b = int(m.group(1)), int(m.group(2))
                if b < a:
                    raise ConfigError(f"--seeds {seeds}: range {piece} runs backwards "
                                      f"(A..B needs A <= B)")
                out.extend(range(a, b + 1))
            elif re.fullmatch(r"-?\d+", piece):
                out.append(int(piece))
            else:
                raise ConfigError(f"--seeds {seeds}: expected A..B or a list 1,2,3 of integers, "
                                  f"got {piece!r}")
    elif isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        out = [int(seeds)]
    else:
        for s in seeds:
            if isinstance(s, bool) or not isinstance(s, (int, np.integer)):
                raise ConfigError(f"seeds: expected integers, got {s!r}")
            out.append(int(s))
    if not out:
        raise ConfigError(f"seeds: no seeds in {seeds!r}")
    bad = [s for s in out if s < 0]
    if bad:
        raise ConfigError(f"seeds: must be >= 0, got {bad[0]}")
    return list(dict.fromkeys(out))


# -------------------------------------------------------------------- runs
def _canon(x):
    """Plain JSON types; integral floats become ints (1.0 and 1 are the same run)."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, np.generic):
        x = x.item()
        if isinstance(x, bool):
            return x
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return int(x) if x.is_integer() and abs(x) < 2 ** 53 else x
    if isinstance(x, dict):
        return {str(k): _canon(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_canon(v) for v in x]
    if isinstance(x, np.ndarray):
        return _canon(x.tolist())
    return str(x)


def _canonical_json(obj) -> str:
    return json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"), ensure_ascii=False)


def run_id(raw, seed=None, steps=None) -> str:
    """The id of a run: a hash of what determines its result.

    Parameters
    ----------
    raw : dict
        The map as read from YAML, overrides applied.
    seed : int or None
        The sweep seed.
    steps : int or None
        The ``steps`` asked of the sweep (None: the map's own).

    Returns
    -------
    str
        The first 16 hex digits of the SHA-256 of the canonical JSON (sorted
        keys, no spaces, integral floats as ints) of
        ``{"map": raw, "seed": seed, "steps": steps}``.

    Examples
    --------
    >>> a = run_id({"controller": {"beta": 1}}, seed=3)
    >>> b = run_id({"controller": {"beta": 1.0}}, seed=3)
    >>> c = run_id({"controller": {"beta": 1}}, seed=4)
    >>> a == b, a == c
    (True, False)
    >>> len(a)
    16
    """
    text = _canonical_json({"map": raw, "seed": seed, "steps": steps})
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Run:
    """One run of a sweep.

    Attributes
    ----------
    id : str
        See :func:`run_id`.
    map : str
        Absolute path of the map file (workers must see the same path).
    overrides : dict
        ``{key path: value}`` applied by :func:`~descswarm_geo.mapfile.load_map`
        (``simulation.steps`` included when the sweep sets ``steps``).
    seed : int or None
    steps : int or None
    columns : dict
        ``{key path: value}`` as stored in the results table (lists and
        mappings, or keys whose values mix types, as JSON strings).
    """

    id: str
    map: str
    overrides: dict
    seed: int | None
    steps: int | None
    columns: dict = field(default_factory=dict)


def _column_kind(v):
    if v is None:
        return None
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, str):
        return "str"
    return "json"


def _column_values(values):
    """How a key's values are stored: as they are, or all as JSON text if their types mix."""
    kinds = {_column_kind(v) for v in values} - {None}
    if len(kinds) <= 1 and "json" not in kinds:
        return list(values)
    return [None if v is None else json.dumps(_canon(v), sort_keys=True) for v in values]


def plan(map_path, grid=None, seeds=None, *, steps=None) -> list:
    """The run list of a sweep: the Cartesian product of the grid and the seeds.

    Parameters
    ----------
    map_path : str or Path
        The YAML map.
    grid : dict or list of str, optional
        See :func:`parse_grid`.
    seeds : optional
        See :func:`parse_seeds`.
    steps : int, optional
        Overrides ``simulation.steps`` of every run.

    Returns
    -------
    list of Run
        In product order (the last key varies fastest, then the seed), runs
        with equal ids kept once.

    Raises
    ------
    MapError
        The map file cannot be read as YAML.
    ConfigError
        A malformed grid or seed list.
    """
    path = Path(map_path).resolve()
    from ..mapfile import read_raw

    raw = read_raw(path)
    grid = parse_grid(grid)
    seed_list = parse_seeds(seeds)
    if steps is not None:
        if isinstance(steps, bool) or int(steps) != steps or steps < 0:
            raise ConfigError(f"steps: must be an integer >= 0, got {steps!r}")
        steps = int(steps)
        if "simulation.steps" in grid:
            raise ConfigError("steps: given and also swept as simulation.steps; use one of them")
    keys = list(grid)
    shown = {k: dict(zip(map(_canonical_json, grid[k]), _column_values(grid[k]))) for k in keys}
    runs, seen = [], set()
    for combo in itertools.product(*(grid[k] for k in keys)):
        overrides = dict(zip(keys, combo))
        if steps is not None:
            overrides["simulation.steps"] = steps
        try:
            from ..mapfile import apply_overrides

            resolved = {"map": apply_overrides(raw, overrides, file=str(path))}
        except MapError:  # the worker reports it; hash what was asked
            resolved = {"map": raw, "overrides": overrides}
        columns = {k: shown[k][_canonical_json(v)] for k, v in zip(keys, combo)}
        for seed in seed_list:
            rid = run_id(resolved, seed, steps)
            if rid in seen:
                continue
            seen.add(rid)
            runs.append(Run(rid, str(path), overrides, seed, steps, columns))
    return runs


def _describe(grid, seeds, n_runs):
    parts = [f"{k} ({len(v)})" for k, v in grid.items()]
    if seeds != [None]:
        parts.append(f"seeds ({len(seeds)})")
    total = math.prod(len(v) for v in grid.values()) * len(seeds)
    text = " x ".join(parts) if parts else "the map as it is"
    text += f" = {total} run{'s' if total != 1 else ''}"
    if n_runs != total:
        text += f" ({total - n_runs} identical to another, kept once)"
    return text


# -------------------------------------------------------------- the task
def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _cell(v):
    """A metric as a results-table cell: scalars as they are, the rest as JSON text."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.generic):
        return v.item()
    return json.dumps(v, sort_keys=True, default=_json_default)


def _error_text(exc):
    if isinstance(exc, DescswarmError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _run_files(result):
    import yaml

    from ..results import trajectory_arrays

    buf = io.BytesIO()
    np.savez_compressed(buf, **trajectory_arrays(result))
    files = {"trajectory.npz": buf.getvalue(),
             "metrics.json": json.dumps(result.metrics, indent=2, default=_json_default) + "\n"}
    if result.scenario.resolved:
        files["resolved.yaml"] = yaml.safe_dump(result.scenario.resolved, sort_keys=False,
                                                default_flow_style=None)
    return files


def run_task(run, *, keep_trajectories=False) -> dict:
    """Run one :class:`Run` (on a worker) and return its row.

    Parameters
    ----------
    run : Run
    keep_trajectories : bool
        Also return the files of ``DIR/runs/<id>/``.

    Returns
    -------
    dict
        ``{"row": {column: value}, "files": {name: bytes or str}}``; a run
        that fails has ``row["status"]`` set to its error text and no files.
        Never raises for an error of the run itself.
    """
    from ..mapfile import load_map
    from ..simulation import Simulation

    t0 = time.perf_counter()
    row = {"id": run.id, "status": None, "seed": run.seed, **run.columns}
    files = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sc = load_map(run.map, run.overrides, seed=run.seed)
            result = Simulation(sc).run(progress=False)
        for k, v in result.metrics.items():
            if k not in row:
                row[k] = _cell(v)
        if keep_trajectories:
            files = _run_files(result)
        row["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - one bad run must not stop the sweep
        row["status"] = _error_text(exc)
    row["task_wall_s"] = time.perf_counter() - t0
    return {"row": row, "files": files}


# ---------------------------------------------------------------- storage
def _order(columns, parameters=()):
    """A stable column order: id, status, seed, the parameters, the metrics, the rest sorted."""
    first = [c for c in _LEAD if c in columns]
    first += [c for c in parameters if c in columns and c not in first]
    metrics = [c for c in _METRIC_ORDER if c in columns and c not in first]
    rest = sorted(c for c in columns if c not in first and c not in metrics)
    return first + metrics + rest


def _rows_table(rows, parameters=()):
    """A pyarrow table of result rows; types inferred per column over all rows.

    A column whose values mix types that Arrow cannot unify (a number in one
    row, text in another) is stored as text.
    """
    pa = _require("pyarrow")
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


def _concat(tables, parameters=()):
    """Tables with different columns and compatible types as one (null where one is missing)."""
    pa = _require("pyarrow")
    tables = [t for t in tables if t is not None]
    if len(tables) == 1:
        out = tables[0]
    else:
        try:
            out = pa.concat_tables(tables, promote_options="permissive")
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            out = _rows_table([r for t in tables for r in t.to_pylist()], parameters)
    return out.select(_order(out.column_names, parameters))


_UMASK = None


def _share(path):
    """Give a file written through a temporary file the mode a plain ``open`` would give it.

    :func:`tempfile.mkstemp` creates files readable by their owner only; results on a shared
    filesystem are meant to be read by others too.
    """
    global _UMASK
    if _UMASK is None:
        _UMASK = os.umask(0o022)
        os.umask(_UMASK)
    with contextlib.suppress(OSError):
        os.chmod(path, 0o666 & ~_UMASK)


def _write_results(path, table):
    """Rewrite ``results.parquet`` atomically: temporary file, fsync, rename."""
    _require("pyarrow")
    import pyarrow.parquet as pq

    from ..fileio import atomic_write

    with atomic_write(path, "wb") as fh:
        pq.write_table(table, fh)
    _share(path)


def read_results(out_dir):
    """The results table of a sweep directory.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's ``DIR``.

    Returns
    -------
    pandas.DataFrame
        One row per run (columns as described in the module docstring); an
        empty frame when the directory has no results yet.
    """
    pd = _require("pandas")
    path = Path(out_dir) / RESULTS_FILE
    if not path.exists():
        return pd.DataFrame(columns=list(_LEAD))
    return pd.read_parquet(path)


def _read_sweep_info(out_dir):
    p = Path(out_dir) / SWEEP_FILE
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return {}


def _write_sweep_info(out_dir, map_path, parameters):
    from ..fileio import write_json

    info = _read_sweep_info(out_dir)
    params = list(info.get("parameters", []))
    params += [p for p in parameters if p not in params]
    maps = list(info.get("maps", []))
    if map_path not in maps:
        maps.append(map_path)
    write_json(Path(out_dir) / SWEEP_FILE, {"version": 1, "parameters": params, "maps": maps})
    _share(Path(out_dir) / SWEEP_FILE)


def _write_run_files(out_dir, rid, files):
    from ..fileio import atomic_write

    run_dir = Path(out_dir) / "runs" / rid
    for name, data in files.items():
        with atomic_write(run_dir / name, "wb" if isinstance(data, bytes) else "w") as fh:
            fh.write(data)
        _share(run_dir / name)


# ---------------------------------------------------------------- progress
def _clock(seconds):
    if seconds is None or not math.isfinite(seconds):
        return "--:--"
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"


class _Bar:
    """``sweep [#####-----] 37/120  2 failed  1.3 runs/s  ETA 1:05`` on stderr."""

    def __init__(self, total, *, enabled=True, stream=None):
        self.total = total
        self.enabled = enabled and total > 0
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self._last = -math.inf
        self._shown = None
        self.done = self.failed = 0

    def update(self, done, failed, *, force=False):
        self.done, self.failed = done, failed
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < (0.2 if self.tty else 10.0):
            return
        if not self.tty and self._shown == (done, failed):
            return
        self._last, self._shown = now, (done, failed)
        elapsed = now - self.t0
        rate = done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else None
        width = 24
        fill = round(width * done / self.total)
        line = (f"sweep [{'#' * fill}{'-' * (width - fill)}] {done}/{self.total}  {failed} failed  "
                f"{rate:.2f} runs/s  ETA {_clock(eta)}  ")
        self.stream.write(f"\r{line}" if self.tty else f"{line.rstrip()}\n")
        self.stream.flush()

    def close(self):
        if self.enabled:
            self.update(self.done, self.failed, force=True)
            if self.tty:
                self.stream.write("\n")
            self.stream.flush()


def _say(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------- sweep
def _open_client(client, workers, progress):
    """(client, things to close) for a Client, a scheduler address or None."""
    distributed = _require("dask")
    if client is not None and not isinstance(client, str):
        if workers is not None:
            raise ConfigError("workers: only for the local cluster; the given client has its own "
                              "workers")
        return client, []
    if isinstance(client, str):
        if workers is not None:
            raise ConfigError(f"workers: only for the local cluster; the scheduler {client} "
                              f"has its own workers")
        try:
            c = distributed.Client(client, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"scheduler {client}: cannot connect ({exc})") from None
        n = len(c.scheduler_info().get("workers", {}))
        _say(progress, f"sweep: connected to {client} ({n} workers)")
        return c, [c]
    n = workers if workers is not None else (os.cpu_count() or 1)
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ConfigError(f"workers: must be an integer >= 1, got {workers!r}")
    try:  # the dashboard needs bokeh; without it, do not claim port 8787 for nothing
        import bokeh  # noqa: F401

        dashboard = ":8787"
    except ImportError:
        dashboard = None
    cluster = distributed.LocalCluster(n_workers=int(n), threads_per_worker=1, processes=True,
                                       dashboard_address=dashboard or ":0")
    c = distributed.Client(cluster)
    where = f", dashboard {c.dashboard_link}" if dashboard else ""
    _say(progress, f"sweep: started a local Dask cluster of {int(n)} worker "
                   f"process{'es' if n != 1 else ''}{where}")
    return c, [c, cluster]


def sweep(map_path, grid=None, seeds=None, *, client=None, workers=None, out=None, steps=None,
          keep_trajectories=False, progress=True, flush_every=2.0):
    """Run a parameter sweep / Monte Carlo study of a map on Dask.

    Parameters
    ----------
    map_path : str or Path
        The YAML map (workers must read it, and the files it refers to, at
        the same absolute path).
    grid : dict or list of str, optional
        Swept keys, ``{"controller.beta": [0.5, 1, 2]}`` or ``--set``
        strings (see :func:`parse_grid`).
    seeds : str, int or iterable of int, optional
        See :func:`parse_seeds`; None keeps the map's own seeds.
    client : distributed.Client, str or None
        A client to use (left open), the address of a running scheduler
        (``"tcp://host:8786"``), or None to start a
        :class:`~distributed.LocalCluster` of ``workers`` processes with one
        thread each, closed afterwards.
    workers : int, optional
        Size of the local cluster (default: the number of cores).
    out : str or Path, optional
        The sweep directory: ``results.parquet``, ``sweep.json`` and, with
        ``keep_trajectories``, ``runs/<id>/``.  Runs whose id is already in
        its results are skipped.  None keeps the results in memory only.
    steps : int, optional
        Overrides ``simulation.steps`` of every run.
    keep_trajectories : bool
        Write ``runs/<id>/trajectory.npz``, ``metrics.json`` and
        ``resolved.yaml`` of every successful run (needs ``out``).
    progress : bool
        Print the run list size and a progress bar (done/total, failures,
        time left) on stderr.
    flush_every : float
        Least number of seconds between rewrites of ``results.parquet``
        (stretched to ten times the cost of a rewrite for very large
        tables); the file is also written at the end and on interruption.

    Returns
    -------
    pandas.DataFrame
        One row per run of this sweep, in run-list order, including runs
        found already done in ``out``.  ``df.attrs["sweep"]`` holds the
        counts ``runs``, ``skipped``, ``ran`` and ``failed`` (of those ran).

    Raises
    ------
    MapError
        The map cannot be read as YAML (a combination that makes the map
        invalid is a failed row instead).
    ConfigError
        A malformed grid, seed list or option.
    KeyboardInterrupt
        After writing what had finished; rerun to resume.

    Examples
    --------
    From a notebook with a running cluster::

        from dask.distributed import Client
        client = Client("tcp://scheduler:8786")
        df = sweep("maps/fig5.yaml", {"controller.beta": [0.5, 1, 2]}, seeds=range(20),
                   client=client, out="sweeps/beta")
        df.groupby("controller.beta").deadlock.mean()
    """
    grid = parse_grid(grid)
    seed_list = parse_seeds(seeds)
    runs = plan(map_path, grid, seed_list, steps=steps)
    if keep_trajectories and out is None:
        raise ConfigError("keep_trajectories: needs an output directory (out)")
    if not (isinstance(flush_every, (int, float)) and flush_every >= 0):
        raise ConfigError(f"flush_every: must be a number of seconds >= 0, got {flush_every!r}")
    parameters = list(grid)
    ids = [r.id for r in runs]
    path = None if out is None else Path(out) / RESULTS_FILE
    table = None  # everything in results.parquet plus the rows flushed so far
    if path is not None and path.exists():
        _require("pyarrow")
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
            raise ConfigError(f"{path}: cannot read the results of an earlier sweep ({exc}); "
                              f"move it away to start afresh") from None
    done = set() if table is None else set(table.column("id").to_pylist())
    todo = [r for r in runs if r.id not in done]
    skipped = len(runs) - len(todo)
    msg = f"sweep: {_describe(grid, seed_list, len(runs))}"
    if skipped:
        msg += f"; {skipped} already in {path}, {len(todo)} to run"
    _say(progress, msg)

    params = parameters
    if path is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        _write_sweep_info(out, str(Path(map_path).resolve()), parameters)
        params = _read_sweep_info(out).get("parameters", parameters)
    stats = {"runs": len(runs), "skipped": skipped, "ran": 0, "failed": 0}
    pending = []  # rows not yet in ``table``
    gap = flush_every  # grows with the cost of a rewrite, to keep it under ~10 % of the time

    def flush():
        nonlocal table, pending, gap
        if pending:
            t0 = time.monotonic()
            table = _concat([table, _rows_table(pending, params)], params)
            pending = []
            if path is not None:
                _write_results(path, table)
            gap = max(flush_every, 10.0 * (time.monotonic() - t0))

    if todo:
        distributed = _require("dask")
        _require("pandas")
        c, owned = _open_client(client, workers, progress)
        bar = _Bar(len(todo), enabled=progress)
        futures = {}
        interrupted = False
        try:
            # keys unique to this sweep: re-submitting a key that was just cancelled races
            token = os.urandom(4).hex()
            fs = c.map(run_task, todo, key=[f"descswarm-run-{r.id}-{token}" for r in todo],
                       keep_trajectories=keep_trajectories, pure=False)
            futures = {f.key: (f, r) for f, r in zip(fs, todo)}
            del fs
            last_flush = -math.inf  # the first row is written at once, then every ``gap`` s
            for fut in distributed.as_completed([f for f, _ in futures.values()]):
                _, r = futures.pop(fut.key)
                try:
                    res = fut.result()
                    row, files = res["row"], res["files"]
                except Exception as exc:  # noqa: BLE001 - the task itself failed, e.g. KilledWorker
                    row = {"id": r.id, "status": _error_text(exc), "seed": r.seed, **r.columns}
                    files = {}
                fut.release()
                if row["id"] in done:  # never twice, whatever Dask does
                    continue
                done.add(row["id"])
                if files and path is not None:
                    _write_run_files(out, row["id"], files)
                pending.append(row)
                stats["ran"] += 1
                stats["failed"] += row["status"] != "ok"
                bar.update(stats["ran"], stats["failed"])
                if time.monotonic() - last_flush >= gap:
                    flush()
                    last_flush = time.monotonic()
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            try:
                flush()
            finally:
                bar.close()
                if futures:
                    with contextlib.suppress(Exception):
                        c.cancel([f for f, _ in futures.values()])
                for thing in owned:
                    with contextlib.suppress(Exception):
                        thing.close()
                if interrupted and path is not None:
                    _say(True, f"sweep: interrupted; {stats['ran']} new runs saved to {path}; "
                               f"run the same sweep again to resume")
    pd = _require("pandas")
    if table is None:
        df = pd.DataFrame(columns=list(_LEAD) + parameters)
    else:
        df = table.to_pandas()
        rank = df["id"].map({rid: i for i, rid in enumerate(ids)})
        keep = rank.notna().to_numpy()
        df = df[keep].iloc[np.argsort(rank[keep].to_numpy(), kind="stable")].reset_index(drop=True)
    df.attrs["sweep"] = stats
    return df


# ------------------------------------------------------------------ report
def _parameters(df, out_dir):
    info = _read_sweep_info(out_dir)
    params = [p for p in info.get("parameters", []) if p in df.columns]
    if not info:
        params = [c for c in df.columns if ("." in c or "[" in c)]
    return params


def report(out_dir, *, metrics=None, plot=True):
    """Summarise a sweep directory and plot each metric against each parameter.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's ``DIR``.
    metrics : list of str, optional
        Metrics to summarise (default: those of :data:`KEY_METRICS` present).
    plot : bool
        Write ``DIR/report.png``.

    Returns
    -------
    summary : pandas.DataFrame
        Index (parameter, value); columns ``runs``, ``ok`` and, per metric,
        ``mean``, ``min`` and ``max`` over the successful runs (``deadlock``
        as a rate).  Without swept parameters, one row ``("all", "")``.
    png : Path or None
        The figure written.
    """
    pd = _require("pandas")
    out_dir = Path(out_dir)
    if not (out_dir / RESULTS_FILE).exists():
        raise FileNotFoundError(f"{out_dir}: no {RESULTS_FILE} (run descswarm sweep MAP --out "
                                f"{out_dir} first)")
    df = read_results(out_dir)
    params = _parameters(df, out_dir)
    if metrics is None:
        metrics = [m for m in KEY_METRICS if m in df.columns and df[m].notna().any()]
    else:
        missing = [m for m in metrics if m not in df.columns]
        if missing:
            raise ConfigError(f"metrics: {missing} not in the results; they have "
                              f"{list(df.columns)}")
    ok = df["status"] == "ok"
    values = pd.DataFrame({m: pd.to_numeric(df[m], errors="coerce").astype(float) for m in metrics},
                          index=df.index)
    values[~ok.to_numpy()] = np.nan
    blocks = []
    groups = params or [None]
    for p in groups:
        key = df[p].astype(str) if p is not None else pd.Series("", index=df.index)
        g = values.groupby(key.to_numpy(), sort=False)
        block = pd.concat({m: g[m].agg(["mean", "min", "max"]) for m in metrics}, axis=1) \
            if metrics else pd.DataFrame(index=pd.unique(key.to_numpy()))
        counts = pd.DataFrame({"runs": df.groupby(key.to_numpy(), sort=False).size(),
                               "ok": ok.groupby(key.to_numpy(), sort=False).sum()})
        counts.columns = pd.MultiIndex.from_tuples([(c, "") for c in counts.columns])
        block = pd.concat([counts, block], axis=1)
        if p is not None:
            try:  # numeric order for numeric parameters
                block = block.iloc[np.argsort(pd.to_numeric(block.index).to_numpy(), kind="stable")]
            except (ValueError, TypeError):
                pass
        block.index = pd.MultiIndex.from_arrays([[p or "all"] * len(block), list(block.index)],
                                                names=["parameter", "value"])
        blocks.append(block)
    summary = pd.concat(blocks)
    png = None
    if plot and metrics:
        png = _plot_report(df, values, params, metrics, out_dir / "report.png")
    return summary, png


def _plot_report(df, values, params, metrics, png):
    import pandas as pd
    from matplotlib.figure import Figure

    from ..fileio import atomic_write

    xs = params or ["seed"]
    nr, nc = len(metrics), len(xs)
    fig = Figure(figsize=(3.2 * nc + 0.8, 2.4 * nr + 0.6), layout="constrained")
    axes = fig.subplots(nr, nc, squeeze=False)
    for j, p in enumerate(xs):
        raw = df[p]
        numeric = pd.to_numeric(raw, errors="coerce")
        if numeric.notna().all():
            x, labels = numeric.to_numpy(dtype=float), None
        else:
            labels = list(pd.unique(raw.astype(str)))
            x = raw.astype(str).map({v: i for i, v in enumerate(labels)}).to_numpy(dtype=float)
        for i, m in enumerate(metrics):
            ax = axes[i, j]
            y = values[m].to_numpy()
            ax.plot(x, y, "o", ms=3, alpha=0.4, color="C0")
            bad = np.isnan(y)
            if np.any(bad):  # failed runs: red crosses along the bottom edge
                ax.plot(x[bad], np.zeros(int(bad.sum())), "x", ms=5, color="C3",
                        transform=ax.get_xaxis_transform(), clip_on=False)
            if p != "seed":
                means = pd.Series(y).groupby(x).mean()
                ax.plot(means.index, means.to_numpy(), "-", color="C1", lw=1.5, label="mean")
            if labels is not None:
                ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=7)
            if i == nr - 1:
                ax.set_xlabel(p)
            if j == 0:
                ax.set_ylabel(m)
    fig.suptitle(f"{len(df)} runs, {int((df['status'] == 'ok').sum())} ok "
                 f"(red crosses: failed or no value)")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    with atomic_write(png, "wb") as fh:
        fh.write(buf.getvalue())
    _share(png)
    return png


# --------------------------------------------------------------------- CLI
def cli_sweep(args) -> int:
    """``descswarm sweep``: see :func:`sweep`; prints a JSON summary on stdout."""
    df = sweep(args.map, parse_grid(args.set), args.seeds, client=args.scheduler,
               workers=args.workers, out=args.out, steps=args.steps,
               keep_trajectories=args.keep_trajectories,
               progress=not args.quiet)
    stats = dict(df.attrs.get("sweep", {}))
    stats["ok"] = int((df["status"] == "ok").sum()) if len(df) else 0
    stats["results"] = str(Path(args.out) / RESULTS_FILE)
    print(json.dumps(stats))
    return 0


def cli_report(args) -> int:
    """``descswarm sweep-report DIR``: print the summary table, write ``report.png``."""
    pd = _require("pandas")
    summary, png = report(args.dir)
    with pd.option_context("display.width", 200, "display.max_columns", None,
                           "display.float_format", "{:.4g}".format):
        print(summary.to_string())
    if png is not None:
        print(f"wrote {png}", file=sys.stderr)
    return 0
