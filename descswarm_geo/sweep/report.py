"""The report of a sweep directory: a summary table per swept key and ``report.png``.

``descswarm sweep-report DIR`` (:func:`cli_report`); see ``docs/cluster.md``,
Results.  pandas and matplotlib are imported when a report is made.
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..fileio import atomic_write
from .storage import RESULTS_FILE, read_results, read_sweep_info, require

__all__ = ["KEY_METRICS", "cli_report", "report"]

#: metrics summarised and plotted by :func:`report` (those present in the results)
KEY_METRICS = ("J_final", "min_obstacle_distance", "min_pair_distance", "collisions",
               "guard_interventions", "deadlock", "coverage_fraction")


def _parameters(df, out_dir):
    info = read_sweep_info(out_dir)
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
    pd = require("pandas")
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
    return png


# --------------------------------------------------------------------- CLI
def cli_report(args) -> int:
    """``descswarm sweep-report DIR``: print the summary table, write ``report.png``."""
    pd = require("pandas")
    summary, png = report(args.dir)
    with pd.option_context("display.width", 200, "display.max_columns", None,
                           "display.float_format", "{:.4g}".format):
        print(summary.to_string())
    if png is not None:
        print(f"wrote {png}", file=sys.stderr)
    return 0
