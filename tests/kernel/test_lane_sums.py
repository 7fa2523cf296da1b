"""The lane sums (rocksweep.kernel.lane_sums), intrinsics that write their own LLVM IR, against
the association order their docstring gives, written here as plain loops over the lanes: every
length from 0 to 50 terms, at offsets in a wider row, on values of mixed sizes and signs where a
changed association rounds differently; the pair equal to two single sums; and the signs of zero
sums, which tell the accumulators' starting zeros apart. This test needs no particular processor."""
import numpy as np
import pytest
from numba import njit

from rocksweep.kernel.lane_sums import fma, lane_sum, lane_sum_pair


@njit
def documented_order(R, row_a, a0, row_b, b0, n):
    """The docstring's order: sixteen accumulators over the blocks of 16, combined and reduced;
    then rounds of four lanes (lane 0 from the sum so far), reduced; then single FMAs."""
    s = 0.0
    i = 0
    blocks = n // 16
    if blocks:
        v = np.full(16, -0.0)
        v[0] = 0.0
        for m in range(blocks):
            for j in range(16):
                v[j] = fma(R[row_a, a0 + 16 * m + j], R[row_b, b0 - 16 * m - j], v[j])
        lanes = np.empty(4)
        for l in range(4):
            lanes[l] = ((v[4 + l] + v[l]) + v[8 + l]) + v[12 + l]
        s = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3])
        i = 16 * blocks
    rounds = (n - i) // 4
    if rounds:
        lanes = np.full(4, -0.0)
        lanes[0] = s
        for r in range(rounds):
            for l in range(4):
                lanes[l] = fma(R[row_a, a0 + i + 4 * r + l], R[row_b, b0 - i - 4 * r - l], lanes[l])
        s = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3])
        i += 4 * rounds
    for j in range(i, n):
        s = fma(R[row_a, a0 + j], R[row_b, b0 - j], s)
    return s


@njit
def single(R, row_a, a0, row_b, b0, n):
    return lane_sum(R, row_a, a0, row_b, b0, n)


@njit
def pair(R, row_a, row_b, row_c, row_d, a0, b0, n):
    return lane_sum_pair(R, row_a, row_b, row_c, row_d, a0, b0, n)


def _rows(rng, columns=64):
    return rng.normal(size=(4, columns)) * 10.0 ** rng.uniform(-4, 4, size=(4, columns))


@pytest.mark.parametrize("n", range(51))
def test_a_lane_sum_has_the_documented_order_to_the_bit(n):
    rng = np.random.default_rng(100 + n)
    for _ in range(40):
        R = _rows(rng)
        a0 = int(rng.integers(0, 64 - n)) if n < 64 else 0
        b0 = int(rng.integers(max(n - 1, 0), 64))
        got = single(R, 0, a0, 2, b0, n)
        want = documented_order(R, 0, a0, 2, b0, n)
        assert got == want or (np.isnan(got) and np.isnan(want)), (n, a0, b0, got, want)
        assert np.signbit(got) == np.signbit(want)


@pytest.mark.parametrize("n", [0, 1, 3, 4, 7, 8, 12, 15, 16, 17, 19, 20, 31, 32, 36, 47, 48])
def test_the_pair_gives_the_two_single_sums(n):
    rng = np.random.default_rng(n)
    for _ in range(40):
        R = _rows(rng)
        b0 = int(rng.integers(max(n - 1, 0), 64))
        s, t = pair(R, 0, 1, 2, 3, 0, b0, n)
        assert s == single(R, 0, 0, 1, b0, n)
        assert t == single(R, 2, 0, 3, b0, n)


def test_the_lane_order_is_seen():
    """The comparisons above, and test_series_bits' against the flagged series, can fail: the
    documented order and a left-to-right chain differ on these values for most lengths from 4 on."""
    @njit
    def left_to_right(R, row_a, a0, row_b, b0, n):
        s = 0.0
        for i in range(n):
            s = fma(R[row_a, a0 + i], R[row_b, b0 - i], s)
        return s

    rng = np.random.default_rng(3)
    differ = 0
    for n in range(4, 51):
        R = _rows(rng)
        differ += single(R, 0, 0, 1, n - 1, n) != left_to_right(R, 0, 0, 1, n - 1, n)
    assert differ > 25


def test_zero_sums_keep_the_sign_the_lanes_give():
    """A sum of -0.0 products: lane 0 starts from +0.0, the others from -0.0, so the reduction is
    +0.0; a chain of fewer than four terms from +0.0 is +0.0 too. And no terms: +0.0."""
    R = np.zeros((2, 40))
    R[0, :] = -0.0
    R[1, :] = 1.0
    for n in (0, 2, 5, 17, 33):
        got = single(R, 0, 0, 1, max(n - 1, 0), n)
        assert got == 0.0 and not np.signbit(got), n
        assert np.signbit(got) == np.signbit(documented_order(R, 0, 0, 1, max(n - 1, 0), n))


def test_the_intrinsics_refuse_what_they_do_not_index():
    """A Fortran-ordered or float32 array is not typed (numba says so), rather than read wrongly."""
    from numba.core.errors import TypingError

    R = np.asfortranarray(np.ones((2, 8)))
    with pytest.raises(TypingError):
        single(R, 0, 0, 1, 3, 4)
    with pytest.raises(TypingError):
        single(np.ones((2, 8), dtype=np.float32), 0, 0, 1, 3, 4)
