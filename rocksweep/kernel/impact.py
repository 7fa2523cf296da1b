"""What an impact does and what follows it closely (docs/model.md §4): the chattering sequence summed
as a geometric series, and the brief excursion after a slow impact taken by its Taylor polynomial.

Pure numba, called by ``rocksweep.kernel.loop``; the restitution law itself (Theta' -> e Theta', the
pivot changes) and the tangent's saltation matrix (``rocksweep.kernel.tangent``) are applied there.
"""
import math

from numba import njit

from rocksweep.kernel.dynamics import I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI, acceleration
from rocksweep.kernel.rest import find_uplift

# Post-impact speed below which a chattering sequence is summed analytically and the block rests.
VELOCITY_FLOOR = 1e-9
# A chattering sequence whose excursions are below this many atol (in Theta) is summed analytically.
CHATTER_AMPLITUDE_PER_ATOL = 100.0
# The tail is summed only where following Theta''(0)'s rate moves the sum by less than this fraction
# of the frozen one (the first order small, the neglected second ~ its square); otherwise its
# impacts are followed until it is (the fraction falls as the speed, by e an impact).
DRIFT_TRUSTED_BELOW = 0.1
# An excursion after an impact shorter than MICRO_PHASE / Omega (at atol = 1e-12; less at smaller atol)
# is taken by its Taylor polynomial.
MICRO_PHASE = 1e-2


@njit(cache=True)
def chatter_rest_time(t_impact, speed, e, par, new_side):
    """Time at which a chattering sequence with post-impact ``speed`` accumulates (docs/model.md §4).

    Excursions alternate between the new and the old side with durations 2 V_k / |Theta''(0)|
    and speeds V_k = e^k V; their sum is the rest of the geometric series. When either side
    pushes away from the base the block does not chatter: it rests now and uplift decides.
    """
    a_new = new_side * acceleration(t_impact, 0.0, new_side, par)
    a_old = -new_side * acceleration(t_impact, 0.0, -new_side, par)
    if a_new >= 0.0 or a_old >= 0.0 or e >= 1.0 or speed == 0.0:
        return t_impact
    return accumulation_time(t_impact, speed, e, a_new, a_old)


@njit(cache=True)
def accumulation_time(t_impact, speed, e, a_new, a_old):
    """Sum of the excursions 2 V_k / |a| alternating between the two (restoring) sides."""
    return t_impact + 2.0 * speed * (1.0 / -a_new + e / -a_old) / (1.0 - e * e)


@njit(cache=True)
def drifting_accumulation_time(t_impact, speed, e, a_new, a_old, rate_new, rate_old):
    """``accumulation_time`` with Theta''(0) changing over the tail at the rates ``rate_new``,
    ``rate_old`` (d/dtau of a_new, a_old), to first order in them.

    With A = -a > 0 and A' its rate, an excursion from speed V lasts 2 V / A - (4/3) A' V^2 / A^3
    and returns at V (1 + (2/3) A' V / A^2), and the k-th starts where A has moved by A' times the
    time since t_impact. Each correction is V^2 times a geometric sum over the alternating sides
    (single for the first, double for the other two), here in closed form. What is left is of
    second order, ~ (A' T / A)^2 T over the tail's duration T, as V^3 (so is the dependence of
    Theta'' on Theta within the excursions, neglected in both sums).
    """
    inv_new, inv_old = 1.0 / -a_new, 1.0 / -a_old                  # 1 / A
    drift_new, drift_old = -rate_new * inv_new ** 2, -rate_old * inv_old ** 2   # A' / A^2
    e2 = e * e
    e4 = e2 * e2
    frozen = 2.0 * speed * (inv_new + e * inv_old) / (1.0 - e2)
    # the jerk within each excursion: sum over k of (A'_k / A_k^3) e^(2k)
    within = (drift_new * inv_new + e2 * drift_old * inv_old) / (1.0 - e4)
    # a later excursion on a faster return: sum over j < k of (1/A_k)(A'_j / A_j^2) e^(j+k)
    faster = _ordered_pairs(inv_new, inv_old, drift_new, drift_old, e)
    # and starting where A has moved: sum over j < k of (A'_k / A_k^2)(1/A_j) e^(j+k)
    moved = _ordered_pairs(drift_new, drift_old, inv_new, inv_old, e)
    first_order = speed * speed * (-4.0 / 3.0 * within + 4.0 / 3.0 * faster - 4.0 * moved)
    return t_impact + frozen + first_order


