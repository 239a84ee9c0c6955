"""Row-level pieces of :func:`descswarm_geo._kernels.window_pass` (private, numba).

The window pass runs, on each row it visits, these helpers, all inlined into it: the runs of
an entry's window on the row (:func:`_span`, the arithmetic of
:func:`descswarm_geo.grid._ball_mask`), their union (:func:`_sort_merge`), the Gaussian
coverage change (:func:`_gauss_move`), the error and weight update (:func:`_vupdate`) and
the task term's row sums, written as explicit vector code in a fixed order
(:func:`_vector_sums`: ``_vdot``, ``_vdot2``, ``_vdot3``).  Every
operation is plain IEEE arithmetic (no fast-math), so compiled and cached kernels give the same
bits (``docs/fast-path.md``).  numba keys ``window_pass``'s cache on the text of its own file,
which records a hash of this one (``ROW_KERNELS_SHA256``; ``tests/test_kernel_cache.py``).
"""

from __future__ import annotations

import math

import numba as nb
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ._kernel_args import _SERIAL


@nb.njit(inline="always", **_SERIAL)
def _sort_merge(sp0, sp1, ns):
    """Sort runs ``[sp0, sp1)`` by start (insertion sort: the lists come nearly sorted), merge
    them."""
    for i in range(1, ns):
        a = sp0[i]
        b = sp1[i]
        j = i - 1
        while j >= 0 and sp0[j] > a:
            sp0[j + 1] = sp0[j]
            sp1[j + 1] = sp1[j]
            j -= 1
        sp0[j + 1] = a
        sp1[j + 1] = b
    m = 0
    for i in range(ns):
        if m > 0 and sp0[i] <= sp1[m - 1]:
            sp1[m - 1] = max(sp1[m - 1], sp1[i])
        else:
            sp0[m] = sp0[i]
            sp1[m] = sp1[i]
            m += 1
    return m


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (``llvm.fma``): an IEEE operation, not a fast-math licence, so it
    gives the same bits however the kernel is optimised (one instruction where the CPU has FMA)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


# The inner loops run over slices from index 0: numba then knows that the
# indices are non-negative (no wrap-around test), and LLVM vectorises them.
@nb.njit(inline="always", **_SERIAL)
def _axpy(buf, tab, a):
    for c in range(buf.shape[0]):
        buf[c] = _fma(a, tab[c], buf[c])


@nb.njit(inline="always", **_SERIAL)
def _axpy2(buf, tn, an, to, ao):
    for c in range(buf.shape[0]):
        buf[c] = _fma(an, tn[c], _fma(-ao, to[c], buf[c]))


#: cells per group of the vector loops: cell c goes to lane c mod GROUP of the accumulators
GROUP = 8
#: lanes of each vector accumulator and the number of accumulators (LANES * ACCUMULATORS =
#: GROUP).  The order of the operations, and so the bits, depend on GROUP alone: 8 x 1 and
#: 4 x 2 give the same numbers.  <8 x double> is one register where LLVM uses 512-bit vectors
#: (AVX-512 on znver5: the task term's sums 0.156 -> 0.119 ns a cell against 4 x 2) and two
#: 256-bit ones on AVX2 machines (4 x 2 as written out)
LANES = 8
ACCUMULATORS = 1


def _lane_tree(builder, accs):
    """The sum of the GROUP lanes of the accumulators ``accs`` (lane ``g = u LANES + k`` is
    lane k of ``accs[u]``) in a fixed tree: ``h_k = g_k + g_(k+4)``, then ``(h_0 + h_1) + (h_2 +
    h_3)``."""
    i32 = ir.IntType(32)
    g = [builder.extract_element(builder.load(a), ir.Constant(i32, k))
         for a in accs for k in range(LANES)]
    assert len(g) == GROUP == 8
    h = [builder.fadd(g[k], g[k + 4]) for k in range(4)]
    return builder.fadd(builder.fadd(h[0], h[1]), builder.fadd(h[2], h[3]))


