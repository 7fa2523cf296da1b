"""The normal force N(tau) as an event of the continuous trajectory, and the extremes of N and |F|/N.

Pure numba (docs/model.md §5). Lift-off (N = 0) hides where step ends do not look: in a dip of N
between two step ends with N > 0, and right after an impact, on the new pivot. The extremes that
users mask atlases by (``min_normal_force``, ``mu_required``) are extremes of the continuous
trajectory, not of the step ends.

Reading N on a step's dense output costs a force evaluation per point, so it is done only in
the steps that need it. Each step is screened first by a bound: with ``|N''| <= M`` on the step,
``N >= min(N_start, N_end) - M h^2 / 8`` anywhere on it (the linear interpolant's error). M is a
rigorous bound from the forcing amplitudes and a bound on |Theta'| over the step
(``force_curvature_bounds``; on a Taylor step the same bound from the run's coefficients, with the
angle bounded on the step: ``curvature_coefficients``, ``screen_curvatures``). A step is scanned
only when that bound leaves room for N <= 0 or
for a new extreme. On a periodic orbit that is still once or twice a period, where the recurring
minimum of N is approached (the bound cannot exclude it); the cost is in BENCHMARKS.md. A Taylor
step this bound keeps is screened again from the low orders of the forces' series and a bound on
the rest (``low_orders_clear_step``), without building the series, then, if the series is built,
by its coefficient bounds (``series_clears_step``): each clears a step only where the scan provably
would change nothing. A
scanned step is sampled at ``SCAN_POINTS`` + 1 points and the same bound, on each sub-interval, decides where a minimum of N (or a maximum of |F|/N)
could beat the running extreme; there it is refined by Brent's minimisation on the polynomial
(not on a force series' sub-interval where N, or |F|/N, is proven monotone: its extreme is an end
sample), and a zero of N is bracketed and bisected to machine precision in the step fraction.
"""
import math

import numpy as np
from numba import njit

from rocksweep.kernel import polynomial, taylor
from rocksweep.kernel.polynomial import SCAN_POINTS  # the sub-intervals of a step a bound is checked on, as in the crossing search
from rocksweep.kernel.dynamics import I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PSI, contact_forces

NORMAL, FRICTION = 0, 1   # the rows of the scan's samples
# The minimum of a sub-interval is located to this fraction of its width, so that the extreme's
# value is exact to ~ M (MINIMUM_XTOL h / 8)^2, far below 1e-12; a bounded number of iterations.
MINIMUM_XTOL = 3e-7
MINIMUM_ITERATIONS = 100
GOLDEN_SHORT = 0.5 * (3.0 - math.sqrt(5.0))   # 1 - 1/golden ratio, Brent's golden-section step
# N below this is "not positive" when computing |F|/N: the ratio there is unbounded.
TINY_NORMAL = 1e-300


@njit(cache=True)
def acceleration_bound(par):
    """A bound on |Theta''| on either pivot at any angle: |A_h| + (1 + psi |A_v|) / psi."""
    psi = par[I_PSI]
    return abs(par[I_A_H]) + (1.0 + psi * abs(par[I_A_V])) / psi


@njit(cache=True)
def _forcing_bounds(par):
    """Bounds on |G|, |G'|, |G''| and |H|, |H'|, |H''| (G = 1 + psi A_v s_v, H = A_h s_h, per tau)."""
    psi = par[I_PSI]
    G0 = 1.0 + psi * abs(par[I_A_V])
    G1 = psi * abs(par[I_A_V]) * par[I_OMEGA_V]
    G2 = G1 * par[I_OMEGA_V]
    H0 = abs(par[I_A_H])
    H1 = H0 * par[I_OMEGA_H]
    H2 = H1 * par[I_OMEGA_H]
    return G0, G1, G2, H0, H1, H2


