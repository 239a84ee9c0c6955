"""Missions on maps in the formats robotics users already have.

One shipped map per format, each built on an unmodified public file under
``maps/data/`` (provenance and licences in ``maps/data/SOURCES.md``):

=================  ==============  =============================================
map                format          file
=================  ==============  =============================================
ros_house          ROS map_server  AWS RoboMaker small house (PGM + YAML)
movingai_room      MovingAI .map   room-64-64-8 (MAPF benchmark)
geojson_floor      GeoJSON         WRLD Westport House, floor 1 (lon/lat)
mesh_room          trimesh meshes  torus.STL and box.obj from trimesh's models
=================  ==============  =============================================

Each map is loaded (which converts the format into obstacles) and run; the
table shows what the loader built and how the mission went.  The checks are
the safety and progress properties every mission should have: no recorded
state inside an obstacle, none within the obstacle term's r of one or
within the collision term's r of another agent, and a lower J at the end.
The safety guard enforces the distance bounds when the barrier alone does
not (finite dt); ``guard_interventions`` says how often it had to.

Run ``python examples/real_maps.py``; :func:`main` prints the table and
returns the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path

from descswarm_geo.mapfile import load_map
from descswarm_geo.simulation import Simulation

MAPS_DIR = Path(__file__).resolve().parent.parent / "maps"
MAPS = ("ros_house", "movingai_room", "geojson_floor", "mesh_room")


def run_map(name, steps=None) -> dict:
    """Load and run ``maps/<name>.yaml``; the numbers of the run.

    Parameters
    ----------
    name : str
        One of :data:`MAPS`.
    steps : int, optional
        Steps of the run; default the map's ``simulation.steps``.

    Returns
    -------
    dict
        Grid and scene sizes, the run's metrics that the checks use, the
        load and run times, and ``checks``.
    """
    path = MAPS_DIR / f"{name}.yaml"
    t0 = time.perf_counter()
    sc = load_map(path)
    t1 = time.perf_counter()
    res = Simulation(sc).run(steps=steps, progress=False)
    t2 = time.perf_counter()
    m = res.metrics
    r_obs = sc.obstacle_term.r if sc.obstacle_term is not None else 0.0
    r_ca = sc.collision_term.r if sc.collision_term is not None else 0.0
    out = {
        "dim": sc.grid.dim,
        "grid_cells": int(sc.grid.size),
        "obstacles": len(sc.obstacles),
        "agents": len(sc.descriptors),
        "steps": m["steps"],
        "J_initial": m["J_initial"],
        "J_final": m["J_final"],
        "coverage_fraction": m["coverage_fraction"],
        "min_obstacle_distance": m["min_obstacle_distance"],
        "obstacle_r": r_obs,
        "collisions": m["collisions"],
        "min_pair_distance": m["min_pair_distance"],
        "collision_r": r_ca,
        "guard_interventions": m["guard_interventions"],
        "load_time_s": t1 - t0,
        "run_time_s": t2 - t1,
    }
    out["checks"] = {
        "no collisions": m["collisions"] == 0,
        "min_obstacle_distance >= obstacle r": m["min_obstacle_distance"] >= r_obs,
        "min_pair_distance >= collision r": m["min_pair_distance"] >= r_ca,
        "J_final < J_initial": m["J_final"] < m["J_initial"],
    }
    return out


def _fmt(v):
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def main(steps=None, *, maps=MAPS) -> dict:
    """Run the maps; print the table and the checks; return the numbers per map.

    Parameters
    ----------
    steps : int, optional
        Steps per run; default each map's ``simulation.steps``.
    maps : sequence of str
        Which maps to run (default all of :data:`MAPS`).

    Returns
    -------
    dict
        ``{map name: run_map(name, steps)}``.
    """
    out = {name: run_map(name, steps) for name in maps}
    quantities = [q for q in next(iter(out.values())) if q != "checks"] if out else []
    rows = [["quantity"] + list(out)]
    rows += [[q] + [_fmt(run[q]) for run in out.values()] for q in quantities]
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    print("Missions on real map formats (maps/data/SOURCES.md)")
    for r in rows:
        cells = [c.ljust(w) if j == 0 else c.rjust(w) for j, (c, w) in enumerate(zip(r, widths))]
        print("  ".join(cells))
    if out:
        print("checks: " + "; ".join(next(iter(out.values()))["checks"]))
    for name, run in out.items():
        failed = [c for c, ok in run["checks"].items() if not ok]
        print(f"  {name}: " + ("all hold" if not failed else "FAILS: " + "; ".join(failed)))
    return out


if __name__ == "__main__":
    main()
