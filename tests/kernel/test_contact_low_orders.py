"""The low-order contact screen (``contact.low_orders_clear_step``): a step it clears, without the
force series, is one whose scan of the series changes nothing, to the bit; its low orders are the
series' own bits and its bound of the rest holds; and a step whose minimum of N (or maximum of |F|/N)
beats the running extreme is never cleared. On Taylor steps built as the kernel builds them, from
random states (steep, shallow-minimum and near-zero N among them) and from states along the (1,1)
orbit and in free rocking, against running extremes from far off to just at the step's own."""
import math

import numpy as np
import pytest

import rocksweep
from rocksweep.cell import parameter_vector
from rocksweep.kernel import contact, polynomial, taylor

PSI = math.atan(0.25)
OMEGA = 15.708
K = contact.LOW_ORDERS
DENSE = 2001  # points of the dense check on [0, x_hi]


def _step(par, tau0, theta, dtheta, order, h_max):
    """A Taylor step from (theta, dtheta) at tau0 as the kernel takes it: the series, its pivot, its
    span (Jorba and Zou's rule, at most ``h_max``)."""
    side = 1.0 if theta > 0.0 or (theta == 0.0 and dtheta > 0.0) else -1.0
    rows = taylor.workspace(order)
    h = min(taylor.series(tau0, np.array([theta, dtheta]), side, par, 2, order, rows), h_max)
    return rows, side, h


def test_the_dense_check_rounds_as_the_scan_does():
    rng = np.random.default_rng(2)
    poly = rng.normal(size=(2, 14)) * 0.3 ** np.arange(14)
    x = rng.uniform(0.0, 1.0, 500)
    assert _horner(poly, 0, x).tobytes() == np.array([polynomial.poly_value(poly, 0, xi) for xi in x]).tobytes()


def _force_poly(rows, side, par, order, h):
    poly = np.zeros((2, order + 1))
    taylor.force_series(rows, side, par, order, h, poly)
    return poly


def _horner(poly, i, x):
    """``polynomial.poly_value`` on an array of x: the same operations in the same order, so the same
    rounding (numba compiles it without contraction into fused multiply-adds)."""
    v = np.full_like(x, poly[i, -1])
    for k in range(poly.shape[1] - 2, -1, -1):
        v = v * x + poly[i, k]
    return v


def _dense(poly, x_hi):
    """N, F (as the scan's Horner evaluation rounds them) on a dense grid of [0, x_hi]."""
    x = np.linspace(0.0, x_hi, DENSE)
    return _horner(poly, 0, x), _horner(poly, 1, x)


def _screen(rows, side, par, order, h, x_hi, extremes):
    low = np.zeros((2, K + 1))
    cleared = contact.low_orders_clear_step(rows, side, par, order, h, x_hi, low, extremes)
    return cleared, low


def _scan(poly, h, x_hi, side, par, extremes):
    """The scan as the kernel runs it on a Taylor step's force series; returns x where contact is lost or -1."""
    return contact.scan_step(poly, 0.0, h, x_hi, side, par, polynomial.curvature_bound(poly, 0, x_hi) / h ** 2,
                             polynomial.curvature_bound(poly, 1, x_hi) / h ** 2, extremes,
                             contact.FROM_FORCE_SERIES, contact.scan_workspace())


def _check(par, rows, side, order, h, x_hi, extremes):
    """Screen one step against ``extremes``; where it clears, the scan must change nothing, to the bit.
    Returns whether it cleared."""
    before = extremes.copy()
    cleared, low = _screen(rows, side, par, order, h, x_hi, extremes)
    assert extremes.tobytes() == before.tobytes()  # the screen itself writes no extreme
    poly = _force_poly(rows, side, par, order, h)
    assert low.tobytes() == poly[:, :K + 1].tobytes()  # the series' own low orders, to the bit
    if cleared:
        normal, friction = _dense(poly, x_hi)
        assert normal.min() > 0.0 and normal.min() >= extremes[0]
        assert np.all(np.abs(friction) / normal <= extremes[1])
        scanned = extremes.copy()
        assert _scan(poly, h, x_hi, side, par, scanned) == -1.0
        assert scanned.tobytes() == before.tobytes()  # the scan found nothing new, to the bit
    return cleared