def _splat(builder, x):
    """The double IR value ``x`` in every lane of a ``<LANES x double>`` vector."""
    v = ir.Constant(ir.VectorType(ir.DoubleType(), LANES), ir.Undefined)
    for lane in range(LANES):
        v = builder.insert_element(v, x, ir.Constant(ir.IntType(32), lane))
    return v


def _vector_sums(builder, arrays, products, shifts=None):
    """IR of ``sum_c prod_k arrays[k][c]`` for each ``products`` entry (tuples of array indices
    into ``arrays``, the first factor ``arrays[0]`` shared), with the cell ``c`` in lane ``c mod
    GROUP`` of the vector accumulators, the lanes added in a fixed tree (:func:`_lane_tree`),
    then the cells beyond the last whole group one by one: a fixed order of IEEE operations, so the
    same bits however LLVM schedules them (fast-math's reassociation is not needed to vectorise
    a sum written this way).  ``shifts`` ``{k: y}`` (a float64 IR value) makes factor ``k``
    ``arrays[k][c] - y``."""
    dbl = ir.DoubleType()
    vec = ir.VectorType(dbl, LANES)
    n = builder.extract_value(arrays[0].shape, 0)
    intp = n.type
    group = GROUP
    vfma = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(vec, [vec, vec, vec]), f"llvm.fma.v{LANES}f64")
    zero = ir.Constant(vec, [0.0] * LANES)
    shifts = shifts or {}
    splat = {k: _splat(builder, y) for k, y in shifts.items()}
    accs = [[cgutils.alloca_once_value(builder, zero) for _ in range(ACCUMULATORS)]
            for _ in products]
    tails = [cgutils.alloca_once_value(builder, ir.Constant(dbl, 0.0)) for _ in products]
    ngroups = builder.udiv(n, ir.Constant(intp, group))

    def term(load, acc, factors, fma):
        """``acc + prod factors`` (the last product as one fused multiply-add)."""
        x = load(factors[0])
        for k in factors[1:-1]:
            x = builder.fmul(x, load(k))
        if len(factors) == 1:
            return builder.fadd(builder.load(acc), x)
        return fma(x, load(factors[-1]), builder.load(acc))

    with cgutils.for_range(builder, ngroups) as loop:
        first = builder.mul(loop.index, ir.Constant(intp, group))
        for u in range(ACCUMULATORS):
            c = builder.add(first, ir.Constant(intp, LANES * u))
            cache = {}

            def load(k, c=c, cache=cache):
                if k not in cache:
                    ptr = builder.bitcast(builder.gep(arrays[k].data, [c]), vec.as_pointer())
                    cache[k] = builder.load(ptr, align=8)
                    if k in splat:
                        cache[k] = builder.fsub(cache[k], splat[k])
                return cache[k]

            for q, factors in enumerate(products):
                builder.store(
                    term(load, accs[q][u], factors, lambda x, y, z: builder.call(vfma, [x, y, z])),
                    accs[q][u])
    start = builder.mul(ngroups, ir.Constant(intp, group))
    with cgutils.for_range(builder, builder.sub(n, start)) as loop:
        c = builder.add(start, loop.index)
        cache = {}

        def load1(k, c=c, cache=cache):
            if k not in cache:
                cache[k] = builder.load(builder.gep(arrays[k].data, [c]))
                if k in shifts:
                    cache[k] = builder.fsub(cache[k], shifts[k])
            return cache[k]

        for q, factors in enumerate(products):
            builder.store(term(load1, tails[q], factors, builder.fma), tails[q])
    return [builder.fadd(_lane_tree(builder, accs[q]), builder.load(tails[q]))
            for q in range(len(products))]


def _contiguous_rows(*args):
    return all(isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"
               and a.dtype == types.float64 for a in args)


