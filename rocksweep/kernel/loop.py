"""The event-driven integrator of one cell (docs/model.md §2-6). Pure numba: numbers in, numbers out.

The trajectory is a chain of segments. A rocking segment integrates one pivot's smooth equation
with Taylor-series steps (``rocksweep.kernel.taylor``, the default) or DOP853 steps (``rocksweep.kernel.dop853``);
each step hands over its polynomial in the step fraction, and an event located on it
(``rocksweep.kernel.polynomial``, the same search for both methods) ends the segment: an impact
(Theta = 0), overturning (|Theta| = overturn angle / psi), contact lost (N = 0, located on the
continuous trajectory by ``rocksweep.kernel.contact``; a fall if the block is past the pivot and moving
away, lift-off otherwise) or the end time. A step is searched for a crossing only where a rigorous
bound cannot exclude one. ``METHOD_PAPER`` is the seed paper's fixed-step scheme
(``rocksweep.kernel.paper``). A rest segment waits, analytically, for the uplift condition
(``rocksweep.kernel.rest``). Impacts apply the restitution law and, when the exponent is asked for,
the saltation matrix to the tangent vector (``rocksweep.kernel.tangent``). Chattering (a Zeno
sequence of impacts) ends at a velocity floor with the sum of the remaining geometric series, then
rest or uplift follows by the same rule as any rest (``rocksweep.kernel.impact``).

Reading order: ``simulate_cell`` allocates the run's arrays and runs the loop, one pass per step
or rest (it also keeps the step and impact budgets and the impact list); each pass calls, in
order, ``_rest_segment`` (at rest) or one method's step (``_micro_step``, ``_taylor_step``,
``_dop853_step``, ``paper.step``) and its event search (``_taylor_events``, ``_dop853_events``,
``paper.events``), then, for the adaptive methods, ``_scan_contact`` and ``_close_step`` (the
common event reading on the step's polynomial; the paper's scheme reads its points in
``paper.events``), and last what the step ended in: ``_lose_contact``, ``_overturn``,
``_impact`` or ``_accept_step``. The state they share is three records, each filled by field:
``RUN`` (the settings of the run, fixed), ``MOTION`` (where the loop is) and ``STEP`` (the step
in hand); what the cell did goes straight into the caller's ``RESULT``. Their dtypes, with the
functions that write each field, the event and flow codes and the loop's constants are in
``rocksweep.kernel.records``.

The loop's functions (with ``records.open_step`` and the paper's ``step`` and ``events``) are
compiled without numba's reference counting (``_nrt=False``, a numba compiler flag): they allocate
nothing and only borrow the arrays ``simulate_cell`` owns. With it, numba wraps every array passed
to every call in an atomic increment and decrement, which makes the split loop 1.22-1.35x slower
(``benchmarks/kernel_ablation.py``, its reference-counting variant); without it the split kernel is
faster than the one large function it replaced was (BENCHMARKS.md, "The kernel in small functions").
numba compiles a function called from one of these with the caller's flags, so all they call runs
without it too; ``simulate_cell`` itself, ``_finish`` (the exponent's estimate allocates) and
``_grow`` keep it.

Every loop is bounded by ``max_steps`` and ``max_events``; the status says why a cell ended.

Risks taken here, on purpose, each with what would show it:

- ``_nrt=False`` is a private numba compiler flag. It has been in numba's options for many
  releases; should it go, ``njit`` refuses the unknown option at import (loudly, never a silent
  change), and the reference-counting variant of ``benchmarks/kernel_ablation.py`` measures what
  it buys.
- ``_hold``: numba frees an array after the array's own last use even while records taken from it
  are still in use (numba issue #9698; it segfaulted here). ``_hold`` is the record arrays' last
  use, after the loop, and no record may be read after it. Should numba fix the issue, ``_hold`` is
  a harmless no-op.
- the DOP853 tableau comes from a private scipy module (``rocksweep.kernel.dop853``).
"""
import math

import numpy as np
from numba import njit

from rocksweep.kernel import candidates, contact, dop853, impact, paper, polynomial, samples, taylor, tangent
from rocksweep.kernel.dynamics import (AUX_COS_PHI, AUX_GRAVITY, AUX_HORIZONTAL, AUX_SIN_PHI, I_A_H, I_E, I_OMEGA_H,
                                       I_PHI_H, I_PSI, N_AUX, acceleration, contact_forces, contact_forces_and_trig,
                                       forces_from_terms, rhs)
# RESULT and PAPER_STEP are not used here: they are read from this module by its callers
# (rocksweep.cell, the benchmarks), with the method codes, as loop.RESULT, loop.PAPER_STEP
from rocksweep.kernel.paper import PAPER_STEP  # noqa: F401
from rocksweep.kernel.records import (EVENT_CONTACT_LOST, EVENT_IMPACT, EVENT_NONE, EVENT_OVERTURN,  # noqa: F401
                                      FIRST_STEP_FRACTION, GO_ON, IMPACTS_FIRST_SIZE, METHOD_DOP853, METHOD_PAPER,
                                      METHOD_TAYLOR, MOTION, RESULT, RETRY, RUN, STEP, STEP_FLOOR, STOP, open_step)
from rocksweep.kernel.rest import find_uplift, forcing_periods

# Status codes and their messages live in rocksweep.status (numba-free, read by the classifier).
from rocksweep.status import (STATE_INVALID, STATE_OVERTURNED, STATE_REST, STATE_ROCKING,  # noqa: E402
                              STATUS_CANDIDATE, STATUS_FELL, STATUS_FINISHED, STATUS_LIFTOFF, STATUS_MAX_EVENTS, STATUS_MAX_STEPS,
                              STATUS_OVER_PIVOT, STATUS_OVERTURNED, STATUS_STEP_UNDERFLOW)

