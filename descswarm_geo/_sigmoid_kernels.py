"""The sigmoid and field-of-view descriptors on one row of a window (private, numba).

:func:`sigmoid_row` is what :func:`descswarm_geo._kernels.window_pass` calls for a
``sigmoid`` or ``sigmoid_fov`` entry: value and state gradient of
:class:`~descswarm_geo.descriptors.Sigmoid` / :class:`~descswarm_geo.descriptors.SigmoidFOV`
at each cell of a run.  The exponential and the angle are evaluated inline (a
polynomial exponential, an arctangent without ``atan2``), with no call into
libm, so that LLVM vectorises the 2-D loops; every operation is plain IEEE
arithmetic in a fixed order (no fast-math), so the result is the same
whichever path numba compiled and on however many threads.  Both agree with
NumPy's ``exp`` / ``arctan2`` within a few units in the last place
(``docs/fast-path.md``, "Sigmoid windows").
"""

from __future__ import annotations

import math

import numba as nb
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from ._kernel_args import _SERIAL
from .descriptors import KIND_FOV, KIND_SIGMOID

__all__ = ["exp_neg", "sigmoid_row"]

# exp(x) = 2^n exp(r), n = round(x / ln 2), r = x - n ln 2 in [-ln 2 / 2, ln 2 / 2] (Cody and
# Waite: ln 2 split so that n * _LN2_HI is exact), exp(r) by its Taylor polynomial of degree
# 13 (remainder below 5e-18 relative), evaluated by Estrin's scheme (within 4.3e-16 of
# math.exp on [-40, 0], tests/test_sigmoid_kernels.py)
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_EXP_C = tuple(1.0 / math.factorial(k) for k in range(14))
# atan(x) = x + x^3 P(x^2) / Q(x^2) on |x| <= 0.66 (Cephes atan.c, 1.8e-16 relative)
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
           -1.228866684490136173410e2, -6.485021904942025371773e1)
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)
#: pi/2 - its double (Cephes MOREBITS)
_PIO2_LO = 6.123233995736765886130e-17


#: 1.5 * 2^52: adding it to a double of magnitude below 2^51 rounds that double to an integer
#: n, held in the low bits of the sum's mantissa
_ROUND = 6755399441055744.0


@intrinsic
def _pow2_of_rounded(typingctx, t):
    """``2.0 ** n`` for ``t = n + _ROUND`` (an integer ``-1022 <= n <= 1023``), from the bits
    of ``t``: no float-integer conversion, which AVX2 has no vector instruction for."""
    sig = types.float64(types.float64)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        bits = builder.bitcast(args[0], i64)
        # bits(t) = bits(_ROUND) + n; (n + 1023) << 52 is the double 2^n
        off = ir.Constant(i64, 1023 - 0x4338000000000000)
        return builder.bitcast(builder.shl(builder.add(bits, off), ir.Constant(i64, 52)),
                               ir.DoubleType())

    return sig, codegen


@nb.njit(inline="always", **_SERIAL)
def exp_neg(x):
    """``exp(x)`` for ``x <= 0`` (0 below -708, where exp(x) < 2.3e-308)."""
    xc = max(x, -708.0)
    t = xc * _LOG2E + _ROUND
    n = t - _ROUND
    r = (xc - n * _LN2_HI) - n * _LN2_LO
    # the polynomial by Estrin's scheme: depth 4 multiply-adds instead of Horner's 13, so
    # that the chains of neighbouring cells overlap in the pipeline
    c = _EXP_C
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    a0 = c[0] + c[1] * r
    a1 = c[2] + c[3] * r
    a2 = c[4] + c[5] * r
    a3 = c[6] + c[7] * r
    a4 = c[8] + c[9] * r
    a5 = c[10] + c[11] * r
    a6 = c[12] + c[13] * r
    b0 = a0 + a1 * r2
    b1 = a2 + a3 * r2
    b2 = a4 + a5 * r2
    p = (b0 + b1 * r4) + (b2 + a6 * r4) * r8
    v = p * _pow2_of_rounded(t)
    return v if x >= -708.0 else 0.0