@njit(cache=True)
def force_curvature_bounds(par, v_max):
    """Bounds on |d^2 N/dtau^2| and |d^2 F/dtau^2| (per unit weight) while rocking with |Theta'| <= v_max.

    From the terms of docs/model.md §5, each a product of a forcing term (G = 1 + psi A_v s_v,
    H = A_h s_h, their derivatives bounded by the amplitudes times powers of Omega), a function
    of phi = psi (1 - s Theta) (|phi'| <= psi v_max, |phi''| <= psi |Theta''|) and of Theta'^2.
    """
    psi = par[I_PSI]
    G0, G1, G2, H0, H1, H2 = _forcing_bounds(par)
    A0 = H0 + G0 / psi                                       # |Theta''|
    A1 = H1 + H0 * psi * v_max + G1 / psi + G0 * v_max       # |Theta'''|
    p1 = psi * v_max                                         # |phi'|
    p2 = psi * A0                                            # |phi''|
    trig2 = 2.0 * p1 * p1 + p2                               # |(sin^2)''|, |(sin cos)''|, |(cos^2)''| <=
    W0 = v_max * v_max                                       # Theta'^2 and its derivatives
    W1 = 2.0 * v_max * A0
    W2 = 2.0 * (A0 * A0 + v_max * A1)
    w2_term = 0.75 * psi * psi * (W2 + 2.0 * W1 * p1 + W0 * (p1 * p1 + p2))
    # N = G (1 - 3/4 sin^2) - 3/4 s psi H sin cos - 3/4 psi^2 W cos
    curv_normal = (G2 + 1.5 * G1 * p1 + 0.75 * G0 * trig2
                   + 0.75 * psi * (0.5 * H2 + 2.0 * H1 * p1 + H0 * trig2) + w2_term)
    # F = psi H (1 - 3/4 cos^2) - 3/4 s G sin cos + 3/4 s psi^2 W sin
    curv_friction = (psi * (H2 + 1.5 * H1 * p1 + 0.75 * H0 * trig2)
                     + 0.75 * (0.5 * G2 + 2.0 * G1 * p1 + G0 * trig2) + w2_term)
    return curv_normal, curv_friction


# The relative widening of ``curvature_coefficients`` over ``force_curvature_bounds``, for the
# rounding of both (a few tens of units of 2^-53 of sums of non-negative terms)
CURVATURE_WIDENING = 1e-12


@njit(cache=True)
def curvature_coefficients(par):
    """``force_curvature_bounds`` multiplied out in v_max, its coefficients fixed for a run, with the
    factors of the forcing's second derivatives that depend on the angle left apart: |sin phi cos phi|
    (<= 1/2 there) in N's H'' term and F's G'' term, and 1 - 3/4 cos^2 phi = 1/4 + 3/4 sin^2 phi
    (<= 1 there) in F's H'' term. Returns (n0, n1, n2, n4, n_sc, f0, f1, f2, f4, f_sc, f_h) with

        |N''| <= n0 + n_sc |sin cos| + n1 v + n2 v^2 + n4 v^4,
        |F''| <= f0 + f_sc |sin cos| + f_h (1/4 + 3/4 sin^2) + f1 v + f2 v^2 + f4 v^4

    (``screen_curvatures``, there is no v^3 term). Each coefficient is a sum of products of
    non-negative terms, widened by CURVATURE_WIDENING, so that with those factors at 1/2 and 1 the
    bounds are at least those ``force_curvature_bounds`` computes (the tests check it)."""
    psi = par[I_PSI]
    G0, G1, G2, H0, H1, H2 = _forcing_bounds(par)
    A0 = H0 + G0 / psi                 # the bound on |Theta''|
    a10 = H1 + G1 / psi                # the bound on |Theta'''| is a10 + a11 v
    a11 = H0 * psi + G0
    psi2 = psi * psi
    p2 = psi * A0                      # the bound on |phi''|
    # Theta'^2's part, 3/4 psi^2 (W'' + 2 W' phi' + W (phi'^2 + phi'')), by powers of v
    w0 = 0.75 * psi2 * 2.0 * A0 * A0
    w1 = 0.75 * psi2 * 2.0 * a10
    w2 = 0.75 * psi2 * (2.0 * a11 + 4.0 * A0 * psi + p2)
    w4 = 0.75 * psi2 * psi2
    # the G and H terms, with trig2 = 2 psi^2 v^2 + p2
    n0 = G2 + 0.75 * G0 * p2 + 0.75 * psi * H0 * p2 + w0
    n1 = 1.5 * G1 * psi + 1.5 * psi2 * H1 + w1
    n2 = 1.5 * G0 * psi2 + 1.5 * psi * H0 * psi2 + w2
    n_sc = 0.75 * psi * H2
    f0 = 0.75 * psi * H0 * p2 + 0.75 * G0 * p2 + w0
    f1 = 1.5 * psi2 * H1 + 1.5 * G1 * psi + w1
    f2 = 1.5 * psi * H0 * psi2 + 1.5 * G0 * psi2 + w2
    f_sc = 0.75 * G2
    f_h = psi * H2
    widen = 1.0 + CURVATURE_WIDENING
    return (n0 * widen, n1 * widen, n2 * widen, w4 * widen, n_sc * widen,
            f0 * widen, f1 * widen, f2 * widen, w4 * widen, f_sc * widen, f_h * widen)