@njit(cache=True)
def simulate_cell(par, t_start, theta0, dtheta0, tangent0, t_end, t_eval, strobe_times, lyapunov_from,
                  want_lyapunov, rtol, atol, theta_overturn, over_pivot, max_steps, max_events, method, paper_step,
                  max_period, candidate_tol, candidate_after, force_seed, result):
    """Integrate one cell from tau = ``t_start`` to ``t_end``.

    par           float64[N_PAR], see ``rocksweep.kernel.dynamics``; theta0, dtheta0: initial Theta, Theta'
    tangent0      float64[2]: the initial tangent vector (dTheta, dTheta'), with ``want_lyapunov``;
                  its image at tau_final is exp(log_growth) * (tangent_theta, tangent_dtheta),
                  so two runs from the unit vectors give the monodromy matrix (``rocksweep.analysis.periodic``)
    t_eval        sorted sample times; strobe_times: sorted Poincare times
    lyapunov_from start of the exponent's window (tau); the window ends at t_end
    theta_overturn overturn angle / psi (Theta at which the block lies on its side)
    over_pivot    the other overturning criterion: the first |Theta| = theta_overturn (1.0, the
                  centre of mass over the pivot) ends the cell as overturned, with its own status
    method        METHOD_TAYLOR (Taylor series of order and step from rtol, ``rocksweep.kernel.taylor``),
                  METHOD_DOP853 (adaptive, rtol/atol) or METHOD_PAPER (Ralston RK2, fixed step)
    paper_step    the fixed step of METHOD_PAPER (the paper's is PAPER_STEP = 0.004)
    max_period    > 0: the online periodicity test (``rocksweep.kernel.candidates``) runs on the strobe
                  points with ``candidate_tol`` from tau >= ``candidate_after``; the first candidate
                  ends the run at its strobe time with status STATUS_CANDIDATE (0: the test is off)
    force_seed    float64[2]: the running [min N, max |F|/N] to start from ([inf, 0]: none). A run
                  that continues a known trajectory (Newton's, on an orbit the cell has reached)
                  seeds them with the cell's, so that only steps that could beat them are scanned
    result        a 1-element array of dtype ``RESULT``: the scalars are written there

    Returns the arrays (theta_eval, dtheta_eval, impact_times, impact_velocities, strobe_theta,
    strobe_dtheta); ``rocksweep.simulate`` names them and the record's fields.
    """
    n = 4 if want_lyapunov else 2
    runs = np.zeros(1, dtype=RUN)
    run = runs[0]
    _settings(run, par, n, t_end, lyapunov_from, rtol, atol, theta_overturn, over_pivot, method, paper_step)
    motions = np.zeros(1, dtype=MOTION)
    m = motions[0]
    steps = np.zeros(1, dtype=STEP)
    s = steps[0]
    # (a record does not keep its array alive: numba frees an array after the array's own last
    # use, even while records taken from it are still in use, numba issue #9698; _hold at the end
    # is the arrays' last use, and no record is read after it)
    r = result[0]

    # what the run keeps: samples, strobes (a tuple the emitting functions unpack), impacts
    trace = (t_eval, np.full(t_eval.size, np.nan), np.full(t_eval.size, np.nan),
             strobe_times, np.full(strobe_times.size, np.nan), np.full(strobe_times.size, np.nan))
    impact_times = np.empty(IMPACTS_FIRST_SIZE)
    impact_velocities = np.empty(IMPACTS_FIRST_SIZE)
    force_extremes = np.array([force_seed[0], force_seed[1]])  # min N, max |F|/N
    # the exponent: log growth sampled at the batch edges of [lyapunov_from, t_end]
    batch_t = np.full(tangent.LYAPUNOV_BATCHES + 1, np.nan)
    batch_log = np.full(tangent.LYAPUNOV_BATCHES + 1, np.nan)
    batch_edges = lyapunov_from + (t_end - lyapunov_from) * np.arange(tangent.LYAPUNOV_BATCHES + 1) \
        / tangent.LYAPUNOV_BATCHES
    batch_edges[tangent.LYAPUNOV_BATCHES] = t_end

    # the state and the methods' workspaces
    y = np.zeros(n)
    y_new = np.zeros(n)
    y_stage = np.zeros(n)
    K = np.zeros((dop853.N_STAGES + 4, n + N_AUX))
    # Taylor: its series' rows; every method's step polynomial in poly (one spare row: DOP853's
    # workspace, the Taylor segment start's deflated Theta); the forces' series for the scan
    series_rows = np.zeros((taylor.N_ROWS, run.order + 2))
    taylor.prepare(series_rows, run.order)
    poly = np.zeros((n + 1, run.order + 1))
    force_poly = np.zeros((2, run.order + 1))
    force_low = np.zeros((2, contact.LOW_ORDERS + 1))  # its low orders alone, for the screen that skips it
    f_paper_new = np.zeros((1, n + N_AUX))  # one row: rhs writes rows
    scan_samples = contact.scan_workspace()

    alive = _start(m, r, run, par, t_start, theta0, dtheta0, tangent0, y, force_extremes)
    while alive:
        if max_period > 0 and m.i_strobe > m.i_checked:
            if _periodic_candidate(m, r, trace, max_period, candidate_tol, candidate_after, par[I_OMEGA_H]):
                break
        if m.at_rest:
            if _rest_segment(m, r, run, par, y, force_extremes, trace) == STOP:
                break
            continue
        if r.n_steps >= max_steps:
            r.status = STATUS_MAX_STEPS
            break
        if m.tau >= t_end:
            break

        # --- one step: its polynomial, and the events that can end it
        if not _micro_step(s, m, r, run, par, y, y_new, poly):
            if m.need_rhs and method != METHOD_TAYLOR:
                rhs(m.tau, y, m.side, par, n, K, 0)
                r.n_rhs += 1
                m.need_rhs = False
            if method == METHOD_TAYLOR:
                _taylor_step(s, m, r, run, par, y, y_new, series_rows, poly)
                outcome = _taylor_events(s, m, r, run, par, y, y_new, poly)
            elif method == METHOD_DOP853:
                outcome = _dop853_step(s, m, r, run, par, y, y_new, y_stage, K)
                if outcome == GO_ON:
                    outcome = _dop853_events(s, m, r, run, par, y, y_new, y_stage, K, poly, trace)
            else:
                paper.step(s, m, r, run, par, y, y_new, y_stage, K)
                outcome = paper.events(s, m, r, run, par, y, y_new, K, f_paper_new, trace)
            if outcome == RETRY:
                continue
            if outcome == STOP:
                break
        if method != METHOD_PAPER:
            _scan_contact(s, m, r, run, par, y, y_new, y_stage, K, poly, series_rows, force_poly, force_low,
                          force_extremes, scan_samples)
            _close_step(s, m, r, run, y_new, poly, trace)

        # --- what the step ended in
        r.max_abs_theta = max(r.max_abs_theta, abs(s.theta_stop))
        in_contact = contact.record_forces(s.normal_end, s.friction_end, force_extremes)
        if s.event == EVENT_CONTACT_LOST or not in_contact:
            _lose_contact(s, m, r, force_extremes)
            break
        if s.event == EVENT_OVERTURN:
            _overturn(s, m, r, run)
            break
        if n == 4:
            _track_tangent(s, m, r, y_new, K, f_paper_new, batch_edges, batch_t, batch_log)
        if s.event == EVENT_IMPACT:
            if m.n_impacts >= max_events:
                m.tau = s.tau_stop
                r.status = STATUS_MAX_EVENTS
                break
            if m.n_impacts == impact_times.size:
                impact_times = _grow(impact_times, m.n_impacts)
                impact_velocities = _grow(impact_velocities, m.n_impacts)
            impact_times[m.n_impacts] = s.tau_stop
            impact_velocities[m.n_impacts] = s.dtheta_stop
            m.n_impacts += 1
            if _impact(s, m, r, run, par, y, y_new, force_extremes, trace) == STOP:
                break
            continue
        _accept_step(s, m, run, y, y_new, K, f_paper_new)
        if s.last:
            break

    if r.status == STATUS_FINISHED and max_period > 0 and m.i_strobe > m.i_checked:
        # the last pass (a rest to t_end, the last step) emitted strobes the loop's top never saw
        _periodic_candidate(m, r, trace, max_period, candidate_tol, candidate_after, par[I_OMEGA_H])
    _finish(m, r, run, y, force_extremes, batch_t, batch_log, impact_times, trace)
    n_impacts = m.n_impacts
    _hold(runs, motions, steps)  # no record may be read after this line: their arrays are freed
    _, theta_eval, dtheta_eval, _, strobe_theta, strobe_dtheta = trace
    return (theta_eval, dtheta_eval, impact_times[:n_impacts], impact_velocities[:n_impacts], strobe_theta,
            strobe_dtheta)


