"""Fig. 8 of the paper: static coverage, with and without collision avoidance.

``maps/fig8.yaml``: four identical agents on the corners of a square around a
small demand spot that asks for more than they can give together.  The
positive part of the error rewards covering the spot and nothing penalises
overlap, so:

* **without collision avoidance** (override ``controller.collision: null``)
  all four run into the spot's centre and meet there, closer than r;
* **with it** (the map as shipped: eqs. 19-21, r = 0.5, R = 1.5) the
  repulsive band stops them on a smaller square, every pair at least r apart.
  No obstacle term here, so the guard acts only on pair distances; it is
  never needed (``guard_interventions`` 0): the potential does the work.

Run ``python examples/fig8_collision_avoidance.py``; :func:`main` prints the
table and returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAP = Path(__file__).resolve().parent.parent / "maps" / "fig8.yaml"

#: the "without collision avoidance" run
WITHOUT = {"controller.collision": None}


def _run(overrides, steps):
    sc = load_map(MAP, overrides)
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    return sc, {
        "steps": m["steps"],
        "min_pair_distance": m["min_pair_distance"],
        "final_pair_distance": float(
            min(((a - b) ** 2).sum() ** 0.5 for i, a in enumerate(res.p[-1, :, :2])
                for b in res.p[-1, i + 1:, :2])
        ),
        "max_pair_distance": m["max_pair_distance"],
        "guard_interventions": m["guard_interventions"],
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
        "J_ca_final": m["J_ca_final"],
        "final_positions": res.p[-1, :, :2].tolist(),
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
        ``{"r": float, "with_ca": {...}, "without_ca": {...}, "checks": {...}}``;
        each run's entry holds ``min_pair_distance`` (over the run),
        ``final_pair_distance``, ``max_pair_distance``, ``guard_interventions``,
        ``J_initial``, ``J_final``, ``J_ca_final``, ``final_positions`` and
        ``wall_time_s``.
    """
    sc, with_ca = _run(None, steps)
    r = sc.collision_term.r
    _, without_ca = _run(WITHOUT, steps)
    out = {"r": r, "with_ca": with_ca, "without_ca": without_ca}
    out["checks"] = {
        "without: min_pair_distance < r": without_ca["min_pair_distance"] < r,
        "with: min_pair_distance >= r": with_ca["min_pair_distance"] >= r,
    }
    print(f"Fig. 8 ({MAP.name}): static coverage, 4 agents, collision r = {r:g}, "
          f"{with_ca['steps']} steps of dt = {sc.simulation.dt:g}")
    _table({"with collision avoidance": with_ca, "without": without_ca},
           ["min_pair_distance", "final_pair_distance", "max_pair_distance",
            "guard_interventions", "J_initial", "J_final", "J_ca_final", "wall_time_s"])
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
