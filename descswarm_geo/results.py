"""Writing and reading a run directory.

Every file is written atomically: to a temporary file in the same directory,
then renamed over the target (:func:`os.replace`), so an interrupted run never
leaves a truncated file and an older complete file is never lost.

Files: ``trajectory.npz`` (arrays of :class:`~descswarm_geo.simulation.Result`),
``metrics.json``, ``resolved.yaml`` (the map with every default filled in),
``mission.png``, ``cost.png`` and, on request, ``mission.gif``.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["TRAJECTORY_KEYS", "atomic_write", "load_run", "save_result"]

TRAJECTORY_KEYS = ("t", "p", "u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J")


@contextlib.contextmanager
def atomic_write(path, mode="wb"):
    """Open a temporary file beside ``path``; rename it over ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        # mkstemp makes the file owner-only; give it the permissions of a plain open()
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def write_json(path, obj):
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n"
    with atomic_write(path, "w") as fh:
        fh.write(text)


def write_npz(path, arrays: dict):
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    with atomic_write(path, "wb") as fh:
        fh.write(buf.getvalue())


def plain(obj):
    """``obj`` with numpy scalars and arrays turned into Python numbers and lists."""
    if isinstance(obj, dict):
        return {k: plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def write_yaml(path, obj):
    import yaml

    text = yaml.safe_dump(plain(obj), sort_keys=False, default_flow_style=None)
    with atomic_write(path, "w") as fh:
        fh.write(text)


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
