"""The event-driven integrator of one cell (docs/model.md §2-6). Pure numba: numbers in, numbers out.

The trajectory is a chain of segments. A rocking segment integrates one pivot's smooth equation
with Taylor-series steps (``rocksweep.taylor``, the default) or DOP853 steps (``rocksweep.dop853``);
each step hands over its polynomial in the step fraction, and an event located on it
(``rocksweep.polynomial``, the same search for both methods) ends the segment: an impact
(Theta = 0), overturning (|Theta| = overturn angle / psi), contact lost (N = 0, located on the
continuous trajectory by ``rocksweep.contact``; a fall if the block is past the pivot and moving
away, lift-off otherwise) or the end time. A step is searched for a crossing only where a rigorous
bound cannot exclude one. ``METHOD_PAPER`` is the seed paper's fixed-step scheme. A
rest segment waits, analytically, for the uplift condition (``rocksweep.rest``). Impacts apply
the restitution law and, when the exponent is asked for, the saltation matrix to the tangent
vector. Chattering (a Zeno sequence of impacts) ends at a velocity floor with the sum of the
remaining geometric series, then rest or uplift follows by the same rule as any rest.

Every loop is bounded by ``max_steps`` and ``max_events``; the status says why a cell ended.
"""
import math

import numpy as np
from numba import njit

from rocksweep import contact, dop853, polynomial, taylor
from rocksweep.dynamics import (AUX_COS_PHI, AUX_GRAVITY, AUX_HORIZONTAL, AUX_SIN_PHI, I_A_H, I_A_V, I_E,
                                I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI, N_AUX, acceleration, contact_forces,
                                forces_from_terms, rhs)
from rocksweep.rest import find_uplift, forcing_periods

# Status codes and their messages live in rocksweep.status (numba-free, read by the classifier).
from rocksweep.status import (STATE_INVALID, STATE_OVERTURNED, STATE_REST, STATE_ROCKING,  # noqa: E402
                              STATUS_CANDIDATE, STATUS_FELL, STATUS_FINISHED, STATUS_LIFTOFF, STATUS_MAX_EVENTS, STATUS_MAX_STEPS,
                              STATUS_OVER_PIVOT, STATUS_OVERTURNED, STATUS_STEP_UNDERFLOW)

# --- the scalars of a cell's result, filled by field (numba compiles and caches record access;
# a jitclass could not be cached). rocksweep.cell allocates one and names it in the Response.
RESULT = np.dtype([
    ("status", np.int64), ("state", np.int64), ("tau_final", np.float64),
    ("theta_final", np.float64), ("dtheta_final", np.float64),           # the state at tau_final
    ("t_overturn", np.float64), ("t_unstable", np.float64), ("t_liftoff", np.float64),
    ("max_abs_theta", np.float64), ("min_normal_force", np.float64), ("mu_required", np.float64),
    ("lyapunov", np.float64), ("lyapunov_stderr", np.float64),
    ("tangent_theta", np.float64), ("tangent_dtheta", np.float64),       # tangent at tau_final is
    ("log_growth", np.float64),                                          # exp(log_growth) * this
    ("min_impact_speed", np.float64),     # smallest |Theta'| at an impact (a grazing impact: -> 0)
    ("min_turning_height", np.float64),   # smallest |Theta| at a turn towards the base without impact
    ("candidate_period", np.int64), ("candidate_strobe", np.int64),      # online periodicity test
    ("n_steps", np.int64), ("n_rhs", np.int64), ("n_rest", np.int64), ("time_at_rest", np.float64),
], align=True)

# --- events that end a step early (located on the step's polynomial)
EVENT_NONE, EVENT_IMPACT, EVENT_OVERTURN, EVENT_CONTACT_LOST = 0, 1, 2, 3

# --- integration methods
METHOD_DOP853 = 0
METHOD_PAPER = 1
METHOD_TAYLOR = 2

# Post-impact speed below which a chattering sequence is summed analytically and the block rests.
VELOCITY_FLOOR = 1e-9
# A chattering sequence whose excursions are below this many atol (in Theta) is summed analytically.
CHATTER_AMPLITUDE_PER_ATOL = 100.0
# An excursion after an impact shorter than MICRO_PHASE / Omega (at atol = 1e-12; less at smaller atol)
# is taken by its Taylor polynomial.
MICRO_PHASE = 1e-2
# Strictest first-step fraction of a short excursion (its estimated duration 2|V|/|Theta''|).
FIRST_STEP_FRACTION = 0.25
# The tangent vector is renormalised when a component passes this size (or its inverse).
TANGENT_RESCALE = 1e100
# Batches for the standard error of the exponent.
LYAPUNOV_BATCHES = 10
# The paper's scheme: Ralston RK2 at a fixed step, cut by 10 at an impact until |Theta| <= tol.
PAPER_STEP = 0.004
PAPER_IMPACT_TOL = 1e-6
PAPER_MIN_STEP = 1e-14


@njit(cache=True)
def _grow(values, n_used):
    bigger = np.empty(2 * values.size)
    bigger[:n_used] = values[:n_used]
    return bigger


@njit(cache=True)
def _chatter_rest_time(t_impact, speed, e, par, new_side):
    """Time at which a chattering sequence with post-impact ``speed`` accumulates (docs/model.md §4).

    Excursions alternate between the new and the old side with durations 2 V_k / |Theta''(0)|
    and speeds V_k = e^k V; their sum is the rest of the geometric series. When either side
    pushes away from the base the block does not chatter: it rests now and uplift decides.
    """
    a_new = new_side * acceleration(t_impact, 0.0, new_side, par)
    a_old = -new_side * acceleration(t_impact, 0.0, -new_side, par)
    if a_new >= 0.0 or a_old >= 0.0 or e >= 1.0 or speed == 0.0:
        return t_impact
    return _accumulation_time(t_impact, speed, e, a_new, a_old)