@intrinsic
def _vdot2(typingctx, w, tab, x, y):
    """``(sum w tab, sum w tab (x - y))`` over three equally long contiguous float64 rows and a
    float ``y``, as :func:`_vector_sums` orders it."""
    if not (_contiguous_rows(w, tab, x) and isinstance(y, types.Float)):
        return None
    sig = types.UniTuple(types.float64, 2)(w, tab, x, types.float64)

    def codegen(context, builder, signature, args):
        arrays = [context.make_array(t)(context, builder, v)
                  for t, v in zip(signature.args[:3], args[:3])]
        sums = _vector_sums(builder, arrays, [(0, 1), (0, 1, 2)], {2: args[3]})
        return context.make_tuple(builder, signature.return_type, sums)

    return sig, codegen


@intrinsic
def _vdot3(typingctx, w, a, b, c):
    """``(sum w a, sum w b, sum w c)`` over four equally long contiguous float64 rows, as
    :func:`_vector_sums` orders it."""
    if not _contiguous_rows(w, a, b, c):
        return None
    sig = types.UniTuple(types.float64, 3)(w, a, b, c)

    def codegen(context, builder, signature, args):
        arrays = [context.make_array(t)(context, builder, v) for t, v in zip(signature.args, args)]
        sums = _vector_sums(builder, arrays, [(0, 1), (0, 2), (0, 3)])
        return context.make_tuple(builder, signature.return_type, sums)

    return sig, codegen


@intrinsic
def _vdot(typingctx, w, a):
    """``sum w a`` over two equally long contiguous float64 rows, as :func:`_vector_sums`
    orders it."""
    if not _contiguous_rows(w, a):
        return None
    sig = types.float64(w, a)

    def codegen(context, builder, signature, args):
        arrays = [context.make_array(t)(context, builder, v) for t, v in zip(signature.args, args)]
        return _vector_sums(builder, arrays, [(0, 1)])[0]

    return sig, codegen


def _update_ir(context, builder, sig, args, has_imp):
    """IR of :func:`_vupdate` (``has_imp`` False) or :func:`_vupdate_imp`."""
    dbl = ir.DoubleType()
    vec = ir.VectorType(dbl, LANES)
    names = ("e", "obst", "imp", "buf") if has_imp else ("e", "obst", "buf")
    arr = {k: context.make_array(t)(context, builder, v)
           for k, t, v in zip(names, sig.args, args)}
    gfree, gobs = args[len(names)], args[len(names) + 1]
    n = builder.extract_value(arr["buf"].shape, 0)
    intp = n.type
    group = GROUP

    def cells(load, store, gf, go, zero, two, zb, acc):
        """One cell (scalars) or LANES cells (vectors): update e and buf, add to acc (``zb``:
        a zero byte or vector of bytes, ``zero``, ``two``: 0.0 and 2.0, of the same shape)."""
        ee = load("e")
        on = builder.icmp_unsigned("!=", load("obst"), zb)
        g = builder.select(on, go, gf)
        fo = builder.select(builder.fcmp_ordered(">", ee, g), ee, g)  # max(g, ee)
        ee = builder.fsub(ee, load("buf"))
        pos = builder.fcmp_ordered(">", ee, g)
        fn = builder.select(pos, ee, g)
        store("e", ee)
        dj = builder.fsub(builder.fmul(fn, fn), builder.fmul(fo, fo))
        w = builder.select(pos, builder.fmul(two, ee), zero)
        if has_imp:
            iv = load("imp")
            dj = builder.fmul(dj, iv)
            w = builder.fmul(w, iv)
        store("buf", w)
        builder.store(builder.fadd(builder.load(acc), dj), acc)

    vzero = ir.Constant(vec, [0.0] * LANES)
    accs = [cgutils.alloca_once_value(builder, vzero) for _ in range(ACCUMULATORS)]
    tail = cgutils.alloca_once_value(builder, ir.Constant(dbl, 0.0))
    vgf, vgo = _splat(builder, gfree), _splat(builder, gobs)
    vtwo = _splat(builder, ir.Constant(dbl, 2.0))
    byte = ir.IntType(8)
    bvec = ir.VectorType(byte, LANES)
    ngroups = builder.udiv(n, ir.Constant(intp, group))
    with cgutils.for_range(builder, ngroups) as loop:
        first = builder.mul(loop.index, ir.Constant(intp, group))
        for u in range(ACCUMULATORS):
            c = builder.add(first, ir.Constant(intp, LANES * u))

            def vptr(k, c=c):
                ty = bvec if k == "obst" else vec
                return builder.bitcast(builder.gep(arr[k].data, [c]), ty.as_pointer())

            def vload(k, vptr=vptr):
                return builder.load(vptr(k), align=1 if k == "obst" else 8)

            def vstore(k, x, vptr=vptr):
                builder.store(x, vptr(k), align=8)

            cells(vload, vstore, vgf, vgo, vzero, vtwo, ir.Constant(bvec, [0] * LANES), accs[u])
    start = builder.mul(ngroups, ir.Constant(intp, group))
    with cgutils.for_range(builder, builder.sub(n, start)) as loop:
        c = builder.add(start, loop.index)

        def sload(k, c=c):
            return builder.load(builder.gep(arr[k].data, [c]))

        def sstore(k, x, c=c):
            builder.store(x, builder.gep(arr[k].data, [c]))

        cells(sload, sstore, gfree, gobs, ir.Constant(dbl, 0.0), ir.Constant(dbl, 2.0),
              ir.Constant(byte, 0), tail)
    return builder.fadd(_lane_tree(builder, accs), builder.load(tail))


