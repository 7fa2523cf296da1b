"""Rest and uplift (docs/model.md §4): when does a block at rest start to rock, and onto which side?

Pure numba. At rest (Theta = Theta' = 0) the block starts rocking onto side s at the first time
the drive ``s * Theta''(Theta = 0, s)`` becomes positive. The drive is a sum of sinusoids, so it
is sampled on a grid fine against the fastest forcing period, and between grid points its maxima
are found from its analytic rate: a threshold met only briefly between two grid points is not
missed, and one met tangentially (maximum exactly 0) does not lift the block.
"""
import math

from numba import njit

from rocksweep.kernel.dynamics import (I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PSI, rest_forces,
                                uplift_drive, uplift_drive_rate)

GRID_PER_PERIOD = 32
# golden-section search for the force extremes at rest (0.618^30 ~ 5e-7 of a grid interval)
REST_GOLDEN_ITERATIONS = 30
GOLDEN = 0.5 * (math.sqrt(5.0) - 1.0)


@njit(cache=True)
def forcing_periods(par):
    """(shortest, longest) forcing period present in the cell; (inf, inf) with no forcing."""
    shortest = math.inf
    longest = 0.0
    if par[I_A_H] != 0.0:
        period = 2.0 * math.pi / par[I_OMEGA_H]
        shortest = min(shortest, period)
        longest = max(longest, period)
    if par[I_A_V] != 0.0:
        period = 2.0 * math.pi / par[I_OMEGA_V]
        shortest = min(shortest, period)
        longest = max(longest, period)
    if longest == 0.0:
        longest = math.inf
    return shortest, longest


@njit(cache=True)
def uplift_possible(par):
    """False when no phase of the excitation can lift the block (then rest lasts forever)."""
    psi = par[I_PSI]
    drive_bound = abs(par[I_A_H]) * math.cos(psi) - (1.0 - abs(par[I_A_V]) * psi) * math.sin(psi) / psi
    return drive_bound > 0.0


@njit(cache=True)
def _drive_root(ta, tb, side, par):
    """Bisection for the uplift time in [ta, tb], drive(ta) <= 0 < drive(tb); returns the right end."""
    for _ in range(200):
        tm = 0.5 * (ta + tb)
        if tm <= ta or tm >= tb:
            break
        if uplift_drive(tm, side, par) > 0.0:
            tb = tm
        else:
            ta = tm
    return tb


@njit(cache=True)
def _drive_peak(ta, tb, side, par):
    """Bisection for the maximum of the drive in [ta, tb], rate(ta) > 0 > rate(tb)."""
    for _ in range(200):
        tm = 0.5 * (ta + tb)
        if tm <= ta or tm >= tb:
            break
        if uplift_drive_rate(tm, side, par) > 0.0:
            ta = tm
        else:
            tb = tm
    return 0.5 * (ta + tb)


@njit(cache=True)
def _uplift_in_interval(ta, tb, side, par):
    """Uplift time onto ``side`` in (ta, tb], or -1.0; drive(ta) <= 0 is given."""
    if uplift_drive(tb, side, par) > 0.0:
        return _drive_root(ta, tb, side, par)
    if uplift_drive_rate(ta, side, par) > 0.0 and uplift_drive_rate(tb, side, par) < 0.0:
        t_peak = _drive_peak(ta, tb, side, par)
        if uplift_drive(t_peak, side, par) > 0.0:
            return _drive_root(ta, t_peak, side, par)
    return -1.0


