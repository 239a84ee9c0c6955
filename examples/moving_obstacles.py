"""Moving obstacles: a cart crossing a room being covered, and detection of obstacles that move.

``maps/corridor_crossing.yaml``: six agents cover a room (static coverage) while a cart crosses
it there and back; ``maps/fig6_moving.yaml``: the field of Fig. 6(b) with two of its obstacles
moving, unknown at the start.  In both the obstacles are slower than the agents, so every
contact is avoidable, and the checks are: no recorded state inside an obstacle or within the
obstacle term's r of it *at that time* (measured at the recorded ``obstacle_pose``), no
unavoidable contact; for the detection mission, when each obstacle was first seen.  With
``split=True`` the corridor run's J is split per step into the part the obstacles' motion makes
and the part the agents' motion makes (``docs/theory.md``, "Moving obstacles"): the first makes
J rise, the second never does.

Run ``python examples/moving_obstacles.py``; :func:`main` prints the tables and returns the
numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation
from descswarm_geo.task_target import TaskTarget

MAPS = Path(__file__).resolve().parent.parent / "maps"
NAMES = ("corridor_crossing", "fig6_moving")


def _clearance(sc, res):
    """Least signed distance of each recorded state to the true obstacles at its time."""
    moved = sc.obstacles_at(0.0)
    m = sc.grid.dim
    out = np.empty(res.p.shape[0])
    for k in range(res.p.shape[0]):
        moved.set_poses(res.obstacle_pose[k])
        out[k] = moved.signed_distance(res.p[k, :, :m]).min()
    return out


def _split(sc, res):
    """Per step ``(obstacle part, agent part)`` of ``J[k+1] - J[k]`` (static tasks only)."""
    dstar = TaskTarget(sc.task, sc.grid).dstar
    moved = sc.obstacles_at(0.0)
    ctl = sc.controller(moved)

    def J(pose_k, state_k):
        moved.set_poses(res.obstacle_pose[pose_k])
        ctl.set_obstacles(moved)
        return ctl.evaluate(res.p[state_k], dstar).J

    T = res.p.shape[0]
    obstacle = np.array([J(k + 1, k) - J(k, k) for k in range(T - 1)])
    agents = np.diff(res.J) - obstacle
    return obstacle, agents


def main(maps=NAMES, steps=None, split=False) -> dict:
    """Run the maps; print the checks; return the numbers per map.

    Parameters
    ----------
    maps : sequence of str
        Map names under ``maps/`` (default both).
    steps : int or dict, optional
        Steps of each run (a dict: per map); default the map's ``simulation.steps``.
    split : bool
        Also split the corridor run's J (two exact evaluations per step).

    Returns
    -------
    dict
        Per map: ``steps``, ``collisions``, ``min_clearance`` (least signed distance of a
        recorded state to an obstacle at that time), ``r``, ``unavoidable_contacts``,
        ``guard_interventions``, ``J_initial``, ``J_final``, ``J_rises`` (steps where J rose),
        ``J_max_rise``, ``J_sum_of_rises``, ``wall_time_s``; with detection
        ``first_seen_s`` (per obstacle, None if never) and ``detected_fraction``; with
        ``split`` ``obstacle_part`` and ``agent_part`` (sums, largest steps); and
        ``checks``: name -> bool.
    """
    out = {}
    for name in maps:
        sc = load_map(MAPS / f"{name}.yaml")
        n = steps.get(name) if isinstance(steps, dict) else steps
        t0 = time.perf_counter()
        res = Simulation(sc).run(steps=n, progress=False)
        wall = time.perf_counter() - t0
        m = res.metrics
        r = sc.obstacle_term.r
        clear = _clearance(sc, res)
        dJ = np.diff(res.J)
        row = {
            "steps": res.steps,
            "collisions": m["collisions"],
            "min_clearance": float(clear.min()),
            "r": r,
            "unavoidable_contacts": m["unavoidable_contacts"],
            "guard_interventions": m["guard_interventions"],
            "J_initial": float(res.J[0]),
            "J_final": float(res.J[-1]),
            "J_rises": int(np.count_nonzero(dJ > 0)),
            "J_max_rise": float(dJ.max(initial=0.0)),
            "J_sum_of_rises": float(dJ[dJ > 0].sum()),
            "wall_time_s": wall,
        }
        checks = {
            "no state inside an obstacle": m["collisions"] == 0,
            "every state >= r from the obstacles at its time": bool(clear.min() >= r - 1e-9),
            "no unavoidable contact": m["unavoidable_contacts"] == 0,
        }
        if sc.sensing.detection:
            dt = sc.simulation.dt
            row["first_seen_s"] = [None if s is None else s * dt for s in m["first_seen_step"]]
            row["detected_fraction"] = m["detected_fraction"]
            moving = [k for k, law in enumerate(sc.motion) if law is not None]
            checks["every moving obstacle detected"] = all(
                m["first_seen_step"][k] is not None for k in moving)
        if split and not sc.task.stateful:
            ob, ag = _split(sc, res)
            row["obstacle_part"] = {"sum": float(ob.sum()), "max": float(ob.max()),
                                    "rises": int(np.count_nonzero(ob > 0))}
            row["agent_part"] = {"sum": float(ag.sum()), "max": float(ag.max())}
            checks["the agents' part never raises J"] = bool(ag.max() <= 1e-9 * abs(res.J[0]))
        row["checks"] = checks
        out[name] = row
        print(f"{name}: {row['steps']} steps in {wall:.1f} s; collisions {row['collisions']}, "
              f"least clearance {row['min_clearance']:.3f} m (r = {r:g}), unavoidable contacts "
              f"{row['unavoidable_contacts']}, guard interventions {row['guard_interventions']}")
        print(f"  J {row['J_initial']:.4g} -> {row['J_final']:.4g}; J rose in {row['J_rises']} "
              f"steps (largest {row['J_max_rise']:.3g}, total {row['J_sum_of_rises']:.3g})")
        if "first_seen_s" in row:
            names = sc.obstacles.names
            seen = ", ".join(f"{nm} {'never' if s is None else f'{s:.2f} s'}"
                             for nm, s in zip(names, row["first_seen_s"]))
            print(f"  first seen: {seen}; detected fraction {row['detected_fraction']:.3f}")
        if "obstacle_part" in row:
            print(f"  per step, obstacle part: sum {row['obstacle_part']['sum']:.4g}, rose in "
                  f"{row['obstacle_part']['rises']} steps; agent part: sum "
                  f"{row['agent_part']['sum']:.4g}, largest {row['agent_part']['max']:.3g}")
        for what, ok in checks.items():
            print(f"  [{'ok' if ok else 'FAIL'}] {what}")
    return out


if __name__ == "__main__":
    main(split=True)