def _extremes_near(poly, x_hi, rng):
    """Running extremes from far below the step's own (min N, max |F|/N) to just at or past them: the
    margin is mostly above the bound of the series' rest (~3e-4 on these steps), often far below it."""
    normal, friction = _dense(poly, x_hi)
    ratio = (np.abs(friction) / normal).max() if normal.min() > 0.0 else math.inf
    exponent = rng.uniform(-3.5, -0.5) if rng.random() < 0.6 else rng.uniform(-15.0, -3.5)
    margin = 10.0 ** exponent * rng.choice([1.0, -1.0], p=[0.8, 0.2])
    return np.array([normal.min() - margin, ratio * (1.0 + margin)])


CELLS = [  # (A_h, A_v): the (1,1) orbit's, the headline cell's, free rocking, near lift-off, strong vertical
    (3.0, 0.0), (3.0, 2.3), (0.0, 0.0), (6.0, 2.2), (1.03, 0.0), (2.0, 3.9)]


@pytest.mark.parametrize("A_h, A_v", CELLS)
def test_a_random_step_the_low_orders_clear_is_one_whose_scan_changes_nothing(A_h, A_v):
    rng = np.random.default_rng(int(10 * A_h + A_v * 100))
    e = 1.0 if A_h == 0.0 else 0.912
    cleared = kept = near_zero = 0
    for tol in (1e-8, 1e-10, 1e-12):
        order = taylor.order_for(tol)
        for _ in range(50):
            par = parameter_vector(A_h, A_v, e, OMEGA, OMEGA, rng.uniform(0, 6), rng.uniform(0, 6), PSI)
            steep = rng.random() < 0.3   # a fast swing: N steep across the step, low on it
            theta = rng.uniform(-0.3, 0.3)
            dtheta = rng.uniform(-4.0, 4.0) if steep else rng.uniform(-1.0, 1.0)
            h_max = 1.0 if A_h == A_v == 0.0 else 0.1
            rows, side, h = _step(par, rng.uniform(0.0, 50.0), theta, dtheta, order, h_max)
            x_hi = 1.0 if rng.random() < 0.5 else rng.uniform(0.05, 1.0)  # a step cut at an event
            poly = _force_poly(rows, side, par, order, h)
            normal, _ = _dense(poly, x_hi)
            near_zero += 0.0 < normal.min() < 0.05
            extremes = _extremes_near(poly, x_hi, rng)
            if _check(par, rows, side, order, h, x_hi, extremes):
                cleared += 1
            else:
                kept += 1
    assert cleared > 10 and kept > 10  # both outcomes exercised
    if A_v > 3.0:
        assert near_zero > 5   # G dips to 1 - psi A_v: N near zero on some steps


@pytest.mark.parametrize("name, cell, t_end, running", [
    ("(1,1) orbit", dict(A_h=3.0, e=0.912, dtheta0=0.1), 200.0, 0.95),
    ("headline", dict(A_h=3.0, A_v=2.3, e=0.912, dtheta0=0.1), 200.0, 0.5),
    ("free rocking", dict(A_h=0.0, e=1.0, theta0=0.5), 40.0, 0.4),
])
def test_steps_along_a_trajectory_against_its_own_running_extremes(name, cell, t_end, running):
    # states along the trajectory, each the start of a kernel-like step, screened against the run's
    # extremes (as the running extremes are late in a run: a recurring minimum of N a few 1e-3 below
    # the steps' shallow minima on the (1,1) orbit) and against extremes just at the step's own
    t_eval = np.linspace(0.5 * t_end, t_end, 240)[:-1]
    response = rocksweep.simulate(t_end=t_end, t_eval=t_eval, **cell)
    par = parameter_vector(cell["A_h"], cell.get("A_v", 0.0), cell["e"], OMEGA, OMEGA, 0.0, 0.0, PSI)
    order = taylor.order_for(1e-10)
    h_max = 1.0 if cell["A_h"] == 0.0 else 0.1
    rng = np.random.default_rng(5)
    cleared = kept = 0
    for tau0, theta, dtheta in zip(t_eval, response.theta, response.dtheta):
        rows, side, h = _step(par, tau0, theta, dtheta, order, h_max)
        for x_hi in (1.0, rng.uniform(0.05, 1.0)):
            run_extremes = np.array([response.min_normal_force, response.mu_required])
            cleared += _check(par, rows, side, order, h, x_hi, run_extremes)
            poly = _force_poly(rows, side, par, order, h)
            if _check(par, rows, side, order, h, x_hi, _extremes_near(poly, x_hi, rng)):
                cleared += 1
            else:
                kept += 1
    assert kept > 10
    # sharp enough to matter: against the run's own extremes most steps clear
    assert cleared > running * len(t_eval) * 2


