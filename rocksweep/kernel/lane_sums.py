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

``lane_sum`` and ``lane_sum_pair`` compute the same sums in the same order, with one rounding per
fused multiply-add (``fma``, the LLVM intrinsic: one ``vfmadd`` instruction), so that code
compiled without fastmath flags reproduces those bits whatever the compiler would vectorise, and
the processor overlaps the independent chains. The terms are R[row_a, a0 + i] * R[row_b, b0 - i]
(a Cauchy product's k-th coefficient is a0 = 0, b0 = k, n = k + 1), on a C-contiguous 2-D float64
array, indexed without bounds checks as numba indexes.

Why intrinsics: they write their LLVM IR where they are called, the lanes unrolled as the
vectorised code has them (the last rounds of four and the last terms as nested branches). Up to
8a3cbff the same code was numba functions that numba inlined (``inline="always"``): numba's own
passes over the ~30 copies ``series`` holds took ~150 s of the kernel's 216 s fresh compile, now
56 s in all, the kernel's time unchanged within the noise (BENCHMARKS.md, "The kernel's compile").
The accumulators are stack slots that LLVM's mem2reg turns into registers; no instruction carries
a fastmath flag, so LLVM keeps the order.
"""
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_DOUBLE = ir.DoubleType()
_INDEX = ir.IntType(64)


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c with one rounding (``llvm.fma.f64``), for three float64 arguments."""
    if not all(isinstance(x, types.Float) and x.bitwidth == 64 for x in (a, b, c)):
        return None
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        return builder.call(_fma_function(builder), args)

    return signature, codegen


def _fma_function(builder):
    return builder.module.declare_intrinsic("llvm.fma", [_DOUBLE] * 3)


class _Terms:
    """The terms R[row_a, a0 + i] * R[row_b, b0 - i] of one sum, for the IR being built."""

    def __init__(self, builder, data, columns, row_a, a0, row_b, b0):
        self.builder = builder
        self.fma = _fma_function(builder)
        self.first = builder.gep(data, [builder.add(builder.mul(row_a, columns), a0)])
        self.second = builder.gep(data, [builder.add(builder.mul(row_b, columns), b0)])

    def fma_onto(self, i, offset, acc):
        """fma(R[row_a, a0 + i + offset], R[row_b, b0 - i - offset], acc), ``i`` an i64 value."""
        builder = self.builder
        at = builder.add(i, _INDEX(offset)) if offset else i
        a = builder.load(builder.gep(self.first, [at]))
        b = builder.load(builder.gep(self.second, [builder.neg(at)]))
        return builder.call(self.fma, [a, b, acc])


def _slots(builder, count, name):
    return [cgutils.alloca_once(builder, _DOUBLE, name=f"{name}{j}") for j in range(count)]


def _reduce(builder, lane):
    """(l0 + l2) + (l1 + l3), unfused."""
    return builder.fadd(builder.fadd(lane[0], lane[2]), builder.fadd(lane[1], lane[3]))


def _sixteen_lanes(builder, terms, n):
    """The n >= 16 main part of one sum: floor(n/16) blocks of 16 terms in sixteen accumulators,
    combined lane-wise ((v1 + v0) + v2) + v3 and reduced (l0 + l2) + (l1 + l3)."""
    slots = _slots(builder, 16, "v")
    for q in range(16):
        builder.store(_DOUBLE(0.0 if q == 0 else -0.0), slots[q])
    blocks = builder.lshr(n, _INDEX(4))
    with cgutils.for_range(builder, blocks) as loop:
        i = builder.shl(loop.index, _INDEX(4))
        for q in range(16):
            builder.store(terms.fma_onto(i, q, builder.load(slots[q])), slots[q])
    v = [builder.load(slot) for slot in slots]
    lanes = [builder.fadd(builder.fadd(builder.fadd(v[4 + l], v[l]), v[8 + l]), v[12 + l]) for l in range(4)]
    return _reduce(builder, lanes)


def _last_terms(builder, all_terms, sums, i, n):
    """The terms i..n-1 (n - i < 16) of each sum onto its slot in ``sums``: four lanes over the
    first 4 floor((n - i)/4) terms, lane 0 from the sum, reduced; then the rest by FMAs. The sums
    advance side by side; ``i`` is an i64 value."""
    left = builder.sub(n, i)
    start = cgutils.alloca_once_value(builder, i, name="start")
    lanes = [_slots(builder, 4, "l") for _ in all_terms]

    def round_of_four(first_round, offset):
        for terms, total, lane in zip(all_terms, sums, lanes):
            for l in range(4):
                acc = (builder.load(total) if l == 0 else _DOUBLE(-0.0)) if first_round else builder.load(lane[l])
                builder.store(terms.fma_onto(i, offset + l, acc), lane[l])

    def at_least(count):
        return builder.icmp_signed(">=", left, _INDEX(count))

    with builder.if_then(at_least(4)):
        round_of_four(True, 0)
        with builder.if_then(at_least(8)):
            round_of_four(False, 4)
            with builder.if_then(at_least(12)):
                round_of_four(False, 8)
        for total, lane in zip(sums, lanes):
            builder.store(_reduce(builder, [builder.load(slot) for slot in lane]), total)
        builder.store(builder.sub(n, builder.and_(left, _INDEX(3))), start)
    j = builder.load(start)

    def term(offset):
        for terms, total in zip(all_terms, sums):
            builder.store(terms.fma_onto(j, offset, builder.load(total)), total)

    def before_n(offset):
        return builder.icmp_signed("<", builder.add(j, _INDEX(offset)) if offset else j, n)

    with builder.if_then(before_n(0)):
        term(0)
        with builder.if_then(before_n(1)):
            term(1)
            with builder.if_then(before_n(2)):
                term(2)


def _is_rows(R):
    return isinstance(R, types.Array) and R.ndim == 2 and R.layout == "C" and R.dtype == types.float64


def _arguments(context, builder, sig, args):
    """(the data pointer, the row length, the integer arguments as i64)."""
    array = context.make_array(sig.args[0])(context, builder, args[0])
    columns = builder.extract_value(array.shape, 1)
    integers = [context.cast(builder, value, ty, types.int64) for value, ty in zip(args[1:], sig.args[1:])]
    return array.data, columns, integers


def _sums(builder, all_terms, n):
    """Each sum of ``all_terms`` over i < n: below 16 terms side by side, from 16 one after the other."""
    sums = _slots(builder, len(all_terms), "s")
    with builder.if_else(builder.icmp_signed(">=", n, _INDEX(16))) as (many, few):
        with many:
            for terms, total in zip(all_terms, sums):
                builder.store(_sixteen_lanes(builder, terms, n), total)
                _last_terms(builder, [terms], [total], builder.and_(n, _INDEX(~15)), n)
        with few:
            for total in sums:
                builder.store(_DOUBLE(0.0), total)
            _last_terms(builder, all_terms, sums, _INDEX(0), n)
    return [builder.load(total) for total in sums]


@intrinsic
def lane_sum(typingctx, R, row_a, a0, row_b, b0, n):
    """sum_(i < n) R[row_a, a0 + i] * R[row_b, b0 - i] in the vectorised reduction's order."""
    if not (_is_rows(R) and all(isinstance(x, types.Integer) for x in (row_a, a0, row_b, b0, n))):
        return None

    def codegen(context, builder, sig, args):
        data, columns, (ra, first, rb, second, count) = _arguments(context, builder, sig, args)
        terms = _Terms(builder, data, columns, ra, first, rb, second)
        return _sums(builder, [terms], count)[0]

    return types.float64(R, row_a, a0, row_b, b0, n), codegen


@intrinsic
def lane_sum_pair(typingctx, R, row_a, row_b, row_c, row_d, a0, b0, n):
    """(sum_i R[row_a, a0 + i] R[row_b, b0 - i], sum_i R[row_c, a0 + i] R[row_d, b0 - i]) over
    i < n, each in ``lane_sum``'s order (to its bits), below 16 terms the two in one pass."""
    if not (_is_rows(R) and all(isinstance(x, types.Integer) for x in (row_a, row_b, row_c, row_d, a0, b0, n))):
        return None

    def codegen(context, builder, sig, args):
        data, columns, (ra, rb, rc, rd, first, second, count) = _arguments(context, builder, sig, args)
        pair = [_Terms(builder, data, columns, ra, first, rb, second),
                _Terms(builder, data, columns, rc, first, rd, second)]
        s, t = _sums(builder, pair, count)
        return context.make_tuple(builder, sig.return_type, [s, t])

    return types.UniTuple(types.float64, 2)(R, row_a, row_b, row_c, row_d, a0, b0, n), codegen