@njit(cache=True, _nrt=False)
def _settings(run, par, n, t_end, lyapunov_from, rtol, atol, theta_overturn, over_pivot, method, paper_step):
    """Fill the run's fixed settings: the caller's, and what follows from them and the forcing.

    Reads par (e, psi, and the forcing: its periods, the bound on Theta''). Writes every field of run, and
    nothing else.
    """
    run.method = method
    run.n = n
    run.order = taylor.order_for(rtol) if method == METHOD_TAYLOR else dop853.DEGREE
    run.t_end = t_end
    run.lyapunov_from = lyapunov_from
    run.e = par[I_E]
    run.psi = par[I_PSI]
    run.theta_overturn = theta_overturn
    run.over_pivot = over_pivot
    run.overturn_status = STATUS_OVER_PIVOT if over_pivot else STATUS_OVERTURNED
    run.rtol = rtol
    run.atol = atol
    run.paper_step = paper_step
    shortest, _ = forcing_periods(par)
    run.shortest = shortest
    run.h_max = min(1.0, 0.25 * shortest)
    run.omega_max = 2.0 * math.pi / shortest if shortest < math.inf else 1.0
    run.a_bound = contact.acceleration_bound(par)
    (run.curv_n0, run.curv_n1, run.curv_n2, run.curv_n4, run.curv_n_sin_cos, run.curv_f0, run.curv_f1, run.curv_f2,
     run.curv_f4, run.curv_f_sin_cos, run.curv_f_h) = contact.curvature_coefficients(par)
    # the Taylor excursion's timing error ~ Omega^3 d^4 / 60 follows atol: 1e-2 of a period at 1e-12
    run.micro_phase = impact.MICRO_PHASE * min(1.0, (atol / 1e-12) ** 0.25)
    run.chatter_amplitude = impact.CHATTER_AMPLITUDE_PER_ATOL * atol
    run.offer_forcing = par[I_A_H] != 0.0 and par[I_PHI_H] == 0.0


@njit(cache=True, _nrt=False)
def _start(m, r, run, par, t_start, theta0, dtheta0, tangent0, y, force_extremes):
    """The record and the loop at the initial state; False if the cell ends there (it starts past
    the overturn angle, or with no contact).

    Reads run.method, run.n, run.shortest, run.paper_step, run.theta_overturn, run.over_pivot,
    run.overturn_status and par. Writes r.status, r.state, r.t_overturn, r.t_unstable, r.t_liftoff,
    r.max_abs_theta, r.min_impact_speed, r.min_turning_height, r.candidate_period, r.candidate_strobe,
    r.log_growth, r.n_steps, r.n_rhs, r.n_rest and r.time_at_rest; m.tau, m.side, m.h, m.h_next, m.h_first,
    m.normal_start, m.friction_start, m.need_rhs, m.segment_start, and m.at_rest when the state is (0, 0)
    (the other fields of m keep the zeros they were allocated with); y (Theta, Theta' unless at rest; with
    n = 4 the tangent from tangent0); force_extremes, with the initial forces (a start that rocks and is not
    past the overturn angle). Returns whether the loop runs.
    """
    r.status = STATUS_FINISHED
    r.state = STATE_ROCKING
    r.t_overturn = math.nan
    r.t_unstable = math.nan
    r.t_liftoff = math.nan
    r.max_abs_theta = abs(theta0)
    r.min_impact_speed = math.inf
    r.min_turning_height = math.inf
    r.candidate_period = 0
    r.candidate_strobe = -1
    r.log_growth = 0.0
    r.n_steps = 0
    r.n_rhs = 0
    r.n_rest = 0
    r.time_at_rest = 0.0
    m.tau = t_start
    m.side = 1.0
    m.normal_start = 1.0
    m.friction_start = 0.0
    m.h_first = math.inf
    m.h = 0.01 * min(1.0, run.shortest) if run.method == METHOD_DOP853 else run.paper_step
    m.h_next = m.h
    m.need_rhs = True
    m.trig_tau = math.nan
    m.trig_theta = math.nan
    alive = True
    if abs(theta0) >= run.theta_overturn:
        r.t_overturn = t_start
        if run.over_pivot:
            r.t_unstable = t_start
        r.status = run.overturn_status
        r.state = STATE_OVERTURNED
        alive = False
    if abs(theta0) > 1.0:
        r.t_unstable = t_start
    if theta0 == 0.0 and dtheta0 == 0.0:
        m.at_rest = True
    else:
        m.side = 1.0 if (theta0 > 0.0 or (theta0 == 0.0 and dtheta0 > 0.0)) else -1.0
        y[0] = theta0
        y[1] = dtheta0
        m.normal_start, m.friction_start = contact_forces(t_start, theta0, dtheta0, m.side, par)
        if alive and not contact.record_forces(m.normal_start, m.friction_start, force_extremes):
            alive = False
            r.t_liftoff = t_start
            r.status, r.state = _contact_lost(theta0, dtheta0)
            if r.state == STATE_OVERTURNED:
                r.t_overturn = t_start
    # A segment that starts on the surface must not see its own start as an impact.
    m.segment_start = theta0 == 0.0
    if run.n == 4:
        y[2] = tangent0[0]
        y[3] = tangent0[1]
    if m.segment_start and not m.at_rest:
        a_start = m.side * acceleration(t_start, 0.0, m.side, par)
        if a_start < 0.0 and run.method != METHOD_TAYLOR:
            m.h_first = FIRST_STEP_FRACTION * 2.0 * abs(dtheta0) / -a_start
    return alive


@njit(cache=True, _nrt=False)
def _periodic_candidate(m, r, trace, max_period, candidate_tol, candidate_after, omega):
    """The online test on the strobes emitted since it last ran; True (and the status set) if they
    converge on a cycle (``rocksweep.kernel.candidates``).

    Reads m.i_checked, m.i_strobe and the strobes (strobe_times, strobe_theta, strobe_dtheta of trace).
    Writes r.candidate_strobe, r.candidate_period, m.i_checked (= m.i_strobe), and
    r.status = STATUS_CANDIDATE when a candidate is found.
    """
    _, _, _, strobe_times, strobe_theta, strobe_dtheta = trace
    r.candidate_strobe, r.candidate_period = candidates.find_candidate(
        strobe_theta, strobe_dtheta, strobe_times, m.i_checked, m.i_strobe, max_period, candidate_tol,
        candidate_after, omega)
    m.i_checked = m.i_strobe
    if r.candidate_strobe >= 0:
        r.status = STATUS_CANDIDATE
        return True
    return False


@njit(cache=True, _nrt=False)
def _rest_until(tau_stop, m, trace):
    """Samples and strobes up to tau_stop read the rest state (0, 0).

    Reads and advances m.i_eval and m.i_strobe; writes zeros into theta_eval, dtheta_eval, strobe_theta and
    strobe_dtheta (of trace) at the times <= tau_stop not filled yet.
    """
    t_eval, theta_eval, dtheta_eval, strobe_times, strobe_theta, strobe_dtheta = trace
    m.i_eval = samples.emit_rest(tau_stop, t_eval, m.i_eval, theta_eval, dtheta_eval)
    m.i_strobe = samples.emit_rest(tau_stop, strobe_times, m.i_strobe, strobe_theta, strobe_dtheta)


