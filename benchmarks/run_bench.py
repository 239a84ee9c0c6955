"""Run ``descswarm bench`` (all scenarios by default) and write ``bench.json``.

Same as the command line ``descswarm bench``; kept here so that the benchmark
can be run from a checkout without installing the entry point::

    python benchmarks/run_bench.py --scenarios grid1024,mesh3d --out bench.json
    python benchmarks/run_bench.py --realmap ../shared/data/realmaps --out bench.json
    python benchmarks/run_bench.py --scenarios agents1000 --window-tol 1e-7 --out tight.json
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
    p.add_argument(
        "--realmap",
        default=None,
        metavar="PATH",
        help="ROS map of the realmap scenario: a map_server .yaml, or a folder searched for "
        "the largest one (e.g. ../shared/data/realmaps; without it the scenario is skipped)",
    )
    p.add_argument("--window-tol", type=float, default=None, dest="window_tol",
                   help="fast path's window_tol (default: the controller's, 1e-10); the agreement "
                        "check against the full grid still applies")
    return bench_main(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