@njit(cache=True)
def phase_bound(psi, side, theta0, swing):
    """A bound on |phi| = psi |1 - s Theta| over a step on pivot ``side`` from Theta = theta0 on which
    |Theta - theta0| <= swing: psi (|1 - s theta0| + swing). About psi near the upright (at the
    impacts, where N is least)."""
    return psi * (abs(1.0 - side * theta0) + swing)


@njit(cache=True)
def screen_curvatures(n0, n1, n2, n4, n_sc, f0, f1, f2, f4, f_sc, f_h, v_max, phi_max):
    """(|N''|, |F''|) bounds from ``curvature_coefficients`` at |Theta'| <= v_max and |phi| <= phi_max
    (|sin phi cos phi| = |sin 2 phi| / 2 <= min(1/2, phi_max), sin^2 phi <= min(1, phi_max^2)): what
    ``step_needs_scan`` screens a Taylor step with, where they decide only whether a further screen
    runs, never what a scan records."""
    sin_cos = min(0.5, phi_max)
    h_factor = 0.25 + 0.75 * min(1.0, phi_max * phi_max)
    v2 = v_max * v_max
    normal = (n0 + n_sc * sin_cos) + v_max * (n1 + v_max * (n2 + v2 * n4))
    friction = (f0 + f_sc * sin_cos + f_h * h_factor) + v_max * (f1 + v_max * (f2 + v2 * f4))
    return normal, friction


@njit(cache=True)
def forces_at(poly, tau0, h, x, side, par):
    """N/(M g) and F/(M g) at step fraction x of the dense polynomial ``poly``."""
    return contact_forces(tau0 + x * h, polynomial.poly_value(poly, 0, x), polynomial.poly_value(poly, 1, x), side, par)


@njit(cache=True)
def step_needs_scan(n_start, f_start, n_end, f_end, span, curv_normal, curv_friction, extremes):
    """Whether N could reach 0, or N or |F|/N a new extreme, on a step of ``span`` tau whose ends
    have the forces (n_start, f_start), (n_end, f_end). ``extremes`` = [min N, max |F|/N]."""
    slack_n = curv_normal * span * span / 8.0
    n_low = min(n_start, n_end) - slack_n
    if n_low <= 0.0 or n_low < extremes[0]:
        return True
    f_high = max(abs(f_start), abs(f_end)) + curv_friction * span * span / 8.0
    return f_high / n_low > extremes[1]


# The forces' series are bounded on a step slightly longer than the scanned one, so that the bound
# also holds at the points Brent's minimisation may place a tolerance past a sub-interval's end
SERIES_BOUND_WIDENING = 1.0 + 4.0 * MINIMUM_XTOL


@njit(cache=True)
def series_clears_step(force_poly, x_hi, extremes):
    """Whether the forces' own polynomials (rows NORMAL and FRICTION, ``taylor.force_series``) prove
    that a scan of [0, x_hi] would change nothing: N stays positive and >= extremes[0] and |F|/N
    <= extremes[1] at every point of the step, by the coefficient bounds of
    ``polynomial.value_bounds`` (widened for the rounding of Horner's evaluation, which the scan
    reads them by). Every value the scan computes lies within these bounds, and min, max and the
    rounded division are monotone, so a step this clears would leave ``extremes`` bit for bit as
    it is: skipping its scan changes no answer. The curvature screen (``step_needs_scan``) bounds
    N through |N''| over the whole step; these bounds follow the step's own series, and clear the
    steps where N is far from its extremes but the step is long."""
    x_bound = x_hi * SERIES_BOUND_WIDENING
    n_low, _ = polynomial.value_bounds(force_poly, NORMAL, x_bound)
    if not (n_low > 0.0 and n_low >= extremes[0]):
        return False
    f_low, f_high = polynomial.value_bounds(force_poly, FRICTION, x_bound)
    return max(abs(f_low), abs(f_high)) / n_low <= extremes[1]


