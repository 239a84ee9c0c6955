"""Writing and reading a run directory.

Every file is written atomically: to a temporary file in the same directory,
then renamed over the target (:func:`os.replace`), so an interrupted run never
leaves a truncated file and an older complete file is never lost.

Files: ``trajectory.npz`` (arrays of :class:`~descswarm_geo.simulation.Result`),
``metrics.json``, ``resolved.yaml`` (the map with every default filled in),
``mission.png``, ``cost.png`` and, on request, ``mission.gif``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .fileio import write_json, write_npz, write_yaml

__all__ = ["TRAJECTORY_KEYS", "load_run", "save_result"]

TRAJECTORY_KEYS = ("t", "p", "u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J")


def trajectory_arrays(result) -> dict:
    arrays = {key: getattr(result, key) for key in TRAJECTORY_KEYS}
    if result.detected is not None:
        arrays["detected"] = result.detected
    if result.task_state is not None:
        arrays["task_state"] = result.task_state
    if result.final_dstar is not None:
        arrays["final_dstar"] = result.final_dstar
    if result.final_coverage is not None:
        arrays["final_coverage"] = result.final_coverage
    return arrays


def save_result(result, out_dir, *, plots=True, animate=False, quiet=True):
    """Write a run directory; returns the list of files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    write_npz(out / "trajectory.npz", trajectory_arrays(result))
    written.append(out / "trajectory.npz")
    write_json(out / "metrics.json", result.metrics)
    written.append(out / "metrics.json")
    if result.scenario.resolved:
        write_yaml(out / "resolved.yaml", result.scenario.resolved)
        written.append(out / "resolved.yaml")
    if result.known_geometry is not None:
        write_json(out / "known.json", result.known_geometry)
        written.append(out / "known.json")
    if plots or animate:
        from .plotting import plot_run

        written += plot_run(result, out, plots=plots, animate=animate)
    return written


def load_run(run_dir) -> dict:
    """Read a run directory back: arrays, metrics and the resolved map."""
    import yaml

    run = Path(run_dir)
    if not (run / "trajectory.npz").exists():
        from .errors import MapError

        raise MapError(f"{run}: not a run directory (no trajectory.npz)")
    with np.load(run / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    metrics = json.loads((run / "metrics.json").read_text()) if (run / "metrics.json").exists() else {}
    resolved = yaml.safe_load((run / "resolved.yaml").read_text()) if (run / "resolved.yaml").exists() else None
    known = json.loads((run / "known.json").read_text()) if (run / "known.json").exists() else None
    return {"arrays": arrays, "metrics": metrics, "resolved": resolved, "known": known, "dir": run}
