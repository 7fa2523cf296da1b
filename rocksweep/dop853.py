"""Dormand-Prince 8(5,3) step, its 7th-order dense output, and polynomial tools for events.

Pure numba. The Butcher tableau is the one of Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I* (2nd ed., 1993), §II.10 (DOP853); we take the numbers from the copy
scipy ships (``scipy.integrate._ivp.dop853_coefficients``) instead of retyping 200 of them.
Numba freezes the arrays into the compiled code.

The dense output of a step is turned into ordinary polynomial coefficients in the step fraction
x = (tau - tau0)/h, so that event functions are polynomials: their derivatives are exact and
their roots can be located to machine precision by safeguarded Newton.
"""
import math

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _tableau

from rocksweep.dynamics import rhs

N_STAGES = 12
A = np.ascontiguousarray(_tableau.A, dtype=np.float64)
B = np.ascontiguousarray(_tableau.B, dtype=np.float64)
C = np.ascontiguousarray(_tableau.C, dtype=np.float64)
E3 = np.ascontiguousarray(_tableau.E3, dtype=np.float64)
E5 = np.ascontiguousarray(_tableau.E5, dtype=np.float64)
D = np.ascontiguousarray(_tableau.D, dtype=np.float64)
DEGREE = 7  # degree of the dense-output polynomial

# Step-size control (Hairer's DOP853 defaults).
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ORDER_EXPONENT = 1.0 / 8.0


@njit(cache=True)
def step(tau, y, h, side, par, n, K, y_new, y_stage, rtol, atol):
    """One DOP853 step of size h from (tau, y); K[0] must hold f(tau, y) on entry.

    Writes y_new and K[1..12] (K[12] = f(tau + h, y_new), reused as the next K[0]).
    Returns the scaled error norm of the state (the first two components only: the tangent
    vector follows the steps the state chooses, so that asking for an exponent does not change
    the trajectory).
    """
    for s in range(1, N_STAGES):  # written out here, not in a helper: numba then unrolls it
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += A[s, j] * K[j, i]
            y_stage[i] = y[i] + h * acc
        rhs(tau + C[s] * h, y_stage, side, par, n, K, s)
    for i in range(n):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        y_new[i] = y[i] + h * acc
    rhs(tau + h, y_new, side, par, n, K, N_STAGES)
    err5 = 0.0
    err3 = 0.0
    for i in range(2):
        scale = atol + rtol * max(abs(y[i]), abs(y_new[i]))
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES + 1):
            e5 += E5[j] * K[j, i]
            e3 += E3[j] * K[j, i]
        e5 /= scale
        e3 /= scale
        err5 += e5 * e5
        err3 += e3 * e3
    if err5 == 0.0 and err3 == 0.0:
        return 0.0
    return abs(h) * err5 / math.sqrt((err5 + 0.01 * err3) * 2.0)


@njit(cache=True)
def step_factor(err_norm):
    """Factor for the next step size from the error norm of the last one."""
    if err_norm == 0.0:
        return MAX_FACTOR
    return min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * err_norm ** -ORDER_EXPONENT))


@njit(cache=True)
def dense_polynomials(tau, y, y_new, h, side, par, n, K, y_stage, poly):
    """Build the dense output of the last step as monomials: poly[i, k] x^k for component i < n
    (``poly`` has one more row, used as workspace).

    Costs the three extra stages of DOP853's interpolant (K[13..15]); called only for steps
    that hold an event, a strobe time or a sample time.
    """
    for s in range(N_STAGES + 1, N_STAGES + 4):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += A[s, j] * K[j, i]
            y_stage[i] = y[i] + h * acc
        rhs(tau + C[s] * h, y_stage, side, par, n, K, s)
    F = poly[n]  # spare row used as workspace
    for i in range(n):
        dy = y_new[i] - y[i]
        F[0] = dy
        F[1] = h * K[0, i] - dy
        F[2] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
        for r in range(4):
            acc = 0.0
            for j in range(N_STAGES + 4):
                acc += D[r, j] * K[j, i]
            F[3 + r] = h * acc
        # y(x) = y0 + x (F0 + (1-x)(F1 + x (F2 + (1-x)(F3 + x (F4 + (1-x)(F5 + x F6))))))
        for k in range(DEGREE + 1):
            poly[i, k] = 0.0
        poly[i, 0] = F[DEGREE - 1]
        degree = 0
        for m in range(DEGREE - 2, -1, -1):
            # multiply by x (m odd position from inside) or by (1 - x), then add F[m]
            if (DEGREE - 2 - m) % 2 == 0:
                for k in range(degree + 1, 0, -1):
                    poly[i, k] = poly[i, k - 1]
                poly[i, 0] = 0.0
            else:
                for k in range(degree + 1, 0, -1):
                    poly[i, k] = poly[i, k] - poly[i, k - 1]
            degree += 1
            poly[i, 0] += F[m]
        # final multiplication by x and the constant y0
        for k in range(degree + 1, 0, -1):
            poly[i, k] = poly[i, k - 1]
        poly[i, 0] = y[i]


@njit(cache=True)
def poly_value(poly, i, x):
    """Value of component i of the dense polynomial at step fraction x."""
    v = poly[i, DEGREE]
    for k in range(DEGREE - 1, -1, -1):
        v = v * x + poly[i, k]
    return v


@njit(cache=True)
def poly_slope(poly, i, x):
    """d/dx of component i of the dense polynomial at step fraction x."""
    v = DEGREE * poly[i, DEGREE]
    for k in range(DEGREE - 1, 0, -1):
        v = v * x + k * poly[i, k]
    return v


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
    for _ in range(200):
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        g = signed_value(poly, i, x, sign, level)
        if g > 0.0:
            xa = x
        else:
            xb = x
            if g == 0.0:
                break
        if xb - xa <= 4e-16 * max(1.0, abs(xb)):
            break
        slope = sign * poly_slope(poly, i, x)
        x = x - g / slope if slope != 0.0 else 0.5 * (xa + xb)
    return xb


@njit(cache=True)
def slope_root(poly, i, sign, xa, xb):
    """A root of sign * P_i'(x) in [xa, xb] where the slope goes from < 0 to >= 0 (bisection)."""
    for _ in range(80):
        xm = 0.5 * (xa + xb)
        if sign * poly_slope(poly, i, xm) < 0.0:
            xa = xm
        else:
            xb = xm
        if xb - xa <= 1e-15:
            break
    return 0.5 * (xa + xb)


SCAN_POINTS = 8


@njit(cache=True)
def first_crossing(poly, i, sign, level, x_hi, armed):
    """First x in (0, x_hi] where g(x) = sign * P_i(x) - level falls to <= 0 after being > 0.

    ``armed`` is False when the step starts on the surface itself (g(0) = 0 at the start of a
    segment): that starting point is not an event, and the search arms itself once g > 0.
    Hidden crossings between scan points (a dip through the surface and back, as at a grazing
    impact) are found from the minima of g. Returns -1.0 when there is none.
    """
    x_prev = 0.0
    g_prev = signed_value(poly, i, 0.0, sign, level)
    if g_prev > 0.0:
        armed = True
    s_prev = sign * poly_slope(poly, i, 0.0)
    for j in range(1, SCAN_POINTS + 1):
        x = x_hi * j / SCAN_POINTS
        g = signed_value(poly, i, x, sign, level)
        s = sign * poly_slope(poly, i, x)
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
