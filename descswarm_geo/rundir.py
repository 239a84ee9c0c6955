"""A run directory: the one place that writes, reads and redraws a run.

:func:`run_mission` loads a map and runs it; :func:`save_run` writes the
:class:`~descswarm_geo.simulation.Result` into a directory; :func:`load_run`
reads it back as a :class:`Run`; :func:`replot` redraws its figures from the
saved files without re-running the simulation (``descswarm plot RUN_DIR``).

Files (``docs/outputs.md`` documents each array and metric):

* ``trajectory.npz`` -- the arrays of the run (:data:`TRAJECTORY_KEYS` and,
  when recorded, ``detected``, ``task_state``, ``final_dstar``,
  ``final_coverage``);
* ``metrics.json`` -- the metrics;
* ``resolved.yaml`` -- the map with every default filled in;
* ``known.json`` -- what the sensor knew at the end (detection on);
* ``mission.png``, ``cost.png`` and, on request, ``mission.gif``.

Every file is written atomically through :mod:`descswarm_geo.fileio`: an
interrupted run never leaves a truncated file and an older complete file is
never lost.

From Python::

    import descswarm_geo as ds

    result = ds.run_mission("maps/fig3.yaml", steps=200)
    ds.save_run(result, "runs/fig3")
    run = ds.load_run("runs/fig3")
    run.arrays["p"].shape, run.metrics["J_final"]
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MapError
from .fileio import atomic_write, write_json, write_npz, write_yaml
from .plotting import MissionView, animate_mission, frame_steps, plot_cost, plot_mission

__all__ = [
    "TRAJECTORY_KEYS",
    "Run",
    "load_run",
    "mission_view",
    "replot",
    "run_mission",
    "save_run",
    "trajectory_arrays",
]

#: arrays every run records, in ``trajectory.npz`` order
TRAJECTORY_KEYS = ("t", "p", "u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J")
#: arrays a run records only in some missions (detection on, effective tasks, ...)
_OPTIONAL_KEYS = ("detected", "task_state", "final_dstar", "final_coverage")


# ------------------------------------------------------------------ running
def run_mission(path, *, steps=None, progress=False, seed=None, **overrides):
    """Load a map, apply ``overrides`` and run it.

    Parameters
    ----------
    path : str or os.PathLike
        Map file (YAML).
    steps : int, optional
        Number of steps (default ``simulation.steps`` of the map).
    progress : bool, optional
        Show a progress bar.
    seed : int, optional
        Re-draw random agent placements with this seed.
    **overrides
        Map keys to override; ``__`` separates the parts of a key path, so
        ``controller__beta=2`` sets ``controller.beta``.

    Returns
    -------
    Result
        The recorded mission; :func:`save_run` writes it to a directory.
    """
    from .mapfile import load_map
    from .simulation import Simulation

    ov = {k.replace("__", "."): v for k, v in overrides.items()}
    sc = load_map(path, ov, seed=seed)
    return Simulation(sc).run(steps=steps, progress=progress)


# ------------------------------------------------------------------ writing
def trajectory_arrays(result) -> dict:
    """The arrays of ``result`` as written to ``trajectory.npz``: ``{name: ndarray}``.

    The :data:`TRAJECTORY_KEYS` always; ``detected``, ``task_state``,
    ``final_dstar`` and ``final_coverage`` when the run recorded them.
    """
    arrays = {key: getattr(result, key) for key in TRAJECTORY_KEYS}
    for key in _OPTIONAL_KEYS:
        if getattr(result, key) is not None:
            arrays[key] = getattr(result, key)
    return arrays


def save_run(result, out_dir, *, plots=True, animate=False) -> list:
    """Write a run directory from a finished mission.

    Parameters
    ----------
    result : Result
        What :meth:`Simulation.run <descswarm_geo.simulation.Simulation.run>`
        returned.
    out_dir : str or os.PathLike
        The run directory; created if missing, files in it are replaced.
    plots : bool, optional
        Draw ``mission.png`` and ``cost.png`` (default True).
    animate : bool, optional
        Draw ``mission.gif`` (default False); with detection on in 2-D its
        frames show what was known at each time.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of the module docstring.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "trajectory.npz", out / "metrics.json"]
    write_npz(written[0], trajectory_arrays(result))
    write_json(written[1], result.metrics)
    if result.scenario.resolved:
        write_yaml(out / "resolved.yaml", result.scenario.resolved)
        written.append(out / "resolved.yaml")
    if result.known_geometry is not None:
        write_json(out / "known.json", result.known_geometry)
        written.append(out / "known.json")
    if plots or animate:
        view = mission_view(result.scenario, trajectory_arrays(result), known=result.known_geometry)
        history = None
        sensor = result.sensor
        if (
            animate
            and sensor is not None
            and view.dim == 2
            and getattr(sensor, "history", None) is not None
        ):
            steps = frame_steps(view.t.shape[0], 60)
            history = ([sensor.known_at(int(k)) for k in steps], steps)
        written += _figures(view, out, plots=plots, animate=animate, history=history)
    return written


