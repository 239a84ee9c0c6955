"""How often does a symmetric start deadlock, and does a small heading perturbation help?

The geometry is the paper's deadlock figure (Fig. 5, ``maps/fig5.yaml``): one
agent in front of a wall with the demand behind it, all symmetric about the
line y = 5.  The task term pulls the agent straight at the wall and the
barrier of eq. 9 pushes it straight back; on the axis the two cancel and the
agent stops with the demand uncovered.  For the study the fixed start of the
map becomes a ``random`` placement in a small box around it (re-drawn by each
seed), and the isotropic descriptor becomes its field-of-view version with
the same range, so that the heading matters; the perturbed case points the
agent a few degrees off the axis.

The study is a sweep over ``agents[0].heading_deg`` (0 and the perturbation)
and the seeds, run on Dask; a run counts as a deadlock when the simulation's
``deadlock`` metric is set: the agent stays still for ``patience`` steps while
J stays above the threshold.

``geometry="wall"`` studies a second, built-in map instead (:data:`WALL_MAP`:
a short thin wall close to the agent, an effective-coverage task), where the
balance on the axis is fragile; it is also used when ``maps/fig5.yaml`` is not
found.

Run it with ``python examples/deadlock_study.py [--geometry wall]`` (a local
cluster of one worker process per core) or pass ``--scheduler
tcp://host:8786``.  Measured on a 2-core machine, 800 steps:

* fig5, 5 starts per heading: the agent deadlocks in 5 of 5 at 0 degrees and
  in 5 of 5 at 3 degrees (the perturbation only delays the stop, from about
  step 140 to about step 560; even 15 and 45 degrees deadlock).  The
  equilibrium of Fig. 5 is a stable local minimum, not a knife edge.
* wall, 20 starts per heading (40 runs, about 1.5 minutes): 5 of 20 deadlock
  at 0 degrees (the starts closest to the axis), none at 3 degrees::

                               runs  ok  deadlocks  deadlock_rate  J_final  steps
        agents[0].heading_deg
        0                        20  20          5           0.25     4.84    617
        3                        20  20          0              0    0.955    564
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

FIG5 = Path(__file__).resolve().parents[1] / "maps" / "fig5.yaml"

#: a fragile symmetric deadlock: a 0.4 m x 3 m wall, demand right behind it,
#: the agent 0.7-1.1 m in front of it within +-0.1 m of the axis y = 5
WALL_MAP = """\
version: 1
name: symmetric_wall_deadlock
domain:
  bounds: [[0, 0], [12, 10]]
  resolution: 0.2
obstacles:
  - name: wall
    box: {min: [5.0, 3.5], max: [5.4, 6.5]}
task:
  type: effective
  demand:
    - box: {min: [5.6, 3.0], max: [9.0, 7.0]}
      value: 1.0
agents:
  - random:
      count: 1
      region: {box: {min: [3.9, 4.9], max: [4.3, 5.1]}}
    heading_deg: 0
    descriptor: {type: sigmoid_fov, range: 1.5, steepness: 4.0, fov_deg: 90,
                 angular_steepness: 8.0}
controller:
  beta: 5.0
  obstacle: {r: 0.2, R: 1.0}
simulation:
  dt: 0.05
  steps: 800
  stop_when: {speed_below: 0.01, patience: 30, cost_below: 1.0}
