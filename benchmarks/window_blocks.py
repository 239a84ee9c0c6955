"""The window pass row by row against sub-blocks of rows, on one captured step of a scenario.

Runs a benchmark scenario on the fast path for a few steps, captures the arguments of the
largest ``window_pass`` call of the next step, then times that call row by row
(``block=None``) and in sub-blocks of each ``--blocks`` size, alternating, and checks that
every variant gives the same bits (cost change, u_task partials and error field). A
Gaussian-only swarm is needed (the sub-block pass has no sigmoid rows); ``--agents N`` keeps
the scenario's first N agents. Prints the table bytes a row reads (what
``fast.BLOCK_MIN_BYTES`` is compared with) and min / median ms per variant::

    NUMBA_NUM_THREADS=1 python benchmarks/window_blocks.py agents1000
    NUMBA_NUM_THREADS=1 python benchmarks/window_blocks.py agents1000 --agents 250
    python benchmarks/window_blocks.py grid1024 --blocks 4,8 --reps 40
"""

import argparse
import time

import numpy as np


def capture(name, agents, realmap):
    from descswarm_geo import _kernels
    from descswarm_geo.bench import build, warm_up
    from descswarm_geo.simulation import Simulation

    warm_up()
    sc = build(name, realmap=realmap) if realmap else build(name)
    if agents:
        sc.descriptors = sc.descriptors[:agents]
        sc.initial_states = sc.initial_states[:agents]
    sim = Simulation(sc, fast=True)
    for _ in range(4):
        sim.step()
    calls, original = [], _kernels.window_pass

    def spy(*args):
        cells = args[0]
        calls.append((cells._replace(error=cells.error.copy()),) + args[1:])
        return original(*args)

    _kernels.window_pass = spy
    try:
        sim.step()
    finally:
        _kernels.window_pass = original
    return max(calls, key=lambda a: a[2].entries.shape[0])


def main(argv=None):
    from descswarm_geo import _kernels
    from descswarm_geo._kernel_args import RowLists
    from descswarm_geo.bench import SCENARIOS
    from descswarm_geo.fast import table_bytes_per_row

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", choices=SCENARIOS)
    p.add_argument("--agents", type=int, default=0, help="keep the first N agents")
    p.add_argument("--blocks", default="4,8,16", help="sub-block sizes, comma-separated")
    p.add_argument("--reps", type=int, default=7)
    p.add_argument("--realmap", default=None, metavar="PATH")
    a = p.parse_args(argv)
    args = capture(a.scenario, a.agents, a.realmap)
    if args[9] is not None:
        p.error(f"{a.scenario}: the sub-block pass is for Gaussian-only swarms")
    rl, old, new = args[2], args[4], args[5]
    if rl.rank.size == 0:  # the row-by-row pass got no rank: build it as fast.py does
        empty_o = np.any(old.hi <= old.lo, axis=1)
        empty_n = np.any(new.hi <= new.lo, axis=1)
        key = np.where(empty_o, new.lo[:, 2],
                       np.where(empty_n, old.lo[:, 2], np.minimum(old.lo[:, 2], new.lo[:, 2])))
        order = np.argsort(key, kind="stable").astype(np.int64)
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        rl = RowLists(rl.rows, rl.ptr, rl.entries, rl.maxcount, rank)
    base = (args[0], args[1], rl) + tuple(args[3:10])
    per_row = rl.entries.shape[0] / max(rl.rows.shape[0], 1)
    print(f"{a.scenario}: {old.lo.shape[0]} entries, {per_row:.1f} a row, "
          f"{table_bytes_per_row(new, rl.rows.size) / 1024:.0f} KB of tables a row")
    variants = {"row by row": None}
    variants.update({f"blocks of {b}": b for b in map(int, a.blocks.split(","))})

    def run(block):
        cells = base[0]._replace(error=base[0].error.copy())
        t = time.perf_counter()
        dJ, U = _kernels.window_pass(cells, *base[1:], block)
        return time.perf_counter() - t, (dJ, U, cells.error)

    ref = run(None)[1]
    for name, block in variants.items():
        out = run(block)[1]
        same = all(np.array_equal(x, y) for x, y in zip(out, ref))
        print(f"  {name}: {'same bits' if same else 'DIFFERENT BITS'}")
    times = {name: [] for name in variants}
    for _ in range(a.reps):
        for name, block in variants.items():
            times[name].append(run(block)[0])
    for name, ts in times.items():
        ts.sort()
        print(f"  {name:14s} min {1e3 * ts[0]:8.2f} ms  median {1e3 * ts[len(ts) // 2]:8.2f} ms")


if __name__ == "__main__":
    main()
