"""The seed paper's fixed-step scheme (``METHOD_PAPER``), kept to compare the adaptive methods with.

Ralston's second-order Runge-Kutta method at a fixed step (the paper's is ``PAPER_STEP``); an
impact is approached by cutting the step by 10 until |Theta| <= ``PAPER_IMPACT_TOL`` and declared
at the last point before the crossing; overturning and |Theta| = 1 are read at the first point
past them; samples and strobes are cubic Hermite between the points. Called by
``rocksweep.kernel.loop`` in place of an adaptive method's step and event search, on the records
of ``rocksweep.kernel.records``. Pure numba, no IO.
"""
import math

from numba import njit

from rocksweep.kernel import samples
from rocksweep.kernel.dynamics import (AUX_COS_PHI, AUX_GRAVITY, AUX_HORIZONTAL, AUX_SIN_PHI, contact_forces,
                                       forces_from_terms, rhs)
from rocksweep.kernel.records import EVENT_IMPACT, EVENT_NONE, EVENT_OVERTURN, GO_ON, RETRY, open_step

# The paper's scheme: Ralston RK2 at a fixed step, cut by 10 at an impact until |Theta| <= tol.
PAPER_STEP = 0.004
PAPER_IMPACT_TOL = 1e-6
PAPER_MIN_STEP = 1e-14


@njit(cache=True, _nrt=False)
def step(s, m, r, run, par, y, y_new, y_stage, K):
    """The paper's scheme: Ralston's RK2 at a fixed step (no first-step cap: its impacts cut it).

    Reads m.tau, m.side, m.h, y, K[0] (f at the step's start), run.n, run.t_end and par. Writes K[1] (the
    second stage), y_stage, y_new, r.n_rhs (+1), r.n_steps (+1), m.h_next (= m.h) and the step record
    (``open_step``). Returns nothing: the scheme rejects no step (its events may RETRY).
    """
    h = min(m.h, run.t_end - m.tau)
    last = h >= run.t_end - m.tau
    if last:
        h = run.t_end - m.tau
    _ralston_step(m.tau, y, h, m.side, par, run.n, K, y_new, y_stage)
    r.n_rhs += 1
    r.n_steps += 1
    m.h_next = m.h
    open_step(s, h, m.tau + h if not last else run.t_end, last, y_new)


@njit(cache=True, _nrt=False)
def events(s, m, r, run, par, y, y_new, K, f_paper_new, trace):
    """The paper's events, read at its points only: an impact is approached by cutting the step by
    10 (RETRY) until |Theta| <= PAPER_IMPACT_TOL, and declared at the last point before the
    crossing; overturning and |Theta| = 1 at the first point past them. Samples are cubic Hermite
    between the points.

    Reads m.tau, m.side, m.segment_start, m.i_eval, m.i_strobe, y, y_new, K[0] (f at the step's start), s.h,
    s.tau_new, s.event, r.t_unstable, run.n, run.theta_overturn, run.psi, the sample and strobe times and
    par. Writes f_paper_new[0] (f at the step's end) and r.n_rhs (+1); then RETRY with m.h = s.h / 10 while
    an impact is not yet within PAPER_IMPACT_TOL (or a segment's first step crosses the base). Otherwise: at
    an impact s.event, s.x_stop = 0, s.theta_stop = 0, s.dtheta_stop, s.tau_new (= m.tau) and y_new (= y);
    at overturning s.event, s.theta_stop, s.dtheta_stop; r.t_unstable (the first point past |Theta| = 1);
    the samples and strobes up to s.tau_new (m.i_eval, m.i_strobe and the trace's arrays); s.normal_end,
    s.friction_end and s.tau_stop; GO_ON.
    """
    t_eval, theta_eval, dtheta_eval, strobe_times, strobe_theta, strobe_dtheta = trace
    n = run.n
    side = m.side
    f1 = side * y_new[0]
    h = s.h
    rhs(s.tau_new, y_new, side, par, n, f_paper_new, 0)
    r.n_rhs += 1
    if f1 <= 0.0:
        if m.segment_start and h > PAPER_MIN_STEP:
            m.h = h / 10.0  # the excursion is shorter than the step: shorten it
            return RETRY
        if abs(y[0]) <= PAPER_IMPACT_TOL or h <= PAPER_MIN_STEP:
            s.event = EVENT_IMPACT  # impact declared at the last point before the crossing
            s.x_stop = 0.0
            s.theta_stop = 0.0
            s.dtheta_stop = y[1]
            s.tau_new = m.tau
            for k in range(n):
                y_new[k] = y[k]
        else:
            m.h = h / 10.0  # retry the step from the same point, ten times shorter
            return RETRY
    if f1 >= run.theta_overturn and s.event == EVENT_NONE:
        s.event = EVENT_OVERTURN
        s.theta_stop = y_new[0]
        s.dtheta_stop = y_new[1]
    if math.isnan(r.t_unstable) and f1 > 1.0 and s.event != EVENT_IMPACT:
        r.t_unstable = s.tau_new
    m.i_eval = samples.emit_hermite(m.tau, y, K, s.tau_new, y_new, f_paper_new, s.tau_new, t_eval, m.i_eval,
                                    theta_eval, dtheta_eval)
    m.i_strobe = samples.emit_hermite(m.tau, y, K, s.tau_new, y_new, f_paper_new, s.tau_new, strobe_times,
                                      m.i_strobe, strobe_theta, strobe_dtheta)
    if s.event == EVENT_NONE:
        terms = f_paper_new[0]
        s.normal_end, s.friction_end = forces_from_terms(terms[n + AUX_SIN_PHI], terms[n + AUX_COS_PHI],
                                                         terms[n + AUX_HORIZONTAL], terms[n + AUX_GRAVITY],
                                                         s.dtheta_stop, side, run.psi)
    else:
        s.normal_end, s.friction_end = contact_forces(s.tau_new, s.theta_stop, s.dtheta_stop, side, par)
    s.tau_stop = m.tau if s.event == EVENT_IMPACT else s.tau_new
    return GO_ON


@njit(cache=True)
def _ralston_step(tau, y, h, side, par, n, K, y_new, y_stage):
    """Ralston's second-order Runge-Kutta step; K[0] holds f(tau, y).

    Reads y and K[0, :n]; writes y_stage, K[1] (f at the second stage) and y_new.
    """
    for i in range(n):
        y_stage[i] = y[i] + (2.0 / 3.0) * h * K[0, i]
    rhs(tau + (2.0 / 3.0) * h, y_stage, side, par, n, K, 1)
    for i in range(n):
        y_new[i] = y[i] + h * (0.25 * K[0, i] + 0.75 * K[1, i])