"""


def fig5_study_map(fig5=FIG5, *, spread=(0.2, 0.1), fov_deg=90.0, angular_steepness=8.0):
    """The Fig. 5 map with a random start around its agent and a field-of-view descriptor.

    Parameters
    ----------
    fig5 : str or Path
        The map (its ``agents[0]`` has a ``position`` and a ``sigmoid`` or
        ``gaussian`` descriptor).
    spread : (float, float)
        Half-widths in x and y of the box of random starts around the position.
    fov_deg, angular_steepness : float
        Field of view of the descriptor that replaces the isotropic one.

    Returns
    -------
    dict
        The map, ready for :func:`yaml.safe_dump`.
    """
    import yaml

    raw = yaml.safe_load(Path(fig5).read_text())
    agent = raw["agents"][0]
    x, y = agent["position"][:2]
    d = agent["descriptor"]
    if d["type"] == "gaussian":  # a sigmoid of about the same reach
        d = {"type": "sigmoid", "peak": d.get("peak", 1.0), "range": 2.0 * d["sigma"],
             "steepness": 2.0}
    fov = {"type": "sigmoid_fov", "peak": d.get("peak", 1.0), "range": d["range"],
           "steepness": d["steepness"], "fov_deg": fov_deg, "angular_steepness": angular_steepness}
    raw["agents"][0] = {
        "random": {"count": 1, "region": {"box": {"min": [x - spread[0], y - spread[1]],
                                                  "max": [x + spread[0], y + spread[1]]}}},
        "heading_deg": 0.0,
        "descriptor": fov,
    }
    raw["name"] = f"{raw.get('name', 'fig5')}-random-starts"
    return raw


def study_table(df, parameter="agents[0].heading_deg"):
    """Deadlock counts per value of ``parameter`` from a sweep's rows.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of :func:`descswarm_geo.sweep.sweep`.
    parameter : str
        The swept column to group by.

    Returns
    -------
    pandas.DataFrame
        Indexed by the parameter; columns ``runs``, ``ok``, ``deadlocks``,
        ``deadlock_rate`` (of the successful runs), ``J_final`` (mean) and
        ``steps`` (mean).
    """
    import pandas as pd

    ok = df["status"] == "ok"
    dead = df["deadlock"].eq(True) & ok
    g = df.assign(_ok=ok, _dead=dead).groupby(parameter, sort=True)
    table = pd.DataFrame({
        "runs": g.size(),
        "ok": g["_ok"].sum(),
        "deadlocks": g["_dead"].sum(),
        "J_final": g["J_final"].mean(),
        "steps": g["steps"].mean(),
    })
    table.insert(3, "deadlock_rate", table["deadlocks"] / table["ok"].where(table["ok"] > 0))
    return table


def main(n_seeds=20, steps=800, *, perturbation_deg=3.0, geometry="fig5", map_path=None,
         client=None, workers=None, out=None, quiet=False):
    """Run the study and print its table.

    Parameters
    ----------
    n_seeds : int
        Random starts per heading (seeds 0 .. n_seeds - 1).
    steps : int
        Steps per run (runs also stop early when J < 1 or the agent stalls).
    perturbation_deg : float
        The heading offset of the perturbed case, degrees.
    geometry : {"fig5", "wall"}
        ``fig5``: :func:`fig5_study_map` (``wall`` when ``maps/fig5.yaml`` is
        missing); ``wall``: :data:`WALL_MAP`.  Written to a temporary
        directory.
    map_path : str or Path, optional
        Another map to study instead (its ``agents[0]`` gets the heading).
    client : distributed.Client or str, optional
        Passed to :func:`~descswarm_geo.sweep.sweep` (None: a local cluster).
    workers : int, optional
        Size of the local cluster.
    out : str or Path, optional
        Sweep directory (resumable); default: a temporary one.
    quiet : bool
        No progress bar and no table printed.

    Returns
    -------
    pandas.DataFrame
        See :func:`study_table`.
    """
    import yaml

    from descswarm_geo.sweep import sweep

    if geometry not in ("fig5", "wall"):
        raise ValueError(f"geometry: expected 'fig5' or 'wall', got {geometry!r}")
    if geometry == "fig5" and map_path is None and not FIG5.exists():
        geometry = "wall"
    with tempfile.TemporaryDirectory(prefix="deadlock_study_") as tmp:
        if map_path is None:
            map_path = Path(tmp) / f"{geometry}_study.yaml"
            text = WALL_MAP if geometry == "wall" else yaml.safe_dump(fig5_study_map(),
                                                                      sort_keys=False)
            map_path.write_text(text)
        else:
            geometry = Path(map_path).stem
        df = sweep(map_path, {"agents[0].heading_deg": [0.0, float(perturbation_deg)]},
                   seeds=range(int(n_seeds)), client=client, workers=workers,
                   out=out if out is not None else Path(tmp) / "sweep", steps=steps,
                   progress=not quiet)
    table = study_table(df)
    if not quiet:
        import pandas as pd

        with pd.option_context("display.float_format", "{:.3g}".format):
            print(f"{geometry}: deadlocks over {n_seeds} random starts, {steps} steps "
                  f"(heading 0 = along the axis of symmetry)")
            print(table.to_string())
    return table


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="random starts per heading")
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--perturbation", type=float, default=3.0, help="heading offset, degrees")
    ap.add_argument("--geometry", choices=("fig5", "wall"), default="fig5")
    ap.add_argument("--map", default=None, help="another map to study")
    ap.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default=None, help="sweep directory (default: temporary)")
    a = ap.parse_args()
    main(a.seeds, a.steps, perturbation_deg=a.perturbation, geometry=a.geometry, map_path=a.map,
         client=a.scheduler, workers=a.workers, out=a.out)
