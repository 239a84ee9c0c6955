"""The cost plot: J, J_df and omega J_ca against time (Figs. 8c, 9c).

With ``J_obs`` recorded (runs since it was added), J_df is drawn as its two
parts, free cells and known obstacle cells (:mod:`descswarm_geo.cost_parts`),
so the three coloured lines add up to J; older runs show J_df whole.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ._common import _check_path, _figure

__all__ = ["cost_figure", "plot_cost"]


def cost_figure(view, *, dpi=120):
    """J, J_df and omega J_ca against t as a Figure (Figs. 8c and 9c).

    With ``view.J_obs`` the J_df line is split into ``J_df - J_obs`` (free
    cells: the coverage still missing) and ``J_obs`` (known obstacle cells:
    coverage spilled onto obstacles and the barrier d_obs), which with
    ``omega J_ca`` add up to J; without it (older runs) J_df is one line.

    The y axis is logarithmic when J and J_df are positive and the values
    span more than three decades; zeros of omega J_ca are then left out and
    the axis stops three decades below the smallest J or J_df.

    Raises
    ------
    ConfigError
        ``view`` has no costs.
    """
    if view.J is None or view.J_df is None or view.J_ca is None:
        raise ConfigError(
            "MissionView: plot_cost needs J, J_df and J_ca, got None for at least one"
        )
    if view.J_obs is None:
        parts = [(view.J_df, r"$J_{df}$", "#1f77b4", "--")]
    else:
        parts = [
            # J_obs is summed apart from J_df: a free part of 0 may come out as -1e-16
            (np.maximum(view.J_df - view.J_obs, 0.0), r"$J_{df}$ on free cells (coverage missing)",
             "#1f77b4", "--"),
            (view.J_obs, r"$J_{obs}$: $J_{df}$ on obstacle cells (spill + barrier)", "#2ca02c",
             ":"),
        ]
    series = [
        (view.J, "J" if view.J_obs is None else "J (total)", "k", "-"),
        *parts,
        (
            view.omega * view.J_ca,
            rf"$\omega J_{{ca}}$  ($\omega$ = {view.omega:g})",
            "#ff7f0e",
            "-.",
        ),
    ]
    fig = _figure((7.0, 4.0), dpi)
    ax = fig.add_subplot()
    for y, label, color, ls in series:
        ax.plot(view.t, y, color=color, ls=ls, lw=1.4, label=label)
    values = np.concatenate([s[0] for s in series])
    values = values[np.isfinite(values)]
    positive = values[values > 0]
    log = (
        positive.size > 0
        and np.all(view.J > 0)
        and np.all(view.J_df > 0)
        and np.all(values >= 0)
        and positive.max() / positive.min() > 1e3
    )
    if log:
        ax.set_yscale("log", nonpositive="mask")
        # omega J_ca far below the cost says nothing: show three decades under min J
        floor = max(float(positive.min()), 1e-3 * float(min(view.J.min(), view.J_df.min())))
        ax.set_ylim(bottom=floor / 1.5, top=float(positive.max()) * 1.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("cost")
    ax.set_title(view.name)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend()
    return fig


def plot_cost(view, path, *, dpi=120):
    """Plot J, J_df and omega J_ca against t and save it (Figs. 8c, 9c).

    Parameters
    ----------
    view : MissionView
        The mission, with ``J``, ``J_df`` and ``J_ca``.
    path : str or os.PathLike
        Output file (format from the suffix).
    dpi : float, optional
        Resolution of raster output.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = _check_path(path)
    fig = cost_figure(view, dpi=dpi)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path