@njit(cache=True, _nrt=False)
def _rest_segment(m, r, run, par, y, force_extremes, trace):
    """At rest: wait, analytically, for the uplift condition (``rocksweep.kernel.rest``), then leave the
    base on its pivot with no speed. STOP if the run ends at rest or without contact at uplift.

    Reads m.tau, run.t_end, run.lyapunov_from, run.n, run.shortest and par. Writes r.time_at_rest,
    m.rest_in_window (True when the rest reaches into the exponent's window), m.tau (the uplift time, or
    t_end), the rest's samples and strobes (``_rest_until``: m.i_eval, m.i_strobe and the trace's arrays)
    and force_extremes (the rest forces, then the forces at uplift). Resting to t_end: r.state = STATE_REST,
    STOP. No contact at uplift: r.t_liftoff, r.status, r.state, STOP. Otherwise m.at_rest = False, m.side,
    m.normal_start, m.friction_start, y (Theta = Theta' = 0; with n = 4 the tangent (1, 1)/sqrt(2)),
    m.segment_start = True, m.h_first, m.need_rhs = True; GO_ON.
    """
    t_up, side_up = find_uplift(m.tau, run.t_end, par, force_extremes)
    t_leave = min(t_up, run.t_end)
    if t_leave > run.lyapunov_from:
        m.rest_in_window = True
    r.time_at_rest += t_leave - m.tau
    _rest_until(t_leave, m, trace)
    m.tau = t_leave
    if t_up >= run.t_end:
        r.state = STATE_REST
        return STOP
    m.at_rest = False
    m.side = side_up
    # uplift: the block pivots on side_up with no speed; N can already be <= 0 there
    m.normal_start, m.friction_start = contact_forces(m.tau, 0.0, 0.0, m.side, par)
    if not contact.record_forces(m.normal_start, m.friction_start, force_extremes):
        r.t_liftoff = m.tau
        r.status = STATUS_LIFTOFF
        r.state = STATE_INVALID
        return STOP
    y[0] = 0.0
    y[1] = 0.0
    if run.n == 4:
        y[2] = math.sqrt(0.5)
        y[3] = math.sqrt(0.5)
    m.segment_start = True
    m.h_first = FIRST_STEP_FRACTION * run.shortest / 16.0
    m.need_rhs = True
    return GO_ON


@njit(cache=True, _nrt=False)
def _micro_step(s, m, r, run, par, y, y_new, poly):
    """A brief excursion after an impact, far shorter than the forcing period, taken whole by its
    Taylor polynomial, which is exact to far below the tolerance (``rocksweep.kernel.impact``); the step
    ends in the next impact. False if this pass is not such an excursion.

    Reads m.micro_next, m.tau, m.side, m.h, y (Theta'; the tangent with n = 4), run.t_end, run.n,
    run.a_bound and par. Writes m.micro_next = False whenever it was set. When the excursion is taken:
    r.n_steps (+1), r.n_rhs (+2), the step record (``open_step``, then s.micro = True,
    s.event = EVENT_IMPACT, s.theta_stop = 0, s.dtheta_stop, s.have_poly = True, s.normal_end,
    s.friction_end, s.v_max), m.h_next (= m.h), r.max_abs_theta (the excursion's peak), poly, and with n = 4
    y_new[2], y_new[3] (y_new[0], y_new[1] are not written: what follows reads s.theta_stop, s.dtheta_stop).
    """
    if not m.micro_next:
        return False
    m.micro_next = False
    speed = m.side * y[1]
    delta, u_peak, u_return = impact.micro_excursion(m.tau, speed, m.side, par)
    if not (delta > 0.0 and m.tau + delta < run.t_end):
        return False
    r.n_steps += 1
    r.n_rhs += 2
    open_step(s, delta, m.tau + delta, False, y_new)
    s.micro = True
    s.event = EVENT_IMPACT
    s.theta_stop = 0.0
    s.dtheta_stop = m.side * u_return
    m.h_next = m.h
    r.max_abs_theta = max(r.max_abs_theta, u_peak)
    impact.micro_polynomial(m.tau, speed, m.side, par, delta, poly)
    s.have_poly = True
    if run.n == 4:
        y_new[2], y_new[3] = impact.micro_tangent(m.tau, speed, m.side, par, delta, y[2], y[3])
    s.normal_end, s.friction_end = contact_forces(s.tau_new, 0.0, s.dtheta_stop, m.side, par)
    s.v_max = abs(y[1]) + 0.5 * delta * run.a_bound
    return True


@njit(cache=True, _nrt=False)
def _span(m, run, h):
    """The step to take from a proposal h: capped by the segment's first-step cap and by t_end.
    Returns (span, whether it ends the run).

    Reads m.segment_start, m.h_first, m.tau and run.t_end; writes nothing.
    """
    if m.segment_start:
        h = min(h, m.h_first)
    last = h >= run.t_end - m.tau
    if last:
        h = run.t_end - m.tau
    return h, last


@njit(cache=True, _nrt=False)
def _taylor_step(s, m, r, run, par, y, y_new, series_rows, poly):
    """A Taylor step: the series at the step's start is the step; its radius of convergence sets
    the span (``rocksweep.kernel.taylor``), and it is never rejected.

    Reads m.tau, m.side, m.h, y, run.n, run.order, run.h_max, run.t_end, par, m.trig_* (the last step end's
    sines and cosines, offered to the series) (and m.segment_start, m.h_first through ``_span``). Writes
    series_rows (the offer, then the series), poly and y_new (the step's polynomial and its end),
    r.n_steps (+1), m.h_next (= m.h: no step controller), the step record (``open_step``) and
    s.have_poly = True.
    """
    taylor.offer_trigonometry(series_rows, m.trig_tau, m.trig_sin_h, m.trig_cos_h, m.trig_theta, m.trig_side,
                              m.trig_sin_phi, m.trig_cos_phi)
    h, last = _span(m, run, min(taylor.series(m.tau, y, m.side, par, run.n, run.order, series_rows), run.h_max,
                                run.t_end - m.tau))
    taylor.to_polynomial(series_rows, run.n, run.order, h, poly, y_new)
    r.n_steps += 1
    m.h_next = m.h
    open_step(s, h, m.tau + h if not last else run.t_end, last, y_new)
    s.have_poly = True


