"""The named arguments of the numba kernels (:mod:`descswarm_geo._kernels`), private.

Plain named tuples: building them needs no numba, and numba compiles a
kernel once per combination of their field types.
"""

from collections import namedtuple

__all__ = ["NCHUNK", "Agents", "Cells", "Demand", "Layout", "Masks", "RowLists", "Windows"]

# No fast-math flags: IEEE arithmetic, evaluated in the order written, so that a kernel gives
# the same bits however numba built it (docs/outputs.md, "Reproducibility").  numba links a
# kernel's callees (a prange loop's body among them) into the kernel's module and optimises it
# again: the process that compiled them runs the callee optimised once, a process that loads
# the kernel from the cache runs the copy optimised twice.  With "reassoc"/"contract" LLVM
# regrouped sums and fused multiply-adds differently in the two (fig3: J 41.1213 vs 41.1462).
_SERIAL = {"cache": True, "error_model": "numpy", "nogil": True}
_PARALLEL = dict(_SERIAL, parallel=True)

#: work chunks of the parallel kernels (fixed, so results do not depend on the thread count)
NCHUNK = 16

# ------------------------------------------------------------- arguments
#: the per-cell fields of the grid (G,) a pass reads and updates, and the weight's clip levels
#: (eqs. 12-15): error ``e = d* - D - d_obs`` (updated in place), known-obstacle flags,
#: importance sigma (``has_importance`` False: a dummy (1,) array, sigma = 1)
Cells = namedtuple("Cells", "error on_obstacle importance has_importance clip_free clip_obstacle")
#: the grid in the 3-axis layout: rows ``n0 * n1``, ``n2`` cells per row, first cell centre
#: ``lo + step / 2`` per axis (3,), ``dim`` the grid's own dimension (2 or 3)
Layout = namedtuple("Layout", "n1 n2 lo step dim")
#: :func:`build_rows`' output: the rows crossed (increasing flat row indices), per row the
#: entries crossing it (``entries[ptr[j]:ptr[j + 1]]``), the largest count of a row; and each
#: entry's position in the order the lists follow (``rank``, (E,))
RowLists = namedtuple("RowLists", "rows ptr entries maxcount rank")
#: one side (old or new) of every entry: boxes ``[lo, hi)`` (E, 3), the offsets of their
#: per-axis Gaussian tables (E, 3), the agent states (E, 4), and the tables themselves
#: (``table``: exp(-d^2 / (2 sigma^2)), ``dtable``: d; only the new side's dtable is read);
#: for the sigmoid kinds, the offset (E,) of each entry's box (C order) in ``values``, the
#: descriptor's value on the window's cells: the new side's is written, the old side's (the
#: previous call's new side) read, so a window leaves without evaluating its descriptor again
Windows = namedtuple("Windows", "lo hi table_offset state table dtable value_offset values")
#: per agent (N,): support radius, descriptor kind code and KERNEL_PARAMS record
Agents = namedtuple("Agents", "radius kind params")
#: the obstacle masks Q_obs^k as CSR (K rows over the G cells)
Masks = namedtuple("Masks", "indptr indices")
#: the demand of a task: a (G,) field (``has_field``) or one value for every cell
Demand = namedtuple("Demand", "field has_field value")