# The orders of the forces' series the low-order screen computes exactly (``low_orders_clear_step``):
# its workspace has LOW_ORDERS + 1 columns. 4 clears 8018 of the 8023 steps of the (1,1) orbit the
# curvature screen keeps, 3 about half (BENCHMARKS.md, "The low-order screen: the force series not built ...")
LOW_ORDERS = 4
# The widening of that screen's bounds, relative to the forces' size on the step, for the rounding
# of the scan's Horner evaluation of the full series (at most 2 order 2^-53 of that size, 7e-15 at
# order 30): over a hundred times what it needs
HORNER_SLACK = 1e-12


# An end of the step within this (relative) of a running extreme: the low-order screen, whose bound
# lies below the step's N by the bound of the series' rest (1e-5 and more on the kernel's steps), would not clear it
NEAR_EXTREME = 1e-6


@njit(cache=True)
def ends_near_extremes(n_start, f_start, n_end, f_end, extremes):
    """Whether N or |F|/N at an end of the step (the forces at its ends, from the state) lies within
    NEAR_EXTREME of the running extreme, or beyond it: then ``low_orders_clear_step`` could not clear
    it (in free rocking, the steps that end on an impact, where N is least), and the series is built
    at once. Only which screen runs depends on this, never what the scan records."""
    n_low = min(n_start, n_end)
    if n_low <= 0.0 or n_low - extremes[0] <= NEAR_EXTREME * abs(extremes[0]):
        return True
    return max(abs(f_start), abs(f_end)) / n_low >= extremes[1] * (1.0 - NEAR_EXTREME)


@njit(cache=True)
def _coefficient_sum(poly, i, x_big):
    """sum_k |c_k| X^k of row i of ``poly`` (X = x_big): |P_i(x)| <= it, and |P_i(x) - c_0| <= it - |c_0|,
    wherever |x| <= X."""
    degree = poly.shape[1] - 1
    total = abs(poly[i, degree])
    for k in range(degree - 1, -1, -1):
        total = total * x_big + abs(poly[i, k])
    return total


@njit(cache=True)
def low_orders_clear_step(series_rows, side, par, order, h, x_hi, low, extremes):
    """Whether a scan of [0, x_hi] of the forces' series would change nothing, proven without
    building the series: ``series_clears_step``'s claim (N > 0, N >= extremes[0] and |F|/N <=
    extremes[1] at every point the scan can read, each value as the scan's Horner evaluation rounds
    it), from the series' orders 0..K computed as ``taylor.force_series`` computes them (into
    ``low``, K + 1 columns) and a bound on the rest (``taylor.force_series_low``).

    N's low-order polynomial is bounded below by its coefficients (c_0 - sum_k>=1 |c_k| X^k) or, where
    that is not enough, by ``polynomial.minimum_bound`` (sharp at the shallow minimum N has inside
    most such steps, which the coefficient bound misses by about its slope); |F|'s above by its
    coefficients (sum_k |c_k| X^k) or, where that is not enough, F's above and below by
    ``polynomial.minimum_bound``; then the orders above K and the scan's rounding are taken off
    (added), and the coefficient bounds widened by the rounding of their own sums. The interval is
    the step's, widened as ``series_clears_step`` widens it on both sides, for the points Brent's
    minimisation can place a tolerance past a sub-interval's end (|x| <= X there). As there, every
    value the scan would compute lies within these bounds and min, max and the rounded division
    are monotone, so a step this clears would leave ``extremes`` as it is, to the bit, and lose no
    contact: skipping the series and the scan changes no answer."""
    x_bound = x_hi * SERIES_BOUND_WIDENING
    tail_n, tail_f, size_n, size_f = taylor.force_series_low(series_rows, side, par, order, h, x_bound, low)
    x_before = x_hi - x_bound  # as far before 0 as the widening reaches past x_hi
    n_margin = tail_n + HORNER_SLACK * size_n
    n_sum = _coefficient_sum(low, NORMAL, x_bound)
    # (2 c_0 - sum_k |c_k| X^k <= c_0 - sum_k>=1 |c_k| X^k whatever c_0's sign)
    n_low = 2.0 * low[NORMAL, 0] - n_sum - polynomial.ROUNDING_SLACK * n_sum - n_margin
    sharp = False
    if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
        n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
        if not (n_low > TINY_NORMAL and n_low >= extremes[0]):
            return False
        sharp = True
    f_margin = tail_f + HORNER_SLACK * size_f
    f_sum = _coefficient_sum(low, FRICTION, x_bound)
    if (f_sum + polynomial.ROUNDING_SLACK * f_sum + f_margin) / n_low <= extremes[1]:
        return True
    f_high = max(-polynomial.minimum_bound(low, FRICTION, -1.0, x_before, x_bound),
                 -polynomial.minimum_bound(low, FRICTION, 1.0, x_before, x_bound)) + f_margin
    if f_high / n_low <= extremes[1]:
        return True
    if sharp:
        return False
    # N's coefficient bound cleared N but is too low for the ratio: its sharp bound, as before
    n_low = polynomial.minimum_bound(low, NORMAL, 1.0, x_before, x_bound) - n_margin
    return n_low > TINY_NORMAL and f_high / n_low <= extremes[1]