@njit(cache=True, _nrt=False)
def _taylor_events(s, m, r, run, par, y, y_new, poly):
    """Impact and overturning on the Taylor step's series: a crossing is searched only where the
    bound from its coefficients cannot exclude it (``rocksweep.kernel.polynomial.lower_bound``). RETRY with
    a shorter first step when a segment's excursion is not resolved on this one.

    Reads m.tau, m.side, m.segment_start, y[1], y_new, poly, s.h, s.x_stop, s.tau_new, r.t_unstable, run.n,
    run.theta_overturn, run.a_bound and par. Writes poly's row n (Theta/x, at a segment's start),
    s.peak_inside, the event found (s.event, s.x_stop: ``_find_impact``, ``_find_overturn``),
    r.min_turning_height (``_turning_height``), s.maybe_unstable, s.normal_end, s.friction_end and s.v_max,
    and, where no event ends the step, m.trig_* (its end's sines and cosines, for the next series); GO_ON. A segment's first step that ends across the base with no return located: m.h_first = s.h / 2 and,
    when that is below the step floor, m.at_rest = True and r.n_rest (+1); RETRY.
    """
    side = m.side
    f1 = side * y_new[0]
    v0 = side * y[1]
    v1 = side * y_new[1]
    impact_row = 0
    armed = not m.segment_start
    if m.segment_start:
        # leaving the base: the return is a root of Theta(x)/x, the start is none
        polynomial.deflate(poly, 0, run.n)
        impact_row = run.n
        armed = side * poly[run.n, 0] > 0.0
    s.peak_inside = v0 > 0.0 and v1 < 0.0
    # Theta's bounds over the whole step: the impact screen's (off a segment's start) and, unless an
    # impact cuts the step short, the overturn screen's, from one pass over the coefficients
    theta_low, theta_high = polynomial.value_bounds(poly, 0, 1.0)
    if impact_row == 0:
        lowest = theta_low if side > 0.0 else -theta_high  # a lower bound on side * Theta
    else:
        lowest = polynomial.lower_bound(poly, impact_row, side, 1.0)
    if lowest <= 0.0:
        if not _find_impact(s, poly, impact_row, side, armed):
            if m.segment_start and f1 <= 0.0:
                # an excursion the search could not resolve on this step: a shorter one
                m.h_first = 0.5 * s.h
                if m.h_first < STEP_FLOOR * max(1.0, m.tau):
                    m.at_rest = True
                    r.n_rest += 1
                return RETRY
            if v0 < 0.0 and v1 > 0.0:
                _turning_height(r, poly, side)
    if s.x_stop == 1.0:
        highest = theta_high if side > 0.0 else -theta_low  # an upper bound on side * Theta
    else:
        highest = -polynomial.lower_bound(poly, 0, -side, s.x_stop)
    if highest >= run.theta_overturn:
        _find_overturn(s, run, poly, side)
    s.maybe_unstable = math.isnan(r.t_unstable) and highest > 1.0
    if s.event != EVENT_NONE:
        _forces_at_event(s, m, par, poly, side)
    else:
        # the forces at the step's end, and the sines and cosines the next step's series can take
        s.normal_end, s.friction_end, m.trig_sin_h, m.trig_cos_h, m.trig_sin_phi, m.trig_cos_phi = \
            contact_forces_and_trig(s.tau_new, y_new[0], y_new[1], side, par)
        m.trig_tau = s.tau_new if run.offer_forcing else math.nan
        m.trig_theta = y_new[0]
        m.trig_side = side
    _speed_bound(s, run, v0, v1)
    return GO_ON


@njit(cache=True, _nrt=False)
def _find_impact(s, poly, row, side, armed):
    """The first impact on the step's polynomial (``row`` 0: Theta; n after deflation: Theta/x),
    made the step's event; False if there is none. Shared by the adaptive methods.

    Reads poly's row ``row``. Writes s.event = EVENT_IMPACT and s.x_stop when it finds an impact, nothing
    otherwise.
    """
    x = polynomial.first_crossing(poly, row, side, 0.0, 1.0, armed)
    if x >= 0.0:
        s.event = EVENT_IMPACT
        s.x_stop = x
        return True
    return False


@njit(cache=True, _nrt=False)
def _find_overturn(s, run, poly, side):
    """Overturning (side Theta reaching the threshold) before the event found so far, made the
    step's event if there is one. Shared by the adaptive methods.

    Reads poly's row 0, run.theta_overturn and s.x_stop (the search ends there). Writes
    s.event = EVENT_OVERTURN and s.x_stop when it finds a crossing, nothing otherwise.
    """
    x = polynomial.first_crossing(poly, 0, -side, -run.theta_overturn, s.x_stop, True)
    if x >= 0.0:
        s.event = EVENT_OVERTURN
        s.x_stop = x


@njit(cache=True, _nrt=False)
def _forces_at_event(s, m, par, poly, side):
    """N and F at the step's event, read on its polynomial. Shared by the adaptive methods.

    Reads poly, m.tau, s.h, s.x_stop and par; writes s.normal_end, s.friction_end.
    """
    s.normal_end, s.friction_end = contact.forces_at(poly, m.tau, s.h, s.x_stop, side, par)


@njit(cache=True, _nrt=False)
def _speed_bound(s, run, v0, v1):
    """A bound on |Theta'| over the step from its end speeds and the acceleration bound.

    Reads s.h and run.a_bound; writes s.v_max.
    """
    s.v_max = max(abs(v0), abs(v1)) + 0.5 * s.h * run.a_bound


@njit(cache=True, _nrt=False)
def _turning_height(r, poly, side):
    """A turn towards the base that misses it: how close it came (a grazing impact, almost).

    Reads poly's row 0; writes r.min_turning_height (lowered, never raised).
    """
    x_turn = polynomial.slope_root(poly, 0, side, 0.0, 1.0)
    r.min_turning_height = min(r.min_turning_height, side * polynomial.poly_value(poly, 0, x_turn))


@njit(cache=True, _nrt=False)
def _dop853_step(s, m, r, run, par, y, y_new, y_stage, K):
    """A DOP853 step with its error control: RETRY after a rejected step or a segment's first step
    that does not end on the segment's side; STOP if the step underflows.

    Reads m.tau, m.side, m.h, y, K[0] (f at the step's start), run.n, run.h_max, run.t_end, run.rtol,
    run.atol, par (and m.segment_start, m.h_first through ``_span``). Writes K[1..N_STAGES] (K[N_STAGES]: f
    at the step's end), y_stage, y_new, r.n_rhs (+N_STAGES) and r.n_steps (+1), whether the step is kept or
    not. Rejected: m.h (the controller's shorter step), RETRY, or r.status = STATUS_STEP_UNDERFLOW and STOP
    when that is below the step floor. A segment's first step that ends off the segment's side:
    m.h_first = h / 2 (below the step floor: m.at_rest = True, r.n_rest + 1), RETRY. Kept: m.h_next (the
    controller's next step) and the step record (``open_step``), GO_ON.
    """
    h, last = _span(m, run, min(m.h, run.h_max, run.t_end - m.tau))
    err = dop853.step(m.tau, y, h, m.side, par, run.n, K, y_new, y_stage, run.rtol, run.atol)
    r.n_rhs += dop853.N_STAGES
    r.n_steps += 1
    if err > 1.0:
        m.h = h * max(dop853.MIN_FACTOR, dop853.SAFETY * err ** -dop853.ORDER_EXPONENT)
        if m.h < STEP_FLOOR * max(1.0, m.tau):
            r.status = STATUS_STEP_UNDERFLOW
            return STOP
        return RETRY
    if m.segment_start and m.side * y_new[0] <= 0.0:
        # The first step of a segment must end on the segment's side (docs/model.md §4):
        # a shorter one resolves an excursion briefer than the step.
        m.h_first = 0.5 * h
        if m.h_first < STEP_FLOOR * max(1.0, m.tau):
            m.at_rest = True
            r.n_rest += 1
        return RETRY
    m.h_next = h * dop853.step_factor(err)
    open_step(s, h, m.tau + h if not last else run.t_end, last, y_new)
    return GO_ON


