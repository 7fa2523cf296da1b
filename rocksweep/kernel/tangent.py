"""The tangent vector's bookkeeping for the largest Lyapunov exponent (docs/model.md §6): the
saltation matrix at an impact, renormalisation, and the exponent with its standard error from the
log growth sampled at batch edges. Pure numba, called by ``rocksweep.kernel.loop``; the tangent itself is
integrated with the state (rows 2, 3 of the step).
"""
import math

import numpy as np
from numba import njit

from rocksweep.kernel.dynamics import acceleration

# The tangent vector is renormalised when a component passes this size (or its inverse).
TANGENT_RESCALE = 1e100
# Batches for the standard error of the exponent.
LYAPUNOV_BATCHES = 10


@njit(cache=True)
def normalise(y):
    """Scale the tangent (y[2], y[3]) to unit length; return the norm it had (1 when it is zero)."""
    norm = math.hypot(y[2], y[3])
    if norm > 0.0:
        y[2] /= norm
        y[3] /= norm
        return norm
    return 1.0


@njit(cache=True)
def apply_saltation(y, tau, side, new_side, velocity, e, par):
    """The tangent (y[2], y[3]) across an impact at tau on pivot ``side`` with pre-impact Theta' =
    ``velocity``: S = [[e, 0], [(a_new - e a_old)/v, e]] (docs/model.md §6), a the Theta'' at Theta = 0
    on the old and the new pivot."""
    a_old = acceleration(tau, 0.0, side, par)
    a_new = acceleration(tau, 0.0, new_side, par)
    dx = y[2]
    dv = y[3]
    y[3] = (a_new - e * a_old) / velocity * dx + e * dv if velocity != 0.0 else e * dv
    y[2] = e * dx


@njit(cache=True)
def exponent_estimate(batch_t, batch_log, i_batch):
    """(exponent, standard error) from the log growth sampled at the batch edges: the slope over the
    window and the spread of the batch slopes (a step longer than a batch leaves that batch empty);
    NaN when the window was not reached."""
    if not (i_batch == LYAPUNOV_BATCHES + 1 and batch_t[LYAPUNOV_BATCHES] > batch_t[0]):
        return math.nan, math.nan
    lyapunov = (batch_log[LYAPUNOV_BATCHES] - batch_log[0]) / (batch_t[LYAPUNOV_BATCHES] - batch_t[0])
    rates = np.empty(LYAPUNOV_BATCHES)
    n_rates = 0
    for b in range(LYAPUNOV_BATCHES):
        if batch_t[b + 1] > batch_t[b]:
            rates[n_rates] = (batch_log[b + 1] - batch_log[b]) / (batch_t[b + 1] - batch_t[b])
            n_rates += 1
    if n_rates < 2:
        return lyapunov, math.nan
    return lyapunov, np.std(rates[:n_rates]) * math.sqrt(n_rates / (n_rates - 1.0)) / math.sqrt(n_rates)