def test_a_step_whose_extreme_beats_the_running_one_is_never_cleared():
    # the running minimum set just above the smallest N the scan would read on the step (or the
    # running |F|/N just below its largest): a scan would record a new extreme, so no screen may clear
    rng = np.random.default_rng(19)
    order = taylor.order_for(1e-10)
    checked = 0
    for _ in range(300):
        A_h, A_v = CELLS[rng.integers(len(CELLS))]
        par = parameter_vector(A_h, A_v, 0.912, OMEGA, OMEGA, rng.uniform(0, 6), rng.uniform(0, 6), PSI)
        rows, side, h = _step(par, rng.uniform(0.0, 50.0), rng.uniform(-0.3, 0.3), rng.uniform(-2.0, 2.0), order,
                              1.0 if A_h == A_v == 0.0 else 0.1)
        x_hi = rng.uniform(0.05, 1.0)
        poly = _force_poly(rows, side, par, order, h)
        normal, friction = _dense(poly, x_hi)
        if normal.min() <= 0.0:
            continue
        n_min = normal.min()
        ratio = (np.abs(friction) / normal).max()
        above = np.nextafter(n_min, math.inf) + rng.choice([0.0, 1e-15, 1e-9]) * n_min
        assert not _screen(rows, side, par, order, h, x_hi, np.array([above, math.inf]))[0]
        below = np.nextafter(ratio, 0.0) * (1.0 - rng.choice([0.0, 1e-15, 1e-9]))
        assert not _screen(rows, side, par, order, h, x_hi, np.array([0.0, below]))[0]
        # ... while the same step, against extremes a little outside its own, clears (the screen is sharp)
        checked += _screen(rows, side, par, order, h, x_hi, np.array([n_min - 1e-2, 1.01 * ratio + 1e-2]))[0]
    assert checked > 200


def test_the_tail_bound_holds_for_the_series_as_built():
    rng = np.random.default_rng(29)
    for _ in range(200):
        A_h, A_v = CELLS[rng.integers(len(CELLS))]
        order = taylor.order_for(10.0 ** rng.uniform(-13.0, -7.0))
        par = parameter_vector(A_h, A_v, 0.912, OMEGA, 20.0, rng.uniform(0, 6), rng.uniform(0, 6), PSI)
        rows, side, h = _step(par, rng.uniform(0.0, 50.0), rng.uniform(-0.4, 0.4), rng.uniform(-3.0, 3.0), order,
                              1.0 if A_h == A_v == 0.0 else 0.1)
        x_bound = rng.uniform(0.05, 1.0)
        low = np.zeros((2, K + 1))
        tail_n, tail_f, size_n, size_f = taylor.force_series_low(rows, side, par, order, h, x_bound, low)
        poly = _force_poly(rows, side, par, order, h)
        weights = np.abs(poly) * x_bound ** np.arange(order + 1)
        assert weights[0, K + 1:].sum() <= tail_n and weights[1, K + 1:].sum() <= tail_f
        assert weights[0].sum() <= size_n and weights[1].sum() <= size_f
        # and not so loose that it would never clear: within a hundred times the rest's own weight
        assert tail_n <= 100.0 * weights[0, K + 1:].sum() + 1e-11 * size_n


