"""Fig. 9 of the paper: effective coverage, with and without collision avoidance.

``maps/fig9.yaml``: four agents start as a small square in a corner of a
field and do effective coverage (eq. 7).

* **Without collision avoidance** (override ``controller.collision: null``)
  each agent runs off to uncovered ground of its own and the swarm spreads
  over the field: the largest pair distance ends far beyond d.
* **With it** (the map as shipped: eq. 20 with r = 0.5, R = 1.5, D = 4,
  d = 7) the attractive band (D, d) holds every pair within d while the
  swarm sweeps the field as a group; the repulsive band keeps pairs at least
  r apart.  The guard only enforces the lower bound r, so ``max_pair_distance
  <= d`` is the potential's doing alone.

Run ``python examples/fig9_effective_collision.py``; :func:`main` prints the
table and returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAP = Path(__file__).resolve().parent.parent / "maps" / "fig9.yaml"

#: the "without collision avoidance" run
WITHOUT = {"controller.collision": None}


def _run(overrides, steps):
    sc = load_map(MAP, overrides)
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    centre = res.p[:, :, :2].mean(axis=1)
    return sc, {
        "steps": m["steps"],
        "max_pair_distance": m["max_pair_distance"],
        "min_pair_distance": m["min_pair_distance"],
        "centroid_travel": float(np.linalg.norm(centre[-1] - centre[0])),
        "coverage_fraction": m["coverage_fraction"],
        "guard_interventions": m["guard_interventions"],
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
        "J_df_final": m["J_df_final"],
        "wall_time_s": wall,
    }


def _fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _table(runs, quantities):
    """Print one column per run, one row per quantity."""
    rows = [["quantity"] + list(runs)]
    rows += [[q] + [_fmt(run[q]) for run in runs.values()] for q in quantities]
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    for r in rows:
        cells = [c.ljust(w) if j == 0 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))]
        print("  ".join(cells))


def main(steps=None) -> dict:
    """Run both cases; print the table and the checks; return the numbers.

    Parameters
    ----------
    steps : int, optional
        Steps per run; default the map's ``simulation.steps``.

    Returns
    -------
    dict
        ``{"r": float, "d": float, "with_ca": {...}, "without_ca": {...},
        "checks": {...}}``; each run's entry holds ``max_pair_distance``,
        ``min_pair_distance``, ``centroid_travel`` (how far the swarm's mean
        position moved), ``coverage_fraction``, ``guard_interventions``,
        ``J_initial``, ``J_final``, ``J_df_final`` and ``wall_time_s``.
    """
    sc, with_ca = _run(None, steps)
    r, d = sc.collision_term.r, sc.collision_term.d
    _, without_ca = _run(WITHOUT, steps)
    out = {"r": r, "d": d, "with_ca": with_ca, "without_ca": without_ca}
    out["checks"] = {
        "with: max_pair_distance <= d": with_ca["max_pair_distance"] <= d,
        "with: min_pair_distance >= r": with_ca["min_pair_distance"] >= r,
        "without: max_pair_distance > d (the swarm splits up)": without_ca["max_pair_distance"] > d,
    }
    print(f"Fig. 9 ({MAP.name}): effective coverage, 4 agents, collision r = {r:g}, d = {d:g}, "
          f"{with_ca['steps']} steps of dt = {sc.simulation.dt:g}")
    _table({"with collision avoidance": with_ca, "without": without_ca},
           ["max_pair_distance", "min_pair_distance", "centroid_travel", "coverage_fraction",
            "guard_interventions", "J_initial", "J_final", "J_df_final", "wall_time_s"])
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