# Where a scan reads the forces: from the state's polynomial (a force evaluation per point) or
# from polynomials of N and F themselves (rows 0 and 1; the Taylor method's, ``taylor.force_series``)
FROM_STATE, FROM_FORCE_SERIES = 0, 1


@njit(cache=True)
def _forces(poly, tau0, h, x, side, par, source):
    if source == FROM_FORCE_SERIES:
        return polynomial.poly_value(poly, 0, x), polynomial.poly_value(poly, 1, x)
    return forces_at(poly, tau0, h, x, side, par)


@njit(cache=True)
def _objective(poly, tau0, h, x, side, par, which, source):
    """N (which = 0) or -|F|/N (which = 1) at x: both are minimised."""
    normal, friction = _forces(poly, tau0, h, x, side, par, source)
    if which == 0:
        return normal
    if normal <= TINY_NORMAL:
        return -math.inf
    return -abs(friction) / normal


@njit(cache=True)
def smallest_on(poly, tau0, h, xa, xb, side, par, which, source):
    """(x, value) of the smallest objective on [xa, xb], the ends included: Brent's minimisation
    (parabolic steps through the three best points, golden-section steps when a parabola is not
    trusted), to ``MINIMUM_XTOL`` of the interval in x: on a smooth minimum the parabolic steps
    converge superlinearly, where golden section alone shrinks the interval by 0.618 an evaluation."""
    fa = _objective(poly, tau0, h, xa, side, par, which, source)
    fb = _objective(poly, tau0, h, xb, side, par, which, source)
    a, b = xa, xb
    tol = MINIMUM_XTOL * (xb - xa)
    x = a + GOLDEN_SHORT * (b - a)
    w = x
    v = x
    fx = _objective(poly, tau0, h, x, side, par, which, source)
    fw = fx
    fv = fx
    d = 0.0
    step_before = 0.0
    for _ in range(MINIMUM_ITERATIONS):
        middle = 0.5 * (a + b)
        if abs(x - middle) <= 2.0 * tol - 0.5 * (b - a):
            break
        parabolic = False
        if abs(step_before) > tol:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            if abs(p) < abs(0.5 * q * step_before) and p > q * (a - x) and p < q * (b - x):
                step_before = d
                d = p / q
                u = x + d
                if u - a < 2.0 * tol or b - u < 2.0 * tol:
                    d = tol if x < middle else -tol
                parabolic = True
        if not parabolic:
            step_before = (b - x) if x < middle else (a - x)
            d = GOLDEN_SHORT * step_before
        u = x + d if abs(d) >= tol else x + (tol if d > 0.0 else -tol)
        fu = _objective(poly, tau0, h, u, side, par, which, source)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv = w, fw
            w, fw = x, fx
            x, fx = u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv = w, fw
                w, fw = u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    best_x, best = (xa, fa) if fa <= fb else (xb, fb)
    if fx < best:
        best_x, best = x, fx
    return best_x, best


@njit(cache=True)
def normal_root(poly, tau0, h, xa, xb, side, par, source):
    """The x in [xa, xb] where N falls to 0, given N(xa) > 0 >= N(xb): bisection to machine
    precision; returns the right end, where N <= 0 (the block has just lost contact)."""
    for _ in range(200):
        xm = 0.5 * (xa + xb)
        if xm <= xa or xm >= xb:
            break
        normal, _ = _forces(poly, tau0, h, xm, side, par, source)
        if normal > 0.0:
            xa = xm
        else:
            xb = xm
    return xb


