"""The trajectory read at given times: samples (t_eval) and Poincare strobes, from a step's polynomial,
from a rest, or between two points of the paper's fixed-step scheme. Pure numba, called by
``rocksweep.kernel.loop``; each function fills the times up to ``tau_stop`` and returns the next index.
"""
from numba import njit

from rocksweep.kernel import polynomial


@njit(cache=True)
def emit_dense(poly, tau0, h, tau_stop, times, index, out_theta, out_dtheta):
    while index < times.size and times[index] <= tau_stop:
        x = min(1.0, max(0.0, (times[index] - tau0) / h))
        out_theta[index] = polynomial.poly_value(poly, 0, x)
        out_dtheta[index] = polynomial.poly_value(poly, 1, x)
        index += 1
    return index


@njit(cache=True)
def emit_rest(tau_stop, times, index, out_theta, out_dtheta):
    while index < times.size and times[index] <= tau_stop:
        out_theta[index] = 0.0
        out_dtheta[index] = 0.0
        index += 1
    return index


@njit(cache=True)
def emit_hermite(tau0, y0, f0, tau1, y1, f1, tau_stop, times, index, out_theta, out_dtheta):
    """Cubic Hermite samples between two points (tau0, y0), (tau1, y1) of the paper's fixed-step
    scheme, with the derivatives f0[0], f1[0] (rows of the right-hand sides) at them."""
    h = tau1 - tau0
    while index < times.size and times[index] <= tau_stop:
        x = min(1.0, max(0.0, (times[index] - tau0) / h)) if h > 0.0 else 1.0
        h00 = (1.0 + 2.0 * x) * (1.0 - x) ** 2
        h10 = x * (1.0 - x) ** 2
        h01 = x * x * (3.0 - 2.0 * x)
        h11 = x * x * (x - 1.0)
        out_theta[index] = h00 * y0[0] + h10 * h * f0[0, 0] + h01 * y1[0] + h11 * h * f1[0, 0]
        out_dtheta[index] = h00 * y0[1] + h10 * h * f0[0, 1] + h01 * y1[1] + h11 * h * f1[0, 1]
        index += 1
    return index
