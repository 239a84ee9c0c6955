"""The ``descswarm`` command.

Sub-commands: ``run``, ``validate``, ``info``, ``plot``, ``export``, ``schema``, ``bench``,
``sweep`` and ``sweep-report``.  ``descswarm COMMAND --help`` lists the
options of each.

Exit codes: 0 success; 2 the input is wrong (the message says what and where);
3 the request was refused for lack of memory; 130 interrupted by Ctrl-C (what
was simulated is saved), 143 by SIGTERM; 1 writing an output failed (disk full,
I/O error: the message says which file; only whole files are left) or an
unexpected internal error; 141 the output pipe was closed early (``| head``),
quietly.  Every ``--help`` ends with an example and this list.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

from .errors import DescswarmError, DivergenceError, OutputError, ResourceError, WriteError

__all__ = ["main"]

# 1 (an unexpected internal error) is Python's own exit code for an uncaught exception
EXIT_OK, EXIT_INPUT, EXIT_RESOURCE, EXIT_INTERRUPT = 0, 2, 3, 130
# writing an output failed part-way (disk full, I/O error): only whole files are left
EXIT_WRITE = 1
# the reader of the output went away (``descswarm schema | head``): 128 + SIGPIPE
EXIT_PIPE = 141


def _err(msg):
    print(f"descswarm: error: {msg}", file=sys.stderr)


# ------------------------------------------------------- option values (argparse types)
def _integer(lo, hi=None):
    """An argparse type: an integer in [lo, hi] (the message names the option; exit 2)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            rule = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"must be an integer {rule}, got {text}")
        return v

    return parse


_SCHEDULER = r"(tcp|tls|ucx|ws|wss|inproc)://[A-Za-z0-9._\-\[\]:]+:\d{1,5}"


def _scheduler(text):
    """An argparse type: a Dask scheduler address ``tcp://host:port`` or a scheduler file."""
    import re

    m = re.fullmatch(_SCHEDULER, text)
    if m and 0 < int(text.rsplit(":", 1)[1]) < 65536:
        return text
    if not m and "://" not in text and Path(text).is_file():
        return text
    raise argparse.ArgumentTypeError(
        "expected a scheduler address like tcp://host:8786 or an existing scheduler file, "
        f"got {text!r}"
    )


