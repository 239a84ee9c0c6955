"""Bit-for-bit reproducibility of a run (docs/outputs.md, "Reproducibility").

The same map, seed and package version must give identical ``trajectory.npz``
arrays whether numba compiled the kernels in the running process or loaded
them from its cache, and whatever the number of numba threads.  Each check
runs the command line in fresh processes; they share one numba cache
directory, empty at the start of this module, so that only the first process
compiles (about a minute) and every later one loads the kernels from it.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]

#: two shipped maps with different descriptor mixes and tasks: fig3 (Gaussian and
#: field-of-view descriptors, static task, obstacle term), fig6b (sigmoid descriptors,
#: dynamic task, collision term, obstacle detection); (name, map, steps)
MAPS = (("fig3", "maps/fig3.yaml", 100), ("fig6b", "maps/fig6b.yaml", 40))

# runs every map through the command line in one process, then records per kernel how
# many of its specialisations were loaded from numba's cache and how many compiled
DRIVER = """
import json, sys
from descswarm_geo import _kernels
from descswarm_geo.cli import main
out, maps = sys.argv[1], json.loads(sys.argv[2])
for name, path, steps in maps:
    rc = main(["run", path, "--out", f"{out}/{name}", "--no-plots", "--quiet",
               "--steps", str(steps)])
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


def _run_maps(out, cache, threads):
    """Run :data:`MAPS` in a new process with ``NUMBA_CACHE_DIR=cache``; the kernel statistics."""
    env = {
        **os.environ,
        "NUMBA_CACHE_DIR": str(cache),
        "NUMBA_NUM_THREADS": str(threads),
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    maps = [[name, str(ROOT / path), steps] for name, path, steps in MAPS]
    out.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(
        [sys.executable, "-c", DRIVER, str(out), json.dumps(maps)],
        check=False,
        env=env,
        capture_output=True,
        text=True,
        cwd=str(out.parent),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads((out / "kernel_stats.json").read_text())


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """An empty numba cache directory, filled by a first run that compiles every kernel it uses."""
    base = tmp_path_factory.mktemp("repro")
    cache = base / "numba-cache"
    cache.mkdir()
    stats = _run_maps(base / "compiled", cache, threads=2)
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