@pytest.mark.parametrize("degree", [2, 3, 4, 5, 6])
def test_the_minimum_bound_of_a_low_degree_polynomial(degree):
    rng = np.random.default_rng(degree)
    sharp = 0
    for _ in range(300):
        poly = np.zeros((1, degree + 1))
        poly[0] = rng.normal(size=degree + 1) * rng.uniform(0.05, 0.6) ** np.arange(degree + 1)
        if rng.random() < 0.5:  # a shallow minimum inside: c1 < 0 < c2
            poly[0, 1] = -abs(poly[0, 1])
            poly[0, 2] = abs(poly[0, 2]) + abs(poly[0, 1])
        xb = rng.uniform(0.1, 1.0)
        xa = -1.2e-6 * xb
        sign = rng.choice([1.0, -1.0])
        x = np.linspace(xa, xb, 20001)
        values = sign * _horner(poly, 0, x)
        bound = polynomial.minimum_bound(poly, 0, sign, xa, xb)
        assert bound <= values.min()
        scale = np.abs(poly[0]).sum()
        sharp += values.min() - bound < 1e-12 * scale
    # sharp (to rounding, plus the grid's own coarseness) on the convex ones, at least
    assert sharp > 100


def test_the_minimum_bound_is_sharp_at_a_shallow_minimum_where_the_coefficient_bound_is_not():
    # N = 1 - 0.1 x + 0.2 x^2 + 0.01 x^3: its minimum inside [0, 1]; value_bounds drops the rising terms
    poly = np.array([[1.0, -0.1, 0.2, 0.01, -0.002]])
    slope_roots = np.roots(np.polyder(poly[0, ::-1]))
    inside = [x.real for x in slope_roots if abs(x.imag) < 1e-12 and 0.0 <= x.real <= 1.0]
    exact = min(np.polyval(poly[0, ::-1], x) for x in inside + [0.0, 1.0])
    assert exact - 1e-12 <= polynomial.minimum_bound(poly, 0, 1.0, 0.0, 1.0) <= exact
    assert polynomial.value_bounds(poly, 0, 1.0)[0] < exact - 0.05


def test_an_end_at_a_running_extreme_sends_the_step_to_the_series():
    # which screen runs: an end's N at the running minimum, or its |F|/N at the running maximum, skips
    # the low-order screen (it could not clear the step); ends clear of both leave it to run
    extremes = np.array([0.8, 0.3])
    assert contact.ends_near_extremes(0.8, 0.1, 0.95, 0.1, extremes)
    assert contact.ends_near_extremes(0.95, 0.1, 0.8 * (1.0 + 1e-7), 0.1, extremes)
    assert contact.ends_near_extremes(0.9, 0.27, 0.95, 0.1, extremes)
    assert contact.ends_near_extremes(0.9, 0.1, -0.01, 0.1, extremes)
    assert not contact.ends_near_extremes(0.9, 0.1, 0.95, -0.2, extremes)


def test_the_coefficient_bounds_tried_first_hold_on_both_sides_of_zero():
    # the screen's first bounds, c_0 - sum_k>=1 |c_k| X^k below and sum_k |c_k| X^k above |P|, on the
    # interval [-(X - x_hi), X] the widened step reaches; the screen adds its own rounding slack
    rng = np.random.default_rng(8)
    for _ in range(300):
        poly = rng.normal(size=(2, K + 1)) * rng.uniform(0.05, 0.8) ** np.arange(K + 1)
        x_big = rng.uniform(0.05, 1.0) * contact.SERIES_BOUND_WIDENING
        x = np.linspace(-(x_big - x_big / contact.SERIES_BOUND_WIDENING), x_big, 501)
        total = contact._coefficient_sum(poly, 0, x_big)
        values = _horner(poly, 0, x)
        assert np.abs(values).max() <= total * (1.0 + 1e-14)
        assert 2.0 * poly[0, 0] - total * (1.0 + 1e-14) <= values.min()
