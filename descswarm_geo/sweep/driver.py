"""Running a sweep on Dask: the task of one run, the client, the progress bar and :func:`sweep`.

Runs go to a Dask cluster: a :class:`~distributed.LocalCluster` of worker
processes by default, any running scheduler when given its address, or the
caller's own :class:`~distributed.Client`.  Rows are written as tasks
finish (:mod:`.storage`); rerunning a sweep into the same directory skips
every id already there.  See ``docs/cluster.md``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConfigError, DescswarmError
from ..progress import Progress
from .plan import describe, parse_grid, parse_seeds, plan
from .storage import (
    LEAD_COLUMNS,
    RESULTS_FILE,
    concat_tables,
    read_sweep_info,
    read_table,
    require,
    rows_table,
    run_files,
    sweep_lock,
    table_cell,
    write_results,
    write_run_files,
    write_sweep_info,
)

__all__ = ["cli_sweep", "run_task", "sweep"]


# -------------------------------------------------------------- the task
def _error_text(exc):
    if isinstance(exc, DescswarmError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"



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
                row[k] = table_cell(v)
        if keep_trajectories:
            files = run_files(result)
        row["status"] = "ok"
    except Exception as exc:  # noqa: BLE001 - one bad run must not stop the sweep
        row["status"] = _error_text(exc)
    row["task_wall_s"] = time.perf_counter() - t0
    return {"row": row, "files": files}


def _ignore_signals():
    """In a local worker process: leave SIGINT and SIGTERM to the sweep's own process.

    Ctrl-C in a terminal (and a batch scheduler's SIGTERM) reaches every process of the
    group; the workers would die mid-task with tracebacks.  The sweep's process stops instead
    (:func:`cli_sweep`), writes the finished rows and closes its cluster, which ends them.
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)


def _quiet_workers(distributed):
    """A worker plugin running :func:`_ignore_signals` in each worker process of a local
    cluster, restarted ones included (defined here: distributed is imported lazily)."""

    class QuietWorkers(distributed.WorkerPlugin):
        name = "descswarm-ignore-signals"

        def setup(self, worker):
            _ignore_signals()

    return QuietWorkers()


# ---------------------------------------------------------------- progress
class _Bar(Progress):
    """``sweep:  31% 37/120 [00:28<01:05,  1.30 runs/s, failed=2]`` on stderr
    (:class:`~descswarm_geo.progress.Progress`, the display of ``descswarm run`` too)."""

    def __init__(self, total, *, enabled=True, stream=None):
        super().__init__(total, label="sweep", unit="runs", enabled=enabled, stream=stream)

    def update(self, done, failed, *, force=False):
        super().update(done, force=force, failed=failed)


def _say(progress, msg):
    if progress:
        print(msg, file=sys.stderr, flush=True)


# ------------------------------------------------------------------- sweep
class _SyncCancelFilter(logging.Filter):
    """Drops the one record distributed's ``sync`` logs when a signal interrupts it before its
    coroutine has started (distributed 2026.11, ``distributed/utils.py``): its ``cancel``
    callback reads ``future`` before anything assigned it, and tornado logs that NameError with
    its traceback (the race pointed out in the review of dask/distributed#5722). Nothing had
    started, so nothing needed cancelling; the sweep reports the interrupt itself."""

    def filter(self, record):
        exc = record.exc_info
        if not exc or exc[0] is not NameError or exc[2] is None:
            return True
        tb = exc[2]
        while tb.tb_next is not None:
            tb = tb.tb_next
        code = tb.tb_frame.f_code
        return not (code.co_name == "cancel"
                    and Path(code.co_filename).as_posix().endswith("distributed/utils.py"))


_SYNC_CANCEL = _SyncCancelFilter()