@nb.njit(inline="always", **_SERIAL)
def _expit_pair(z):
    """``(sig(z), sig(-z))`` from one exponential, without overflow (no branch)."""
    ez = exp_neg(-abs(z))
    inv = 1.0 / (1.0 + ez)
    small = ez * inv
    pos = z >= 0.0
    return (inv if pos else small), (small if pos else inv)


@nb.njit(inline="always", **_SERIAL)
def _angle(a, b):
    """``atan2(a, b)`` for ``a >= 0``, in ``[0, pi]`` (0 for a = b = 0), without branches."""
    bb = abs(b)
    swap = a > bb
    num = bb if swap else a
    den = a if swap else bb
    big = num > 0.66 * den
    # x = t, or (t - 1) / (t + 1) for t = num / den > 0.66 (atan t = pi/4 + atan x)
    # one division: the operands chosen first
    x = ((num - den) if big else num) / ((num + den) if big else max(den, 1e-300))
    z = x * x
    P, Q = _ATAN_P, _ATAN_Q
    p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4]
    q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4]
    r = x * z * p / q + x
    r = (0.25 * math.pi + 0.5 * _PIO2_LO) + r if big else r
    r = (0.5 * math.pi + _PIO2_LO) - r if swap else r
    return (math.pi + 2.0 * _PIO2_LO) - r if b < 0.0 else r


@nb.njit(**_SERIAL)
def _wrap(a):
    """Wrap to (-pi, pi] as :func:`descswarm_geo.descriptors.wrap_angle`."""
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    if w == -math.pi:
        return math.pi
    return w


# ---------------------------------------------------------------- 2-D rows, vectorised
@nb.njit(inline="always", **_SERIAL)
def _fov_terms(A, k, Rs, kt, half, d1, d2, rho, alpha, sgn):
    """Value and gradient ``(v, gx, gy, gh)`` of a 2-D sigmoid_fov at offset ``(d1, d2)`` from
    the agent, ``rho`` its norm, ``alpha`` the angle to the heading and ``sgn`` the sign of
    beta (0 where alpha is not differentiable), as :meth:`SigmoidFOV.value_grad`."""
    s, sm = _expit_pair(k * (Rs - rho))
    ds = -k * s * sm
    ir = 1.0 / rho if rho > 0.0 else 0.0
    u1 = d1 * ir
    u2 = d2 * ir
    sa, sam = _expit_pair(kt * (half - alpha))
    dsa = -kt * sa * sam
    cr = -ds * sa
    ca = s * dsa
    # d alpha / d position = sgn (d2, -d1) / rho^2
    return (A * s * sa, A * (cr * u1 + ca * (sgn * ir * u2)), A * (cr * u2 - ca * (sgn * ir * u1)),
            A * s * dsa * -sgn)


@nb.njit(inline="always", **_SERIAL)
def _fov_cell(A, k, Rs, kt, half, ch, sh, d1, d2):
    """:func:`_fov_terms` with alpha the angle of the offset turned by ``-theta`` (``ch, sh``:
    cos and sin theta), the arctangent inline."""
    rho = math.sqrt(d1 * d1 + d2 * d2)
    cross = d2 * ch - d1 * sh
    alpha = _angle(abs(cross), d1 * ch + d2 * sh)
    sgn = 1.0 if cross > 0.0 else (-1.0 if cross < 0.0 else 0.0)
    sgn = sgn if (alpha < math.pi and rho > 0.0) else 0.0
    return _fov_terms(A, k, Rs, kt, half, d1, d2, rho, alpha, sgn)


@nb.njit(**_SERIAL)
def _fov_cell_reference(A, k, Rs, kt, half, theta, d1, d2):
    """:func:`_fov_terms` with the angle computed as :meth:`SigmoidFOV.value_grad` does,
    ``|wrap(atan2(d2, d1) - theta)|``: on the heading's axis (alpha = 0 or pi within rounding)
    the sign of beta, hence which one-sided derivative the subgradient takes, is decided by
    that rounding (``wrap`` turns |beta| < 2.2e-16 into 0); at rho = 0 alpha is
    ``|wrap(-theta)|``."""
    rho = math.sqrt(d1 * d1 + d2 * d2)
    beta = _wrap(math.atan2(d2, d1) - theta)
    alpha = abs(beta)
    sgn = 0.0
    if rho > 0.0 and alpha < math.pi:
        if beta > 0.0:
            sgn = 1.0
        elif beta < 0.0:
            sgn = -1.0
    return _fov_terms(A, k, Rs, kt, half, d1, d2, rho, alpha, sgn)


