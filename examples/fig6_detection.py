"""Fig. 6 of the paper: obstacle detection, effective vs dynamic coverage.

``maps/fig6a.yaml`` and ``maps/fig6b.yaml`` put the same six agents in the
bottom-left corner of the same obstacle field, every obstacle unknown at the
start.  An agent senses the super-level set ``{d_i >= tau}`` of its
descriptor (Section II-E); what of an obstacle falls inside becomes known,
and only known geometry acts on the controller.

* **Effective coverage** (fig6a, eq. 7): d* only falls, the agents stall once
  no uncovered demand is within reach, and detection stops growing.
* **Dynamic coverage** (fig6b, decay 0.2 /s): covered ground regains demand,
  the agents keep moving and keep passing new stretches of the obstacles,
  so more gets detected.

The checks: dynamic coverage detects more (overall, area-weighted); the
effective swarm detects nothing new over the second half of the run (it has
stalled at the obstacles) while the dynamic one still does;
neither run comes within r of any obstacle, known or not (the sensing disk
is wider than r plus the longest guard-capped step); and a detected
obstacle never acts on an agent farther than the influence distance R from
it: the recorded u_obs is exactly zero at every (state, agent) farther than
R from every obstacle, and for each detected obstacle a fresh controller
that knows only its final known part gives u_obs = 0 at the recorded states
where every agent is farther than R from it (the final known part contains
every earlier one, so it is the nearest the obstacle ever was to acting).

Run ``python examples/fig6_detection.py``; :func:`main` prints the table and
returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from descswarm_geo.controller import Controller
from descswarm_geo.geometry.planar import PolygonObstacles
from descswarm_geo.mapfile import load_map
from descswarm_geo.sensing import known_parts
from descswarm_geo.simulation import Simulation

ROOT = Path(__file__).resolve().parent.parent
MAPS = {"effective": ROOT / "maps" / "fig6a.yaml", "dynamic": ROOT / "maps" / "fig6b.yaml"}

#: states per obstacle checked by a fresh controller evaluation
FAR_STATES = 4


def _far_checks(sc, res):
    """u_obs of detected obstacles at states where they lie beyond R of every agent."""
    R = sc.obstacle_term.R
    T, N = res.p.shape[:2]
    pos = res.p[:, :, :2]
    true = sc.obstacles
    dist = np.stack(
        [
            true.subset([k]).signed_distance(pos.reshape(-1, 2)).reshape(T, N)
            for k in range(len(true))
        ],
        axis=-1,
    )  # (T, N, K) true distances
    # recorded terms: an agent beyond R of every obstacle gets no u_obs at all
    alone = np.all(dist >= R, axis=2)
    recorded_zero = bool(np.all(res.u_obs[alone] == 0.0))
    parts = known_parts(res.known_geometry)
    ctrl_zero, evaluated, never_within_R = True, 0, []
    dstar = np.ones(sc.grid.size)
    for k, part in enumerate(parts):
        if part is None:
            continue
        if dist[:, :, k].min() >= R:
            never_within_R.append(true.names[k])
        far = np.flatnonzero(np.all(dist[:, :, k] >= R, axis=1))
        if far.size == 0:
            continue
        # the far states where the swarm came closest to obstacle k
        pick = far[np.argsort(dist[far, :, k].min(axis=1))[:FAR_STATES]]
        c = Controller(
            sc.grid,
            sc.descriptors,
            beta=sc.beta,
            weight=sc.weight,
            obstacle=sc.obstacle_term,
            obstacles=PolygonObstacles([part], [true.names[k]]),
        )
        for s in pick:
            terms = c.evaluate(res.p[s], dstar)
            ctrl_zero &= bool(np.all(terms.u_obs == 0.0)) and len(terms.pairs) == 0
            evaluated += 1
    return {
        "agent_states_beyond_R": int(alone.sum()),
        "recorded_u_obs_zero_beyond_R": recorded_zero,
        "fresh_evaluations": evaluated,
        "fresh_u_obs_zero_beyond_R": ctrl_zero,
        "detected_never_within_R": never_within_R,
    }


def _run(kind, steps):
    sc = load_map(MAPS[kind])
    t0 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    wall = time.perf_counter() - t0
    m = res.metrics
    speed = np.linalg.norm(res.u[:, :, :2], axis=2).mean(axis=1)
    q = max(1, (len(speed) - 1) * 3 // 4)
    out = {
        "steps": m["steps"],
        "detected_fraction": m["detected_fraction"],
        "detected_fraction_per_obstacle": dict(
            zip(sc.obstacles.names, m["detected_fraction_per_obstacle"])
        ),
        "first_seen_step": dict(zip(sc.obstacles.names, m["first_seen_step"])),
        "detected_at_half": float(
            np.sum(res.detected[len(res.t) // 2] * sc.obstacles.measures())
            / np.sum(sc.obstacles.measures())
        ),
        "last_quarter_mean_speed": float(speed[q:].mean()),
        "coverage_fraction": m["coverage_fraction"],
        "min_obstacle_distance": m["min_obstacle_distance"],
        "collisions": m["collisions"],
        "guard_interventions": m["guard_interventions"],
        "sensing_time_s": m["sensing_time_s"],
        "wall_time_s": wall,
    }
    out.update(_far_checks(sc, res))
    return sc, out


def main(steps=None) -> dict:
    """Run both maps; print the table and the checks; return the numbers.

    Parameters
    ----------
    steps : int, optional
        Steps of each run; default the maps' ``simulation.steps``.

    Returns
    -------
    dict
        ``effective`` and ``dynamic``: per run ``detected_fraction``
        (overall, area-weighted), ``detected_fraction_per_obstacle``,
        ``first_seen_step``, ``detected_at_half`` (overall fraction at half
        the run), ``last_quarter_mean_speed`` (mean agent speed over the
        last quarter), ``coverage_fraction``, ``min_obstacle_distance``,
        ``collisions``, ``guard_interventions``, ``sensing_time_s``,
        ``wall_time_s`` and the far-obstacle figures; plus ``r``, ``R`` and
        ``checks``.
    """
    sc, eff = _run("effective", steps)
    _, dyn = _run("dynamic", steps)
    r, R = sc.obstacle_term.r, sc.obstacle_term.R
    out = {"effective": eff, "dynamic": dyn, "r": r, "R": R}
    out["checks"] = {
        "dynamic coverage detects more than effective coverage": dyn["detected_fraction"]
        > eff["detected_fraction"],
        "effective coverage detects nothing new in the second half, dynamic coverage does": eff[
            "detected_fraction"
        ]
        - eff["detected_at_half"]
        < 1e-3
        < dyn["detected_fraction"] - dyn["detected_at_half"],
        "no collisions, min_obstacle_distance >= r in both runs": all(
            x["collisions"] == 0 and x["min_obstacle_distance"] >= r for x in (eff, dyn)
        ),
        "recorded u_obs = 0 for agents beyond R of every obstacle": all(
            x["recorded_u_obs_zero_beyond_R"] for x in (eff, dyn)
        ),
        "a detected obstacle beyond R of every agent gives u_obs = 0 (fresh evaluation)": all(
            x["fresh_u_obs_zero_beyond_R"] and x["fresh_evaluations"] > 0 for x in (eff, dyn)
        ),
    }
    print(
        f"Fig. 6 ({MAPS['effective'].name}, {MAPS['dynamic'].name}): "
        "detection from the bottom-left corner, "
        f"{len(sc.obstacles)} obstacles, {len(sc.descriptors)} agents, "
        f"tau = {sc.sensing.threshold:g}"
    )
    print(
        f"  detected fraction: effective {eff['detected_fraction']:.3f}, "
        f"dynamic {dyn['detected_fraction']:.3f}"
    )
    keys = [k for k in eff if not isinstance(eff[k], (dict, list))]
    width = max(map(len, keys))
    print(f"  {''.ljust(width)}  {'effective':>10}  {'dynamic':>10}")
    for key in keys:
        a, b = eff[key], dyn[key]
        fmt = (lambda v: f"{v:10.4g}") if isinstance(a, float) else (lambda v: f"{v!s:>10}")
        print(f"  {key.ljust(width)}  {fmt(a)}  {fmt(b)}")
    for name in sc.obstacles.names:
        print(
            f"  {name:>12}: detected {eff['detected_fraction_per_obstacle'][name]:.3f} / "
            f"{dyn['detected_fraction_per_obstacle'][name]:.3f}, first seen at step "
            f"{eff['first_seen_step'][name]} / {dyn['first_seen_step'][name]}"
        )
    for name, ok in out["checks"].items():
        print(f"check: {name}: {'holds' if ok else 'FAILS'}")
    return out


if __name__ == "__main__":
    main()