@njit(cache=True)
def _value_and_size(poly, i, x):
    """(P_i(x), sum_k |c_k| x^k) by Horner: the size bounds the rounding of the value."""
    degree = poly.shape[1] - 1
    v = poly[i, degree]
    size = abs(v)
    for k in range(degree - 1, -1, -1):
        v = v * x + poly[i, k]
        size = size * x + abs(poly[i, k])
    return v, size


@njit(cache=True)
def _slope_and_size(poly, i, x):
    """(P_i'(x), sum_k k |c_k| x^(k-1)) by Horner."""
    degree = poly.shape[1] - 1
    v = degree * poly[i, degree]
    size = abs(v)
    for k in range(degree - 1, 0, -1):
        v = v * x + k * poly[i, k]
        size = size * x + k * abs(poly[i, k])
    return v, size


# The half-width of a sub-interval, widened for the rounding of its ends and midpoint
HALF_WIDTH_WIDENING = 1.0 + 1e-12


@njit(cache=True)
def normal_is_monotone(poly, xa, xb, curvature):
    """Whether N (row NORMAL of a force polynomial) is proven strictly monotone on [xa, xb]: its
    slope at the midpoint exceeds, by a margin for Horner's rounding, how far the slope can move
    over half the width with |N''| <= ``curvature`` (in x, on the step). Then N's smallest value
    there is at an end, where the scan has sampled it already, and Brent's minimisation, whose
    points all lie in [xa, xb], returns that end's value (``scan_step``), unless one of its points
    falls so near the end (~1e-14 of the width) that an interior value rounds below the end's: not
    excluded by a proof, and not seen (BENCHMARKS.md, "The contact target of issue #19")."""
    half = 0.5 * (xb - xa) * HALF_WIDTH_WIDENING
    slope, size = _slope_and_size(poly, NORMAL, 0.5 * (xa + xb))
    return abs(slope) > curvature * half + 4.0 * polynomial.ROUNDING_SLACK * size


@njit(cache=True)
def ratio_is_monotone(poly, xa, xb, curv_normal, curv_friction, samples, j, slack_n, slack_f):
    """Whether |F|/N is proven strictly monotone on the sub-interval [xa, xb] between samples j - 1
    and j of a force polynomial (curvatures in x, on the step; slacks, the scan's bounds of the dip
    between two samples, in the forces' units): F keeps one sign there
    (its end samples have one sign and are farther from 0 than F can dip between them, ``slack_f``)
    and (F/N)' = (F' N - F N') / N^2 keeps one sign, because F' N - F N' at the midpoint exceeds
    its possible change over half the width, |(F' N - F N')'| = |F'' N - F N''| <= curv_friction
    max|N| + max|F| curv_normal. Then the largest |F|/N there is at an end: a sample already."""
    f_a = samples[FRICTION, j - 1]
    f_b = samples[FRICTION, j]
    rounding = 4.0 * polynomial.ROUNDING_SLACK * (abs(f_a) + abs(f_b))
    if not (f_a * f_b > 0.0 and min(abs(f_a), abs(f_b)) > slack_f + rounding):
        return False
    half = 0.5 * (xb - xa) * HALF_WIDTH_WIDENING
    c = 0.5 * (xa + xb)
    n, n_size = _value_and_size(poly, NORMAL, c)
    f, f_size = _value_and_size(poly, FRICTION, c)
    dn, dn_size = _slope_and_size(poly, NORMAL, c)
    df, df_size = _slope_and_size(poly, FRICTION, c)
    n_high = max(abs(samples[NORMAL, j - 1]), abs(samples[NORMAL, j])) + slack_n
    f_high = max(abs(f_a), abs(f_b)) + slack_f
    change = (curv_friction * n_high + f_high * curv_normal) * half * HALF_WIDTH_WIDENING
    margin = 8.0 * polynomial.ROUNDING_SLACK * (df_size * n_size + f_size * dn_size)
    return abs(df * n - f * dn) > change + margin


@njit(cache=True)
def scan_workspace():
    """The rows scan_step writes its samples of N and F into (allocated once per run)."""
    return np.empty((2, SCAN_POINTS + 1))


