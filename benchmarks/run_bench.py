"""Run ``descswarm bench`` (all scenarios by default) and write ``bench.json``.

Same as the command line ``descswarm bench``; kept here so that the benchmark
can be run from a checkout without installing the entry point::

    python benchmarks/run_bench.py --scenarios grid1024,mesh3d --out bench.json
"""

import argparse
import sys


def main(argv=None):
    from descswarm_geo.bench import main as bench_main

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", default="all", help="comma-separated names, or 'all'")
    p.add_argument("--steps", type=int, default=None, help="timed steps per scenario")
    p.add_argument("--out", default="bench.json", help="JSON output file")
    p.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    return bench_main(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