@njit(cache=True)
def _accumulation_time(t_impact, speed, e, a_new, a_old):
    """Sum of the excursions 2 V_k / |a| alternating between the two (restoring) sides."""
    return t_impact + 2.0 * speed * (1.0 / -a_new + e / -a_old) / (1.0 - e * e)


@njit(cache=True)
def _chatter_completes(t_impact, speed, e, par, new_side, amplitude, force_extremes):
    """The accumulation time when a chattering sequence will surely accumulate, else -1: both
    sides pull back to the base, the excursions are already below ``amplitude`` in Theta, and no
    uplift can start before the accumulation time. Then the rest of the Zeno sequence changes
    Theta by less than ``amplitude`` and is summed analytically instead of integrated impact by
    impact.
    """
    if e >= 1.0:
        return -1.0
    a_new = new_side * acceleration(t_impact, 0.0, new_side, par)
    a_old = -new_side * acceleration(t_impact, 0.0, -new_side, par)
    if a_new >= 0.0 or a_old >= 0.0:
        return -1.0
    if speed * speed / (2.0 * min(-a_new, -a_old)) > amplitude:
        return -1.0
    t_rest = _accumulation_time(t_impact, speed, e, a_new, a_old)
    t_up, _ = find_uplift(t_impact, t_impact + 1.5 * (t_rest - t_impact), par, force_extremes)
    return t_rest if t_up > t_impact + 1.5 * (t_rest - t_impact) else -1.0


@njit(cache=True)
def _micro_terms(tau0, speed, side, par):
    """Taylor coefficients of u = side * Theta after an impact at tau0 with du/dtau = speed > 0:
    u = speed d + c2 d^2/2 + c3 d^3/6 + c4 d^4/24, from u'' = g(tau, u), the pivot's equation
    written for the distance from the base, and its partial derivatives at (tau0, 0).

    Returns (c2, c3, c4, k0, k1): also the tangent slope k = dTheta''/dTheta = g_u along the
    excursion, k0 + k1 d, for the tangent map of the excursion."""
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
def _micro_excursion(tau0, speed, side, par):
    """Return (duration, peak u, return du/dtau) of an excursion from Theta = 0 with du/dtau = speed.

    Used only when the duration d is below MICRO_PHASE / Omega: the neglected d^5 term of the
    Taylor polynomial, about A Omega^3 d^5 / 120, moves the return by ~ Omega^3 d^4 / 60, about
    1e-11 at the paper frequency and atol = 1e-12 (the threshold shrinks with atol^(1/4)), for a
    few multiplications instead of two steps. Returns a
    duration of -1 if the polynomial has no return root (then the excursion is integrated).
    """
    c2, c3, c4, _, _ = _micro_terms(tau0, speed, side, par)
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
def _micro_polynomial(tau0, speed, side, par, d, poly):
    """The excursion's Taylor polynomial as a dense polynomial in x = (tau - tau0)/d (rows Theta,
    Theta'), so that samples, strobes and the contact forces read it as they read a DOP853 step."""
    c2, c3, c4, _, _ = _micro_terms(tau0, speed, side, par)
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
def _micro_tangent(tau0, speed, side, par, d, dx, dv):
    """The tangent vector (dTheta, dTheta') carried over the excursion of duration d: the series
    of dx'' = k(tau) dx with k = k0 + k1 (tau - tau0), to d^4 but for the k'' term (~ k'' dx d^4/24,
    below 1e-10 relative at the excursions' d < 1e-2 / Omega)."""
    _, _, _, k0, k1 = _micro_terms(tau0, speed, side, par)
    third = k1 * dx + k0 * dv           # third derivative of dx
    fourth = 2.0 * k1 * dv + k0 * k0 * dx
    x_end = dx + dv * d + 0.5 * k0 * dx * d * d + third * d ** 3 / 6.0 + fourth * d ** 4 / 24.0
    v_end = dv + k0 * dx * d + 0.5 * third * d * d + fourth * d ** 3 / 6.0
    return x_end, v_end


@njit(cache=True)
def _emit_dense(poly, tau0, h, tau_stop, times, index, out_theta, out_dtheta):
    while index < times.size and times[index] <= tau_stop:
        x = min(1.0, max(0.0, (times[index] - tau0) / h))
        out_theta[index] = polynomial.poly_value(poly, 0, x)
        out_dtheta[index] = polynomial.poly_value(poly, 1, x)
        index += 1
    return index


@njit(cache=True)
def _emit_rest(tau_stop, times, index, out_theta, out_dtheta):
    while index < times.size and times[index] <= tau_stop:
        out_theta[index] = 0.0
        out_dtheta[index] = 0.0
        index += 1
    return index


@njit(cache=True)
def _emit_hermite(tau0, y0, f0, tau1, y1, f1, tau_stop, times, index, out_theta, out_dtheta):
    """Cubic Hermite samples between two points of the paper's fixed-step scheme."""
    h = tau1 - tau0
    while index < times.size and times[index] <= tau_stop:
        x = min(1.0, max(0.0, (times[index] - tau0) / h)) if h > 0.0 else 1.0
        h00 = (1.0 + 2.0 * x) * (1.0 - x) ** 2
        h10 = x * (1.0 - x) ** 2
        h01 = x * x * (3.0 - 2.0 * x)
        h11 = x * x * (x - 1.0)
        out_theta[index] = h00 * y0[0] + h10 * h * f0[0] + h01 * y1[0] + h11 * h * f1[0]
        out_dtheta[index] = h00 * y0[1] + h10 * h * f0[1] + h01 * y1[1] + h11 * h * f1[1]
        index += 1
    return index


