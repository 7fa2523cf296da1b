"""rocksweep.analysis.basin_statistics on id grids built by hand, where the shares can be counted."""
import math

import numpy as np
import pytest

from rocksweep.analysis.basin_statistics import FALL_ID, fall_shares, interleaving, neighbour_disagreement
from rocksweep.regimes import REGIMES

REST = -REGIMES["rest"]


def test_one_basin_does_not_interleave_and_a_checkerboard_interleaves_fully():
    assert interleaving(np.zeros((4, 5), dtype=int)) == (0.0, 0.0)
    checkerboard = np.indices((4, 5)).sum(axis=0) % 2        # attractors 0 and 1 alternating
    assert interleaving(checkerboard) == (1.0, 1.0)


def test_stripes_interleave_along_one_axis_only():
    stripes = np.array([[0, 1, 2]] * 4)                       # each column one attractor
    assert neighbour_disagreement(stripes, 0) == 0.0          # down a column: the same attractor
    assert neighbour_disagreement(stripes, 1) == 1.0
    assert neighbour_disagreement(stripes, -1) == 1.0


def test_pairs_with_an_outcome_are_left_out():
    ids = np.array([[0, 1, FALL_ID],
                    [0, 0, 1],
                    [REST, 0, 0]])
    # along axis 0 (down the columns), pairs with both on an attractor: (0,0) (1,0) (0,0) (1,0): 2 of 4 differ
    assert neighbour_disagreement(ids, 0) == pytest.approx(2 / 4)
    # along axis 1: (0,1) (0,0) (0,1) (0,0): 2 of 4 differ
    assert neighbour_disagreement(ids, 1) == pytest.approx(2 / 4)


def test_no_pair_on_an_attractor_gives_nan_and_a_bad_axis_is_named():
    assert math.isnan(neighbour_disagreement(np.full((3, 3), FALL_ID), 0))
    assert math.isnan(neighbour_disagreement(np.array([[0, FALL_ID, 1]]), 0))     # a single row
    with pytest.raises(ValueError, match=r"`axis` must index the 2-D id array \(got 2\)"):
        neighbour_disagreement(np.zeros((2, 2), dtype=int), 2)


def test_fall_shares_count_the_falls_by_their_starting_rate():
    dtheta0 = np.array([-1.0, -0.5, -0.3, 0.0, 0.3, 0.5])
    ids = np.array([[FALL_ID, FALL_ID, FALL_ID, 0, FALL_ID, FALL_ID],
                    [FALL_ID, 0, 1, 1, 0, 0]])
    shares = fall_shares(ids, dtheta0[None, :], split=0.3)
    # 6 falls; those at exactly -0.3 and +0.3 count in neither share
    assert (shares.falls, shares.starts) == (6, 12)
    assert shares.below == pytest.approx(3 / 6)               # -1.0, -0.5 (row 0), -1.0 (row 1)
    assert shares.above == pytest.approx(1 / 6)               # 0.5 (row 0)


def test_no_falls_give_zero_shares_and_errors_name_the_argument():
    shares = fall_shares(np.zeros((2, 3), dtype=int), np.array([-1.0, 0.0, 1.0]))
    assert (shares.falls, shares.below, shares.above) == (0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"`dtheta0` of shape \(2,\) does not broadcast to the id grid's shape \(2, 3\)"):
        fall_shares(np.zeros((2, 3), dtype=int), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"`split` must be a finite number >= 0 \(got -0.1\)"):
        fall_shares(np.zeros((2, 3), dtype=int), np.zeros(3), split=-0.1)
