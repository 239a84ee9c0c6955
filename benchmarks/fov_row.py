"""Nanoseconds per cell of the 2-D field-of-view row kernel (``_sigmoid_kernels._fov_row2``).

Evaluates the rows of one 540 x 540 window (the issue's sensor: range 2 m, steepness 4,
90 degrees, angular steepness 8, on 0.03 m cells) from a jitted loop, so that no Python
call is timed, and prints the best of ``--repeat`` passes. To compare two trees, run it
once per tree, alternating (the machine is noisy)::

    python benchmarks/fov_row.py
    PYTHONPATH=/path/to/other/tree python benchmarks/fov_row.py
"""

import argparse
import math
import time

import numba as nb
import numpy as np


def main(argv=None):
    import descswarm_geo
    from descswarm_geo import _sigmoid_kernels as sk
    from descswarm_geo.descriptors import KERNEL_PARAMS, SigmoidFOV

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cells", type=int, default=540, help="window side, cells")
    p.add_argument("--repeat", type=int, default=15)
    a = p.parse_args(argv)
    desc = SigmoidFOV(peak=1.0, range=2.0, steepness=4.0, fov=math.pi / 2,
                      angular_steepness=8.0)
    params = np.zeros(1, dtype=KERNEL_PARAMS)
    for name, value in desc.kernel_params().items():
        params[0][name] = value
    row = sk._fov_row2

    @nb.njit(cache=False)
    def window(values, g1, g2, gh, par, st, lo2, step2):
        for r in range(values.shape[0]):
            row(values[r], g1, g2, gh, 0, par, st, lo2 + r * step2 + 0.013, lo2, step2)

    n = a.cells
    out = np.zeros((n, n)), np.zeros(n), np.zeros(n), np.zeros(n)
    st = np.array([0.0, 5.0, 5.0, 0.3])
    args = (*out, params[0], st, -3.0, 0.03)
    window(*args)
    best = math.inf
    for _ in range(a.repeat):
        t = time.perf_counter()
        window(*args)
        best = min(best, time.perf_counter() - t)
    print(f"{descswarm_geo.__file__}: {1e9 * best / (n * n):.2f} ns per cell "
          f"(best of {a.repeat} passes over {n} x {n} cells)")


if __name__ == "__main__":
    main()