@njit(cache=True)
def _strobe_distance(strobe_theta, strobe_dtheta, i, j, omega):
    """max(|dTheta|, |dTheta'| / Omega) between strobe points i and j (inf if either is NaN)."""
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
def _find_candidate(strobe_theta, strobe_dtheta, strobe_times, k_from, k_to, max_period, tol, after, omega):
    """The first strobe k in [k_from, k_to) and the smallest period n <= max_period at which the
    strobe sequence converges on a period-n cycle: with r_j = |x_j - x_(j-n)|,
    r_k <= tol and r_k <= r_(k-n) <= r_(k-2n) <= CANDIDATE_HISTORY_FACTOR tol. Returns (k, n), or (-1, 0)."""
    for k in range(k_from, k_to):
        if strobe_times[k] < after:
            continue
        for n in range(1, max_period + 1):
            if k - 3 * n < 0:
                break
            now = _strobe_distance(strobe_theta, strobe_dtheta, k, k - n, omega)
            if now > tol:
                continue
            before = _strobe_distance(strobe_theta, strobe_dtheta, k - n, k - 2 * n, omega)
            earlier = _strobe_distance(strobe_theta, strobe_dtheta, k - 2 * n, k - 3 * n, omega)
            if now <= before <= earlier <= CANDIDATE_HISTORY_FACTOR * tol:
                return k, n
    return -1, 0


@njit(cache=True)
def _normalise_tangent(y):
    """Scale the tangent (y[2], y[3]) to unit length; return the norm it had (1 when it is zero)."""
    norm = math.hypot(y[2], y[3])
    if norm > 0.0:
        y[2] /= norm
        y[3] /= norm
        return norm
    return 1.0


@njit(cache=True)
def _apply_saltation(y, tau, side, new_side, velocity, e, par):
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
def _lyapunov_estimate(batch_t, batch_log, i_batch):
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


@njit(cache=True)
def _contact_lost(theta, dtheta):
    """(status, state) of a cell whose normal force reached zero at (theta, dtheta): a fall if past
    the pivot and moving away from the upright, else lift-off while rocking (docs/model.md §5)."""
    if contact.is_falling(theta, dtheta):
        return STATUS_FELL, STATE_OVERTURNED
    return STATUS_LIFTOFF, STATE_INVALID