@njit(cache=True, _nrt=False)
def _dop853_events(s, m, r, run, par, y, y_new, y_stage, K, poly, trace):
    """Impact and overturning on a DOP853 step. Its dense output is built only when a rigorous
    bound leaves room for an event, or a sample or strobe falls in the step.

    Reads m.tau, m.side, m.segment_start, m.i_eval, m.i_strobe, y, y_new, K (the step's stages;
    K[N_STAGES]'s trigonometry for the forces at the step's end), s.h, s.tau_new, s.x_stop, r.t_unstable,
    run.n, run.a_bound, run.theta_overturn, run.psi, the sample and strobe times (t_eval, strobe_times of
    trace) and par. Writes s.peak_inside and s.maybe_unstable; when the dense output is built,
    K[N_STAGES + 1..N_STAGES + 3], y_stage, poly (its row n as workspace), r.n_rhs (+3), s.have_poly = True,
    the event found (s.event, s.x_stop) and r.min_turning_height; then s.normal_end, s.friction_end and
    s.v_max. Returns GO_ON.
    """
    t_eval, _, _, strobe_times, _, _ = trace
    side = m.side
    f0 = side * y[0]
    f1 = side * y_new[0]
    v0 = side * y[1]
    v1 = side * y_new[1]
    h = s.h
    # A crossing needs the block to reach the base inside the step: with |Theta''| <= a_bound,
    # |Theta'| <= max(|v0|, |v1|) + h a_bound / 2 on it, so side Theta >= (f0 + f1 - h v_bound) / 2
    # (the end values and velocities alone miss a dip that starts moving away).
    v_bound = max(abs(v0), abs(v1)) + 0.5 * h * run.a_bound
    maybe_impact = f1 <= 0.0 or f0 + f1 < h * v_bound
    s.peak_inside = v0 > 0.0 and v1 < 0.0
    highest = 0.5 * (f0 + f1 + h * v_bound)  # and side Theta <= this on the step
    maybe_overturn = f1 >= run.theta_overturn or highest > run.theta_overturn
    s.maybe_unstable = math.isnan(r.t_unstable) and (f1 > 1.0 or highest > 1.0)
    need_output = ((m.i_eval < t_eval.size and t_eval[m.i_eval] <= s.tau_new)
                   or (m.i_strobe < strobe_times.size and strobe_times[m.i_strobe] <= s.tau_new))
    if maybe_impact or maybe_overturn or s.maybe_unstable or need_output or s.peak_inside:
        dop853.dense_polynomials(m.tau, y, y_new, h, side, par, run.n, K, y_stage, poly)
        r.n_rhs += 3
        s.have_poly = True
        if maybe_impact and (m.segment_start or polynomial.lower_bound(poly, 0, side, 1.0) <= 0.0):
            if not _find_impact(s, poly, 0, side, not m.segment_start) and v0 < 0.0 and v1 > 0.0:
                _turning_height(r, poly, side)
        if maybe_overturn:
            _find_overturn(s, run, poly, side)
    if s.event != EVENT_NONE:
        _forces_at_event(s, m, par, poly, side)
    else:
        # the last stage was evaluated at this very state: reuse its trigonometry
        terms = K[dop853.N_STAGES]
        n = run.n
        s.normal_end, s.friction_end = forces_from_terms(terms[n + AUX_SIN_PHI], terms[n + AUX_COS_PHI],
                                                         terms[n + AUX_HORIZONTAL], terms[n + AUX_GRAVITY],
                                                         y_new[1], side, run.psi)
    _speed_bound(s, run, v0, v1)
    return GO_ON


@njit(cache=True, _nrt=False)
def _scan_contact(s, m, r, run, par, y, y_new, y_stage, K, poly, series_rows, force_poly, force_low,
                  force_extremes, scan_samples):
    """The normal force between the step's ends (``rocksweep.kernel.contact``): screened by a bound, scanned
    where the bound leaves room for N = 0 or for a new extreme of N or |F|/N. N = 0 ends the step
    there (EVENT_CONTACT_LOST). A Taylor step the curvature bound does not clear is screened again
    from the low orders of the forces' series and a bound on the rest (``contact.low_orders_clear_step``),
    before the series is built, and then by the bounds of the built series (``contact.series_clears_step``)
    before it is sampled.

    Reads m.tau, m.side, m.normal_start, m.friction_start, s.h, s.x_stop, s.v_max, s.normal_end, s.friction_end,
    s.micro, s.have_poly, run.method, run.order, run.n, run.psi and run.curv_* (a Taylor step's curvature screen,
    with y[0]), force_extremes and par, and what the scan reads the step
    on: series_rows (a Taylor step) or poly (else; built from y, y_new and K when the step has none yet). When
    the bound leaves room it writes either force_low (the series' low orders; series_rows' product rows as
    workspace) and, unless they clear the step, force_poly (the forces' series) or, for a step without its polynomial, poly, K[N_STAGES + 1..N_STAGES + 3], y_stage, r.n_rhs (+3)
    and s.have_poly = True; when the step is scanned (a Taylor step: when its series' bounds leave room too),
    scan_samples (workspace) and force_extremes (the step's extremes of N and |F|/N); where N reaches 0: s.event
    = EVENT_CONTACT_LOST, s.x_stop, s.normal_end and s.friction_end.
    """
    side = m.side
    h = s.h
    span = s.x_stop * h
    taylor_step = run.method == METHOD_TAYLOR and not s.micro
    if taylor_step:
        # the bounds only decide whether the next screen runs: from the run's coefficients, with
        # the angle phi bounded on the step
        curv_normal, curv_friction = contact.screen_curvatures(
            run.curv_n0, run.curv_n1, run.curv_n2, run.curv_n4, run.curv_n_sin_cos, run.curv_f0, run.curv_f1,
            run.curv_f2, run.curv_f4, run.curv_f_sin_cos, run.curv_f_h, s.v_max,
            contact.phase_bound(run.psi, side, y[0], s.v_max * span))
    else:
        # the scans of DOP853 and of a brief excursion refine where these decide: the bounds as they were
        curv_normal, curv_friction = contact.force_curvature_bounds(par, s.v_max)
    if not contact.step_needs_scan(m.normal_start, m.friction_start, s.normal_end, s.friction_end, span,
                                   curv_normal, curv_friction, force_extremes):
        return
    if taylor_step:
        if (not contact.ends_near_extremes(m.normal_start, m.friction_start, s.normal_end, s.friction_end,
                                           force_extremes)
                and contact.low_orders_clear_step(series_rows, side, par, run.order, h, s.x_stop, force_low,
                                                  force_extremes)):
            return  # the series' low orders and a bound on the rest prove the scan would change nothing
        # the forces' own series: the scan reads polynomials, with their own curvature bounds
        taylor.force_series(series_rows, side, par, run.order, h, force_poly)
        if contact.series_clears_step(force_poly, s.x_stop, force_extremes):
            return  # the series' bounds prove the scan would change nothing
        x_lost = contact.scan_step(force_poly, m.tau, h, s.x_stop, side, par,
                                   polynomial.curvature_bound(force_poly, 0, s.x_stop) / h ** 2,
                                   polynomial.curvature_bound(force_poly, 1, s.x_stop) / h ** 2,
                                   force_extremes, contact.FROM_FORCE_SERIES, scan_samples)
    else:
        if not s.have_poly:
            dop853.dense_polynomials(m.tau, y, y_new, h, side, par, run.n, K, y_stage, poly)
            r.n_rhs += 3
            s.have_poly = True
        x_lost = contact.scan_step(poly, m.tau, h, s.x_stop, side, par, curv_normal, curv_friction,
                                   force_extremes, contact.FROM_STATE, scan_samples)
    if x_lost >= 0.0:
        s.event = EVENT_CONTACT_LOST
        s.x_stop = x_lost
        s.normal_end, s.friction_end = contact.forces_at(poly, m.tau, h, s.x_stop, side, par)