#: cells with ``|cross| <= _AXIS * (|d1| + |d2|)`` (within 1e-12 rad of the heading's axis, or
#: the agent's own cell) take the reference's angle (:func:`_fov_cell_reference`)
_AXIS = 1e-12


@nb.njit(**_SERIAL)
def _fov_row2(v, g1, g2, gh, b0, par, st, q1, lo2, step2):
    """2-D sigmoid_fov on cells ``b0 + c`` of a row (``v`` and the gradient slices from 0)."""
    A, k, Rs = par.peak, par.steepness, par.range
    kt, half = par.angular_steepness, 0.5 * par.fov
    ch = math.cos(st[3])
    sh = math.sin(st[3])
    d1 = q1 - st[1]
    y = st[2]
    # the row's two halves side by side: a cell's chain (arctangent, then the angular
    # exponential, then its division) is long, and two independent chains per iteration
    # keep the pipeline fuller (12.2 against 17.7 ns a cell with one, issue 16)
    n = v.shape[0]
    m = n // 2
    for c in range(m):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - y
        e2 = (lo2 + (b0 + c + m + 0.5) * step2) - y
        v[c], g1[c], g2[c], gh[c] = _fov_cell(A, k, Rs, kt, half, ch, sh, d1, d2)
        v[c + m], g1[c + m], g2[c + m], gh[c + m] = _fov_cell(A, k, Rs, kt, half, ch, sh, d1, e2)
    for c in range(2 * m, n):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - y
        v[c], g1[c], g2[c], gh[c] = _fov_cell(A, k, Rs, kt, half, ch, sh, d1, d2)
    # the few cells on the axis again, with the reference's angle (a second loop: the
    # first one has no branch and vectorises); cross = d2 ch - d1 sh is 0 at d2 = d1 sh / ch,
    # so only the cells within w of that offset can pass the test (w: its tolerance and the
    # rounding of cross, over |d1| + |d2| <= 2 D), and only those are tested
    c_lo, c_hi = 0, n
    if n > 0 and ch != 0.0:
        dmax = max(abs(d1), abs((lo2 + (b0 + 0.5) * step2) - y),
                   abs((lo2 + (b0 + n - 0.5) * step2) - y))
        w = (_AXIS + 1e-15) * 2.0 * dmax / abs(ch) / step2 + 2.0  # in cells, 2 to spare
        mid = ((d1 * sh / ch + y) - lo2) / step2 - b0 - 0.5  # the cell index of that offset
        if mid + w < 0.0 or mid - w > n:
            c_hi = 0
        elif w < n:
            c_lo = max(0, math.floor(mid - w))
            c_hi = min(n, math.ceil(mid + w) + 1)
    for c in range(c_lo, c_hi):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - y
        if abs(d2 * ch - d1 * sh) <= _AXIS * (abs(d1) + abs(d2)):
            v[c], g1[c], g2[c], gh[c] = _fov_cell_reference(A, k, Rs, kt, half, st[3], d1, d2)


@nb.njit(**_SERIAL)
def _radial_row(v, g0, g1, g2, b0, par, st, q0, q1, lo2, step2, dim):
    """Sigmoid (any dimension) on cells ``b0 + c`` of a row; the heading gradient is 0."""
    A, k, Rs = par.peak, par.steepness, par.range
    d0 = q0 - st[0] if dim == 3 else 0.0
    d1 = q1 - st[1]
    y = st[2]
    for c in range(v.shape[0]):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - y
        rho = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        s, sm = _expit_pair(k * (Rs - rho))
        ir = 1.0 / rho if rho > 0.0 else 0.0
        cu = (A * (k * s * sm)) * ir  # -A ds / rho
        v[c] = A * s
        g0[c] = cu * d0
        g1[c] = cu * d1
        g2[c] = cu * d2