def _figures(view, out, *, plots, animate, history=None):
    """Draw the figures of ``view`` into ``out``; returns the files written."""
    jobs = []
    if plots:
        jobs += [(plot_mission, "mission.png"), (plot_cost, "cost.png")]
    if animate:

        def gif(v, path):
            if history is None:
                return animate_mission(v, path)
            return animate_mission(v, path, known_history=history[0], known_steps=history[1])

        jobs.append((gif, "mission.gif"))
    written = []
    for fn, name in jobs:
        target = out / name
        # draw to a temporary name, then rename: never a half-written figure
        tmp = out / f".{target.stem}.partial{target.suffix}"
        fn(view, tmp)
        with atomic_write(target, "wb") as fh:
            fh.write(tmp.read_bytes())
        tmp.unlink()
        written.append(target)
    return written


# ------------------------------------------------------------------ reading
@dataclass(frozen=True, eq=False)
class Run:
    """A run directory read back by :func:`load_run`.

    Attributes
    ----------
    dir : pathlib.Path
        The run directory.
    arrays : dict of str to ndarray
        The contents of ``trajectory.npz`` (see :func:`trajectory_arrays`).
    metrics : dict
        ``metrics.json``; empty when the file is missing.
    resolved : dict or None
        ``resolved.yaml``, the map with every default filled in.
    known : dict or None
        ``known.json``, what the sensor knew at the end (detection on).
    """

    dir: Path
    arrays: dict
    metrics: dict
    resolved: dict | None = None
    known: dict | None = None

    def scenario(self):
        """The :class:`~descswarm_geo.scenario.Scenario` rebuilt from ``resolved.yaml``.

        Raises
        ------
        MapError
            The run has no ``resolved.yaml``, or it is not a valid map.
        """
        from .mapfile import load_map

        path = self.dir / "resolved.yaml"
        if not path.exists():
            raise MapError(f"{self.dir}: no resolved.yaml to rebuild the map from")
        return load_map(path, check_memory=False)


def load_run(run_dir) -> Run:
    """Read a run directory back: arrays, metrics, the resolved map and the known geometry.

    Raises
    ------
    MapError
        ``run_dir`` has no ``trajectory.npz``.
    """
    import yaml

    run = Path(run_dir)
    if not (run / "trajectory.npz").exists():
        raise MapError(f"{run}: not a run directory (no trajectory.npz)")
    with np.load(run / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    metrics = _read(run / "metrics.json", json.loads) or {}
    return Run(
        dir=run,
        arrays=arrays,
        metrics=metrics,
        resolved=_read(run / "resolved.yaml", yaml.safe_load),
        known=_read(run / "known.json", json.loads),
    )


def _read(path, parse):
    return parse(path.read_text()) if path.exists() else None


# ------------------------------------------------------------------ redrawing
def _known_from_json(known, dim):
    """Per-obstacle known parts (2-D shapely geometries) from ``known.json`` content."""
    if known is None or dim != 2:
        return None
    import shapely.geometry

    parts = known.get("parts") if isinstance(known, dict) else known
    if parts is None:
        return None
    return [None if g is None else shapely.geometry.shape(g) for g in parts]


def mission_view(scenario, arrays, *, known=None) -> MissionView:
    """The :class:`~descswarm_geo.plotting.MissionView` of a run.

    Parameters
    ----------
    scenario : Scenario
        The mission that was run (grid, obstacles, descriptors, sensing).
    arrays : dict of str to ndarray
        Its arrays, as :func:`trajectory_arrays` gives them or :func:`load_run` reads them.
    known : dict, optional
        ``known.json`` content (detection on).
    """
    sc = scenario
    return MissionView(
        grid=sc.grid,
        obstacles=sc.obstacles,
        t=arrays["t"],
        p=arrays["p"],
        J_df=arrays.get("J_df"),
        J_ca=arrays.get("J_ca"),
        J=arrays.get("J"),
        omega=sc.collision_term.omega if sc.collision_term is not None else 1.0,
        descriptors=tuple(sc.descriptors),
        threshold=sc.sensing.threshold if sc.sensing.detection else None,
        known=_known_from_json(known, sc.grid.dim),
        dstar_final=arrays.get("final_dstar"),
        coverage_final=arrays.get("final_coverage"),
        name=sc.name,
        detected=arrays.get("detected"),
    )


def replot(run_dir, *, animate=False) -> list:
    """Redraw ``mission.png`` and ``cost.png`` (and ``mission.gif``) of a run from its saved files.

    This is ``descswarm plot RUN_DIR``.  The map is rebuilt from
    ``resolved.yaml``; the simulation is not run again.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    run = load_run(run_dir)
    view = mission_view(run.scenario(), run.arrays, known=run.known)
    return _figures(view, run.dir, plots=True, animate=animate)
