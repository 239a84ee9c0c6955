"""Bit-for-bit reproducibility of a run (docs/outputs.md, "Reproducibility").

The same map, seed and package version must give identical ``trajectory.npz``
arrays whether numba compiled the kernels in the running process or loaded
them from its cache, and whatever the number of numba threads.  Each check
runs the command line in fresh processes; they share one numba cache
directory, empty at the start of this module, so that only the first process
compiles (minutes) and every later one loads the kernels from it.  The first
process starts when the suite's tests are collected (tests/conftest.py), so
that it compiles beside the other tests instead of before these.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]

#: two shipped maps with different descriptor mixes and tasks: fig3 (Gaussian and
#: field-of-view descriptors, static task, obstacle term), fig6b (sigmoid descriptors,
#: dynamic task, collision term, obstacle detection); (name, map, steps)
MAPS = (("fig3", "maps/fig3.yaml", 100), ("fig6b", "maps/fig6b.yaml", 40))

# runs every map through the command line in one process (on the fast path, which these short
# runs would not take by default: docs/fast-path.md), then records per kernel how
# many of its specialisations were loaded from numba's cache and how many compiled
DRIVER = """
import json, sys
from descswarm_geo import _kernels
from descswarm_geo.cli import main
out, maps = sys.argv[1], json.loads(sys.argv[2])
for name, path, steps in maps:
    rc = main(["run", path, "--out", f"{out}/{name}", "--no-plots", "--quiet",
               "--steps", str(steps), "--set", "simulation.evaluation=fast"])
    if rc != 0:
        sys.exit(f"{path}: exit {rc}")
stats = {}
for kname in _kernels.__all__:
    f = getattr(_kernels, kname)
    if hasattr(f, "stats"):
        stats[kname] = {"loaded": sum(f.stats.cache_hits.values()),
                        "compiled": sum(f.stats.cache_misses.values())}
with open(f"{out}/kernel_stats.json", "w") as fh:
    json.dump(stats, fh)
"""


def _start_maps(out, cache, threads):
    """Start running :data:`MAPS` in a new process with ``NUMBA_CACHE_DIR=cache``."""
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(cache),
        "NUMBA_NUM_THREADS": str(threads),
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    maps = [[name, str(ROOT / path), steps] for name, path, steps in MAPS]
    out.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [sys.executable, "-c", DRIVER, str(out), json.dumps(maps)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=str(out.parent),
    )


def _finish_maps(proc, out):
    """Wait for a run of :func:`_start_maps`; the kernel statistics."""
    _, err = proc.communicate()
    assert proc.returncode == 0, err[-3000:]
    return json.loads((out / "kernel_stats.json").read_text())


def _run_maps(out, cache, threads):
    """Run :data:`MAPS` in a new process with ``NUMBA_CACHE_DIR=cache``; the kernel statistics."""
    return _finish_maps(_start_maps(out, cache, threads), out)


# The first run compiles every kernel (minutes on CI's 2 cores) on one core.  conftest.py calls
# start_in_background() once the tests are collected, if any test of this module is selected,
# so that it runs beside the rest of the suite; the fixture below waits for it.
_background = {}


def start_in_background():
    """Start the compiling run (idempotent): a new empty cache directory, the first process."""
    if _background:
        return
    base = Path(tempfile.mkdtemp(prefix="descswarm-repro-"))
    cache = base / "numba-cache"
    cache.mkdir()
    proc = _start_maps(base / "compiled", cache, threads=2)
    _background.update(base=base, cache=cache, proc=proc)


def stop_background():
    """Kill a compiling run nobody waited for, and remove its files (end of the session)."""
    proc = _background.pop("proc", None)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.communicate()
    base = _background.pop("base", None)
    _background.clear()
    if base is not None:
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(scope="module")
def cache():
    """An empty numba cache directory, filled by a first run that compiles every kernel it uses."""
    start_in_background()
    base, cache = _background["base"], _background["cache"]
    stats = _finish_maps(_background["proc"], base / "compiled")
    return base, cache, stats


@pytest.fixture(scope="module")
def cached_run(cache):
    """The same runs in a second process, 2 threads, every kernel loaded from the cache."""
    base, cache_dir, _ = cache
    return base / "cached", _run_maps(base / "cached", cache_dir, threads=2)


def _assert_same_trajectories(a, b):
    for name, _, _ in MAPS:
        with np.load(a / name / "trajectory.npz") as fa, np.load(b / name / "trajectory.npz") as fb:
            assert sorted(fa.files) == sorted(fb.files), name
            for key in fa.files:
                x, y = fa[key], fb[key]
                assert x.dtype == y.dtype and x.shape == y.shape, (name, key)
                if x.tobytes() != y.tobytes():
                    if x.dtype.kind not in "fciu":  # grid_axis_order, a string
                        pytest.fail(f"{name}: {key} differs: {x} and {y}")
                    diff = (
                        np.abs(x - y).reshape(x.shape[0], -1).max(axis=1)
                        if x.ndim
                        else np.abs(x - y)
                    )
                    first = int(np.flatnonzero(diff != 0)[0]) if x.ndim else 0
                    pytest.fail(
                        f"{name}: {key} differs bit-wise, first at index {first}, "
                        f"by up to {np.nanmax(diff):.3g}"
                    )
                assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc")


def test_compiled_and_cached_kernels_give_identical_trajectories(cache, cached_run):
    base, cache_dir, compiled = cache
    # the first process compiled the kernels and numba stored them ...
    assert compiled["window_pass"]["compiled"] > 0 and compiled["window_pass"]["loaded"] == 0
    assert list(cache_dir.rglob("*window_pass*.nbi")) and list(cache_dir.rglob("*.nbc"))
    # ... the second compiled nothing and loaded them
    out, loaded = cached_run
    assert loaded["window_pass"]["loaded"] > 0
    assert {k: v["compiled"] for k, v in loaded.items() if v["compiled"]} == {}
    _assert_same_trajectories(base / "compiled", out)


def test_one_and_two_numba_threads_give_identical_trajectories(cache, cached_run):
    base, cache_dir, _ = cache
    one = _run_maps(base / "one-thread", cache_dir, threads=1)
    assert one["window_pass"]["loaded"] > 0
    two, _ = cached_run
    _assert_same_trajectories(two, base / "one-thread")
