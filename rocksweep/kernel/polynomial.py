"""Polynomials over one step, and the events located on them. Pure numba.

Every method hands the kernel the state over its last step as ordinary polynomials in the step
fraction x = (tau - tau0)/h: row i of ``poly`` holds the coefficients of component i, lowest
first (DOP853: its 7th-order dense output, ``rocksweep.kernel.dop853``; Taylor: its own series,
``rocksweep.kernel.taylor``). The degree is the array's width less one. Impacts, the overturn angle,
|Theta| = 1, strobe and sample times are all read here, in one way for every method.

An event function is g(x) = sign * P_i(x) - level, the surface is g = 0 and the state is on the
allowed side while g > 0. ``value_bounds`` proves a step free of a crossing from the
coefficients alone (on [0, x_hi] each c_k x^k lies between 0 and c_k x_hi^k); only a step it cannot
clear is searched, and one whose slope has a sign throughout (``falls_throughout``) is searched
by safeguarded Newton alone.
"""
import math

from numba import njit

# Points at which a step that may hold a crossing is sampled (with the slope at each, so that a
# dip through the surface and back between two points is found from its minimum).
SCAN_POINTS = 8
# Safeguarded Newton iterations on a bracketed root, and the bisections for a slope root.
ROOT_ITERATIONS = 200
SLOPE_ITERATIONS = 80
# Relative widening of the coefficient bounds, for the rounding of their sums (and of Horner's
# evaluation they are compared with): a few units of 2^-52 per term at degree 30.
ROUNDING_SLACK = 1e-14


@njit(cache=True)
def poly_value(poly, i, x):
    """Value of component i at step fraction x (Horner)."""
    degree = poly.shape[1] - 1
    v = poly[i, degree]
    for k in range(degree - 1, -1, -1):
        v = v * x + poly[i, k]
    return v


@njit(cache=True)
def poly_slope(poly, i, x):
    """d/dx of component i at step fraction x."""
    degree = poly.shape[1] - 1
    v = degree * poly[i, degree]
    for k in range(degree - 1, 0, -1):
        v = v * x + k * poly[i, k]
    return v


@njit(cache=True)
def value_and_slope(poly, i, x):
    """(``poly_value``, ``poly_slope``) of component i at x, to the bit: the same two Horner chains,
    run side by side in one loop (a root search reads both at each point)."""
    degree = poly.shape[1] - 1
    v = poly[i, degree]
    d = degree * poly[i, degree]
    for k in range(degree - 1, 0, -1):
        v = v * x + poly[i, k]
        d = d * x + k * poly[i, k]
    if degree >= 1:
        v = v * x + poly[i, 0]
    return v, d


@njit(cache=True)
def slope_and_curvature(poly, i, x):
    """(``poly_slope``, ``poly_curvature``) of component i at x, to the bit, in one loop."""
    degree = poly.shape[1] - 1
    if degree < 2:
        return poly_slope(poly, i, x), 0.0
    d = degree * poly[i, degree]
    c = degree * (degree - 1.0) * poly[i, degree]
    for k in range(degree - 1, 1, -1):
        d = d * x + k * poly[i, k]
        c = c * x + k * (k - 1.0) * poly[i, k]
    d = d * x + 1 * poly[i, 1]
    return d, c


@njit(cache=True)
def value_bounds(poly, i, x_hi):
    """(lower, upper) bounds of component i on [0, x_hi]: as x^k lies in [0, x_hi^k] there, each term
    c_k x^k lies between 0 and c_k x_hi^k. Rigorous (widened for rounding), sharp when the step is
    short against the polynomial's scale, as Taylor and DOP853 steps are."""
    degree = poly.shape[1] - 1
    below = 0.0
    above = 0.0
    power = 1.0
    for k in range(1, degree + 1):
        power *= x_hi
        term = poly[i, k] * power
        # both sums every time, one of them with an exact 0 (the same sums as a branch on the
        # term's sign gives, which the signs of a series' coefficients would mispredict)
        below += min(term, 0.0)
        above += max(term, 0.0)
    slack = ROUNDING_SLACK * (abs(poly[i, 0]) + above - below)  # the sums' own rounding
    return poly[i, 0] + below - slack, poly[i, 0] + above + slack


@njit(cache=True)
def curvature_bound(poly, i, x_hi):
    """A bound on |P_i''| on [0, x_hi]: sum_k>=2 k (k-1) |c_k| x_hi^(k-2)."""
    degree = poly.shape[1] - 1
    bound = 0.0
    power = 1.0
    for k in range(2, degree + 1):
        bound += k * (k - 1.0) * abs(poly[i, k]) * power
        power *= x_hi
    return bound


