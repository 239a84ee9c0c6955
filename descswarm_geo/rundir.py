"""A run directory: the one place that writes, reads and redraws a run.

:func:`run_mission` loads a map and runs it; :func:`save_run` writes the
:class:`~descswarm_geo.simulation.Result` into a directory; :func:`load_run`
reads it back as a :class:`Run`; :func:`replot` redraws its figures from the
saved files without re-running the simulation (``descswarm plot RUN_DIR``).

Files (``docs/outputs.md`` documents each array and metric):

* ``trajectory.npz`` -- the arrays of the run (:data:`TRAJECTORY_KEYS` and,
  when recorded, ``v``, ``omega``, ``detected``, ``task_state``, ``final_dstar``,
  ``final_coverage`` and ``J_obs``) and the grid they are on
  (:data:`~descswarm_geo.frames.GRID_KEYS`);
* ``metrics.json`` -- the metrics;
* ``resolved.yaml`` -- the map with every default filled in;
* ``known.json`` -- what the sensor knew at the end (detection on);
* ``mission.png``, ``cost.png`` and, on request, ``mission.gif``.

Every file is written atomically through :mod:`descswarm_geo.fileio`: an
interrupted run never leaves a truncated file and an older complete file is
never lost.  :data:`RUN_FILES` is the one list of the names a run writes:
:func:`save_run` removes each of them before writing its own, so no file of
an earlier run stays beside a new one; :func:`check_run_dir` refuses a
directory that holds a run unless told to overwrite it (``descswarm run
--overwrite``), and :func:`run_slug` makes a map's ``name`` safe as a
directory name.  ``docs/outputs.md``, "Output safety", states the rules.

From Python::

    import descswarm_geo as ds

    result = ds.run_mission("maps/fig3.yaml", steps=200)
    ds.save_run(result, "runs/fig3")
    run = ds.load_run("runs/fig3")
    run.arrays["p"].shape, run.metrics["J_final"]
    run.to_dataframe(), run.to_xarray()       # the 'frames' extra: pandas, xarray
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tempfile
import time
import unicodedata
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import MapError, OutputError
from .fileio import (
    atomic_write,
    check_target,
    make_dirs,
    output_error,
    write_json,
    write_npz,
    write_yaml,
)
from .frames import GRID_KEYS, grid_arrays, grid_from_arrays
from .plotting import (
    MissionView,
    animate_mission,
    frame_steps,
    plot_cost,
    plot_mission,
    reference_points,
)
from .plotting.view import POSE_FIELDS

__all__ = [
    "RUN_FILES",
    "TRAJECTORY_KEYS",
    "Run",
    "check_arrays",
    "check_run_dir",
    "clear_run_files",
    "default_run_dir",
    "load_run",
    "mission_view",
    "replot",
    "run_mission",
    "run_slug",
    "save_run",
    "trajectory_arrays",
]

#: arrays every run records, in ``trajectory.npz`` order
TRAJECTORY_KEYS = ("t", "p", "u_task", "u_obs", "u_ca", "u", "J_df", "J_ca", "J")
#: arrays a run records only in some missions (detection on, effective tasks, unicycles, ...);
#: J_obs (the part of J_df on obstacle cells) is in every run since it was added, not in older ones
_OPTIONAL_KEYS = ("v", "omega", "detected", "task_state", "final_dstar", "final_coverage", "J_obs",
                  "obstacle_pose")
#: every file a run directory may hold, in the order :func:`save_run` writes them
RUN_FILES = ("trajectory.npz", "metrics.json", "resolved.yaml", "known.json", "mission.png",
             "cost.png", "mission.gif")
#: the figures, drawn to ``.<stem>.partial<suffix>`` and then renamed
_FIGURES = ("mission.png", "cost.png", "mission.gif")
_SLUG_MAX = 64


# ------------------------------------------------------------------ the directory
def run_slug(name) -> str:
    """``name`` reduced to a safe directory name: ASCII letters, digits, ``.``, ``_``, ``-``.

    Separators, ``..``, NUL and other characters become ``-``; leading dots and
    dashes are dropped (no hidden or parent names); at most 64 characters;
    ``"run"`` if nothing is left.

    Examples
    --------
    >>> run_slug("../../x"), run_slug("/etc/passwd"), run_slug("fig 3/a"), run_slug("..")
    ('x', 'etc-passwd', 'fig-3-a', 'run')
    """
    text = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode()
    text = re.sub(r"[^A-Za-z0-9._-]+", "-", text)
    text = re.sub(r"\.{2,}", "-", text)
    text = re.sub(r"-{2,}", "-", text).strip(".-")[:_SLUG_MAX].strip(".-")
    return text or "run"


def default_run_dir(name, *, root="runs") -> Path:
    """``root/<slug>-<timestamp>`` for a map named ``name``, never one that exists already."""
    base = Path(root) / f"{run_slug(name)}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, k = base, 1
    while os.path.lexists(out):
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


def _held(out: Path) -> list:
    """The names of :data:`RUN_FILES` (and partial figures) present in ``out``."""
    names = list(RUN_FILES) + [f".{Path(f).stem}.partial{Path(f).suffix}" for f in _FIGURES]
    return [n for n in names if os.path.lexists(out / n)]


def check_run_dir(out_dir, *, overwrite=False) -> Path:
    """Make sure a run can be saved in ``out_dir``, before it is simulated.

    ``out_dir`` is created if missing; it must be a directory where a file can
    be created.  A directory that already holds a run (any of
    :data:`RUN_FILES`) is refused unless ``overwrite``; its files are removed
    only when :func:`save_run` writes the new ones.

    Raises
    ------
    OutputError
        ``out_dir`` is a file or lies under one, cannot be written, or holds
        a run and ``overwrite`` is false.
    """
    out = make_dirs(out_dir)
    try:
        fd, probe = tempfile.mkstemp(prefix=".descswarm-probe.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise output_error(out, exc) from None
    held = _held(out)
    if held and not overwrite:
        raise OutputError(f"{out}: holds a run already ({', '.join(held)}); overwrite it "
                          f"(--overwrite) or choose another directory")
    for name in held:
        _check_removable(out / name)
    return out


def _check_removable(path: Path):
    st = os.lstat(path)
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
        raise OutputError(f"{path}: expected a file of an earlier run, got something else "
                          f"(a directory or a special file); refusing to remove it")


def clear_run_files(out_dir) -> list:
    """Remove every file of :data:`RUN_FILES` (and partial figures) from ``out_dir``.

    Other files are left alone.  Returns the paths removed.
    """
    out = Path(out_dir)
    removed = []
    for name in _held(out):
        path = out / name
        _check_removable(path)
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise output_error(path, exc) from None
        removed.append(path)
    return removed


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

    The :data:`TRAJECTORY_KEYS` always; ``v`` and ``omega`` (some agent a
    unicycle), ``detected``, ``task_state``, ``final_dstar``, ``final_coverage`` and ``J_obs``
    when the run recorded them; then the grid's shape, bounds, cell widths, resolution and
    axis order (:func:`~descswarm_geo.frames.grid_arrays`), so the flat grid fields can
    be reshaped from the file alone.
    """
    arrays = {key: getattr(result, key) for key in TRAJECTORY_KEYS}
    for key in _OPTIONAL_KEYS:
        if getattr(result, key) is not None:
            arrays[key] = getattr(result, key)
    pose = getattr(result, "obstacle_pose", None)  # moving obstacles: (T, K, m + 1)
    if pose is not None:
        arrays["obstacle_pose"] = pose
    arrays.update(grid_arrays(result.scenario.grid))
    return arrays