@njit(cache=True, _nrt=False)
def _close_step(s, m, r, run, y_new, poly, trace):
    """Read the step's polynomial once its end is known: the first |Theta| = 1, the peak of
    |Theta|, the state at the event, and the samples and strobes up to the step's end.

    Reads s.have_poly, s.micro, s.maybe_unstable, s.peak_inside, s.event, s.x_stop, s.h, s.tau_new, m.tau,
    m.side, m.i_eval, m.i_strobe, run.n, poly and the sample and strobe times. Writes r.t_unstable (when
    |Theta| = 1 may be crossed), r.max_abs_theta (a peak inside the step), s.theta_stop and s.dtheta_stop at
    an event read on the step's polynomial (with n = 4 also the tangent there, y_new[2], y_new[3]; a brief
    excursion's: at contact lost only), s.tau_stop, and, when the step has its polynomial, the samples and
    strobes up to s.tau_stop (m.i_eval, m.i_strobe and the trace's arrays).
    """
    side = m.side
    if s.have_poly and not s.micro:
        if s.maybe_unstable:
            x = polynomial.first_crossing(poly, 0, -side, -1.0, s.x_stop, True)
            if x >= 0.0:
                r.t_unstable = m.tau + x * s.h
        if s.peak_inside:
            x_peak = polynomial.slope_root(poly, 0, -side, 0.0, s.x_stop)
            r.max_abs_theta = max(r.max_abs_theta, abs(polynomial.poly_value(poly, 0, x_peak)))
        if s.event != EVENT_NONE:
            s.theta_stop = polynomial.poly_value(poly, 0, s.x_stop)
            s.dtheta_stop = polynomial.poly_value(poly, 1, s.x_stop)
            if run.n == 4:
                y_new[2] = polynomial.poly_value(poly, 2, s.x_stop)
                y_new[3] = polynomial.poly_value(poly, 3, s.x_stop)
    elif s.micro and s.event == EVENT_CONTACT_LOST:
        s.theta_stop = polynomial.poly_value(poly, 0, s.x_stop)
        s.dtheta_stop = polynomial.poly_value(poly, 1, s.x_stop)
    s.tau_stop = m.tau + s.x_stop * s.h if s.event != EVENT_NONE else s.tau_new
    if s.have_poly:
        t_eval, theta_eval, dtheta_eval, strobe_times, strobe_theta, strobe_dtheta = trace
        m.i_eval = samples.emit_dense(poly, m.tau, s.h, s.tau_stop, t_eval, m.i_eval, theta_eval, dtheta_eval)
        m.i_strobe = samples.emit_dense(poly, m.tau, s.h, s.tau_stop, strobe_times, m.i_strobe, strobe_theta,
                                        strobe_dtheta)


@njit(cache=True, _nrt=False)
def _lose_contact(s, m, r, force_extremes):
    """N reached zero: a fall if past the pivot and moving away, else lift-off (docs/model.md §5).
    As N falls continuously to 0+ with F != 0, |F|/N is unbounded: no friction coefficient holds
    the block until it lifts off.

    Reads s.tau_stop, s.theta_stop and s.dtheta_stop. Writes force_extremes (min N <= 0, max |F|/N = inf),
    m.tau, r.t_liftoff, r.status, r.state and, for a fall, r.t_overturn. The loop stops after it.
    """
    force_extremes[0] = min(force_extremes[0], 0.0)  # (located on N's own series, read on the state's)
    force_extremes[1] = math.inf
    m.tau = s.tau_stop
    r.t_liftoff = s.tau_stop
    r.status, r.state = _contact_lost(s.theta_stop, s.dtheta_stop)
    if r.state == STATE_OVERTURNED:
        r.t_overturn = s.tau_stop


@njit(cache=True, _nrt=False)
def _overturn(s, m, r, run):
    """|Theta| reached the overturn angle (or, with over_pivot, 1): the block is down.

    Reads s.tau_stop, r.t_unstable, r.max_abs_theta, run.over_pivot, run.theta_overturn and
    run.overturn_status. Writes m.tau, r.t_overturn, r.t_unstable (with over_pivot, when not set yet),
    r.max_abs_theta, r.status and r.state. The loop stops after it.
    """
    m.tau = s.tau_stop
    r.t_overturn = s.tau_stop
    if run.over_pivot and math.isnan(r.t_unstable):
        r.t_unstable = s.tau_stop
    r.max_abs_theta = max(r.max_abs_theta, run.theta_overturn)
    r.status = run.overturn_status
    r.state = STATE_OVERTURNED


@njit(cache=True, _nrt=False)
def _track_tangent(s, m, r, y_new, K, f_paper_new, batch_edges, batch_t, batch_log):
    """The tangent is linear: it is rescaled only when it nears over- or underflow, and its log
    growth is read off at the batch edges the step passed.

    Reads y_new[2], y_new[3], s.tau_stop, m.i_batch, batch_edges and r.log_growth. Writes, when it rescales,
    y_new[2], y_new[3], r.log_growth, K[N_STAGES, 2:4] and f_paper_new[0, 2:4]; at each batch edge passed,
    batch_t, batch_log and m.i_batch.
    """
    size = max(abs(y_new[2]), abs(y_new[3]))
    if size > tangent.TANGENT_RESCALE or size < 1.0 / tangent.TANGENT_RESCALE:
        norm = tangent.normalise(y_new)
        r.log_growth += math.log(norm)
        # the derivative reused as the next step's first stage scales with it
        K[dop853.N_STAGES, 2] /= norm
        K[dop853.N_STAGES, 3] /= norm
        f_paper_new[0, 2] /= norm
        f_paper_new[0, 3] /= norm
    while m.i_batch <= tangent.LYAPUNOV_BATCHES and s.tau_stop >= batch_edges[m.i_batch]:
        batch_t[m.i_batch] = s.tau_stop
        batch_log[m.i_batch] = r.log_growth + math.log(math.hypot(y_new[2], y_new[3]))
        m.i_batch += 1