@njit(cache=True)
def lower_bound(poly, i, sign, x_hi):
    """A lower bound of sign * P_i on [0, x_hi] (``value_bounds``): where it is > level, the event
    sign * P_i = level cannot lie on the step."""
    low, high = value_bounds(poly, i, x_hi)
    return low if sign > 0.0 else -high


@njit(cache=True)
def signed_value(poly, i, x, sign, level):
    """sign * (component i at x) - level: the event functions are all of this form."""
    return sign * poly_value(poly, i, x) - level


@njit(cache=True)
def root_in_bracket(poly, i, sign, level, xa, xb):
    """Root of sign * P_i(x) - level in [xa, xb], given g(xa) > 0 >= g(xb).

    Safeguarded Newton: a Newton step that leaves the bracket is replaced by bisection. Returns
    the smallest x found with g(x) <= 0, so that the event point is on or past the surface.
    """
    ga = signed_value(poly, i, xa, sign, level)
    gb = signed_value(poly, i, xb, sign, level)
    x = xb - gb * (xb - xa) / (gb - ga) if gb != ga else 0.5 * (xa + xb)
    for _ in range(ROOT_ITERATIONS):
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        value, slope = value_and_slope(poly, i, x)
        g = sign * value - level
        if g > 0.0:
            xa = x
        else:
            xb = x
            if g == 0.0:
                break
        if xb - xa <= 4e-16 * max(1.0, abs(xb)):
            break
        slope = sign * slope
        x = x - g / slope if slope != 0.0 else 0.5 * (xa + xb)
    return xb


@njit(cache=True)
def poly_curvature(poly, i, x):
    """d^2/dx^2 of component i at step fraction x."""
    degree = poly.shape[1] - 1
    if degree < 2:
        return 0.0
    v = degree * (degree - 1.0) * poly[i, degree]
    for k in range(degree - 1, 1, -1):
        v = v * x + k * (k - 1.0) * poly[i, k]
    return v


@njit(cache=True)
def slope_root(poly, i, sign, xa, xb):
    """A root of sign * P_i'(x) in [xa, xb] where the slope goes from < 0 to >= 0: safeguarded
    Newton on the slope (bisection when a Newton step leaves the bracket), to 1e-15 in x."""
    x = 0.5 * (xa + xb)
    for _ in range(SLOPE_ITERATIONS):
        slope, curvature = slope_and_curvature(poly, i, x)
        slope = sign * slope
        if slope < 0.0:
            xa = x
        else:
            xb = x
            if slope == 0.0:
                return x
        if xb - xa <= 1e-15:
            break
        curvature = sign * curvature
        x_new = x - slope / curvature if curvature > 0.0 else 0.5 * (xa + xb)
        if not (xa < x_new < xb):
            x_new = 0.5 * (xa + xb)
        if abs(x_new - x) <= 1e-16:
            x = x_new
            break
        x = x_new
    return x


@njit(cache=True)
def falls_throughout(poly, i, sign, x_hi):
    """Whether sign * P_i is strictly decreasing on [0, x_hi]: the upper bound of its slope, from
    the slope's coefficients as in ``value_bounds``, is negative (then a crossing is unique)."""
    degree = poly.shape[1] - 1
    highest = sign * poly[i, 1]
    size = abs(highest)
    power = 1.0
    for k in range(2, degree + 1):
        power *= x_hi
        term = sign * k * poly[i, k] * power
        size += abs(term)
        highest += max(term, 0.0)  # (an exact 0 where the term is not positive: no branch)
    return highest + ROUNDING_SLACK * size < 0.0