def _update_args_ok(e, obst, buf, *imp):
    return (_contiguous_rows(e, buf, *imp) and isinstance(obst, types.Array) and obst.ndim == 1
            and obst.layout == "C" and obst.dtype == types.boolean)


@intrinsic
def _vupdate(typingctx, e, obst, buf, gfree, gobs):
    """Step (2) on one run (equally long contiguous slices; ``dv = buf``), cell by cell: ``g``
    the clip level (``gobs`` on known-obstacle cells, else ``gfree``), ``fo = max(g, e)``,
    ``e -= dv``, ``fn = max(g, e)``, ``buf = 2 e`` where ``e > g`` else 0 (w = f_e, dV and sigma
    left out); returns ``sum fn^2 - fo^2`` (the change of sum f), cell ``c`` in lane ``c mod
    GROUP`` of the vector accumulators, the lanes added in a fixed tree, the
    cells past the last whole group one by one: a fixed order of IEEE operations, vector code
    with no store but e and buf."""
    if not (_update_args_ok(e, obst, buf) and isinstance(gfree, types.Float)
            and isinstance(gobs, types.Float)):
        return None
    sig = types.float64(e, obst, buf, types.float64, types.float64)
    return sig, lambda context, builder, signature, args: _update_ir(
        context, builder, signature, args, False)


@intrinsic
def _vupdate_imp(typingctx, e, obst, imp, buf, gfree, gobs):
    """:func:`_vupdate` with the importance sigma: each cell's change of f and its weight
    times ``imp``."""
    if not (_update_args_ok(e, obst, buf, imp) and isinstance(gfree, types.Float)
            and isinstance(gobs, types.Float)):
        return None
    sig = types.float64(e, obst, imp, buf, types.float64, types.float64)
    return sig, lambda context, builder, signature, args: _update_ir(
        context, builder, signature, args, True)


@nb.njit(inline="always", **_SERIAL)
def _box_row(lo, hi, s, a0, a1):
    """Offset of row ``(a0, a1)``'s cell 0 in entry ``s``'s box ``[lo, hi)``, C order."""
    return ((a0 - lo[s, 0]) * (hi[s, 1] - lo[s, 1]) + (a1 - lo[s, 1])) * (hi[s, 2] - lo[s, 2]) - lo[
        s, 2
    ]


@nb.njit(inline="always", **_SERIAL)
def _in_rows(lo, hi, s, a0, a1):
    return hi[s, 2] > lo[s, 2] and lo[s, 0] <= a0 < hi[s, 0] and lo[s, 1] <= a1 < hi[s, 1]


