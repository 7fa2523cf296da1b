"""Cauchy-product sums in the association order of LLVM's vectorised reduction, in scalar code.

Pure numba. ``taylor.series`` was compiled with reassociation and FMA contraction, under which LLVM
(numba 0.68, llvmlite 0.50, AVX2 + FMA, 4 doubles to a vector) vectorises each sum
s = sum_(i < n) a_i b_i and fixes its rounding by the order it chose, read off the optimized IR and
the final assembly of that ``series``:

- n < 4: one chain from 0.0, s = fma(a_i, b_i, s) for i = 0, 1, ...;
- 4 <= n < 16: four lanes (lane 0 from 0.0, lanes 1-3 from -0.0), lane l taking the terms
  i = 4 m + l of the first 4 floor(n/4), each by an FMA; the lanes reduced as (l0 + l2) + (l1 + l3);
  then the last n mod 4 terms by FMAs onto that, in order;
- n >= 16: sixteen accumulators v_q[l] (q = 0..3, v_0[0] from 0.0, the rest from -0.0), v_q[l]
  taking the terms i = 16 m + 4 q + l of the first 16 floor(n/16); combined lane-wise as
  ((v_1 + v_0) + v_2) + v_3 and reduced as above; then, if n mod 16 >= 4, the four lanes again
  (lane 0 from that sum) over the next 4 floor((n mod 16)/4) terms, reduced; then the rest by FMAs.

The functions here compute the same sums in the same order, with one rounding per fused
multiply-add (``fma``, the LLVM intrinsic: one ``vfmadd`` instruction), so that code compiled
without fastmath flags reproduces those bits whatever the compiler would vectorise, and the
processor overlaps the independent chains. They are inlined where they are called and hold no
integer division (nothing in them can raise). The terms are R[row_a, a0 + i] * R[row_b, b0 - i]: a
Cauchy product's k-th coefficient is a0 = 0, b0 = k, n = k + 1.
"""
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@njit(cache=True, inline="always")
def _column(index):
    """A column index as unsigned, so that numba indexes without the wraparound of negative
    indices (a compare and a select per load, which LLVM cannot remove here): every index is >= 0."""
    return np.uint64(index)


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c with one rounding (``llvm.fma.f64``), for three float64 arguments."""
    if not all(isinstance(x, types.Float) and x.bitwidth == 64 for x in (a, b, c)):
        return None
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        function = builder.module.declare_intrinsic("llvm.fma", [ir.DoubleType()] * 3)
        return builder.call(function, args)

    return signature, codegen


@njit(cache=True, inline="always")
def _sixteen_lanes(R, row_a, a0, row_b, b0, blocks):
    """The n >= 16 main part of ``lane_sum``: ``blocks`` blocks of 16 terms in sixteen
    accumulators, combined lane-wise ((v1 + v0) + v2) + v3 and reduced (l0 + l2) + (l1 + l3)."""
    z = -0.0
    v00, v01, v02, v03 = 0.0, z, z, z
    v10, v11, v12, v13 = z, z, z, z
    v20, v21, v22, v23 = z, z, z, z
    v30, v31, v32, v33 = z, z, z, z
    for m in range(blocks):
        i = 16 * m
        a = a0 + i
        b = b0 - i
        v00 = fma(R[row_a, _column(a)], R[row_b, _column(b)], v00)
        v01 = fma(R[row_a, _column(a + 1)], R[row_b, _column(b - 1)], v01)
        v02 = fma(R[row_a, _column(a + 2)], R[row_b, _column(b - 2)], v02)
        v03 = fma(R[row_a, _column(a + 3)], R[row_b, _column(b - 3)], v03)
        v10 = fma(R[row_a, _column(a + 4)], R[row_b, _column(b - 4)], v10)
        v11 = fma(R[row_a, _column(a + 5)], R[row_b, _column(b - 5)], v11)
        v12 = fma(R[row_a, _column(a + 6)], R[row_b, _column(b - 6)], v12)
        v13 = fma(R[row_a, _column(a + 7)], R[row_b, _column(b - 7)], v13)
        v20 = fma(R[row_a, _column(a + 8)], R[row_b, _column(b - 8)], v20)
        v21 = fma(R[row_a, _column(a + 9)], R[row_b, _column(b - 9)], v21)
        v22 = fma(R[row_a, _column(a + 10)], R[row_b, _column(b - 10)], v22)
        v23 = fma(R[row_a, _column(a + 11)], R[row_b, _column(b - 11)], v23)
        v30 = fma(R[row_a, _column(a + 12)], R[row_b, _column(b - 12)], v30)
        v31 = fma(R[row_a, _column(a + 13)], R[row_b, _column(b - 13)], v31)
        v32 = fma(R[row_a, _column(a + 14)], R[row_b, _column(b - 14)], v32)
        v33 = fma(R[row_a, _column(a + 15)], R[row_b, _column(b - 15)], v33)
    l0 = ((v10 + v00) + v20) + v30
    l1 = ((v11 + v01) + v21) + v31
    l2 = ((v12 + v02) + v22) + v32
    l3 = ((v13 + v03) + v23) + v33
    return (l0 + l2) + (l1 + l3)


@njit(cache=True, inline="always")
def _last_terms(R, row_a, a0, row_b, b0, i, n, s):
    """The terms i..n-1 onto s (n - i < 16): four lanes over the first 4 floor((n - i)/4), lane 0
    from s, reduced; then the rest by FMAs. Unrolled: at most three rounds of lanes and three terms."""
    if n - i >= 4:
        z = -0.0
        l0 = fma(R[row_a, _column(a0 + i)], R[row_b, _column(b0 - i)], s)
        l1 = fma(R[row_a, _column(a0 + i + 1)], R[row_b, _column(b0 - i - 1)], z)
        l2 = fma(R[row_a, _column(a0 + i + 2)], R[row_b, _column(b0 - i - 2)], z)
        l3 = fma(R[row_a, _column(a0 + i + 3)], R[row_b, _column(b0 - i - 3)], z)
        if n - i >= 8:
            l0 = fma(R[row_a, _column(a0 + i + 4)], R[row_b, _column(b0 - i - 4)], l0)
            l1 = fma(R[row_a, _column(a0 + i + 5)], R[row_b, _column(b0 - i - 5)], l1)
            l2 = fma(R[row_a, _column(a0 + i + 6)], R[row_b, _column(b0 - i - 6)], l2)
            l3 = fma(R[row_a, _column(a0 + i + 7)], R[row_b, _column(b0 - i - 7)], l3)
            if n - i >= 12:
                l0 = fma(R[row_a, _column(a0 + i + 8)], R[row_b, _column(b0 - i - 8)], l0)
                l1 = fma(R[row_a, _column(a0 + i + 9)], R[row_b, _column(b0 - i - 9)], l1)
                l2 = fma(R[row_a, _column(a0 + i + 10)], R[row_b, _column(b0 - i - 10)], l2)
                l3 = fma(R[row_a, _column(a0 + i + 11)], R[row_b, _column(b0 - i - 11)], l3)
        s = (l0 + l2) + (l1 + l3)
        i = n - ((n - i) & 3)
    if i < n:
        s = fma(R[row_a, _column(a0 + i)], R[row_b, _column(b0 - i)], s)
        if i + 1 < n:
            s = fma(R[row_a, _column(a0 + i + 1)], R[row_b, _column(b0 - i - 1)], s)
            if i + 2 < n:
                s = fma(R[row_a, _column(a0 + i + 2)], R[row_b, _column(b0 - i - 2)], s)
    return s


@njit(cache=True, inline="always")
def lane_sum(R, row_a, a0, row_b, b0, n):
    """sum_(i < n) R[row_a, a0 + i] * R[row_b, b0 - i] in the vectorised reduction's order."""
    if n >= 16:
        i = n & ~15
        return _last_terms(R, row_a, a0, row_b, b0, i, n, _sixteen_lanes(R, row_a, a0, row_b, b0, n >> 4))
    return _last_terms(R, row_a, a0, row_b, b0, 0, n, 0.0)


