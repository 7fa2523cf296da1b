"""The Taylor step's radius of convergence (``taylor.series``' last lines): the min over orders
p - 1 and p of (size0 / size_k)^(1/k), where the second pow is skipped when ``_root_is_above`` proves
it above the first. The proof must hold to the bit: wherever it says "above", the pow it skips is
above, on ratios placed within a few units of the threshold on both sides and far from it, for
every order the kernel uses; and it must skip where the second root is clearly larger, or it
saves nothing."""
import math

import numpy as np
import pytest
from numba import njit

from rocksweep.kernel import taylor


@njit
def root(ratio, inverse):
    return ratio ** inverse


@pytest.mark.parametrize("k", range(taylor.MIN_ORDER, taylor.MAX_ORDER + 2))
def test_a_skipped_pow_is_above_the_first_root(k):
    rng = np.random.default_rng(k)
    inverse = 1.0 / k          # as the workspace's row of reciprocals holds it
    skipped = 0
    for _ in range(3000):
        rho = 10.0 ** rng.uniform(-8.0, 8.0)
        if not 1e-290 < rho ** k < 1e290:
            continue
        # ratios whose k-th root is rho to within a relative 1e-9 (mostly inside the margin's reach)
        # or 1e-3 (far above or below)
        spread = 1e-9 if rng.random() < 0.7 else 1e-3
        ratio = rho ** k * (1.0 + spread * rng.uniform(-1.0, 1.0) * k)
        if taylor._root_is_above(ratio, rho, k):
            skipped += 1
            assert root(ratio, inverse) > rho, (k, ratio, rho)
    assert skipped > 300


def test_the_proof_declines_near_the_threshold_and_outside_the_normal_range():
    rho, k = 2.0, 13
    assert not taylor._root_is_above(rho ** k, rho, k)                 # equal roots: the pow decides
    assert not taylor._root_is_above(rho ** k * (1.0 + 1e-11), rho, k)  # inside the margin
    assert taylor._root_is_above(rho ** k * (1.0 + 1e-9), rho, k)
    assert not taylor._root_is_above(1e300, 1e30, 13)                   # 1e390: beyond the normal range
    assert not taylor._root_is_above(1.0, 1e-30, 13)                    # 1e-390 likewise
    assert not taylor._root_is_above(5.0, math.inf, 13)                 # no first root: nothing to skip


def test_the_step_is_the_min_of_both_roots_to_the_bit():
    """series' step against the min of both pows computed without the skip, on random states."""
    from rocksweep.cell import parameter_vector

    rng = np.random.default_rng(5)
    for order in (8, 13, 20):
        R = taylor.workspace(order)
        for _ in range(300):
            par = parameter_vector(rng.uniform(0.0, 6.0), rng.uniform(0.0, 3.0), 0.9, 15.708, 15.708, 0.0, 0.0, 0.25)
            y = np.array([rng.uniform(-0.9, 0.9), rng.normal() * 10.0 ** rng.uniform(-3, 1)])
            side = 1.0 if rng.random() < 0.5 else -1.0
            step = taylor.series(rng.uniform(0.0, 100.0), y, side, par, 2, order, R)
            size0 = max(1.0, abs(y[0]), abs(y[1]))
            rho = math.inf
            for k in (order - 1, order):
                size = max(abs(R[taylor.ROW_THETA, k]), (k + 1.0) * abs(R[taylor.ROW_THETA, k + 1]))
                if size > 0.0:
                    rho = min(rho, root(size0 / size, R[taylor.ROW_INVERSE, k]))
            assert step == rho * R[taylor.ROW_INVERSE, 0]
