"""Parameter sweeps and Monte Carlo studies on Dask (``descswarm sweep``, ``docs/cluster.md``).

A sweep is the Cartesian product of a few map keys, each over a list of
values, and of a list of seeds; every combination is one run, a Dask task
that returns one row of ``DIR/results.parquet``.  Modules: :mod:`.plan` (the
``--set`` grammar, seeds, run ids, the run list), :mod:`.storage` (the files
of a sweep directory), :mod:`.driver` (the task, the client, :func:`sweep`)
and :mod:`.report` (the summary and ``report.png``).

Dask, pandas and pyarrow are the ``sweep`` extra
(``pip install descswarm_geo[sweep]``); they are imported only when a sweep
runs.
"""

from .driver import cli_sweep, run_task, sweep
from .plan import Run, parse_grid, parse_seeds, parse_values, plan, run_id
from .report import KEY_METRICS, cli_report, report
from .storage import RESULTS_FILE, TIMING_COLUMNS, read_results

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