def _open_client(client, workers, progress):
    """(client, things to close) for a Client, a scheduler address or None."""
    distributed = require("dask")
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
            # a scheduler file (dask's --scheduler-file)
            if "://" not in client and Path(client).is_file():
                c = distributed.Client(scheduler_file=client, timeout="20s")
            else:
                c = distributed.Client(client, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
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
    cluster = distributed.LocalCluster(
        n_workers=int(n), threads_per_worker=1, processes=True, dashboard_address=dashboard or ":0"
    )
    c = distributed.Client(cluster)
    with contextlib.suppress(Exception):  # interrupts reach the sweep's process only
        c.register_plugin(_quiet_workers(distributed))
    where = f", dashboard {c.dashboard_link}" if dashboard else ""
    _say(
        progress,
        f"sweep: started a local Dask cluster of {int(n)} worker "
        f"process{'es' if n != 1 else ''}{where}",
    )
    return c, [c, cluster]


def sweep(
    map_path,
    grid=None,
    seeds=None,
    *,
    client=None,
    workers=None,
    out=None,
    steps=None,
    keep_trajectories=False,
    progress=True,
    flush_every=2.0,
):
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
    lock = contextlib.nullcontext() if out is None else sweep_lock(out)
    with lock:  # one sweep at a time reads and rewrites results.parquet
        return _sweep(
            runs,
            grid,
            seed_list,
            out=out,
            map_path=map_path,
            client=client,
            workers=workers,
            keep_trajectories=keep_trajectories,
            progress=progress,
            flush_every=flush_every,
        )


def _sweep(
    runs,
    grid,
    seed_list,
    *,
    out,
    map_path,
    client,
    workers,
    keep_trajectories,
    progress,
    flush_every,
):
    """:func:`sweep` once the run list is made and the directory locked."""
    parameters = list(grid)
    ids = [r.id for r in runs]
    path = None if out is None else Path(out) / RESULTS_FILE
    table = None  # everything in results.parquet plus the rows flushed so far
    if path is not None and path.exists():
        table = read_table(path)
    done = set() if table is None else set(table.column("id").to_pylist())
    todo = [r for r in runs if r.id not in done]
    skipped = len(runs) - len(todo)
    msg = f"sweep: {describe(grid, seed_list, len(runs))}"
    if skipped:
        msg += f"; {skipped} already in {path}, {len(todo)} to run"
    _say(progress, msg)

    params = parameters
    if path is not None:
        Path(out).mkdir(parents=True, exist_ok=True)
        write_sweep_info(out, str(Path(map_path).resolve()), parameters)
        params = read_sweep_info(out).get("parameters", parameters)
    stats = {"runs": len(runs), "skipped": skipped, "ran": 0, "failed": 0}
    pending = []  # rows not yet in ``table``
    gap = flush_every  # grows with the cost of a rewrite, to keep it under ~10 % of the time

    def flush():
        nonlocal table, pending, gap
        if pending:
            t0 = time.monotonic()
            table = concat_tables([table, rows_table(pending, params)], params)
            pending = []
            if path is not None:
                write_results(path, table)
            gap = max(flush_every, 10.0 * (time.monotonic() - t0))

    if todo:
        distributed = require("dask")
        require("pandas")
        c, owned = _open_client(client, workers, progress)
        # stays installed: the loop may run that callback after the sweep has returned
        logging.getLogger("tornado.application").addFilter(_SYNC_CANCEL)
        bar = _Bar(len(todo), enabled=progress)
        futures = {}
        interrupted = False
        try:
            # keys unique to this sweep: re-submitting a key that was just cancelled races
            token = os.urandom(4).hex()
            fs = c.map(
                run_task,
                todo,
                key=[f"descswarm-run-{r.id}-{token}" for r in todo],
                keep_trajectories=keep_trajectories,
                pure=False,
            )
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
                    write_run_files(out, row["id"], files)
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
                if interrupted and owned:
                    # our own cluster ends with the sweep: its closing (which kills workers
                    # busy in a run after a few seconds) is not news
                    logging.getLogger("distributed").setLevel(logging.ERROR)
                elif futures:
                    with contextlib.suppress(Exception):
                        c.cancel([f for f, _ in futures.values()])
                for thing in owned:
                    with contextlib.suppress(Exception):
                        thing.close()
                if interrupted and path is not None:
                    _say(
                        True,
                        f"sweep: interrupted; {stats['ran']} new runs saved to {path}; "
                        f"run the same sweep again to resume",
                    )
    pd = require("pandas")
    if table is None:
        df = pd.DataFrame(columns=list(LEAD_COLUMNS) + parameters)
    else:
        df = table.to_pandas()
        rank = df["id"].map({rid: i for i, rid in enumerate(ids)})
        keep = rank.notna().to_numpy()
        df = df[keep].iloc[np.argsort(rank[keep].to_numpy(), kind="stable")].reset_index(drop=True)
    df.attrs["sweep"] = stats
    return df


# --------------------------------------------------------------------- CLI
def cli_sweep(args) -> int:
    """``descswarm sweep``: see :func:`sweep`; prints a JSON summary on stdout.

    SIGINT and SIGTERM stop it like Ctrl-C: the finished rows are written (whole files), the
    workers are closed, and the exit code is 130 or 143.
    """
    from ..interrupts import raise_on_signals

    with raise_on_signals():
        df = sweep(
            args.map,
            parse_grid(args.set),
            args.seeds,
            client=args.scheduler,
            workers=args.workers,
            out=args.out,
            steps=args.steps,
            keep_trajectories=args.keep_trajectories,
            progress=not args.quiet,
        )
    stats = dict(df.attrs.get("sweep", {}))
    stats["ok"] = int((df["status"] == "ok").sum()) if len(df) else 0
    stats["results"] = str(Path(args.out) / RESULTS_FILE)
    print(json.dumps(stats))
    return 0