@njit(cache=True)
def scan_step(poly, tau0, h, x_hi, side, par, curv_normal, curv_friction, extremes, source, samples):
    """Scan N and |F|/N on the step fraction [0, x_hi] of ``poly``: update ``extremes`` (= [min N,
    max |F|/N]) with the extremes of the continuous trajectory there, and return the first x where
    N falls to zero (contact lost), or -1.0 if it stays positive. ``samples`` (``scan_workspace()``)
    receives N and F at the SCAN_POINTS + 1 sample points.

    The samples' own extremes enter ``extremes`` first, so that only the sub-intervals whose bound
    could beat them (next to the smallest sample, as a rule) are refined (``smallest_on``). On a
    force polynomial (``FROM_FORCE_SERIES``), a sub-interval where N (or |F|/N) is proven monotone
    (``normal_is_monotone``, ``ratio_is_monotone``) is not refined: its extreme is an end sample, the
    value the refinement would return (as in free rocking, where N is least at the impact that
    ends the step).
    """
    for j in range(SCAN_POINTS + 1):
        samples[NORMAL, j], samples[FRICTION, j] = _forces(poly, tau0, h, x_hi * j / SCAN_POINTS, side, par, source)
    if samples[NORMAL, 0] <= 0.0:
        return 0.0
    for j in range(SCAN_POINTS + 1):
        if samples[NORMAL, j] <= 0.0:
            break
        extremes[0] = min(extremes[0], samples[NORMAL, j])
        extremes[1] = max(extremes[1], abs(samples[FRICTION, j]) / samples[NORMAL, j])
    width = x_hi / SCAN_POINTS
    slack_n = curv_normal * (width * h) ** 2 / 8.0
    slack_f = curv_friction * (width * h) ** 2 / 8.0
    series = source == FROM_FORCE_SERIES
    curv_x_normal = curv_normal * h * h    # the curvature bounds in x, the polynomial's variable
    curv_x_friction = curv_friction * h * h
    for j in range(1, SCAN_POINTS + 1):
        x_prev = x_hi * (j - 1) / SCAN_POINTS
        x = x_hi * j / SCAN_POINTS
        n_low = min(samples[NORMAL, j - 1], samples[NORMAL, j]) - slack_n
        if n_low <= 0.0 or n_low < extremes[0]:
            # a dip below the end values is possible here: find the interval's minimum, unless N is
            # proven monotone there (read from its own series): then it is the smaller end sample,
            # the value Brent's minimisation would return
            if (series and samples[NORMAL, j - 1] > 0.0 and samples[NORMAL, j] > 0.0
                    and normal_is_monotone(poly, x_prev, x, curv_x_normal)):
                n_min = min(samples[NORMAL, j - 1], samples[NORMAL, j])
            else:
                x_min, n_min = smallest_on(poly, tau0, h, x_prev, x, side, par, 0, source)
                if n_min <= 0.0 or samples[NORMAL, j] <= 0.0:
                    if samples[NORMAL, j] <= 0.0 and not n_min < 0.0:
                        return normal_root(poly, tau0, h, x_prev, x, side, par, source)
                    return normal_root(poly, tau0, h, x_prev, x_min, side, par, source)
            extremes[0] = min(extremes[0], n_min)
            n_low = n_min
        f_high = max(abs(samples[FRICTION, j - 1]), abs(samples[FRICTION, j])) + slack_f
        if n_low <= TINY_NORMAL or f_high / n_low > extremes[1]:
            # (where |F|/N is proven monotone, its largest value is an end sample, in extremes already)
            if not (series and n_low > TINY_NORMAL
                    and ratio_is_monotone(poly, x_prev, x, curv_x_normal, curv_x_friction, samples, j, slack_n,
                                          slack_f)):
                _, neg_ratio = smallest_on(poly, tau0, h, x_prev, x, side, par, 1, source)
                extremes[1] = max(extremes[1], -neg_ratio)
    return -1.0


@njit(cache=True)
def record_forces(normal, friction, extremes):
    """Add one state's forces to ``extremes``; False when N <= 0 (contact lost there)."""
    extremes[0] = min(extremes[0], normal)
    if normal <= 0.0:
        return False
    extremes[1] = max(extremes[1], abs(friction) / normal)
    return True


@njit(cache=True)
def is_falling(theta, dtheta):
    """Past the point of no return and moving away from the upright (docs/model.md §5)."""
    return abs(theta) > 1.0 and theta * dtheta > 0.0