@njit(cache=True, inline="always")
def lane_sum_pair(R, row_a, row_b, row_c, row_d, a0, b0, n):
    """(sum_i R[row_a, a0 + i] R[row_b, b0 - i], sum_i R[row_c, a0 + i] R[row_d, b0 - i]) over
    i < n, each in ``lane_sum``'s order (to its bits), below 16 terms the two in one pass."""
    if n >= 16:
        return lane_sum(R, row_a, a0, row_b, b0, n), lane_sum(R, row_c, a0, row_d, b0, n)
    s = 0.0
    t = 0.0
    i = 0
    if n >= 4:
        z = -0.0
        s0 = fma(R[row_a, _column(a0)], R[row_b, _column(b0)], s)
        t0 = fma(R[row_c, _column(a0)], R[row_d, _column(b0)], t)
        s1 = fma(R[row_a, _column(a0 + 1)], R[row_b, _column(b0 - 1)], z)
        t1 = fma(R[row_c, _column(a0 + 1)], R[row_d, _column(b0 - 1)], z)
        s2 = fma(R[row_a, _column(a0 + 2)], R[row_b, _column(b0 - 2)], z)
        t2 = fma(R[row_c, _column(a0 + 2)], R[row_d, _column(b0 - 2)], z)
        s3 = fma(R[row_a, _column(a0 + 3)], R[row_b, _column(b0 - 3)], z)
        t3 = fma(R[row_c, _column(a0 + 3)], R[row_d, _column(b0 - 3)], z)
        if n >= 8:
            s0 = fma(R[row_a, _column(a0 + 4)], R[row_b, _column(b0 - 4)], s0)
            t0 = fma(R[row_c, _column(a0 + 4)], R[row_d, _column(b0 - 4)], t0)
            s1 = fma(R[row_a, _column(a0 + 5)], R[row_b, _column(b0 - 5)], s1)
            t1 = fma(R[row_c, _column(a0 + 5)], R[row_d, _column(b0 - 5)], t1)
            s2 = fma(R[row_a, _column(a0 + 6)], R[row_b, _column(b0 - 6)], s2)
            t2 = fma(R[row_c, _column(a0 + 6)], R[row_d, _column(b0 - 6)], t2)
            s3 = fma(R[row_a, _column(a0 + 7)], R[row_b, _column(b0 - 7)], s3)
            t3 = fma(R[row_c, _column(a0 + 7)], R[row_d, _column(b0 - 7)], t3)
            if n >= 12:
                s0 = fma(R[row_a, _column(a0 + 8)], R[row_b, _column(b0 - 8)], s0)
                t0 = fma(R[row_c, _column(a0 + 8)], R[row_d, _column(b0 - 8)], t0)
                s1 = fma(R[row_a, _column(a0 + 9)], R[row_b, _column(b0 - 9)], s1)
                t1 = fma(R[row_c, _column(a0 + 9)], R[row_d, _column(b0 - 9)], t1)
                s2 = fma(R[row_a, _column(a0 + 10)], R[row_b, _column(b0 - 10)], s2)
                t2 = fma(R[row_c, _column(a0 + 10)], R[row_d, _column(b0 - 10)], t2)
                s3 = fma(R[row_a, _column(a0 + 11)], R[row_b, _column(b0 - 11)], s3)
                t3 = fma(R[row_c, _column(a0 + 11)], R[row_d, _column(b0 - 11)], t3)
        s = (s0 + s2) + (s1 + s3)
        t = (t0 + t2) + (t1 + t3)
        i = n & ~3
    if i < n:
        s = fma(R[row_a, _column(a0 + i)], R[row_b, _column(b0 - i)], s)
        t = fma(R[row_c, _column(a0 + i)], R[row_d, _column(b0 - i)], t)
        if i + 1 < n:
            s = fma(R[row_a, _column(a0 + i + 1)], R[row_b, _column(b0 - i - 1)], s)
            t = fma(R[row_c, _column(a0 + i + 1)], R[row_d, _column(b0 - i - 1)], t)
            if i + 2 < n:
                s = fma(R[row_a, _column(a0 + i + 2)], R[row_b, _column(b0 - i - 2)], s)
                t = fma(R[row_c, _column(a0 + i + 2)], R[row_d, _column(b0 - i - 2)], t)
    return s, t
