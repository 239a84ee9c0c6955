"""Fig. 4 of the paper: effective coverage among obstacles, J non-increasing.

``maps/fig4.yaml``: four agents cover a hall with three obstacles under the
effective-coverage task (eq. 7, ``d* = max(0, 1 - Z)``).  Section III's
Lyapunov argument gives ``dJ/dt <= 0``: covering lowers d* where it is still
positive, and ``u = -beta grad J`` lowers J by ``beta |grad J|^2``.  The run is
explicit Euler, so the check allows a relative rise of 1e-9 per step (plus
1e-12 absolute) for rounding and nothing more; the map's dt is small enough
that J in fact falls at every step.  J levels off well above zero: the
agents stall once no uncovered demand is within reach of their sensors, and
the ground in the pillar's lee stays mostly uncovered.

Run ``python examples/fig4_effective_coverage.py``; :func:`main` prints the
table and returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAP = Path(__file__).resolve().parent.parent / "maps" / "fig4.yaml"

#: allowed rise per step: J[k+1] <= J[k] * (1 + REL) + ABS
REL, ABS = 1e-9, 1e-12


def main(steps=None) -> dict:
    """Run the map; print the table and the checks; return the numbers.

    Parameters
    ----------
    steps : int, optional
        Steps of the run; default the map's ``simulation.steps``.

    Returns
    -------
    dict
        ``J_initial``, ``J_final``, ``J_final_over_initial``, ``rises`` (steps
        where J rose beyond the tolerance), ``max_relative_change`` (largest
        ``(J[k+1] - J[k]) / J[k]``), ``last_quarter_drop`` (relative drop of J
        over the last quarter of the run), ``coverage_fraction``,
        ``min_obstacle_distance``, ``collisions``, ``guard_interventions``,
        ``r``, ``wall_time_s`` and ``checks``.
    """
    sc = load_map(MAP)
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    J = res.J
    rises = int(np.count_nonzero(J[1:] > J[:-1] * (1 + REL) + ABS))
    rel = np.diff(J) / np.maximum(np.abs(J[:-1]), 1e-300)
    q = max(1, (len(J) - 1) * 3 // 4)
    out = {
        "steps": m["steps"],
        "J_initial": float(J[0]),
        "J_final": float(J[-1]),
        "J_final_over_initial": float(J[-1] / J[0]),
        "rises": rises,
        "max_relative_change": float(rel.max()) if rel.size else 0.0,
        "last_quarter_drop": float((J[q] - J[-1]) / J[q]),
        "coverage_fraction": m["coverage_fraction"],
        "min_obstacle_distance": m["min_obstacle_distance"],
        "collisions": m["collisions"],
        "guard_interventions": m["guard_interventions"],
        "r": sc.obstacle_term.r,
        "wall_time_s": wall,
    }
    out["checks"] = {
        f"J non-increasing (J[k+1] <= J[k] (1 + {REL:g}) + {ABS:g})": rises == 0,
        "J does not reach zero (J_final > 0.1 J_initial)": out["J_final"] > 0.1 * out["J_initial"],
        "no collisions, min_obstacle_distance >= r": bool(
            m["collisions"] == 0 and m["min_obstacle_distance"] >= out["r"]
        ),
    }
    print(f"Fig. 4 ({MAP.name}): effective coverage with {len(sc.obstacles)} obstacles, "
          f"{len(sc.descriptors)} agents, {m['steps']} steps of dt = {sc.simulation.dt:g}")
    width = max(map(len, out))
    for key, value in out.items():
        if key != "checks":
            print(f"  {key.ljust(width)}  {value:.4g}" if isinstance(value, float)
                  else f"  {key.ljust(width)}  {value}")
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