def save_run(result, out_dir, *, plots=True, animate=False, overwrite=True) -> list:
    """Write a run directory from a finished mission.

    Parameters
    ----------
    result : Result
        What :meth:`Simulation.run <descswarm_geo.simulation.Simulation.run>`
        returned.
    out_dir : str or os.PathLike
        The run directory; created if missing.
    plots : bool, optional
        Draw ``mission.png`` and ``cost.png`` (default True).
    animate : bool, optional
        Draw ``mission.gif`` (default False); with detection on in 2-D its
        frames show what was known at each time.
    overwrite : bool, optional
        Replace a run saved there before (default True): every file of
        :data:`RUN_FILES` is removed first, so none of the earlier run stays.
        False refuses such a directory (:func:`check_run_dir`).

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of the module docstring.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be used (see :func:`check_run_dir`).
    WriteError
        Writing failed part-way (disk full, I/O error); the files written
        are whole, the others missing.
    """
    out = check_run_dir(out_dir, overwrite=overwrite)
    clear_run_files(out)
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
        tmp = check_target(out / f".{target.stem}.partial{target.suffix}")
        check_target(target)
        try:
            fn(view, tmp)
            with atomic_write(target, "wb") as fh:
                fh.write(tmp.read_bytes())
        except OutputError:
            raise
        except OSError as exc:
            raise output_error(target, exc) from None
        finally:
            with contextlib.suppress(OSError):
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

    def grid(self):
        """The run's :class:`~descswarm_geo.grid.Grid`, or None if nothing records it.

        From the grid keys of ``trajectory.npz``; for runs written before
        those keys existed, from the domain of ``resolved.yaml``.
        """
        return grid_from_arrays(
            self.arrays, resolved=self.resolved, file=self.dir / "trajectory.npz"
        )

    def to_dataframe(self):
        """The run as a long :class:`pandas.DataFrame`, one row per (step, agent).

        Columns ``step``, ``t``, ``agent``, ``x``, ``y`` [, ``z``],
        ``heading``, the components of ``u``, ``u_task``, ``u_obs``, ``u_ca``
        and the per-step costs ``J_df``, ``J_ca``, ``J``
        (:func:`descswarm_geo.frames.to_dataframe`); the values are the
        arrays of ``trajectory.npz`` unchanged.

        Raises
        ------
        DependencyError
            pandas is missing: ``pip install 'descswarm_geo[frames]'``.
        """
        from .frames import to_dataframe

        return to_dataframe(self.arrays)

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset` (dims ``time``, ``agent``, ``x``, ``y`` [, ``z``]).

        Agent arrays are (time, agent) variables (``p_x``, ``u_heading``, ...),
        costs (time,), the grid fields (x, y[, z]) with the cell centres as
        coordinates (:func:`descswarm_geo.frames.to_xarray`).

        Raises
        ------
        DependencyError
            xarray is missing: ``pip install 'descswarm_geo[frames]'``.
        """
        from .frames import to_xarray

        return to_xarray(self.arrays, grid=self.grid(), file=self.dir / "trajectory.npz")


def load_run(run_dir) -> Run:
    """Read a run directory back: arrays, metrics, the resolved map and the known geometry.

    This is the one reader of run directories (``plot`` and ``export`` use
    it); a damaged file is an error that names it and says what is wrong,
    never its content.

    Raises
    ------
    MapError
        ``run_dir`` has no ``trajectory.npz``, or one of its files cannot be
        read: ``<file>: cannot be read (<what is wrong>)``.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise MapError(f"{run}: not a run directory (no such directory)")
    if not os.path.lexists(run / "trajectory.npz"):
        raise MapError(f"{run}: not a run directory (no trajectory.npz)")
    arrays = _read(run / "trajectory.npz", _parse_npz)
    check_arrays(run / "trajectory.npz", arrays)
    if any(k in arrays for k in GRID_KEYS):
        grid_from_arrays(arrays, file=run / "trajectory.npz")  # refuse a grid that is not one
    metrics = _read(run / "metrics.json", _parse_json, dict) or {}
    return Run(
        dir=run,
        arrays=arrays,
        metrics=metrics,
        resolved=_read(run / "resolved.yaml", _parse_yaml, dict),
        known=_read(run / "known.json", _parse_json, (dict, list)),
    )


def check_arrays(file, arrays):
    """Refuse arrays that no run writes.

    ``t`` (T,) and ``p`` (T, N, 3 or 4), finite, time ordered; ``v`` and ``omega``, when
    there, (T, N) floats; ``obstacle_pose``, when there, finite floats (T, K, 3) in 2-D
    (dx, dy, yaw) and (T, K, 4) in 3-D (dx, dy, dz, yaw)."""
    missing = [k for k in ("t", "p") if k not in arrays]
    if missing:
        raise MapError(f"{file}: expected arrays t and p, got {sorted(arrays)}")
    t, p = np.asarray(arrays["t"]), np.asarray(arrays["p"])
    if p.ndim != 3 or p.shape[2] not in (3, 4) or t.shape != (p.shape[0],):
        raise MapError(
            f"{file}: p: expected shape (T, N, 3 or 4) and t (T,), got p {p.shape} and t {t.shape}"
        )
    if not (np.issubdtype(p.dtype, np.number) and np.issubdtype(t.dtype, np.number)):
        raise MapError(f"{file}: t, p: expected numbers, got {t.dtype} and {p.dtype}")
    if p.shape[0] == 0 or not (np.all(np.isfinite(p)) and np.all(np.isfinite(t))):
        raise MapError(f"{file}: t, p: expected at least one state, all finite")
    if np.any(t < 0) or np.any(np.diff(t) < 0):
        raise MapError(f"{file}: t: expected non-negative and non-decreasing times")
    for key in ("v", "omega"):  # a unicycle's speeds: (T, N), NaN for the other agents
        if key in arrays:
            a = np.asarray(arrays[key])
            if a.shape != p.shape[:2] or not np.issubdtype(a.dtype, np.floating):
                raise MapError(
                    f"{file}: {key}: expected floats of shape {p.shape[:2]} (T, N), "
                    f"got {a.dtype} {a.shape}"
                )
    if "obstacle_pose" in arrays:  # (T, K, m + 1): the pose of every obstacle at every step
        _check_obstacle_pose(file, arrays["obstacle_pose"], p.shape[0], p.shape[2] - 1)


def _check_obstacle_pose(file, pose, T, m, K=None):
    """Refuse an ``obstacle_pose`` that is not ``(T, K, m + 1)`` finite floats."""
    a = np.asarray(pose)
    fields = POSE_FIELDS[m]
    want_k = "K" if K is None else str(K)
    if (
        a.ndim != 3
        or a.shape[0] != T
        or a.shape[2] != m + 1
        or (K is not None and a.shape[1] != K)
        or not np.issubdtype(a.dtype, np.floating)
    ):
        which = "" if K is None else ", one per obstacle of the map in resolved.yaml"
        raise MapError(
            f"{file}: obstacle_pose: expected floats of shape (T, {want_k}, {m + 1}) with "
            f"T = {T} steps and ({fields}) per obstacle{which}, got {a.dtype} {a.shape}"
        )
    if not np.all(np.isfinite(a)):
        raise MapError(f"{file}: obstacle_pose: expected finite poses, got NaN or infinity")


class _Unreadable(Exception):
    """A file of a run does not parse; the text says why (never the file's content)."""


def _read(path, parse, expected=None):
    """``parse(path)`` or None if ``path`` is missing; a damaged file is a :class:`MapError`."""
    if not os.path.lexists(path):
        return None
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            raise _Unreadable("not a regular file")
        value = parse(path)
    except _Unreadable as exc:
        raise MapError(f"{path}: cannot be read ({exc})") from None
    except OSError as exc:
        raise MapError(f"{path}: cannot be read ({exc.strerror or type(exc).__name__})") from None
    if expected is not None and not isinstance(value, expected):
        names = {dict: "a mapping", list: "a list"}
        want = " or ".join(
            names[t] for t in (expected if isinstance(expected, tuple) else (expected,))
        )
        raise MapError(
            f"{path}: cannot be read (expected {want} at the top, got {type(value).__name__})"
        )
    return value


def _parse_npz(path):
    import zipfile
    import zlib

    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise _Unreadable("a single .npy array, expected a .npz archive")
        with data:
            return {k: data[k] for k in data.files}
    except _Unreadable:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, KeyError) as exc:
        raise _Unreadable(f"not a whole .npz archive: {type(exc).__name__}") from None
    except ValueError as exc:
        if "pickle" in str(exc):
            raise _Unreadable(
                "not a .npz archive of plain arrays: reading it would need "
                "unpickling, which is never done"
            ) from None
        raise _Unreadable(f"not a valid .npz archive: {type(exc).__name__}") from None


def _text(path):
    try:
        return path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _Unreadable(f"not UTF-8 text (byte {exc.start})") from None


def _parse_json(path):
    try:
        return json.loads(_text(path))
    except json.JSONDecodeError as exc:
        raise _Unreadable(
            f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None
    except RecursionError:
        raise _Unreadable("JSON nested too deeply") from None


def _parse_yaml(path):
    import yaml

    from .safeyaml import load  # the map's limits: duplicate keys, depth, alias expansion

    try:
        return load(_text(path), where=str(path))
    except yaml.constructor.ConstructorError as exc:
        raise _Unreadable(f"a YAML tag or construct the safe loader refuses{_where(exc)}") from None
    except yaml.YAMLError as exc:
        raise _Unreadable(f"not valid YAML{_where(exc)}") from None
    except RecursionError:
        raise _Unreadable("YAML nested too deeply") from None


def _where(exc) -> str:
    mark = getattr(exc, "problem_mark", None)
    return "" if mark is None else f" at line {mark.line + 1}, column {mark.column + 1}"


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
        obstacle_ref=_obstacle_references(sc, arrays.get("obstacle_pose")),
        grid=sc.grid,
        obstacles=sc.obstacles,
        t=arrays["t"],
        p=arrays["p"],
        J_df=arrays.get("J_df"),
        J_ca=arrays.get("J_ca"),
        J=arrays.get("J"),
        J_obs=arrays.get("J_obs"),
        omega=sc.collision_term.omega if sc.collision_term is not None else 1.0,
        descriptors=tuple(sc.descriptors),
        threshold=sc.sensing.threshold if sc.sensing.detection else None,
        known=_known_from_json(known, sc.grid.dim),
        dstar_final=arrays.get("final_dstar"),
        coverage_final=arrays.get("final_coverage"),
        name=sc.name,
        detected=arrays.get("detected"),
        area=sc.area_mask,
        headings=None if arrays.get("v") is None else np.isfinite(np.asarray(arrays["v"])[0]),
        obstacle_pose=arrays.get("obstacle_pose"),
    )


def _obstacle_references(scenario, pose):
    """The points the obstacles turn about (K, m): each moving obstacle's ``motion.reference``
    (the one the simulation used), the map centroid for the others (their pose is zero)."""
    if pose is None or scenario.motion is None:
        return None
    ref = np.array(reference_points(scenario.obstacles), dtype=float)
    for k, law in enumerate(scenario.motion):
        if law is not None:
            ref[k] = law.reference
    return ref


def replot(run_dir, *, animate=False) -> list:
    """Redraw ``mission.png`` and ``cost.png`` (and ``mission.gif``) of a run from its saved files.

    This is ``descswarm plot RUN_DIR``.  The map is rebuilt from
    ``resolved.yaml``; the simulation is not run again.  Moving obstacles are
    the map's geometry moved by the ``obstacle_pose`` of ``trajectory.npz``
    (one pose per obstacle of the map, in map order, at every step).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    run = load_run(run_dir)
    sc = run.scenario()
    npz = run.dir / "trajectory.npz"
    p = run.arrays["p"]
    if p.shape[1:] != (sc.n_agents, sc.grid.dim + 1):
        raise MapError(
            f"{npz}: p: expected (T, {sc.n_agents}, {sc.grid.dim + 1}) for the map in "
            f"resolved.yaml, got {p.shape}"
        )
    for key in ("J_df", "J_ca", "J", "J_obs"):
        if key in run.arrays and run.arrays[key].shape != (p.shape[0],):
            raise MapError(
                f"{npz}: {key}: expected shape ({p.shape[0]},), got {run.arrays[key].shape}"
            )
    if "obstacle_pose" in run.arrays:
        _check_obstacle_pose(
            npz, run.arrays["obstacle_pose"], p.shape[0], sc.grid.dim, len(sc.obstacles)
        )
    for key in ("final_dstar", "final_coverage"):
        if key in run.arrays and run.arrays[key].shape != (sc.grid.size,):
            raise MapError(
                f"{npz}: {key}: expected shape ({sc.grid.size},), got {run.arrays[key].shape}"
            )
    try:
        view = mission_view(sc, run.arrays, known=run.known)
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        if run.known is None:
            raise
        raise MapError(
            f"{run.dir / 'known.json'}: cannot be read (expected GeoJSON geometries: "
            f"{type(exc).__name__})"
        ) from None
    return _figures(view, run.dir, plots=True, animate=animate)
