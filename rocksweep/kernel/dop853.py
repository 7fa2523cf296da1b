"""Dormand-Prince 8(5,3) step, its 7th-order dense output, and polynomial tools for events.

Pure numba. The Butcher tableau is the one of Hairer, Norsett & Wanner, *Solving Ordinary
Differential Equations I* (2nd ed., 1993), §II.10 (DOP853); we take the numbers from the copy
scipy ships (``scipy.integrate._ivp.dop853_coefficients``) instead of retyping 200 of them.
Numba freezes the arrays into the compiled code.

The dense output of a step is turned into ordinary polynomial coefficients in the step fraction
x = (tau - tau0)/h, as the Taylor method's series are (``rocksweep.kernel.taylor``), so that the one event
search of ``rocksweep.kernel.polynomial`` serves both.
"""
import math

import numpy as np
from numba import njit
# A risk taken on purpose: ``scipy.integrate._ivp`` is private. Should scipy move or change it, this
# import fails at once (never a silently different tableau), and tests/kernel/test_dop853.py checks
# the tableau's consistency conditions (weights summing to 1, nodes equal to the rows of A).
from scipy.integrate._ivp import dop853_coefficients as _tableau

from rocksweep.kernel.dynamics import rhs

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
