"""The online periodicity test: do the strobe points converge on a period-n cycle? It runs inside the
kernel's loop on the strobes each pass emits, so that a cell that has settled stops early
(``rocksweep.analysis.periodic`` confirms the candidate by Newton's method on the strobe map).
"""
import math

from numba import njit


@njit(cache=True)
def strobe_distance(strobe_theta, strobe_dtheta, i, j, omega):
    """``rocksweep.model.strobe_distance`` between strobe points i and j, compiled for the loop
    (inf if either is NaN)."""
    d_theta = abs(strobe_theta[i] - strobe_theta[j])
    d_rate = abs(strobe_dtheta[i] - strobe_dtheta[j]) / omega
    distance = max(d_theta, d_rate)
    return distance if distance == distance else math.inf


# The online test's evidence: the residuals at lag n over the last three lags must shrink, from at
# most this many candidate_tol to candidate_tol. A chaotic orbit's close returns drop from 1e-2 to
# 1e-5 in one lag and a saddle orbit passed near in a transient gives a residual that falls and
# rises; a converging orbit's falls geometrically (by |mu| per lag) through the whole run.
CANDIDATE_HISTORY_FACTOR = 10.0


@njit(cache=True)
def find_candidate(strobe_theta, strobe_dtheta, strobe_times, k_from, k_to, max_period, tol, after, omega):
    """The first strobe k in [k_from, k_to) and the smallest period n <= max_period at which the
    strobe sequence converges on a period-n cycle: with r_j = |x_j - x_(j-n)|,
    r_k <= tol and r_k <= r_(k-n) <= r_(k-2n) <= CANDIDATE_HISTORY_FACTOR tol. Returns (k, n), or (-1, 0)."""
    for k in range(k_from, k_to):
        if strobe_times[k] < after:
            continue
        for n in range(1, max_period + 1):
            if k - 3 * n < 0:
                break
            now = strobe_distance(strobe_theta, strobe_dtheta, k, k - n, omega)
            if now > tol:
                continue
            before = strobe_distance(strobe_theta, strobe_dtheta, k - n, k - 2 * n, omega)
            earlier = strobe_distance(strobe_theta, strobe_dtheta, k - 2 * n, k - 3 * n, omega)
            if now <= before <= earlier <= CANDIDATE_HISTORY_FACTOR * tol:
                return k, n
    return -1, 0
