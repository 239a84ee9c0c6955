"""Fig. 5 of the paper: a symmetric deadlock, detected and reported.

``maps/fig5.yaml``: one agent, a wall and the demand behind it all lie on the
mirror axis y = 5 of the map.  The demand pulls the agent straight at the
wall; inside the influence distance R the obstacle term pushes straight
back.  On the axis the two are exactly opposed (the lateral part of u_task is
zero up to rounding), so the agent stops in front of the wall with the demand
uncovered.  The simulation reports a deadlock: every agent still (below
1e-3 of the largest speed seen) for ``patience`` steps while J stays above
1e-3 of its initial value.

Run ``python examples/fig5_deadlock.py``; :func:`main` prints the table and
returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAP = Path(__file__).resolve().parent.parent / "maps" / "fig5.yaml"


def main(steps=None) -> dict:
    """Run the map; print the table and the checks; return the numbers.

    Parameters
    ----------
    steps : int, optional
        Steps of the run; default the map's ``simulation.steps``.

    Returns
    -------
    dict
        ``deadlock``, ``deadlock_step``, ``J_initial``, ``J_final``,
        ``J_final_over_initial``, ``start``, ``end`` (agent 0's position),
        ``distance_moved``, ``wall_distance_final``, ``R``, ``u_task_final``,
        ``u_obs_final`` (agent 0's position parts, before beta), ``speed_final``,
        ``max_speed``, ``min_obstacle_distance``, ``guard_interventions``,
        ``wall_time_s`` and ``checks``.
    """
    sc = load_map(MAP)
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    start, end = res.p[0, 0, :2], res.p[-1, 0, :2]
    speed = np.linalg.norm(res.u[:, 0, :2], axis=1)
    out = {
        "steps": m["steps"],
        "deadlock": m["deadlock"],
        "deadlock_step": m["deadlock_step"],
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
        "J_final_over_initial": m["J_final"] / m["J_initial"],
        "start": start.tolist(),
        "end": end.tolist(),
        "distance_moved": float(np.linalg.norm(end - start)),
        "wall_distance_final": float(sc.obstacles.signed_distance(end[None])[0]),
        "R": sc.obstacle_term.R,
        "u_task_final": res.u_task[-1, 0, :2].tolist(),
        "u_obs_final": res.u_obs[-1, 0, :2].tolist(),
        "speed_final": float(speed[-1]),
        "max_speed": float(speed.max()),
        "min_obstacle_distance": m["min_obstacle_distance"],
        "guard_interventions": m["guard_interventions"],
        "wall_time_s": wall,
    }
    out["checks"] = {
        "deadlock reported": out["deadlock"] is True,
        "J stays well above 0 (J_final > 0.5 J_initial)": out["J_final"] > 0.5 * out["J_initial"],
        "the agent moved, then stalled in front of the wall within R": bool(
            out["distance_moved"] > 0.5 and 0 < out["wall_distance_final"] < out["R"]
            and out["speed_final"] < 1e-3 * out["max_speed"]
        ),
    }
    print(f"Fig. 5 ({MAP.name}): symmetric deadlock, {m['steps']} steps of "
          f"dt = {sc.simulation.dt:g}")
    width = max(map(len, out))
    for key, value in out.items():
        if key == "checks":
            continue
        if isinstance(value, float):
            text = f"{value:.4g}"
        elif isinstance(value, list):
            text = "(" + ", ".join(f"{v:.4g}" for v in value) + ")"
        else:
            text = str(value)
        print(f"  {key.ljust(width)}  {text}")
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