@njit(cache=True)
def _ordered_pairs(later_new, later_old, earlier_new, earlier_old, e):
    """sum over 0 <= j < k of later_k earlier_j e^(j+k), each sequence alternating new (even
    index) and old (odd) sides: the geometric double sum, in closed form."""
    e2 = e * e
    after_new = (later_old * e + later_new * e2) / (1.0 - e2)      # j even: the k > j that follow it
    after_old = (later_new * e + later_old * e2) / (1.0 - e2)      # j odd
    return (earlier_new * after_new + earlier_old * e2 * after_old) / (1.0 - e2 * e2)


@njit(cache=True)
def chatter_completes(t_impact, speed, e, par, new_side, amplitude, force_extremes):
    """The accumulation time when a chattering sequence will surely accumulate, else -1: both
    sides pull back to the base, the excursions are already below ``amplitude`` in Theta, and no
    uplift can start before the accumulation time. Then the rest of the Zeno sequence changes
    Theta by less than ``amplitude`` and is summed analytically instead of integrated impact by
    impact, following Theta''(0)'s rate over the tail (``drifting_accumulation_time``), at every
    tolerance: with it frozen the sum is off by ~ (dTheta''/dtau) V^2 / Theta''^3, on the grazing
    cell 8.3e-7 a sequence at the default tolerance and 9e-12 at atol 1e-17, the whole of the
    cell's error at either (benchmarks/grazing_tail.py). Not summed (-1: the impacts followed) where
    the rate's first-order term would exceed ``DRIFT_TRUSTED_BELOW`` of the frozen sum.
    """
    if e >= 1.0:
        return -1.0
    a_new = new_side * acceleration(t_impact, 0.0, new_side, par)
    a_old = -new_side * acceleration(t_impact, 0.0, -new_side, par)
    if a_new >= 0.0 or a_old >= 0.0:
        return -1.0
    if speed * speed / (2.0 * min(-a_new, -a_old)) > amplitude:
        return -1.0
    # micro_terms' third coefficient at speed 0 is the rate of Theta''(0)
    rate_new = micro_terms(t_impact, 0.0, new_side, par)[1]
    rate_old = micro_terms(t_impact, 0.0, -new_side, par)[1]
    t_rest = drifting_accumulation_time(t_impact, speed, e, a_new, a_old, rate_new, rate_old)
    frozen = accumulation_time(t_impact, speed, e, a_new, a_old) - t_impact
    if abs(t_rest - t_impact - frozen) > DRIFT_TRUSTED_BELOW * frozen:
        return -1.0  # Theta''(0) moves too much over the tail for a first-order sum: follow the impacts
    t_up, _ = find_uplift(t_impact, t_impact + 1.5 * (t_rest - t_impact), par, force_extremes)
    return t_rest if t_up > t_impact + 1.5 * (t_rest - t_impact) else -1.0


@njit(cache=True)
def micro_terms(tau0, speed, side, par):
    """Taylor coefficients of u = side * Theta after an impact at tau0 with du/dtau = speed > 0:
    u = speed d + c2 d^2/2 + c3 d^3/6 + c4 d^4/24, from u'' = g(tau, u), the pivot's equation
    written for the distance from the base, and its partial derivatives at (tau0, 0).

    Returns (c2, c3, c4, k0, k1), c2 = g(tau0, 0) (returned as ``g``); also the tangent slope
    k = dTheta''/dTheta = g_u along the excursion, k0 + k1 d, for the tangent map of the excursion."""
    psi = par[I_PSI]
    a_h, a_v = par[I_A_H], par[I_A_V]
    phase_h = par[I_OMEGA_H] * tau0 + par[I_PHI_H]
    phase_v = par[I_OMEGA_V] * tau0 + par[I_PHI_V]
    H = a_h * math.sin(phase_h)
    H1 = a_h * par[I_OMEGA_H] * math.cos(phase_h)
    H2 = -par[I_OMEGA_H] ** 2 * H
    G = 1.0 + a_v * psi * math.sin(phase_v)
    G1 = a_v * psi * par[I_OMEGA_V] * math.cos(phase_v)
    G2 = -par[I_OMEGA_V] ** 2 * (G - 1.0)
    c = math.cos(psi)
    s = math.sin(psi)
    # g = -side H cos(psi (1 - u)) - G sin(psi (1 - u)) / psi, and d/du cos(psi (1 - u)) = psi sin(psi (1 - u))
    g = -side * H * c - G * s / psi
    g_t = -side * H1 * c - G1 * s / psi
    g_u = -side * H * psi * s + G * c
    g_tt = -side * H2 * c - G2 * s / psi
    g_tu = -side * H1 * psi * s + G1 * c
    g_uu = side * H * psi * psi * c + G * psi * s
    c3 = g_t + g_u * speed
    c4 = g_tt + 2.0 * g_tu * speed + g_uu * speed * speed + g_u * g
    return g, c3, c4, g_u, g_tu + g_uu * speed


