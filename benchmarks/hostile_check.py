"""Hostile inputs of every family of issue 15, each run by the CLI under an 8 GiB address space.

Not a timed test: a check to run by hand after changing a loader, a limit or an output path::

    PYTHONPATH=$PWD python benchmarks/hostile_check.py [--limit-gib 8] [--only NAME...]

Each case runs ``descswarm ...`` in a fresh subprocess with ``RLIMIT_AS`` set, in a scratch
directory, and passes when the exit code is one it may be (0, 2 or 3, or the case's own), stderr
holds no ``Traceback``, neither output echoes a marker planted in the environment, nothing is
written outside the scratch directory's ``out*`` paths, and it ends within 60 s.  Prints a table
and exits 1 if any case fails.  The cheap cases are also tests (``tests/test_budget.py``,
``tests/test_hostile_parsing.py``, ``tests/test_output_safety.py`` ...).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = "hostile-marker-5f3a9c"  # planted in the environment: no output may contain it
LIMITED = textwrap.dedent("""
    import resource, sys
    limit = int(sys.argv[1])
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    from descswarm_geo.cli import main
    sys.exit(main(sys.argv[2:]))
""")

AGENT = "agents:\n  - position: [1.5, 0.5]\n    descriptor: {type: gaussian, sigma: 1.0}\n"
SMALL = "version: 1\ndomain: {bounds: [[0, 0], [10, 10]], resolution: 0.5}\n"
QUICK = SMALL + AGENT + "simulation: {steps: 5}\n"
ROS = ("image: {image}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
       "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def _png(width, height, rows: bytes, *, bits=1):
    """A grey PNG of ``height`` rows (each ``rows`` bytes, filter byte included)."""
    import struct

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    head = struct.pack(">IIBBBBB", width, height, bits, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(rows, 9))
            + chunk(b"IEND", b""))


def _checker_png(n):
    row_a = b"\x00" + bytes([0b01010101]) * (n // 8)
    row_b = b"\x00" + bytes([0b10101010]) * (n // 8)
    return _png(n, n, (row_a + row_b) * (n // 2))


def _checker_map(n):
    rows = ["".join("@" if (r + c) % 2 else "." for c in range(n)) for r in range(n)]
    return f"type octile\nheight {n}\nwidth {n}\nmap\n" + "\n".join(rows) + "\n"


def _deep(n):
    return "[" * n + "]" * n


def _laughs(levels=9):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]")
    return "\n".join(lines) + f"\nbomb: *a{levels - 1}\n"


def cases():
    """``(name, family, files {name: text or bytes}, argv, allowed exit codes)``."""
    run = ["run", "--no-plots", "--quiet", "--out", "out"]
    ok23 = {2, 3}
    yield ("deep map", "bounded parsing", {"m.yaml": QUICK + "x: " + _deep(100_000)},
           ["validate", "m.yaml"], {2})
    yield ("deep ROS yaml", "bounded parsing",
           {"r.yaml": "image: m.pgm\nresolution: 0.1\norigin: " + _deep(100_000),
            "m.yaml": "version: 1\nobstacles:\n  - occupancy: r.yaml\n" + AGENT},
           ["validate", "m.yaml"], {2})
    yield ("deep GeoJSON", "bounded parsing",
           {"g.geojson": '{"features": ' + _deep(100_000) + "}",
            "m.yaml": SMALL + "obstacles:\n  - geojson: g.geojson\n" + AGENT},
           ["validate", "m.yaml"], {2})
    yield ("alias bomb (run)", "bounded parsing", {"m.yaml": QUICK + _laughs()},
           run + ["m.yaml"], {2})
    yield ("alias bomb (sweep)", "bounded parsing", {"m.yaml": QUICK + _laughs()},
           ["sweep", "m.yaml", "--out", "out", "--seeds", "0..3", "--quiet"], {2})
    yield ("recursive --set alias", "bounded parsing", {"m.yaml": QUICK},
           run + ["m.yaml", "--set", "controller.beta=&a [*a]"], {2})
    yield ("duplicate key", "bounded parsing",
           {"m.yaml": QUICK + "controller: {beta: 1}\ncontroller: {beta: 2}\n"},
           ["validate", "m.yaml"], {2})
    big2 = "version: 1\ndomain: {bounds: [[0, 0], [1.0e+9, 1.0e+9]], resolution: 1.0e-9}\n"
    big3 = ("version: 1\ndomain: {bounds: [[-1.0e+9, -1.0e+9, -1.0e+9], [1.0e+9, 1.0e+9, "
            "1.0e+9]], resolution: 1.0e-9}\nagents:\n  - position: [1, 1, 1]\n"
            "    descriptor: {type: gaussian, sigma: 1.0}\n")
    yield ("grid wraps 2^64 (2-D)", "sizes", {"m.yaml": big2 + AGENT}, run + ["m.yaml"], {3})
    yield ("grid wraps 2^64 (3-D)", "sizes", {"m.yaml": big3}, run + ["m.yaml"], {3})
    yield ("random count 1e9", "sizes",
           {"m.yaml": SMALL + "agents:\n  - random: {count: 1000000000, region: "
            "{box: {min: [0, 0], max: [10, 10]}}}\n    descriptor: {type: gaussian, sigma: 1.0}\n"},
           run + ["m.yaml"], {3})
    yield ("1e5 random with collision, too many", "sizes",
           {"m.yaml": SMALL + "agents:\n  - random: {count: 100000, region: "
            "{box: {min: [0, 0], max: [10, 10]}}}\n    descriptor: {type: gaussian, sigma: 1.0}\n"
            "controller:\n  collision: {omega: 1.0, r: 0.2, R: 1.0, D: 1.5, d: 2.0}\n"},
           run + ["m.yaml"], ok23)  # 3: the records of 1e5 agents come first
    yield ("1e5 random with collision, fits", "sizes",
           {"m.yaml": "version: 1\ndomain: {bounds: [[0, 0], [1000, 1000]], resolution: 10}\n"
            "agents:\n  - random: {count: 100000, region: "
            "{box: {min: [0, 0], max: [1000, 1000]}}}\n"
            "    descriptor: {type: gaussian, sigma: 1.0}\n"
            "controller:\n  collision: {omega: 1.0, r: 1.0, R: 2.0, D: 3.0, d: 4.0}\n"},
           ["validate", "m.yaml"], {0})
    yield ("checkerboard PNG 1000x1000", "sizes",
           {"c.png": _checker_png(1000), "r.yaml": ROS.format(image="c.png"),
            "m.yaml": "version: 1\nobstacles:\n  - occupancy: r.yaml\n" + AGENT},
           run + ["m.yaml"], ok23)
    yield ("checkerboard PNG 4000x4000", "sizes",
           {"c.png": _checker_png(4000), "r.yaml": ROS.format(image="c.png"),
            "m.yaml": "version: 1\nobstacles:\n  - occupancy: r.yaml\n" + AGENT},
           run + ["m.yaml"], ok23)
    yield ("PNG header 60000x60000", "sizes",
           {"c.png": _png(60000, 60000, b"\x00" + b"\x00" * 7500), "r.yaml": ROS.format(
               image="c.png"),
            "m.yaml": "version: 1\nobstacles:\n  - occupancy: r.yaml\n" + AGENT},
           run + ["m.yaml"], ok23)
    yield ("checkerboard MovingAI 300x300", "sizes",
           {"c.map": _checker_map(300),
            "m.yaml": "version: 1\nobstacles:\n  - movingai: c.map\n" + AGENT},
           run + ["m.yaml"], ok23)
    yield ("sigma 1e-300", "numeric domains",
           {"m.yaml": SMALL + "agents:\n  - position: [1, 1]\n"
            "    descriptor: {type: gaussian, sigma: 1.0e-300}\n"}, run + ["m.yaml"], {2})
    yield ("beta and dt 1e300, guard off", "numeric domains",
           {"m.yaml": QUICK + "controller: {beta: 1.0e+300}\n"}, run + [
               "m.yaml", "--set", "simulation.dt=1.0e+300", "--set", "simulation.guard=false"],
           {2})
    yield ("ROS resolution 1e300", "numeric domains",
           {"c.png": _checker_png(8), "r.yaml": ROS.format(image="c.png").replace(
               "0.05", "1.0e+300"),
            "m.yaml": "version: 1\nobstacles:\n  - occupancy: r.yaml\n" + AGENT},
           ["validate", "m.yaml"], {2})
    yield ("MovingAI at /proc/self/environ", "no echo",
           {"m.yaml": SMALL + "obstacles:\n  - movingai: /proc/self/environ\n" + AGENT},
           run + ["m.yaml"], {2})
    yield ("occupancy at /etc/passwd", "no echo",
           {"m.yaml": SMALL + "obstacles:\n  - occupancy: /etc/passwd\n" + AGENT},
           run + ["m.yaml"], {2})
    yield ("environment copied into a map", "no echo",
           {"m.yaml": SMALL + "obstacles:\n  - movingai: env.map\n" + AGENT,
            "env.map": f"type octile\nheight 1\nwidth 3\nmap\n{MARKER}\n"},
           run + ["m.yaml"], {2})
    yield ("name ../../x", "output safety", {"m.yaml": QUICK + "name: ../../x\n"},
           ["run", "--no-plots", "--quiet", "m.yaml"], {0})
    yield ("name with NUL", "output safety", {"m.yaml": QUICK + 'name: "a\\0b"\n'},
           ["run", "--no-plots", "--quiet", "m.yaml"], {0, 2})
    yield ("--out is a file", "output safety", {"m.yaml": QUICK, "out": "x"},
           run + ["m.yaml"], {2})
    yield ("--out under a file", "output safety", {"m.yaml": QUICK, "out": "x"},
           ["run", "--no-plots", "--out", "out/sub", "m.yaml"], {2})
    yield ("broken npz", "damaged runs",
           {"out/trajectory.npz": b"PK\x03\x04 broken", "out/metrics.json": "{}"},
           ["plot", "out"], {2})
    yield ("tagged resolved.yaml", "damaged runs",
           {"out/resolved.yaml": "!!python/object/apply:os.system [echo hi]\n"},
           ["plot", "out"], {2})
    yield ("alias bomb in resolved.yaml", "damaged runs",
           {"out/resolved.yaml": _laughs()}, ["plot", "out"], {2})
    yield ("corrupt parquet", "damaged runs", {"out/results.parquet": b"PAR1 not really"},
           ["sweep-report", "out"], {2})
    yield ("--seed -1", "CLI values", {"m.yaml": QUICK}, run + ["m.yaml", "--seed", "-1"], {2})
    yield ("--seeds 0..1e11", "CLI values", {"m.yaml": QUICK},
           ["sweep", "m.yaml", "--out", "out", "--seeds", "0..100000000000"], {2})
    yield ("--scheduler notaurl!!", "CLI values", {"m.yaml": QUICK},
           ["sweep", "m.yaml", "--out", "out", "--scheduler", "notaurl!!"], {2})


def _snapshot(d: Path):
    return {p for p in d.rglob("*") if not p.relative_to(d).parts[0].startswith(("out", "runs"))}


def _around(scratch: Path):
    """Entries beside the case directories, and beside the scratch directory."""
    return set(scratch.parent.iterdir()) | {p for p in scratch.iterdir()
                                            if not p.name.startswith("hostile-")}


def check(case, limit, scratch):
    name, family, files, argv, allowed = case
    d = Path(tempfile.mkdtemp(prefix="hostile-", dir=scratch))
    for rel, content in files.items():
        p = d / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
    before = _snapshot(d)
    around = _around(scratch)
    env = dict(os.environ, PYTHONPATH=str(ROOT), HOSTILE_MARKER=MARKER)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", LIMITED, str(limit), *argv], cwd=d, env=env,
                              capture_output=True, text=True, timeout=120, check=False)
        code, out, err = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired:
        code, out, err = "timeout", "", ""
    wall = time.perf_counter() - t0
    problems = []
    if code not in allowed:
        problems.append(f"exit {code}, expected {sorted(allowed)}")
    if "Traceback" in err:
        problems.append("traceback")
    if MARKER in out or MARKER in err:
        problems.append("echoes the environment")
    if wall >= 60:
        problems.append(f"{wall:.0f} s")
    extra = sorted(str(p.relative_to(d)) for p in _snapshot(d) - before)
    extra += [str(p) for p in _around(scratch) - around]
    if extra:
        problems.append(f"wrote {extra[:3]}")
    last = (err.strip().splitlines() or [""])[-1][:110]
    return name, family, code, wall, problems, last


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit-gib", type=float, default=8.0)
    ap.add_argument("--only", nargs="*", help="run only cases whose name contains one of these")
    args = ap.parse_args(argv)
    limit = int(args.limit_gib * 2**30)
    scratch = Path(tempfile.mkdtemp(prefix="hostile-check-")) / "scratch"
    scratch.mkdir()
    failed = 0
    print(f"{'case':40s} {'family':16s} {'exit':>5s} {'s':>6s}  result")
    for case in cases():
        if args.only and not any(s in case[0] for s in args.only):
            continue
        name, family, code, wall, problems, last = check(case, limit, scratch)
        failed += bool(problems)
        verdict = "ok" if not problems else "FAIL: " + "; ".join(problems)
        print(f"{name:40s} {family:16s} {code!s:>5s} {wall:6.1f}  {verdict}", flush=True)
        if problems and last:
            print(f"{'':40s} {last}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