# ------------------------------------------------------------------ 3-D field of view
@nb.njit(inline="always", **_SERIAL)
def _fov_angle3(st, d0, d1, d2, rho):
    """3-D angle alpha between delta and the heading, and ``(da0, da1, da2, dah)``, with the
    subgradient conventions of :meth:`descswarm_geo.descriptors.SigmoidFOV.value_grad`."""
    heading = st[3]
    pos = rho > 0.0
    safe = rho if pos else 1.0
    ch = math.cos(heading)
    sh = math.sin(heading)
    c = (d0 * ch + d1 * sh) / safe
    if c > 1.0:
        c = 1.0
    elif c < -1.0:
        c = -1.0
    alpha = math.acos(c) if pos else 0.0
    sin_a = math.sqrt(max(0.0, 1.0 - c * c))
    inv = 1.0 / sin_a if (pos and sin_a > 1e-12) else 0.0
    k = c / (safe * safe)
    da0 = inv * (ch / safe - k * d0)
    da1 = inv * (sh / safe - k * d1)
    da2 = inv * (0.0 - k * d2)
    dah = -inv * (d0 * (-sh) + d1 * ch) / safe
    return alpha, da0, da1, da2, dah


@nb.njit(**_SERIAL)
def _fov_row3(v, grads, b0, par, st, q0, q1, lo2, step2):
    """3-D sigmoid_fov on cells ``b0 + c`` of a row, one cell at a time (``acos``)."""
    A, k, Rs = par.peak, par.steepness, par.range
    kt, half = par.angular_steepness, 0.5 * par.fov
    d0 = q0 - st[0]
    d1 = q1 - st[1]
    for c in range(v.shape[0]):
        d2 = (lo2 + (b0 + c + 0.5) * step2) - st[2]
        rho = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        s, sm = _expit_pair(k * (Rs - rho))
        ds = -k * s * sm
        ir = 1.0 / rho if rho > 0.0 else 0.0
        alpha, da0, da1, da2, dah = _fov_angle3(st, d0, d1, d2, rho)
        sa, sam = _expit_pair(kt * (half - alpha))
        dsa = -kt * sa * sam
        cr = -ds * sa * ir
        ca = s * dsa
        v[c] = A * s * sa
        grads[0, c] = A * (cr * d0 + ca * da0)
        grads[1, c] = A * (cr * d1 + ca * da1)
        grads[2, c] = A * (cr * d2 + ca * da2)
        grads[3, c] = A * s * dsa * dah


@nb.njit(**_SERIAL)
def sigmoid_row(buf, vals, vo, grads, b0, b1, add, kind, par, st, q0, q1, lo2, step2, dim):
    """The new window's run ``[b0, b1)`` of a sigmoid entry on one row.

    Each cell's value goes to ``vals[vo + c]`` (the next call removes the window from there),
    and is added to ``buf[c]`` if ``add``; its state gradient, 3-axis layout, to ``grads[:, c -
    b0]`` (the task term reads it once w is known; 2-D: rows 1-3, row 0 is not written).
    ``par`` is the agent's KERNEL_PARAMS record, ``st`` its state (4,), ``q0, q1`` the row's
    cell centre on axes 0 and 1, ``lo2 + (c + 0.5) step2`` cell c's on axis 2.
    """
    n = b1 - b0
    v = vals[vo + b0 : vo + b1]
    if kind == KIND_SIGMOID:
        _radial_row(v, grads[0, :n], grads[1, :n], grads[2, :n], b0, par, st, q0, q1, lo2,
                    step2, dim)
        grads[3, :n] = 0.0
    elif kind == KIND_FOV and dim == 2:
        _fov_row2(v, grads[1, :n], grads[2, :n], grads[3, :n], b0, par, st, q1, lo2, step2)
    else:
        _fov_row3(v, grads, b0, par, st, q0, q1, lo2, step2)
    if add:
        bs = buf[b0:b1]
        for c in range(n):
            bs[c] += v[c]