def _compile_kernels(quiet):
    """Compile every fast-path kernel up front, with a message, when numba's cache lacks them
    (``descswarm sweep``: its local workers then load them instead of each compiling them)."""
    from .bench import warm_up
    from .fast import kernels_cached

    if kernels_cached() is not False:
        return
    if not quiet:
        print(
            "descswarm: compiling the fast path's kernels, once per machine and version (about "
            "a minute on 2 cores; `descswarm warm-up` does it ahead) ...",
            file=sys.stderr,
            flush=True,
        )
    t0 = time.perf_counter()
    warm_up()
    if not quiet:
        print(f"descswarm: compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


def _simulation(sc, *, quiet):
    """``Simulation(sc)``, saying so first when it compiles the fast path's kernels.

    Only the kernels the mission calls are compiled (numba compiles on the first
    call: building the simulation evaluates the controller once); an exact-path
    mission (``simulation.evaluation``, docs/fast-path.md) compiles none.
    """
    from .scenario import choose_evaluation
    from .simulation import Simulation

    fast = choose_evaluation(sc) == "fast"
    note = False
    if fast and not quiet:
        from .fast import kernels_cached  # imports numba: not for the exact path

        note = kernels_cached(["window_pass"]) is False
    if note:
        print(
            "descswarm: compiling the fast path's kernels for this mission, once per machine "
            "and version (about a minute on 2 cores; `descswarm warm-up` compiles them all "
            "ahead; --set simulation.evaluation=exact needs none) ...",
            file=sys.stderr,
            flush=True,
        )
    t0 = time.perf_counter()
    sim = Simulation(sc, fast=fast)
    if note:
        print(f"descswarm: compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return sim


def _cmd_warm_up(args):
    """Compile (or load) every kernel now: for a Dockerfile or a CI cache step."""
    import os

    from .bench import warm_up
    from .fast import kernels_cached

    before = kernels_cached()
    t0 = time.perf_counter()
    warm_up()
    took = time.perf_counter() - t0
    where = os.environ.get("NUMBA_CACHE_DIR") or "the package's __pycache__ folders"
    state = "were already cached; loaded" if before else "compiled and cached"
    print(f"descswarm: the fast path's kernels {state} in {took:.1f} s (numba cache: {where})")
    return 0


def _out_dir(args, name):
    """The run directory, checked before the simulation starts (exit 2 if it cannot be used)."""
    from .rundir import check_run_dir, default_run_dir

    out = Path(args.out) if args.out else default_run_dir(name)
    try:
        return check_run_dir(out, overwrite=args.overwrite)
    except OutputError as exc:
        raise OutputError(f"--out: {exc}" if args.out else str(exc)) from None


def _cmd_run(args):
    from .interrupts import stop_on_signals

    # SIGINT / SIGTERM: the run stops after the current step and saves what was simulated
    with stop_on_signals() as stop:
        return _run(args, stop)


def _run(args, stop):
    from .mapfile import load_map, parse_overrides
    from .rundir import save_run

    overrides = parse_overrides(args.set)
    if args.steps is not None:
        overrides["simulation.steps"] = args.steps
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sc = load_map(args.map, overrides, seed=args.seed)
        out = _out_dir(args, sc.name)  # before anything slow: never lose a run to its --out
        sim = _simulation(sc, quiet=args.quiet)
    for w in caught:
        print(f"descswarm: warning: {w.message}", file=sys.stderr)
    if not args.quiet:
        print(
            f"{sc.name}: {sc.n_agents} agents, {len(sc.obstacles)} obstacles, "
            f"grid {sc.grid.shape}, "
            f"{sc.simulation.steps} steps of dt = {sc.simulation.dt:g}, {sim.evaluation} path",
            file=sys.stderr,
        )
    if stop():  # interrupted while loading: nothing was simulated
        _err(f"interrupted by {stop.name} before the run started; nothing written")
        return stop.exit_code
    try:
        result = sim.run(progress=not args.quiet, stop=stop)
    except DivergenceError as exc:  # save what was simulated, then report it (exit 2)
        if exc.result is not None:
            save_run(exc.result, out, plots=False, overwrite=True)
            exc.args = (
                f"{args.map}: {exc}; saved the {exc.result.steps} steps before it to {out}",
            )
        raise
    files = save_run(result, out, plots=not args.no_plots, animate=args.animate, overwrite=True)
    m = result.metrics
    if not args.quiet:
        for f in files:
            print(f"  wrote {f}", file=sys.stderr)
    summary = {
        k: m.get(k)
        for k in (
            "steps",
            "J_initial",
            "J_final",
            "min_obstacle_distance",
            "collisions",
            "min_pair_distance",
            "guard_interventions",
            "obstacle_term_switched_off_steps",
            "deadlock",
            "steps_per_s",
        )
    }
    print(json.dumps(summary))
    if m.get("obstacle_term_switched_off_steps"):
        print(
            f"descswarm: note: at {m['obstacle_term_switched_off_steps']} of "
            f"{m['steps'] + 1} recorded "
            "states the clipped weight switched the obstacle term off for some agent within R "
            "(f_e = 0 on every cell of that obstacle; the safety guard still holds agents off; "
            "docs/theory.md, finding 2)",
            file=sys.stderr,
        )
    if result.interrupted:
        why = f" by {stop.name}" if stop() else ""
        print(
            f"descswarm: interrupted{why} after {m['steps']} steps; saved what was simulated to "
            f"{out}",
            file=sys.stderr,
        )
        return stop.exit_code or EXIT_INTERRUPT
    return EXIT_OK


def _cmd_validate(args):
    from .mapfile import load_map

    ok = True
    for path in args.maps:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sc = load_map(path, check_memory=False)
            print(f"{path}: ok ({sc.n_agents} agents, {len(sc.obstacles)} obstacles, {sc.dim}-D)")
        except (DescswarmError, FileNotFoundError) as exc:
            ok = False
            print(str(exc), file=sys.stderr)
        except RecursionError:  # a safety net: the loaders bound nesting (descswarm_geo.safeyaml)
            ok = False
            print(f"{path}: nested too deeply to check", file=sys.stderr)
    return EXIT_OK if ok else EXIT_INPUT


def _plan(key, vm) -> dict:
    """A GeoJSON plan of a map: its key path, file, projected extent and projection."""
    return {"obstacle": key, "file": str(vm.source), "extent": vm.bounds.tolist(),
            "projection": vm.projection}


def _cmd_info(args):
    from .mapfile import available_memory, load_map, memory_estimate, plan_extents
    from .scenario import choose_evaluation, window_cells

    if Path(args.map).suffix.lower() == ".geojson":  # a bare plan: what a map of it would get
        from .formats.geojson import read_geojson
        from .mapfile import plan_domain, plan_resolution

        vm = read_geojson(args.map)
        plans = [_plan(None, vm)]
        lo, hi = plan_domain(*vm.bounds)
        info = {"plans": plans, "default_bounds": [lo.tolist(), hi.tolist()],
                "default_resolution": plan_resolution(lo, hi)}
        return _print_info(info, args.json)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = load_map(args.map, check_memory=False)
    g = sc.grid
    need = memory_estimate(g, sc.n_agents, sc.simulation.steps, g.dim + 1)
    info = {
        "name": sc.name,
        "dimension": g.dim,
        "grid": list(g.shape),
        "cells": g.size,
        "cell_size": g.step.tolist(),
        "bounds": g.bounds.tolist(),
        "obstacles": len(sc.obstacles),
        "obstacle_measure": float(sc.obstacles.measures().sum()) if len(sc.obstacles) else 0.0,
        "agents": sc.n_agents,
        "task": sc.task.kind,
        "steps": sc.simulation.steps,
        "dt": sc.simulation.dt,
        "window_cells_per_step": window_cells(sc),
        # the path a run takes (simulation.evaluation, "auto" resolved: docs/fast-path.md)
        "evaluation": choose_evaluation(sc),
        "memory_estimate_bytes": need,
        "memory_available_bytes": available_memory(),
    }
    plans = [_plan(key, vm) for key, vm in plan_extents(args.map, sc.resolved or {})]
    if plans:
        info["plans"] = plans
    if sc.motion is not None:  # each law, its reach over the mission; warn if it leaves the domain
        from .obstacle_reach import motion_summary, warning

        info["moving_obstacles"] = motion_summary(sc)
        for entry in info["moving_obstacles"]:
            if (text := warning(entry, g.bounds)) is not None:
                print(f"descswarm: warning: {text}", file=sys.stderr)
    return _print_info(info, args.json)


def _print_info(info, as_json):
    if as_json:
        print(json.dumps(info, indent=2))
        return EXIT_OK
    for k, v in info.items():
        if k == "plans":  # the projected extent in mm, the projection used
            for plan in v:
                extent = [[round(c, 3) for c in corner] for corner in plan["extent"]]
                where = f"{plan['obstacle']}: " if plan["obstacle"] else ""
                print(f"{'plan_extent':>22}: {extent} ({where}{plan['file']})")
                print(f"{'projection':>22}: {plan['projection']}")
            continue
        if k == "moving_obstacles":
            from .obstacle_reach import describe_line, reach_line

            print(f"{k:>22}: {len(v)}")
            for entry in v:
                print(f"{'obstacle ' + str(entry['index']):>22}: {entry['name']}: "
                      f"{describe_line(entry)}")
                print(f"{'reach':>22}: {reach_line(entry)}")
            continue
        if k.endswith("_bytes"):
            v = f"{v / 2**20:.1f} MiB"
        print(f"{k:>22}: {v}")
    return EXIT_OK


def _cmd_plot(args):
    from .rundir import replot

    for f in replot(args.run_dir, animate=args.animate):
        print(f"wrote {f}", file=sys.stderr)
    return EXIT_OK


def _cmd_export(args):
    from .export import export_rosbag2, parse_epoch

    summary = export_rosbag2(
        args.run_dir,
        args.out,
        coverage_every=args.coverage_every,
        path_every=args.path_every,
        epoch_ns=parse_epoch(args.epoch),
        coverage_scale=args.coverage_scale,
    )
    print(json.dumps(summary))
    return EXIT_OK


def _cmd_schema(args):
    from .spec import json_schema

    text = json.dumps(json_schema(), indent=2)
    if args.out:
        from .fileio import atomic_write

        try:
            with atomic_write(args.out, "w") as fh:
                fh.write(text + "\n")
        except WriteError:
            raise
        except OutputError as exc:
            raise OutputError(f"--out: {exc}") from None
    else:
        print(text)
    return EXIT_OK


def _cmd_bench(args):
    from .bench import main as bench_main

    return bench_main(args)


def _sweep_uses_fast_path(args) -> bool:
    """Whether some run of the sweep takes the fast path (``simulation.evaluation``); True when
    that cannot be told here (the sweep itself then reports what is wrong)."""
    from .mapfile import load_map
    from .scenario import choose_evaluation
    from .sweep.plan import plan

    try:
        runs = plan(args.map, args.set, [0], steps=args.steps)
    except (DescswarmError, OSError):  # the sweep reports it in its own words
        return True
    for run in runs:  # one per combination of the swept values (seed 0)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sc = load_map(run.map, run.overrides, seed=run.seed)
        except (DescswarmError, OSError):  # that run's row says why; it needs no kernel
            sc = None
        if sc is not None and choose_evaluation(sc) == "fast":
            return True
    return False


def _cmd_sweep(args):
    from .sweep import cli_sweep

    # local workers then load the kernels from the cache instead of each compiling them; a
    # sweep whose runs all take the exact path needs none
    if _sweep_uses_fast_path(args):
        _compile_kernels(quiet=args.quiet)
    return cli_sweep(args)


def _cmd_sweep_report(args):
    from .sweep import cli_report

    return cli_report(args)


_EXIT_CODES = """\
exit codes:
  0    success
  1    writing an output failed (disk full, I/O error; only whole files are left),
       or an unexpected internal error
  2    bad input: a map, an option or a run directory is wrong (the message says
       what and where)
  3    refused: the run would not fit in the available memory (see descswarm info)
  130  interrupted by Ctrl-C (SIGINT): a run saves what it simulated
  143  stopped by SIGTERM: as 130
  141  the output pipe was closed early (e.g. descswarm schema | head -1)"""


def _epilog(*examples, codes=""):
    """The end of a ``--help``: examples, then the exit codes (``codes``: a note on them)."""
    lines = ["example:" if len(examples) == 1 else "examples:"]
    lines += [f"  {e}" for e in examples]
    text = "\n".join(lines) + "\n\n" + _EXIT_CODES
    return text + ("\n" + codes if codes else "")


def _command(sub, name, help, *examples, codes="", description=None):
    """A sub-command whose ``--help`` ends with ``examples`` and the exit codes."""
    return sub.add_parser(
        name,
        help=help,
        description=description or help[:1].upper() + help[1:] + ".",
        epilog=_epilog(*examples, codes=codes),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def _add_export(sub):
    e = _command(
        sub,
        "export",
        "write a run as a ROS 2 bag (MCAP) for ros2 bag play, RViz "
        "and Foxglove (needs the 'ros' extra)",
        "descswarm export runs/fig3 --format rosbag2 --out fig3_bag",
    )
    e.add_argument("run_dir", metavar="RUN", help="run directory written by 'descswarm run'")
    e.add_argument(
        "--format",
        choices=("rosbag2",),
        default="rosbag2",
        help="output format (default rosbag2: a ROS 2 bag with MCAP storage)",
    )
    e.add_argument(
        "--out", required=True, metavar="DIR", help="bag directory to create (must not exist)"
    )
    e.add_argument(
        "--coverage-every",
        type=int,
        default=10,
        metavar="K",
        help="a /coverage frame every K recorded states and at the last (default 10; 0: none)",
    )
    e.add_argument(
        "--coverage-scale",
        type=float,
        default=None,
        metavar="D",
        help="coverage D shown as 100 on /coverage (default: the largest demand d*)",
    )
    e.add_argument(
        "--path-every",
        type=int,
        default=0,
        metavar="K",
        help="publish each agent's growing Path every K states (default 0: once, at the end)",
    )
    e.add_argument(
        "--epoch",
        default="0",
        metavar="SECONDS",
        help="seconds since 1970 added to the run's time t for every stamp (default 0)",
    )
    e.set_defaults(func=_cmd_export)


def build_parser():
    p = argparse.ArgumentParser(
        prog="descswarm",
        description="Swarm coverage control with obstacle and "
        "collision avoidance on real geometry (descriptor functions).",
        epilog=_epilog(
            "descswarm run maps/fig3.yaml --out runs/fig3 --set controller.beta=2 "
            "--set simulation.steps=200",
            "descswarm COMMAND --help   (the options of each command)",
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from . import __version__
    from .limits import MAX_RUNS, MAX_SEED, MAX_STEPS

    p.add_argument("--version", action="version", version=f"descswarm_geo {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = _command(
        sub,
        "run",
        "run a mission and write trajectories, metrics and figures",
        "descswarm run maps/fig3.yaml --out runs/fig3 --set controller.beta=2 "
        "--set simulation.steps=200",
    )
    r.add_argument("map", help="map file (YAML)")
    r.add_argument(
        "--out",
        help="output directory (default runs/<name>-<timestamp>); checked before the run starts",
    )
    r.add_argument(
        "--overwrite",
        action="store_true",
        help="reuse an --out that holds a run: its files are removed before the new "
        "ones are written (default: refuse, exit 2)",
    )
    r.add_argument(
        "--steps", type=_integer(0, MAX_STEPS), help="number of steps (overrides simulation.steps)"
    )
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override one map key, e.g. --set controller.beta=2; repeat the option for "
        "more keys: --set a=1 --set b=2",
    )
    r.add_argument(
        "--seed", type=_integer(0, MAX_SEED), help="re-draw random agent placements with this seed"
    )
    r.add_argument("--no-plots", action="store_true", help="do not draw mission.png and cost.png")
    r.add_argument("--animate", action="store_true", help="also write mission.gif")
    r.add_argument("--quiet", action="store_true", help="no progress display or file list")
    r.set_defaults(func=_cmd_run)

    v = _command(
        sub,
        "validate",
        "check map files; exit 2 and print the errors if any",
        "descswarm validate maps/*.yaml",
        codes="validate exits 0 when every map is valid, 2 when at least one is not.",
    )
    v.add_argument("maps", nargs="+", metavar="MAP", help="map files (YAML) to check")
    v.set_defaults(func=_cmd_validate)

    i = _command(
        sub,
        "info",
        "grid size, obstacles, step cost and memory estimates of a map; the projected extent "
        "and projection of its GeoJSON plans (or of a bare PLAN.geojson); each moving "
        "obstacle's motion and reach over the mission",
        "descswarm info maps/ros_house.yaml --json",
    )
    i.add_argument("map", help="map file (YAML), or a bare PLAN.geojson")
    i.add_argument("--json", action="store_true", help="print the facts as a JSON object")
    i.set_defaults(func=_cmd_info)

    pl = _command(
        sub,
        "plot",
        "redraw the figures of a run directory from its saved files",
        "descswarm plot runs/fig3 --animate",
    )
    pl.add_argument("run_dir", metavar="RUN", help="run directory written by 'descswarm run'")
    pl.add_argument("--animate", action="store_true", help="also write mission.gif")
    pl.set_defaults(func=_cmd_plot)

    _add_export(sub)

    s = _command(
        sub,
        "schema",
        "print the JSON Schema of the map format (generated from the spec)",
        "descswarm schema --out map.schema.json",
    )
    s.add_argument("--out", metavar="FILE", help="write it to this file instead of stdout")
    s.set_defaults(func=_cmd_schema)

    w = _command(
        sub,
        "warm-up",
        "compile the fast path's kernels into numba's cache now, so that the first mission "
        "does not wait for them",
        "descswarm warm-up",
        "NUMBA_CACHE_DIR=/cache descswarm warm-up   (a Docker layer or a CI cache folder)",
    )
    w.set_defaults(func=_cmd_warm_up)

    b = _command(
        sub,
        "bench",
        "benchmark the fast path against the naive full-grid evaluation",
        "descswarm bench --quick --out bench.json",
        codes="bench also exits 1 when the fast and naive terms of a scenario disagree.",
    )
    b.add_argument(
        "--scenarios",
        default="all",
        metavar="NAMES",
        help="comma-separated scenario names, or 'all' (default)",
    )
    b.add_argument("--steps", type=_integer(1, MAX_STEPS), default=None, help="steps per scenario")
    b.add_argument("--out", default="bench.json", help="JSON output file (default bench.json)")
    b.add_argument("--quick", action="store_true", help="small sizes (for a smoke test)")
    b.add_argument(
        "--realmap",
        default=None,
        metavar="PATH",
        help="ROS map of the realmap scenario: a map_server .yaml, or a folder searched for "
        "the largest one (without it the scenario is skipped)",
    )
    b.set_defaults(func=_cmd_bench)

    sw = _command(
        sub,
        "sweep",
        "parameter sweep / Monte Carlo study on Dask",
        "descswarm sweep maps/fig3.yaml --set controller.beta=0.5,1,2 --seeds 0..9 "
        "--out sweeps/beta --workers 2",
    )
    sw.add_argument("map", help="map file (YAML); workers read it and the files it names")
    sw.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=V1,V2|LO:HI:N",
        help="sweep one map key over comma-separated values or LO:HI:N ranges, e.g. "
        "--set controller.beta=0.5,1,2; repeat the option for more keys (every combination runs)",
    )
    sw.add_argument(
        "--seeds",
        default=None,
        help=f"e.g. 0..99 or 1,2,3 (seeds in [0, 2^63 - 1], at most {MAX_RUNS:,} runs)",
    )
    sw.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="sweep directory: results.parquet and sweep.json; an interrupted sweep resumes there",
    )
    sw.add_argument(
        "--workers", type=_integer(1, 4096), default=None,
        help="local Dask worker processes, >= 1 (default: one per CPU)",
    )
    sw.add_argument(
        "--scheduler",
        type=_scheduler,
        default=None,
        help="address of a running Dask scheduler (tcp://host:port) or its scheduler file",
    )
    sw.add_argument("--steps", type=_integer(0, MAX_STEPS), default=None,
                    help="number of steps of every run (overrides simulation.steps)")
    sw.add_argument("--keep-trajectories", action="store_true",
                    help="also keep each run's trajectory.npz, metrics.json and resolved.yaml "
                    "in DIR/runs/<id>/")
    sw.add_argument("--quiet", action="store_true", help="no progress display or messages")
    sw.set_defaults(func=_cmd_sweep)

    sr = _command(
        sub,
        "sweep-report",
        "summarise a sweep directory and plot metrics",
        "descswarm sweep-report sweeps/beta",
    )
    sr.add_argument("dir", metavar="DIR", help="sweep directory written by 'descswarm sweep'")
    sr.set_defaults(func=_cmd_sweep_report)
    return p


def _closed_pipe():
    """The reader of stdout (or stderr) has gone, as in ``descswarm schema | head -1``.

    Python's recipe (the ``signal`` module's "Note on SIGPIPE"): point the
    standard streams at ``os.devnull``, so that the flush at exit does not fail
    again with a traceback, and end with an exit code: 141, a shell's
    128 + SIGPIPE, what a program that SIGPIPE ends reports.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    for stream in (sys.stdout, sys.stderr):
        try:
            os.dup2(devnull, stream.fileno())
        except (OSError, ValueError, AttributeError):  # not a real file (a test's capture)
            pass
    os.close(devnull)
    return EXIT_PIPE


def main(argv=None):
    """``descswarm ARGV``: returns the exit code (see the module docstring)."""
    try:
        return _main(argv)
    except BrokenPipeError:
        return _closed_pipe()


def _main(argv):
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit:
        sys.stdout.flush()  # --help or --version into a closed pipe fails here, not at exit
        raise
    try:
        code = args.func(args)
        sys.stdout.flush()  # buffered output into a closed pipe fails here, inside the try
        return code
    except WriteError as exc:  # disk full, I/O error: whole files only, no traceback
        _err(str(exc))
        return EXIT_WRITE
    except ResourceError as exc:
        _err(str(exc))
        return EXIT_RESOURCE
    except (DescswarmError, FileNotFoundError) as exc:
        _err(str(exc))
        return EXIT_INPUT
    except KeyboardInterrupt as exc:  # a second signal (Aborted), or Ctrl-C outside a run
        _err(str(exc) or "interrupted")
        return getattr(exc, "exit_code", EXIT_INTERRUPT)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