@njit(cache=True)
def micro_excursion(tau0, speed, side, par):
    """Return (duration, peak u, return du/dtau) of an excursion from Theta = 0 with du/dtau = speed.

    Used only when the duration d is below MICRO_PHASE / Omega: the neglected d^5 term of the
    Taylor polynomial, about A Omega^3 d^5 / 120, moves the return by ~ Omega^3 d^4 / 60, about
    1e-11 at the paper frequency and atol = 1e-12 (the threshold shrinks with atol^(1/4)), for a
    few multiplications instead of two steps. Returns a
    duration of -1 if the polynomial has no return root (then the excursion is integrated).
    """
    c2, c3, c4, _, _ = micro_terms(tau0, speed, side, par)
    if c2 >= 0.0:
        return -1.0, 0.0, 0.0
    d = 2.0 * speed / -c2
    for _ in range(12):  # Newton on u/d = speed + c2 d/2 + c3 d^2/6 + c4 d^3/24 = 0
        value = speed + 0.5 * c2 * d + c3 * d * d / 6.0 + c4 * d ** 3 / 24.0
        slope = 0.5 * c2 + c3 * d / 3.0 + c4 * d * d / 8.0
        if slope >= 0.0:
            return -1.0, 0.0, 0.0
        d -= value / slope
    if not d > 0.0:
        return -1.0, 0.0, 0.0
    d_peak = speed / -c2
    for _ in range(12):  # Newton on du/dd = 0
        value = speed + c2 * d_peak + 0.5 * c3 * d_peak ** 2 + c4 * d_peak ** 3 / 6.0
        slope = c2 + c3 * d_peak + 0.5 * c4 * d_peak ** 2
        if slope >= 0.0:
            break
        d_peak -= value / slope
    peak = speed * d_peak + 0.5 * c2 * d_peak ** 2 + c3 * d_peak ** 3 / 6.0 + c4 * d_peak ** 4 / 24.0
    return d, peak, speed + c2 * d + 0.5 * c3 * d * d + c4 * d ** 3 / 6.0


@njit(cache=True)
def micro_polynomial(tau0, speed, side, par, d, poly):
    """The excursion's Taylor polynomial as a dense polynomial in x = (tau - tau0)/d (rows Theta,
    Theta'), so that samples, strobes and the contact forces read it as they read a DOP853 step."""
    c2, c3, c4, _, _ = micro_terms(tau0, speed, side, par)
    for i in range(2):
        for k in range(poly.shape[1]):
            poly[i, k] = 0.0
    poly[0, 1] = side * speed * d
    poly[0, 2] = side * 0.5 * c2 * d * d
    poly[0, 3] = side * c3 * d ** 3 / 6.0
    poly[0, 4] = side * c4 * d ** 4 / 24.0
    poly[1, 0] = side * speed
    poly[1, 1] = side * c2 * d
    poly[1, 2] = side * 0.5 * c3 * d * d
    poly[1, 3] = side * c4 * d ** 3 / 6.0


@njit(cache=True)
def micro_tangent(tau0, speed, side, par, d, dx, dv):
    """The tangent vector (dTheta, dTheta') carried over the excursion of duration d: the series
    of dx'' = k(tau) dx with k = k0 + k1 (tau - tau0), to d^4 but for the k'' term (~ k'' dx d^4/24,
    below 1e-10 relative at the excursions' d < 1e-2 / Omega)."""
    _, _, _, k0, k1 = micro_terms(tau0, speed, side, par)
    third = k1 * dx + k0 * dv           # third derivative of dx
    fourth = 2.0 * k1 * dv + k0 * k0 * dx
    x_end = dx + dv * d + 0.5 * k0 * dx * d * d + third * d ** 3 / 6.0 + fourth * d ** 4 / 24.0
    v_end = dv + k0 * dx * d + 0.5 * third * d * d + fourth * d ** 3 / 6.0
    return x_end, v_end
