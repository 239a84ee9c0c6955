"""Fig. 3 of the paper: static coverage past an obstacle, with and without u_obs.

``maps/fig3.yaml``: three omnidirectional agents and one with a field of view
(agent 0) start left of a thin wall; all the demand lies right of it, and
agent 0 is on the wall's line of sight, so the task term pulls it straight at
the wall.  The map is run twice:

* **with u_obs** (the map as shipped): the obstacle term of eqs. 8-10 turns
  agent 0 away and it passes over the wall's top end; the closest any agent
  comes to the wall is well outside the safety distance r;
* **without u_obs** (override ``controller.obstacle: null``, and the safety
  guard off, since it would otherwise stop the agent at the wall): only the
  clipped weight's penalty on covering wall cells resists, the demand wins
  and agents cross the wall (recorded states inside it).

Run ``python examples/fig3_obstacle_avoidance.py``; :func:`main` prints the
table and returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAP = Path(__file__).resolve().parent.parent / "maps" / "fig3.yaml"

#: the "without u_obs" run: no obstacle term, no guard (it would stop the agent)
WITHOUT = {"controller.obstacle": None, "simulation.guard": False}


def _run(overrides, steps):
    sc = load_map(MAP, overrides)
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    return sc, res, time.perf_counter() - t0


def _summary(sc, res, wall_s):
    """The numbers of one run: metrics plus which agents entered / crossed the wall."""
    m = res.metrics
    T, N = res.p.shape[:2]
    pos = res.p[:, :, :2]
    sd = sc.obstacles.signed_distance(pos.reshape(-1, 2)).reshape(T, N)
    wall_lo, wall_hi = sc.obstacles.bounds()[0]
    entered = np.flatnonzero((sd <= 0).any(axis=0))
    # crossed: inside the wall at some state, and left of it at the start, right of it at the end
    crossed = [int(i) for i in entered if pos[0, i, 0] < wall_lo[0] and pos[-1, i, 0] > wall_hi[0]]
    return {
        "steps": m["steps"],
        "min_obstacle_distance": m["min_obstacle_distance"],
        "collisions": m["collisions"],
        "agents_inside": [int(i) for i in entered],
        "agents_crossed": crossed,
        "guard_interventions": m["guard_interventions"],
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
        "final_positions": pos[-1].tolist(),
        "wall_time_s": wall_s,
    }


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ",".join(map(str, v)) or "-"
    return str(v)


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
        Steps per run; default the map's ``simulation.steps`` (the length the
        checks are meant for).

    Returns
    -------
    dict
        ``{"r": float, "with_u_obs": {...}, "without_u_obs": {...}, "checks": {...}}``;
        each run's entry holds ``min_obstacle_distance``, ``collisions``,
        ``agents_inside``, ``agents_crossed``, ``guard_interventions``,
        ``J_initial``, ``J_final``, ``final_positions`` and ``wall_time_s``.
    """
    sc, res, wall = _run(None, steps)
    r = sc.obstacle_term.r
    out = {"r": r, "with_u_obs": _summary(sc, res, wall)}
    sc, res, wall = _run(WITHOUT, steps)
    out["without_u_obs"] = _summary(sc, res, wall)
    w, wo = out["with_u_obs"], out["without_u_obs"]
    out["checks"] = {
        "without: an agent crosses the wall": bool(
            wo["agents_crossed"] and (wo["collisions"] > 0 or wo["min_obstacle_distance"] < 0)
        ),
        "with: min_obstacle_distance >= r": bool(w["min_obstacle_distance"] >= r),
    }
    print(f"Fig. 3 ({MAP.name}): static coverage past a wall, safety distance r = {r:g}, "
          f"{w['steps']} steps of dt = {sc.simulation.dt:g}")
    _table({"with u_obs": w, "without u_obs": wo},
           ["min_obstacle_distance", "collisions", "agents_inside", "agents_crossed",
            "guard_interventions", "J_initial", "J_final", "wall_time_s"])
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