# no fastmath here: the same arithmetic, rounded the same way, as grid._ball_mask, so that
# the exact controller and the kernels use the same cells.  fastmath=False must be explicit:
# a jitted function that leaves it unset inherits the flags of the kernel whose compilation
# first calls it (numba's Flags.inherit_if_not_set), and with window_pass's "contract"
# r^2 - d^2 became one fused multiply-add that drops cells exactly on the circle
@nb.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)
def _span(st, r, a0, a1, b0, b1, lo3, step3, dim):
    """Cells ``[c0, c1)`` of row ``(a0, a1)`` within ``r`` of the agent at ``st``, inside
    ``[b0, b1)``."""
    rem = r * r
    if dim == 3:
        d = (lo3[0] + (a0 + 0.5) * step3[0]) - st[0]
        rem = rem - d * d
    d = (lo3[1] + (a1 + 0.5) * step3[1]) - st[1]
    rem = rem - d * d
    if not rem >= 0.0:
        return b0, b0
    hw = math.sqrt(rem)
    first = math.ceil((st[2] - hw - lo3[2]) / step3[2] - 0.5 - 1e-9)
    last = math.floor((st[2] + hw - lo3[2]) / step3[2] - 0.5 + 1e-9)
    c0 = b0
    c1 = b1
    if first > c0:
        c0 = int(first)
    if last + 1.0 < c1:
        c1 = int(last) + 1
    return c0, max(c1, c0)


@nb.njit(inline="always", **_SERIAL)
def _entry_span(lo, hi, st, s, r, a0, a1, lo3, step3, dim, sp0, sp1, ns):
    """Run ``(c0, c1)`` of entry ``s``'s box ``[lo, hi)`` on row ``(a0, a1)`` (``(0, 0)`` if none),
    appended to the row's runs ``sp0, sp1`` (``ns`` of them so far) when not empty."""
    if not _in_rows(lo, hi, s, a0, a1):
        return 0, 0, ns
    c0, c1 = _span(st[s], r, a0, a1, lo[s, 2], hi[s, 2], lo3, step3, dim)
    if c1 > c0:
        sp0[ns] = c0
        sp1[ns] = c1
        ns += 1
    return c0, c1, ns


@nb.njit(inline="always", **_SERIAL)
def _gauss_move(buf, tab_old, oo, ob0, ob1, po, tab_new, no, nb0, nb1, pn):
    """``buf += pn t_new - po t_old`` on the old span ``[ob0, ob1)`` and the new one (either
    may be empty)."""
    c0 = max(ob0, nb0)
    c1 = min(ob1, nb1)
    if ob1 > ob0 and nb1 > nb0 and c0 < c1:
        _axpy2(buf[c0:c1], tab_new[no + c0 : no + c1], pn, tab_old[oo + c0 : oo + c1], po)
        if ob0 < c0:
            _axpy(buf[ob0:c0], tab_old[oo + ob0 : oo + c0], -po)
        if nb0 < c0:
            _axpy(buf[nb0:c0], tab_new[no + nb0 : no + c0], pn)
        if ob1 > c1:
            _axpy(buf[c1:ob1], tab_old[oo + c1 : oo + ob1], -po)
        if nb1 > c1:
            _axpy(buf[c1:nb1], tab_new[no + c1 : no + nb1], pn)
    else:
        if ob1 > ob0:
            _axpy(buf[ob0:ob1], tab_old[oo + ob0 : oo + ob1], -po)
        if nb1 > nb0:
            _axpy(buf[nb0:nb1], tab_new[no + nb0 : no + nb1], pn)