@njit(cache=True)
def first_crossing(poly, i, sign, level, x_hi, armed):
    """First x in (0, x_hi] where g(x) = sign * P_i(x) - level falls to <= 0 after being > 0.

    ``armed`` is False when the step starts on the surface itself (g(0) = 0 at the start of a
    segment): that starting point is not an event, and the search arms itself once g > 0.
    Hidden crossings between scan points (a dip through the surface and back, as at a grazing
    impact) are found from the minima of g. Returns -1.0 when there is none.
    """
    g_prev = signed_value(poly, i, 0.0, sign, level)
    if g_prev > 0.0:
        armed = True
        if falls_throughout(poly, i, sign, x_hi):
            # one crossing at most, and the end says whether there is one: no scan
            if signed_value(poly, i, x_hi, sign, level) > 0.0:
                return -1.0
            return root_in_bracket(poly, i, sign, level, 0.0, x_hi)
    x_prev = 0.0
    s_prev = sign * poly_slope(poly, i, 0.0)
    for j in range(1, SCAN_POINTS + 1):
        x = x_hi * j / SCAN_POINTS
        value, slope = value_and_slope(poly, i, x)
        g = sign * value - level
        s = sign * slope
        if armed and g <= 0.0:
            return root_in_bracket(poly, i, sign, level, x_prev, x)
        if armed and s_prev < 0.0 and s > 0.0:
            x_min = slope_root(poly, i, sign, x_prev, x)
            if signed_value(poly, i, x_min, sign, level) <= 0.0:
                return root_in_bracket(poly, i, sign, level, x_prev, x_min)
        if g > 0.0:
            armed = True
        x_prev = x
        g_prev = g
        s_prev = s
    return -1.0


@njit(cache=True)
def deflate(poly, i, row):
    """Row ``row`` := P_i(x) / x, for P_i(0) = 0: a segment that starts on the surface returns to
    it where this quotient vanishes, and its start is no root of it (``first_crossing`` armed at
    once when the block leaves the base with a speed)."""
    degree = poly.shape[1] - 1
    for k in range(degree):
        poly[row, k] = poly[i, k + 1]
    poly[row, degree] = 0.0


@njit(cache=True)
def _signed_value_and_slope(poly, i, sign, degree, x):
    """(sign P_i(x), sign P_i'(x)) of the row's first ``degree`` + 1 coefficients, by Horner."""
    v = poly[i, degree]
    d = 0.0
    for k in range(degree - 1, -1, -1):
        d = d * x + v
        v = v * x + poly[i, k]
    return sign * v, sign * d


@njit(cache=True)
def minimum_bound(poly, i, sign, xa, xb):
    """A lower bound of L = sign * P_i on [xa, xb] (|x| <= X there), for a polynomial of low degree
    (the row's width less one, 2 to 6), that is sharp where L has a shallow minimum inside the
    interval: where ``value_bounds`` loses about |c_1| X, this loses a few units of 2^-52 of L.

    A quadratic model from below: with m2 <= L'' on the interval (2 c_2 less sum_k>=3 k (k-1) |c_k| X^(k-2)),
    Taylor's theorem gives L(x) >= L(z) + L'(z) (x - z) + m2 (x - z)^2 / 2 for any z and x in it, so the
    model's minimum over [xa, xb] bounds L's, whatever z is. z is where the minimum is expected: the
    quadratic's vertex refined by two Newton steps on L' when m2 > 0 (the model's minimum is then
    L(z) less a term quadratic in L'(z), nearly 0), else the lower end value (a concave model is least
    at an end). Widened by the rounding of these few sums (ROUNDING_SLACK degree^2 sum_k |c_k| X^k,
    over ten times what degree 6 needs)."""
    degree = poly.shape[1] - 1
    big = max(abs(xa), abs(xb))
    m2 = 2.0 * sign * poly[i, 2]
    size = abs(poly[i, 0]) + abs(poly[i, 1]) * big + abs(poly[i, 2]) * big * big
    power = 1.0
    for k in range(3, degree + 1):
        power *= big
        m2 -= k * (k - 1.0) * abs(poly[i, k]) * power
        size += abs(poly[i, k]) * power * big * big
    if m2 > 0.0:
        z = min(max(-poly[i, 1] / (2.0 * poly[i, 2]), xa), xb)
        for _ in range(2):
            _, slope = _signed_value_and_slope(poly, i, sign, degree, z)
            curvature = sign * poly_curvature(poly, i, z)
            if curvature > 0.0:
                z = min(max(z - slope / curvature, xa), xb)
        value, slope = _signed_value_and_slope(poly, i, sign, degree, z)
        t = min(max(z - slope / m2, xa), xb)
        low = value + slope * (t - z) + 0.5 * m2 * (t - z) ** 2
    else:
        value_a, slope_a = _signed_value_and_slope(poly, i, sign, degree, xa)
        value_b, slope_b = _signed_value_and_slope(poly, i, sign, degree, xb)
        width = xb - xa
        if value_a <= value_b:
            low = min(value_a, value_a + slope_a * width + 0.5 * m2 * width * width)
        else:
            low = min(value_b, value_b - slope_b * width + 0.5 * m2 * width * width)
    return low - ROUNDING_SLACK * degree * degree * size