@njit(cache=True)
def find_uplift(t_start, t_end, par, force_extremes):
    """First uplift time in [t_start, t_end] and its side, or (inf, 0.0) if the block stays at rest.

    ``force_extremes`` = [min N/(M g), max |F|/N] is updated with the rest forces on the grid.
    """
    shortest, longest = forcing_periods(par)
    if shortest == math.inf:
        _update_rest_forces(t_start, t_start, 1.0, par, force_extremes)
        return math.inf, 0.0
    dt = shortest / GRID_PER_PERIOD
    if not uplift_possible(par):
        # Forces are periodic (or nearly so): a few of the longest periods give their extremes.
        _update_rest_forces(t_start, min(t_end, t_start + 4.0 * longest), dt, par, force_extremes)
        return math.inf, 0.0
    for side in (1.0, -1.0):
        if uplift_drive(t_start, side, par) > 0.0:
            _update_rest_forces(t_start, t_start, dt, par, force_extremes)
            return t_start, side
    ta = t_start
    while ta < t_end:
        tb = min(ta + dt, t_end)
        best = math.inf
        best_side = 0.0
        for side in (1.0, -1.0):
            t_up = _uplift_in_interval(ta, tb, side, par)
            if t_up >= 0.0 and t_up < best:
                best = t_up
                best_side = side
        _update_rest_forces(ta, min(tb, best), dt, par, force_extremes)
        if best_side != 0.0:
            return best, best_side
        ta = tb
    return math.inf, 0.0


@njit(cache=True)
def _rest_objective(t, par, which):
    """N = 1 + a_v/g (which = 0) or -|F|/N = -|a_h/g| / (1 + a_v/g) (which = 1) at rest: both minimised."""
    normal, friction = rest_forces(t, par)
    if which == 0:
        return normal
    if normal <= 0.0:
        return -math.inf
    return -abs(friction) / normal


@njit(cache=True)
def _rest_golden(ta, tb, par, which):
    """Smallest objective on [ta, tb] by golden-section search (the ends included)."""
    best = min(_rest_objective(ta, par, which), _rest_objective(tb, par, which))
    a, b = ta, tb
    c = b - GOLDEN * (b - a)
    d = a + GOLDEN * (b - a)
    fc = _rest_objective(c, par, which)
    fd = _rest_objective(d, par, which)
    for _ in range(REST_GOLDEN_ITERATIONS):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = _rest_objective(c, par, which)
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = _rest_objective(d, par, which)
    return min(best, fc, fd)


@njit(cache=True)
def _update_rest_forces(ta, tb, dt, par, force_extremes):
    """Extremes of N and |F|/N at rest over [ta, tb], continuous, not grid values.

    The forces at rest are the excitation itself (N = 1 + a_v/g, F = a_h/g). On each grid
    interval of width w, |N''| <= psi |A_v| Omega_v^2 and |F''| <= psi |A_h| Omega_h^2 bound how far
    the forces can stray from their end values (by M w^2 / 8); where that leaves room for a new
    extreme, it is found by golden-section search.
    """
    psi = par[I_PSI]
    curv_normal = psi * abs(par[I_A_V]) * par[I_OMEGA_V] ** 2
    curv_friction = psi * abs(par[I_A_H]) * par[I_OMEGA_H] ** 2
    t = ta
    n_prev, f_prev = rest_forces(t, par)
    force_extremes[0] = min(force_extremes[0], n_prev)
    if n_prev > 0.0:
        force_extremes[1] = max(force_extremes[1], abs(f_prev) / n_prev)
    while t < tb:
        t_next = min(t + dt, tb)
        n_next, f_next = rest_forces(t_next, par)
        width = t_next - t
        n_low = min(n_prev, n_next) - curv_normal * width * width / 8.0
        if n_low < force_extremes[0]:
            n_low = _rest_golden(t, t_next, par, 0)
            force_extremes[0] = min(force_extremes[0], n_low)
        force_extremes[0] = min(force_extremes[0], n_next)
        if n_next > 0.0:
            force_extremes[1] = max(force_extremes[1], abs(f_next) / n_next)
        f_high = max(abs(f_prev), abs(f_next)) + curv_friction * width * width / 8.0
        if n_low <= 0.0 or f_high / n_low > force_extremes[1]:
            force_extremes[1] = max(force_extremes[1], -_rest_golden(t, t_next, par, 1))
        t = t_next
        n_prev, f_prev = n_next, f_next