@njit(cache=True, _nrt=False)
def _impact(s, m, r, run, par, y, y_new, force_extremes, trace):
    """The step ended on the base (the loop has recorded the impact and checked max_events): the
    restitution law, the saltation matrix, and what follows: rest (chattering that accumulates,
    ``rocksweep.kernel.impact``) or the next segment on the other pivot. STOP if contact is lost at once or
    the run ends at rest.

    Reads s.tau_stop, s.dtheta_stop, m.side, m.h_next, y_new[2], y_new[3] (n = 4), run.e, run.n, run.t_end,
    run.method, run.chatter_amplitude, run.micro_phase, run.omega_max, run.paper_step, force_extremes and
    par. Writes r.min_impact_speed, m.tau (the impact's time), m.normal_start, m.friction_start and
    force_extremes (the forces on the new pivot; the rest forces the chattering test reads). No contact on
    the new pivot: r.t_liftoff, r.status, r.state, STOP. With n = 4: y_new[2], y_new[3] (the saltation, then
    normalised) and r.log_growth. Chattering that accumulates: m.tau (its rest time, at most t_end),
    m.at_rest = True, r.n_rest (+1), the samples and strobes up to it (``_rest_until``: m.i_eval, m.i_strobe
    and the trace's arrays), and at t_end r.state = STATE_REST, STOP; else GO_ON. Otherwise the next
    segment: m.side, y (Theta = 0, Theta' = e times the impact speed, the tangent), m.segment_start = True,
    m.h_first, m.micro_next, m.h (m.h_next; the paper's scheme: run.paper_step), m.need_rhs = True; GO_ON.
    """
    e = run.e
    side = m.side
    new_side = -side
    r.min_impact_speed = min(r.min_impact_speed, abs(s.dtheta_stop))
    m.tau = s.tau_stop
    # N jumps at an impact: on the new pivot, with the post-impact speed, it can be <= 0 at once
    m.normal_start, m.friction_start = contact_forces(m.tau, 0.0, e * s.dtheta_stop, new_side, par)
    if not contact.record_forces(m.normal_start, m.friction_start, force_extremes):
        r.t_liftoff = m.tau
        r.status = STATUS_LIFTOFF
        r.state = STATE_INVALID
        return STOP
    if run.n == 4:
        tangent.apply_saltation(y_new, s.tau_stop, side, new_side, s.dtheta_stop, e, par)
        r.log_growth += math.log(tangent.normalise(y_new))
    speed = e * abs(s.dtheta_stop)
    if speed <= impact.VELOCITY_FLOOR:
        t_rest = impact.chatter_rest_time(m.tau, speed, e, par, new_side)
    else:
        t_rest = impact.chatter_completes(m.tau, speed, e, par, new_side, run.chatter_amplitude, force_extremes)
    if t_rest >= 0.0:
        m.tau = min(t_rest, run.t_end)
        m.at_rest = True
        r.n_rest += 1
        _rest_until(m.tau, m, trace)
        if m.tau >= run.t_end:
            r.state = STATE_REST
            return STOP
        return GO_ON
    m.side = new_side
    y[0] = 0.0
    y[1] = e * s.dtheta_stop
    if run.n == 4:
        y[2] = y_new[2]
        y[3] = y_new[3]
    m.segment_start = True
    a_start = new_side * acceleration(m.tau, 0.0, new_side, par)
    # (the Taylor step finds the return inside its own series: no cap)
    if a_start < 0.0 and run.method != METHOD_TAYLOR:
        m.h_first = FIRST_STEP_FRACTION * 2.0 * speed / -a_start
    else:
        m.h_first = math.inf
    # the excursion's own tangent map (impact.micro_tangent) keeps the trajectory the same with
    # and without the exponent
    m.micro_next = (run.method != METHOD_PAPER and a_start < 0.0
               and 2.0 * speed / -a_start < run.micro_phase / run.omega_max)
    m.h = m.h_next
    m.need_rhs = True
    if run.method == METHOD_PAPER:
        m.h = run.paper_step
    return GO_ON


@njit(cache=True, _nrt=False)
def _accept_step(s, m, run, y, y_new, K, f_paper_new):
    """A step that ended in no event: its end is the next step's start.

    Reads s.tau_new, s.normal_end, s.friction_end, y_new, m.h_next, run.n, run.method, and K[N_STAGES]
    (DOP853) or f_paper_new[0] (the others). Writes m.tau, m.normal_start, m.friction_start, y, K[0, :n] (f
    at the new start: the next DOP853 or paper step's first stage; the Taylor step reads none),
    m.segment_start = False and m.h (= m.h_next).
    """
    m.tau = s.tau_new
    m.normal_start = s.normal_end
    m.friction_start = s.friction_end
    for k in range(run.n):
        y[k] = y_new[k]
    if run.method == METHOD_DOP853:
        for k in range(run.n):
            K[0, k] = K[dop853.N_STAGES, k]
    else:
        for k in range(run.n):
            K[0, k] = f_paper_new[0, k]
    m.segment_start = False
    m.h = m.h_next


@njit(cache=True)
def _finish(m, r, run, y, force_extremes, batch_t, batch_log, impact_times, trace):
    """Fill the rest of the record: the final state, the force extremes and the exponent. A run
    stopped by the online test ends at its candidate's strobe: what came after it is dropped.

    Reads run.n, r.status, r.state, r.candidate_strobe, m.tau, m.at_rest, m.rest_in_window, m.i_batch,
    m.n_impacts, y, force_extremes, batch_t, batch_log, impact_times and the strobes. Writes r.lyapunov,
    r.lyapunov_stderr, r.tau_final, r.theta_final, r.dtheta_final, r.min_normal_force, r.mu_required,
    r.tangent_theta and r.tangent_dtheta; after a candidate also m.n_impacts (the impacts after its strobe
    dropped) and NaN into strobe_theta, strobe_dtheta after it.
    """
    _, _, _, strobe_times, strobe_theta, strobe_dtheta = trace
    r.lyapunov = math.nan
    r.lyapunov_stderr = math.nan
    if run.n == 4 and r.state != STATE_OVERTURNED and r.state != STATE_INVALID and r.status == STATUS_FINISHED:
        if m.rest_in_window:
            r.lyapunov = -math.inf
            r.lyapunov_stderr = 0.0
        else:
            r.lyapunov, r.lyapunov_stderr = tangent.exponent_estimate(batch_t, batch_log, m.i_batch)
    r.tau_final = m.tau
    if r.status == STATUS_CANDIDATE:
        # the run stops at the candidate's strobe: that is its state, and nothing after it counts
        # (the pass that emitted it may have gone on to an impact)
        k_stop = r.candidate_strobe
        while m.n_impacts > 0 and impact_times[m.n_impacts - 1] > strobe_times[k_stop]:
            m.n_impacts -= 1
        r.tau_final = strobe_times[k_stop]
        r.theta_final = strobe_theta[k_stop]
        r.dtheta_final = strobe_dtheta[k_stop]
        for k in range(k_stop + 1, strobe_times.size):
            strobe_theta[k] = math.nan
            strobe_dtheta[k] = math.nan
    elif m.at_rest or r.state == STATE_REST:
        r.theta_final = 0.0
        r.dtheta_final = 0.0
    else:
        r.theta_final = y[0]
        r.dtheta_final = y[1]
    r.min_normal_force = force_extremes[0]
    r.mu_required = force_extremes[1]
    r.tangent_theta = y[2] if run.n == 4 else math.nan
    r.tangent_dtheta = y[3] if run.n == 4 else math.nan


@njit(cache=True)
def _contact_lost(theta, dtheta):
    """(status, state) of a cell whose normal force reached zero at (theta, dtheta): a fall if past
    the pivot and moving away from the upright, else lift-off while rocking (docs/model.md §5).

    Reads and writes no record.
    """
    if contact.is_falling(theta, dtheta):
        return STATUS_FELL, STATE_OVERTURNED
    return STATUS_LIFTOFF, STATE_INVALID


@njit(cache=True)
def _hold(runs, motions, steps):
    """Nothing: a use of the record arrays after the loop, so that they live as long as their records.

    Reads the three arrays' sizes; writes nothing.
    """
    return runs.size + motions.size + steps.size


@njit(cache=True)
def _grow(values, n_used):
    """A copy of ``values`` twice as long with its first ``n_used`` entries (the impact arrays, when full).
    Writes nothing of the caller's; returns the new array."""
    bigger = np.empty(2 * values.size)
    bigger[:n_used] = values[:n_used]
    return bigger