@njit(cache=True)
def simulate_cell(par, t_start, theta0, dtheta0, tangent0, t_end, t_eval, strobe_times, lyapunov_from,
                  want_lyapunov, rtol, atol, theta_overturn, over_pivot, max_steps, max_events, method, paper_step,
                  max_period, candidate_tol, candidate_after, force_seed, result):
    """Integrate one cell from tau = ``t_start`` to ``t_end``.

    par           float64[N_PAR], see ``rocksweep.dynamics``; theta0, dtheta0: initial Theta, Theta'
    tangent0      float64[2]: the initial tangent vector (dTheta, dTheta'), with ``want_lyapunov``;
                  its image at tau_final is exp(log_growth) * (tangent_theta, tangent_dtheta),
                  so two runs from the unit vectors give the monodromy matrix (``rocksweep.periodic``)
    t_eval        sorted sample times; strobe_times: sorted Poincare times
    lyapunov_from start of the exponent's window (tau); the window ends at t_end
    theta_overturn overturn angle / psi (Theta at which the block lies on its side)
    over_pivot    the other overturning criterion: the first |Theta| = theta_overturn (1.0, the
                  centre of mass over the pivot) ends the cell as overturned, with its own status
    method        METHOD_TAYLOR (Taylor series of order and step from rtol, ``rocksweep.taylor``),
                  METHOD_DOP853 (adaptive, rtol/atol) or METHOD_PAPER (Ralston RK2, fixed step)
    paper_step    the fixed step of METHOD_PAPER (the paper's is PAPER_STEP = 0.004)
    max_period    > 0: the online periodicity test (``_find_candidate``) runs on the strobe points
                  with ``candidate_tol`` from tau >= ``candidate_after``; the first candidate ends
                  the run at its strobe time with status STATUS_CANDIDATE (0: the test is off)
    force_seed    float64[2]: the running [min N, max |F|/N] to start from ([inf, 0]: none). A run
                  that continues a known trajectory (Newton's, on an orbit the cell has reached)
                  seeds them with the cell's, so that only steps that could beat them are scanned
    result        a 1-element array of dtype ``RESULT``: the scalars are written there

    Returns the arrays (theta_eval, dtheta_eval, impact_times, impact_velocities, strobe_theta,
    strobe_dtheta); ``rocksweep.simulate`` names them and the record's fields.
    """
    psi = par[I_PSI]
    e = par[I_E]
    n = 4 if want_lyapunov else 2
    chatter_amplitude = CHATTER_AMPLITUDE_PER_ATOL * atol
    shortest, _ = forcing_periods(par)
    h_max = min(1.0, 0.25 * shortest)
    omega_max = 2.0 * math.pi / shortest if shortest < math.inf else 1.0
    micro = False
    # the Taylor excursion's timing error ~ Omega^3 d^4 / 60 follows atol: 1e-2 of a period at 1e-12
    micro_phase = MICRO_PHASE * min(1.0, (atol / 1e-12) ** 0.25)
    a_bound = contact.acceleration_bound(par)

    theta_eval = np.full(t_eval.size, np.nan)
    dtheta_eval = np.full(t_eval.size, np.nan)
    strobe_theta = np.full(strobe_times.size, np.nan)
    strobe_dtheta = np.full(strobe_times.size, np.nan)
    impact_times = np.empty(256)
    impact_velocities = np.empty(256)
    n_impacts = 0
    i_eval = 0
    i_strobe = 0

    force_extremes = np.array([force_seed[0], force_seed[1]])  # min N, max |F|/N
    t_overturn = math.nan
    t_unstable = math.nan
    t_liftoff = math.nan
    max_abs_theta = abs(theta0)
    min_impact_speed = math.inf
    min_turning_height = math.inf
    candidate_period = 0
    candidate_strobe = -1
    omega_strobe = par[I_OMEGA_H]
    n_steps = 0
    n_rhs = 0
    n_rest = 0
    time_at_rest = 0.0
    status = STATUS_FINISHED
    state = STATE_ROCKING
    overturn_status = STATUS_OVER_PIVOT if over_pivot else STATUS_OVERTURNED

    # Lyapunov bookkeeping: log growth accumulated at every accepted step, sampled at batch edges.
    log_growth = 0.0
    batch_t = np.full(LYAPUNOV_BATCHES + 1, np.nan)
    batch_log = np.full(LYAPUNOV_BATCHES + 1, np.nan)
    batch_edges = lyapunov_from + (t_end - lyapunov_from) * np.arange(LYAPUNOV_BATCHES + 1) / LYAPUNOV_BATCHES
    batch_edges[LYAPUNOV_BATCHES] = t_end
    i_batch = 0
    rest_in_window = False

    y = np.zeros(n)
    y_new = np.zeros(n)
    y_stage = np.zeros(n)
    K = np.zeros((dop853.N_STAGES + 4, n + N_AUX))
    # Taylor: its order from the tolerance, its series' rows; every method's step polynomial in poly
    # (one spare row: DOP853's workspace, the Taylor segment start's deflated Theta)
    order = taylor.order_for(rtol) if method == METHOD_TAYLOR else dop853.DEGREE
    series_rows = np.zeros((taylor.N_ROWS, order + 2))
    taylor.prepare(series_rows, order)
    poly = np.zeros((n + 1, order + 1))
    force_poly = np.zeros((2, order + 1))
    f_paper = np.zeros(n)
    f_paper_new = np.zeros((1, n + N_AUX))  # one row: rhs writes rows

    tau = t_start
    at_rest = False
    side = 1.0
    alive = True
    normal_start = 1.0    # the forces at the start of the current step
    friction_start = 0.0
    if abs(theta0) >= theta_overturn:
        t_overturn = t_start
        if over_pivot:
            t_unstable = t_start
        status = overturn_status
        state = STATE_OVERTURNED
        alive = False
    if abs(theta0) > 1.0:
        t_unstable = t_start
    if theta0 == 0.0 and dtheta0 == 0.0:
        at_rest = True
    else:
        side = 1.0 if (theta0 > 0.0 or (theta0 == 0.0 and dtheta0 > 0.0)) else -1.0
        y[0] = theta0
        y[1] = dtheta0
        normal_start, friction_start = contact_forces(t_start, theta0, dtheta0, side, par)
        if alive and not contact.record_forces(normal_start, friction_start, force_extremes):
            alive = False
            t_liftoff = t_start
            status, state = _contact_lost(theta0, dtheta0)
            if state == STATE_OVERTURNED:
                t_overturn = t_start
    # A segment that starts on the surface must not see its own start as an impact.
    segment_start = theta0 == 0.0
    h_first = math.inf
    if n == 4:
        y[2] = tangent0[0]
        y[3] = tangent0[1]
    if segment_start and not at_rest:
        a_start = side * acceleration(t_start, 0.0, side, par)
        if a_start < 0.0 and method != METHOD_TAYLOR:
            h_first = FIRST_STEP_FRACTION * 2.0 * abs(dtheta0) / -a_start
    h = 0.01 * min(1.0, shortest) if method == METHOD_DOP853 else paper_step
    h_next = h
    need_rhs = True

    i_checked = 0  # strobes up to here have been through the online test
    while alive:
        if max_period > 0 and i_strobe > i_checked:
            # the online test, once per pass, on the strobes the last pass emitted (rocksweep.periodic)
            candidate_strobe, candidate_period = _find_candidate(strobe_theta, strobe_dtheta, strobe_times,
                                                                 i_checked, i_strobe, max_period, candidate_tol,
                                                                 candidate_after, omega_strobe)
            i_checked = i_strobe
            if candidate_strobe >= 0:
                status = STATUS_CANDIDATE
                break
        if at_rest:
            t_up, side_up = find_uplift(tau, t_end, par, force_extremes)
            t_leave = min(t_up, t_end)
            if t_leave > lyapunov_from:
                rest_in_window = True
            time_at_rest += t_leave - tau
            i_eval = _emit_rest(t_leave, t_eval, i_eval, theta_eval, dtheta_eval)
            i_strobe = _emit_rest(t_leave, strobe_times, i_strobe, strobe_theta, strobe_dtheta)
            tau = t_leave
            if t_up >= t_end:
                state = STATE_REST
                break
            at_rest = False
            side = side_up
            # uplift: the block pivots on side_up with no speed; N can already be <= 0 there
            normal_start, friction_start = contact_forces(tau, 0.0, 0.0, side, par)
            if not contact.record_forces(normal_start, friction_start, force_extremes):
                t_liftoff = tau
                status = STATUS_LIFTOFF
                state = STATE_INVALID
                break
            y[0] = 0.0
            y[1] = 0.0
            if n == 4:
                y[2] = math.sqrt(0.5)
                y[3] = math.sqrt(0.5)
            segment_start = True
            h_first = FIRST_STEP_FRACTION * shortest / 16.0
            need_rhs = True
            continue

        if n_steps >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if tau >= t_end:
            break
        micro_now = micro
        micro = False
        have_poly = False
        maybe_unstable = False
        peak_inside = False
        v_max = 0.0
        if micro_now:
            # A brief excursion after an impact, far shorter than the forcing period: its
            # Taylor polynomial is exact to far below the tolerance (see _micro_excursion).
            delta, u_peak, u_return = _micro_excursion(tau, side * y[1], side, par)
            micro_now = delta > 0.0 and tau + delta < t_end
        if micro_now:
            n_steps += 1
            n_rhs += 2
            h_try = delta
            x_stop = 1.0
            event = EVENT_IMPACT
            last_step = False
            tau_new = tau + delta
            theta_stop = 0.0
            dtheta_stop = side * u_return
            h_next = h
            max_abs_theta = max(max_abs_theta, u_peak)
            _micro_polynomial(tau, side * y[1], side, par, delta, poly)
            have_poly = True
            if n == 4:
                y_new[2], y_new[3] = _micro_tangent(tau, side * y[1], side, par, delta, y[2], y[3])
            normal_end, friction_end = contact_forces(tau_new, 0.0, dtheta_stop, side, par)
            v_max = abs(y[1]) + 0.5 * delta * a_bound
        else:
            if need_rhs and method != METHOD_TAYLOR:
                rhs(tau, y, side, par, n, K, 0)
                n_rhs += 1
                need_rhs = False

            if method == METHOD_DOP853:
                h_try = min(h, h_max, t_end - tau)
                if segment_start:
                    h_try = min(h_try, h_first)
                last_step = h_try >= t_end - tau
                if last_step:
                    h_try = t_end - tau
                err = dop853.step(tau, y, h_try, side, par, n, K, y_new, y_stage, rtol, atol)
                n_rhs += dop853.N_STAGES
                n_steps += 1
                if err > 1.0:
                    h = h_try * max(dop853.MIN_FACTOR, dop853.SAFETY * err ** -dop853.ORDER_EXPONENT)
                    if h < 1e-15 * max(1.0, tau):
                        status = STATUS_STEP_UNDERFLOW
                        break
                    continue
                if segment_start and side * y_new[0] <= 0.0:
                    # The first step of a segment must end on the segment's side (docs/model.md §4):
                    # a shorter one resolves an excursion briefer than the step.
                    h_first = 0.5 * h_try
                    if h_first < 1e-15 * max(1.0, tau):
                        at_rest = True
                        n_rest += 1
                        continue
                    continue
                h_next = h_try * dop853.step_factor(err)
            elif method == METHOD_TAYLOR:
                # the series is the step: its radius of convergence sets h, and it is never rejected
                h_try = min(taylor.series(tau, y, side, par, n, order, series_rows), h_max, t_end - tau)
                if segment_start:
                    h_try = min(h_try, h_first)
                last_step = h_try >= t_end - tau
                if last_step:
                    h_try = t_end - tau
                taylor.to_polynomial(series_rows, n, order, h_try, poly, y_new)
                have_poly = True
                n_steps += 1
                h_next = h
            else:
                # The paper's scheme: Ralston's RK2 at a fixed step; an impact is approached by
                # cutting the step by 10 until |Theta| <= PAPER_IMPACT_TOL.
                h_try = min(h, t_end - tau)
                last_step = h_try >= t_end - tau
                if last_step:
                    h_try = t_end - tau
                _ralston_step(tau, y, h_try, side, par, n, K, y_new, y_stage)
                n_rhs += 1
                n_steps += 1
                h_next = h
            tau_new = tau + h_try if not last_step else t_end

            # --- which events can lie inside this step?
            f0 = side * y[0]
            f1 = side * y_new[0]
            v0 = side * y[1]
            v1 = side * y_new[1]
            event = EVENT_NONE
            x_stop = 1.0
            theta_stop = y_new[0]
            dtheta_stop = y_new[1]

            if method == METHOD_DOP853:
                # A crossing needs the block to reach the base inside the step: with |Theta''| <= a_bound,
                # |Theta'| <= max(|v0|, |v1|) + h a_bound / 2 on it, so side Theta >= (f0 + f1 - h v_bound) / 2
                # (the end values and velocities alone miss a dip that starts moving away).
                v_bound = max(abs(v0), abs(v1)) + 0.5 * h_try * a_bound
                maybe_impact = f1 <= 0.0 or f0 + f1 < h_try * v_bound
                peak_inside = v0 > 0.0 and v1 < 0.0
                highest = 0.5 * (f0 + f1 + h_try * v_bound)  # and side Theta <= this on the step
                maybe_overturn = f1 >= theta_overturn or highest > theta_overturn
                maybe_unstable = math.isnan(t_unstable) and (f1 > 1.0 or highest > 1.0)
                need_output = ((i_eval < t_eval.size and t_eval[i_eval] <= tau_new)
                               or (i_strobe < strobe_times.size and strobe_times[i_strobe] <= tau_new))
                if maybe_impact or maybe_overturn or maybe_unstable or need_output or peak_inside:
                    dop853.dense_polynomials(tau, y, y_new, h_try, side, par, n, K, y_stage, poly)
                    n_rhs += 3
                    have_poly = True
                    if maybe_impact and (segment_start or polynomial.lower_bound(poly, 0, side, 1.0) <= 0.0):
                        x = polynomial.first_crossing(poly, 0, side, 0.0, 1.0, not segment_start)
                        if x >= 0.0:
                            event = EVENT_IMPACT
                            x_stop = x
                        elif v0 < 0.0 and v1 > 0.0:
                            # a turn towards the base that misses it: how close it came (grazing)
                            x_turn = polynomial.slope_root(poly, 0, side, 0.0, 1.0)
                            min_turning_height = min(min_turning_height, side * polynomial.poly_value(poly, 0, x_turn))
                    if maybe_overturn:
                        x = polynomial.first_crossing(poly, 0, -side, -theta_overturn, x_stop, True)
                        if x >= 0.0:
                            event = EVENT_OVERTURN
                            x_stop = x
                if event != EVENT_NONE:
                    normal_end, friction_end = contact.forces_at(poly, tau, h_try, x_stop, side, par)
                else:
                    # the last stage was evaluated at this very state: reuse its trigonometry
                    terms = K[dop853.N_STAGES]
                    normal_end, friction_end = forces_from_terms(terms[n + AUX_SIN_PHI], terms[n + AUX_COS_PHI],
                                                                 terms[n + AUX_HORIZONTAL], terms[n + AUX_GRAVITY],
                                                                 y_new[1], side, psi)
                v_max = max(abs(v0), abs(v1)) + 0.5 * h_try * a_bound
            elif method == METHOD_TAYLOR:
                # The series is the step's polynomial. A crossing is searched only where the bound
                # from its coefficients cannot exclude it (rocksweep.polynomial.lower_bound).
                impact_row = 0
                armed = not segment_start
                if segment_start:
                    # leaving the base: the return is a root of Theta(x)/x, the start is none
                    polynomial.deflate(poly, 0, n)
                    impact_row = n
                    armed = side * poly[n, 0] > 0.0
                peak_inside = v0 > 0.0 and v1 < 0.0
                if polynomial.lower_bound(poly, impact_row, side, 1.0) <= 0.0:
                    x = polynomial.first_crossing(poly, impact_row, side, 0.0, 1.0, armed)
                    if x >= 0.0:
                        event = EVENT_IMPACT
                        x_stop = x
                    elif segment_start and f1 <= 0.0:
                        # an excursion the search could not resolve on this step: a shorter one
                        h_first = 0.5 * h_try
                        if h_first < 1e-15 * max(1.0, tau):
                            at_rest = True
                            n_rest += 1
                        continue
                    elif v0 < 0.0 and v1 > 0.0:
                        x_turn = polynomial.slope_root(poly, 0, side, 0.0, 1.0)
                        min_turning_height = min(min_turning_height, side * polynomial.poly_value(poly, 0, x_turn))
                highest = -polynomial.lower_bound(poly, 0, -side, x_stop)  # bound on side * Theta
                if highest >= theta_overturn:
                    x = polynomial.first_crossing(poly, 0, -side, -theta_overturn, x_stop, True)
                    if x >= 0.0:
                        event = EVENT_OVERTURN
                        x_stop = x
                maybe_unstable = math.isnan(t_unstable) and highest > 1.0
                if event != EVENT_NONE:
                    normal_end, friction_end = contact.forces_at(poly, tau, h_try, x_stop, side, par)
                else:
                    normal_end, friction_end = contact_forces(tau_new, y_new[0], y_new[1], side, par)
                v_max = max(abs(v0), abs(v1)) + 0.5 * h_try * a_bound
            else:
                rhs(tau_new, y_new, side, par, n, f_paper_new, 0)
                n_rhs += 1
                if f1 <= 0.0:
                    if segment_start and h_try > PAPER_MIN_STEP:
                        h = h_try / 10.0  # the excursion is shorter than the step: shorten it
                        continue
                    if abs(y[0]) <= PAPER_IMPACT_TOL or h_try <= PAPER_MIN_STEP:
                        event = EVENT_IMPACT  # impact declared at the last point before the crossing
                        x_stop = 0.0
                        theta_stop = 0.0
                        dtheta_stop = y[1]
                        tau_new = tau
                        y_new[:] = y
                    else:
                        h = h_try / 10.0  # retry the step from the same point, ten times shorter
                        continue
                if f1 >= theta_overturn and event == EVENT_NONE:
                    event = EVENT_OVERTURN
                    theta_stop = y_new[0]
                    dtheta_stop = y_new[1]
                if math.isnan(t_unstable) and f1 > 1.0 and event != EVENT_IMPACT:
                    t_unstable = tau_new
                for k in range(n):
                    f_paper[k] = K[0, k]
                i_eval = _emit_hermite(tau, y, f_paper, tau_new, y_new, f_paper_new[0], tau_new, t_eval, i_eval,
                                       theta_eval, dtheta_eval)
                i_strobe = _emit_hermite(tau, y, f_paper, tau_new, y_new, f_paper_new[0], tau_new, strobe_times,
                                         i_strobe, strobe_theta, strobe_dtheta)
                # the paper's scheme reads the forces at its points only
                if event == EVENT_NONE:
                    terms = f_paper_new[0]
                    normal_end, friction_end = forces_from_terms(terms[n + AUX_SIN_PHI], terms[n + AUX_COS_PHI],
                                                                 terms[n + AUX_HORIZONTAL], terms[n + AUX_GRAVITY],
                                                                 dtheta_stop, side, psi)
                else:
                    normal_end, friction_end = contact_forces(tau_new, theta_stop, dtheta_stop, side, par)

        if method != METHOD_PAPER:
            # --- the normal force between the step's ends (rocksweep.contact)
            span = x_stop * h_try
            curv_normal, curv_friction = contact.force_curvature_bounds(par, v_max)
            if contact.step_needs_scan(normal_start, friction_start, normal_end, friction_end, span,
                                       curv_normal, curv_friction, force_extremes):
                if method == METHOD_TAYLOR and not micro_now:
                    # the forces' own series: the scan reads polynomials, with their own curvature bounds
                    taylor.force_series(series_rows, side, par, order, h_try, force_poly)
                    x_lost = contact.scan_step(force_poly, tau, h_try, x_stop, side, par,
                                               polynomial.curvature_bound(force_poly, 0, x_stop) / h_try ** 2,
                                               polynomial.curvature_bound(force_poly, 1, x_stop) / h_try ** 2,
                                               force_extremes, contact.FROM_FORCE_SERIES)
                else:
                    if not have_poly:
                        dop853.dense_polynomials(tau, y, y_new, h_try, side, par, n, K, y_stage, poly)
                        n_rhs += 3
                        have_poly = True
                    x_lost = contact.scan_step(poly, tau, h_try, x_stop, side, par, curv_normal, curv_friction,
                                               force_extremes, contact.FROM_STATE)
                if x_lost >= 0.0:
                    event = EVENT_CONTACT_LOST
                    x_stop = x_lost
                    normal_end, friction_end = contact.forces_at(poly, tau, h_try, x_stop, side, par)
            if have_poly and not micro_now:
                if maybe_unstable:
                    x = polynomial.first_crossing(poly, 0, -side, -1.0, x_stop, True)
                    if x >= 0.0:
                        t_unstable = tau + x * h_try
                if peak_inside:
                    x_peak = polynomial.slope_root(poly, 0, -side, 0.0, x_stop)
                    max_abs_theta = max(max_abs_theta, abs(polynomial.poly_value(poly, 0, x_peak)))
                if event != EVENT_NONE:
                    theta_stop = polynomial.poly_value(poly, 0, x_stop)
                    dtheta_stop = polynomial.poly_value(poly, 1, x_stop)
                    if n == 4:
                        y_new[2] = polynomial.poly_value(poly, 2, x_stop)
                        y_new[3] = polynomial.poly_value(poly, 3, x_stop)
            elif micro_now and event == EVENT_CONTACT_LOST:
                theta_stop = polynomial.poly_value(poly, 0, x_stop)
                dtheta_stop = polynomial.poly_value(poly, 1, x_stop)
            tau_stop = tau + x_stop * h_try if event != EVENT_NONE else tau_new
            if have_poly:
                i_eval = _emit_dense(poly, tau, h_try, tau_stop, t_eval, i_eval, theta_eval, dtheta_eval)
                i_strobe = _emit_dense(poly, tau, h_try, tau_stop, strobe_times, i_strobe, strobe_theta,
                                       strobe_dtheta)
        else:
            tau_stop = tau if event == EVENT_IMPACT else tau_new

        max_abs_theta = max(max_abs_theta, abs(theta_stop))
        in_contact = contact.record_forces(normal_end, friction_end, force_extremes)
        if event == EVENT_CONTACT_LOST or not in_contact:
            # N reached zero: a fall if past the pivot and moving away, else lift-off (docs/model.md §5).
            # As N falls continuously to 0+ with F != 0, |F|/N is unbounded: no friction coefficient
            # holds the block until it lifts off.
            force_extremes[0] = min(force_extremes[0], 0.0)  # (located on N's own series, read on the state's)
            force_extremes[1] = math.inf
            tau = tau_stop
            t_liftoff = tau_stop
            status, state = _contact_lost(theta_stop, dtheta_stop)
            if state == STATE_OVERTURNED:
                t_overturn = tau_stop
            break

        if event == EVENT_OVERTURN:
            tau = tau_stop
            t_overturn = tau_stop
            if over_pivot and math.isnan(t_unstable):
                t_unstable = tau_stop
            max_abs_theta = max(max_abs_theta, theta_overturn)
            status = overturn_status
            state = STATE_OVERTURNED
            break

        # --- tangent vector: renormalise, accumulate, sample at batch edges
        if n == 4:
            # The tangent is linear: it is rescaled only when it nears over- or underflow, and its
            # log growth is read off at the batch edges.
            size = max(abs(y_new[2]), abs(y_new[3]))
            if size > TANGENT_RESCALE or size < 1.0 / TANGENT_RESCALE:
                norm = _normalise_tangent(y_new)
                log_growth += math.log(norm)
                # the derivative reused as the next step's first stage scales with it
                K[dop853.N_STAGES, 2] /= norm
                K[dop853.N_STAGES, 3] /= norm
                f_paper_new[0, 2] /= norm
                f_paper_new[0, 3] /= norm
            while i_batch <= LYAPUNOV_BATCHES and tau_stop >= batch_edges[i_batch]:
                batch_t[i_batch] = tau_stop
                batch_log[i_batch] = log_growth + math.log(math.hypot(y_new[2], y_new[3]))
                i_batch += 1

        if event == EVENT_IMPACT:
            if n_impacts >= max_events:
                tau = tau_stop
                status = STATUS_MAX_EVENTS
                break
            if n_impacts == impact_times.size:
                impact_times = _grow(impact_times, n_impacts)
                impact_velocities = _grow(impact_velocities, n_impacts)
            impact_times[n_impacts] = tau_stop
            impact_velocities[n_impacts] = dtheta_stop
            n_impacts += 1
            min_impact_speed = min(min_impact_speed, abs(dtheta_stop))
            new_side = -side
            tau = tau_stop
            # N jumps at an impact: on the new pivot, with the post-impact speed, it can be <= 0 at once
            normal_start, friction_start = contact_forces(tau, 0.0, e * dtheta_stop, new_side, par)
            if not contact.record_forces(normal_start, friction_start, force_extremes):
                t_liftoff = tau
                status = STATUS_LIFTOFF
                state = STATE_INVALID
                break
            if n == 4:
                _apply_saltation(y_new, tau_stop, side, new_side, dtheta_stop, e, par)
                log_growth += math.log(_normalise_tangent(y_new))
            speed = e * abs(dtheta_stop)
            t_rest = _chatter_rest_time(tau, speed, e, par, new_side) if speed <= VELOCITY_FLOOR else \
                _chatter_completes(tau, speed, e, par, new_side, chatter_amplitude, force_extremes)
            if t_rest >= 0.0:
                tau = min(t_rest, t_end)
                at_rest = True
                n_rest += 1
                i_eval = _emit_rest(tau, t_eval, i_eval, theta_eval, dtheta_eval)
                i_strobe = _emit_rest(tau, strobe_times, i_strobe, strobe_theta, strobe_dtheta)
                if tau >= t_end:
                    state = STATE_REST
                    break
                continue
            side = new_side
            y[0] = 0.0
            y[1] = e * dtheta_stop
            if n == 4:
                y[2] = y_new[2]
                y[3] = y_new[3]
            segment_start = True
            a_start = side * acceleration(tau, 0.0, side, par)
            # (the Taylor step finds the return inside its own series: no cap)
            h_first = FIRST_STEP_FRACTION * 2.0 * speed / -a_start if a_start < 0.0 and method != METHOD_TAYLOR \
                else math.inf
            # the excursion's own tangent map (_micro_tangent) keeps the trajectory the same with
            # and without the exponent
            micro = (method != METHOD_PAPER and a_start < 0.0
                     and 2.0 * speed / -a_start < micro_phase / omega_max)
            h = h_next
            need_rhs = True
            if method == METHOD_PAPER:
                h = paper_step
            continue

        # --- plain accepted step
        tau = tau_new
        normal_start = normal_end
        friction_start = friction_end
        for k in range(n):
            y[k] = y_new[k]
        if method == METHOD_DOP853:
            for k in range(n):
                K[0, k] = K[dop853.N_STAGES, k]
        else:
            for k in range(n):
                K[0, k] = f_paper_new[0, k]
        segment_start = False
        h = h_next
        if last_step:
            break

    if status == STATUS_FINISHED and max_period > 0 and i_strobe > i_checked:
        # the last pass (a rest to t_end, the last step) emitted strobes the loop's top never saw
        candidate_strobe, candidate_period = _find_candidate(strobe_theta, strobe_dtheta, strobe_times, i_checked,
                                                             i_strobe, max_period, candidate_tol, candidate_after,
                                                             omega_strobe)
        if candidate_strobe >= 0:
            status = STATUS_CANDIDATE
    lyapunov = math.nan
    lyapunov_stderr = math.nan
    if want_lyapunov and state != STATE_OVERTURNED and state != STATE_INVALID and status == STATUS_FINISHED:
        if rest_in_window:
            lyapunov = -math.inf
            lyapunov_stderr = 0.0
        else:
            lyapunov, lyapunov_stderr = _lyapunov_estimate(batch_t, batch_log, i_batch)
    r = result[0]
    r.status = status
    r.state = state
    r.tau_final = tau
    if status == STATUS_CANDIDATE:
        # the run stops at the candidate's strobe: that is its state, and nothing after it counts
        # (the pass that emitted it may have gone on to an impact)
        while n_impacts > 0 and impact_times[n_impacts - 1] > strobe_times[candidate_strobe]:
            n_impacts -= 1
        r.tau_final = strobe_times[candidate_strobe]
        r.theta_final = strobe_theta[candidate_strobe]
        r.dtheta_final = strobe_dtheta[candidate_strobe]
        for k in range(candidate_strobe + 1, strobe_times.size):
            strobe_theta[k] = math.nan
            strobe_dtheta[k] = math.nan
    elif at_rest or state == STATE_REST:
        r.theta_final = 0.0
        r.dtheta_final = 0.0
    else:
        r.theta_final = y[0]
        r.dtheta_final = y[1]
    r.t_overturn = t_overturn
    r.t_unstable = t_unstable
    r.t_liftoff = t_liftoff
    r.max_abs_theta = max_abs_theta
    r.min_normal_force = force_extremes[0]
    r.mu_required = force_extremes[1]
    r.lyapunov = lyapunov
    r.lyapunov_stderr = lyapunov_stderr
    r.tangent_theta = y[2] if n == 4 else math.nan
    r.tangent_dtheta = y[3] if n == 4 else math.nan
    r.log_growth = log_growth
    r.min_impact_speed = min_impact_speed
    r.min_turning_height = min_turning_height
    r.candidate_period = candidate_period
    r.candidate_strobe = candidate_strobe
    r.n_steps = n_steps
    r.n_rhs = n_rhs
    r.n_rest = n_rest
    r.time_at_rest = time_at_rest
    return (theta_eval, dtheta_eval, impact_times[:n_impacts], impact_velocities[:n_impacts], strobe_theta,
            strobe_dtheta)


@njit(cache=True)
def _ralston_step(tau, y, h, side, par, n, K, y_new, y_stage):
    """Ralston's second-order Runge-Kutta step; K[0] holds f(tau, y)."""
    for i in range(n):
        y_stage[i] = y[i] + (2.0 / 3.0) * h * K[0, i]
    rhs(tau + (2.0 / 3.0) * h, y_stage, side, par, n, K, 1)
    for i in range(n):
        y_new[i] = y[i] + h * (0.25 * K[0, i] + 0.75 * K[1, i])
