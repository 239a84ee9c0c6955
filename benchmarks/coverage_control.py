"""grid1024 beside CoverageControl's ClairvoyantCVT on a 1024 x 1024 world with 32 robots.

CoverageControl (Agarwal and Kumar, ``pip install coverage_control``) is a C++ library for
coverage control of robot swarms; ``ClairvoyantCVT`` moves every robot towards the centroid of
its Voronoi cell over the full importance map (Lloyd's algorithm, the "clairvoyant" oracle of
that library), a step of the same size as ours: a 1024 x 1024 map, 32 robots. Its default world
is 1024 x 1024 cells with 32 Gaussian features; ours is ``descswarm bench``'s ``grid1024``
(1024 x 1024 cells, 32 agents, 50 polygon obstacles, collision avoidance, fast path).

The two run in alternating processes (``--repeat`` times, the machine is noisy), each timing
``--blocks`` blocks of ``--steps`` steps after a warm-up; printed: wall and CPU ms per step of
each block, medians, and the ratio CoverageControl / ours (above 1: ours is faster).

CoverageControl's package ``__init__`` imports torch, torch_geometric and torchvision for its
learning parts; this script needs only its compiled core, so when that import fails it loads
``coverage_control._core`` alone. Without CUDA the core prints a CUDA error once and runs on
the CPU. CoverageControl may live in another virtual environment: ``--cc-python`` is that
environment's interpreter::

    python -m venv /tmp/ccvenv && /tmp/ccvenv/bin/pip install coverage_control
    python benchmarks/coverage_control.py --cc-python /tmp/ccvenv/bin/python
"""

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

CC_WORKER = r"""
import json, sys, time, types
steps, blocks = int(sys.argv[1]), int(sys.argv[2])
try:
    from coverage_control import _core as C
except ImportError:  # its __init__ needs torch & co.; the core does not
    import importlib.util
    spec = importlib.util.find_spec("coverage_control")
    if spec is None:
        raise SystemExit("coverage_control is not installed in " + sys.executable)
    pkg = types.ModuleType("coverage_control")
    pkg.__path__ = list(spec.submodule_search_locations)
    sys.modules["coverage_control"] = pkg
    from coverage_control import _core as C
p = C.Parameters()
assert p.pWorldMapSize == 1024 and p.pNumRobots == 32, (p.pWorldMapSize, p.pNumRobots)
env = C.CoverageSystem(p)
alg = C.ClairvoyantCVT(p, env)

def step():
    alg.ComputeActions()
    if env.StepActions(alg.GetActions()):
        raise SystemExit("CoverageControl: StepActions reported an error")

for _ in range(5):
    step()
block_ms = __import__("runpy").run_path(sys.argv[-1])["block_ms"]  # _timing.py
cpu, wall = block_ms(step, steps, blocks)
print(json.dumps({"cpu_ms": cpu, "wall_ms": wall}))
"""

OURS_WORKER = r"""
import json, sys, time
from descswarm_geo.bench import build, warm_up
from descswarm_geo.simulation import Simulation
steps, blocks = int(sys.argv[1]), int(sys.argv[2])
warm_up()
sim = Simulation(build("grid1024"), fast=True)
for _ in range(5):
    sim.step()
block_ms = __import__("runpy").run_path(sys.argv[-1])["block_ms"]  # _timing.py
cpu, wall = block_ms(sim.step, steps, blocks)
print(json.dumps({"cpu_ms": cpu, "wall_ms": wall}))
"""


def _run(python, code, steps, blocks):
    timing = str(Path(__file__).resolve().parent / "_timing.py")
    out = subprocess.run([python, "-c", code, str(steps), str(blocks), timing],
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{python}: the worker failed:\n{out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cc-python", default=sys.executable,
                   help="the Python interpreter that has coverage_control (default: this one)")
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--blocks", type=int, default=3)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    runs = {"CoverageControl ClairvoyantCVT": [], "descswarm grid1024": []}
    for _ in range(a.repeat):
        for name, python, code in (("CoverageControl ClairvoyantCVT", a.cc_python, CC_WORKER),
                                   ("descswarm grid1024", sys.executable, OURS_WORKER)):
            r = _run(python, code, a.steps, a.blocks)
            runs[name].append(r)
            print(f"{name}: wall ms/step {[round(x, 2) for x in r['wall_ms']]} "
                  f"cpu {[round(x, 2) for x in r['cpu_ms']]}", flush=True)
    med = {name: {key: statistics.median(x for r in rs for x in r[key])
                  for key in ("wall_ms", "cpu_ms")} for name, rs in runs.items()}
    cc, ours = med["CoverageControl ClairvoyantCVT"], med["descswarm grid1024"]
    print(json.dumps({"median": med,
                      "ratio_wall": cc["wall_ms"] / ours["wall_ms"],
                      "ratio_cpu": cc["cpu_ms"] / ours["cpu_ms"]}))


if __name__ == "__main__":
    main()