@nb.njit(inline="always", **_SERIAL)
def _gauss_peaks(A, s, a0, a1, ino, inn, tab_old, ooff, olo, tab_new, noff, nlo):
    """``(po, pn)``: the value factors ``A t0 t1`` of entry ``s``'s old and new Gaussian windows
    on row ``(a0, a1)``, from their axis-0 and axis-1 tables (0 for a side not on the row)."""
    po = 0.0
    pn = 0.0
    if ino:
        po = A * tab_old[ooff[s, 0] + a0 - olo[s, 0]] * tab_old[ooff[s, 1] + a1 - olo[s, 1]]
    if inn:
        pn = A * tab_new[noff[s, 0] + a0 - nlo[s, 0]] * tab_new[noff[s, 1] + a1 - nlo[s, 1]]
    return po, pn


@nb.njit(inline="always", **_SERIAL)
def _gauss_task(U, ch, i, s, a0, a1, b0, b1, w, A, inv_s2, y, tab_new, dtab_new, noff, nlo, xs,
                dim):
    """Add to ``U[ch, i]`` the task term of entry ``s`` (agent ``i``, a Gaussian of peak ``A``,
    ``inv_s2 = 1 / sigma^2``, at ``y`` on axis 2) on the run ``[b0, b1)`` of row ``(a0, a1)``,
    ``w`` the row's weights: ``sum_c w t2`` and ``sum_c w t2 d2`` (t2: its axis-2 table, d2 =
    q2 - y from the cell centres ``xs``) times the row's factors, in the state layout (2-D:
    x, y)."""
    k0 = noff[s, 0] + a0 - nlo[s, 0]
    k1 = noff[s, 1] + a1 - nlo[s, 1]
    o = noff[s, 2] + b0 - nlo[s, 2]
    s0, s1 = _vdot2(w[b0:b1], tab_new[o : o + b1 - b0], xs[b0:b1], y)
    pre = A * inv_s2 * tab_new[k0] * tab_new[k1]
    if dim == 3:
        U[ch, i, 0] += pre * dtab_new[k0] * s0
        U[ch, i, 1] += pre * dtab_new[k1] * s0
        U[ch, i, 2] += pre * s1
    else:
        U[ch, i, 0] += pre * dtab_new[k1] * s0
        U[ch, i, 1] += pre * s1


@nb.njit(inline="always", **_SERIAL)
def _row_runs(p0, p1, seg, eag, rad, olo, ohi, ost, nlo, nhi, nst, a0, a1, lo3, step3, dim,
              os0, os1, ns0, ns1, sp0, sp1, buf):
    """Step (0) of row ``(a0, a1)``: the old and new runs of its entries ``seg[p0:p1]`` (into
    ``os0, os1`` and ``ns0, ns1`` at their positions in the list), the union of those runs
    (``sp0, sp1``), cleared in ``buf``; returns the union's number of runs."""
    ns = 0
    for t in range(p0, p1):
        s = seg[t]
        u = t - p0
        i = eag[s]
        os0[u], os1[u], ns = _entry_span(olo, ohi, ost, s, rad[i], a0, a1, lo3, step3, dim,
                                         sp0, sp1, ns)
        ns0[u], ns1[u], ns = _entry_span(nlo, nhi, nst, s, rad[i], a0, a1, lo3, step3, dim,
                                         sp0, sp1, ns)
    ns = _sort_merge(sp0, sp1, ns)
    for k in range(ns):
        buf[sp0[k] : sp1[k]] = 0.0
    return ns


@nb.njit(inline="always", **_SERIAL)
def _union_update(e, obst, imp, has_imp, gfree, gobs, base, sp0, sp1, ns, buf):
    """Step (2) of the row whose cell 0 is ``base``: :func:`_vupdate` on each run of its union
    ``[sp0, sp1)`` (``ns`` runs); returns the row's change of sum f sigma (the runs' sums added
    in order)."""
    dj = 0.0
    for k in range(ns):
        c0 = sp0[k]
        c1 = sp1[k]
        if has_imp:
            dj += _vupdate_imp(e[base + c0 : base + c1], obst[base + c0 : base + c1],
                               imp[base + c0 : base + c1], buf[c0:c1], gfree, gobs)
        else:
            dj += _vupdate(e[base + c0 : base + c1], obst[base + c0 : base + c1], buf[c0:c1],
                           gfree, gobs)
    return dj
