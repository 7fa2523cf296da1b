"""The records the kernel loop shares, its codes and its named constants.

``rocksweep.kernel.loop`` runs one cell on four numpy record dtypes, each filled by field:
``RUN``, the run's settings, fixed once it starts; ``MOTION``, where the loop is between passes;
``STEP``, the step in hand; and ``RESULT``, what the cell did, which the caller
(``rocksweep.cell``) allocates and reads. The comment above each group of fields names the
functions that write it (of ``rocksweep.kernel.loop`` unless named with their module). ``open_step`` is the one
function that fills a fresh ``STEP``: the loop's steps and the paper's scheme
(``rocksweep.kernel.paper``) both open theirs with it. Pure numba, no IO.
"""
import numpy as np
from numba import njit

# --- the scalars of a cell's result, filled by field (numba compiles and caches record access;
# a jitclass could not be cached). rocksweep.cell allocates one and names it in the Response.
RESULT = np.dtype([
    # _start; then whatever ends the run (_lose_contact, _overturn, _impact, _rest_segment, _dop853_step,
    # _periodic_candidate, the loop's budgets)
    ("status", np.int64), ("state", np.int64),
    # _finish
    ("tau_final", np.float64),
    ("theta_final", np.float64), ("dtheta_final", np.float64),           # the state at tau_final
    # _start; then t_overturn: _overturn, _lose_contact; t_unstable: _close_step, paper.events,
    # _overturn; t_liftoff: _lose_contact, _impact, _rest_segment
    ("t_overturn", np.float64), ("t_unstable", np.float64), ("t_liftoff", np.float64),
    # _start, the loop (each step's end), _micro_step, _close_step, _overturn
    ("max_abs_theta", np.float64),
    # _finish (min_normal_force, mu_required from the running force_extremes)
    ("min_normal_force", np.float64), ("mu_required", np.float64),
    ("lyapunov", np.float64), ("lyapunov_stderr", np.float64),
    ("tangent_theta", np.float64), ("tangent_dtheta", np.float64),       # tangent at tau_final is
    # _start, _track_tangent, _impact
    ("log_growth", np.float64),                                          # exp(log_growth) * this
    # _start; then _impact, _turning_height
    ("min_impact_speed", np.float64),     # smallest |Theta'| at an impact (a grazing impact: -> 0)
    ("min_turning_height", np.float64),   # smallest |Theta| at a turn towards the base without impact
    # _start, _periodic_candidate
    ("candidate_period", np.int64), ("candidate_strobe", np.int64),      # online periodicity test
    # _start; then n_steps: the methods' steps, _micro_step; n_rhs: those, the event searches, _scan_contact
    # and the loop; n_rest: _impact, _taylor_events, _dop853_step; time_at_rest: _rest_segment
    ("n_steps", np.int64), ("n_rhs", np.int64), ("n_rest", np.int64), ("time_at_rest", np.float64),
], align=True)

# --- the settings of one run, fixed once it starts
RUN = np.dtype([
    # every field: _settings, once; read-only after it
    ("method", np.int64), ("n", np.int64),     # METHOD_*; 2 (Theta, Theta') or 4 (with the tangent)
    ("order", np.int64),                       # the Taylor order (DOP853: its dense output's degree)
    ("t_end", np.float64), ("lyapunov_from", np.float64),
    ("e", np.float64), ("psi", np.float64),
    ("theta_overturn", np.float64), ("over_pivot", np.bool_), ("overturn_status", np.int64),
    ("rtol", np.float64), ("atol", np.float64), ("paper_step", np.float64),
    ("shortest", np.float64),                  # the shortest forcing period
    ("h_max", np.float64),                     # no step is longer than a quarter of it
    ("omega_max", np.float64),                 # the fastest forcing frequency
    ("a_bound", np.float64),                   # bound on |Theta''| at any angle, either pivot
    ("micro_phase", np.float64),               # an excursion shorter than this / omega_max: micro
    ("chatter_amplitude", np.float64),         # excursions below this (in Theta) are summed
    ("offer_forcing", np.bool_),               # A_h != 0, Phi_h = 0: the end's forcing angle is the series'
    # the coefficients of the bounds on |N''| and |F''| in |Theta'| (contact.curvature_coefficients)
    ("curv_n0", np.float64), ("curv_n1", np.float64), ("curv_n2", np.float64), ("curv_n4", np.float64),
    ("curv_n_sin_cos", np.float64),
    ("curv_f0", np.float64), ("curv_f1", np.float64), ("curv_f2", np.float64), ("curv_f4", np.float64),
    ("curv_f_sin_cos", np.float64), ("curv_f_h", np.float64),
], align=True)

# --- where the loop is, between passes
MOTION = np.dtype([
    # tau: _start, then what moves the loop on (_rest_segment, _impact, _accept_step, _lose_contact,
    # _overturn, the loop at the impact budget); side: _start, _rest_segment, _impact
    ("tau", np.float64), ("side", np.float64),      # time; pivot (+1: Theta > 0 side, -1: the other)
    # h: _start, _dop853_step (a rejection), paper.events (cut by 10), _impact, _accept_step;
    # h_next: _start, the methods' steps, _micro_step; h_first: _start, _rest_segment, _impact (halved
    # by _taylor_events, _dop853_step)
    ("h", np.float64),                              # the step to try next
    ("h_next", np.float64),                         # the step after this one (DOP853's controller;
                                                    # the others keep h)
    ("h_first", np.float64),                        # cap on a segment's first step (inf: none)
    # _start, _rest_segment, _impact, _accept_step
    ("normal_start", np.float64), ("friction_start", np.float64),   # N, F at the step's start
    # i_eval, i_strobe: _rest_until, _close_step, paper.events; i_checked: _periodic_candidate;
    # i_batch: _track_tangent; n_impacts: the loop (trimmed by _finish)
    ("i_eval", np.int64), ("i_strobe", np.int64),   # samples and strobes filled so far
    ("i_checked", np.int64),                        # strobes the online test has seen
    ("i_batch", np.int64),                          # the exponent's batch edges passed
    ("n_impacts", np.int64),
    # at_rest: _start, _rest_segment, _impact, _taylor_events, _dop853_step; segment_start: _start,
    # _rest_segment, _impact, _accept_step; micro_next: _impact, _micro_step; need_rhs: _start,
    # _rest_segment, _impact, the loop; rest_in_window: _rest_segment
    ("at_rest", np.bool_),
    ("segment_start", np.bool_),                    # the state is on the base, leaving it
    ("micro_next", np.bool_),                       # the next excursion is taken by its polynomial
    ("need_rhs", np.bool_),                         # DOP853 / paper: K[0] is stale
    ("rest_in_window", np.bool_),                   # a rest inside the exponent's window
    # _start (NaN: none), _taylor_events (a Taylor step's end, no event): the sines and cosines of its
    # forces, each with its argument (tau for the forcing's, Theta and side for phi's), which
    # _taylor_step offers the next series (``taylor.offer_trigonometry``)
    ("trig_tau", np.float64), ("trig_sin_h", np.float64), ("trig_cos_h", np.float64),
    ("trig_theta", np.float64), ("trig_side", np.float64), ("trig_sin_phi", np.float64),
    ("trig_cos_phi", np.float64),
], align=True)

# --- the step in hand: its span, the event that ends it, and the state and forces there
STEP = np.dtype([
    # open_step (from each method's step and _micro_step); tau_new also paper.events (an impact)
    ("h", np.float64), ("tau_new", np.float64), ("last", np.bool_),  # span, end, ends at t_end
    # open_step, then the event searches (_find_impact, _find_overturn, _micro_step, paper.events,
    # _scan_contact)
    ("event", np.int64), ("x_stop", np.float64),    # EVENT_*, and where, as a fraction of h
    # tau_stop: _close_step, paper.events; theta_stop, dtheta_stop: open_step, then _micro_step,
    # _close_step, paper.events
    ("tau_stop", np.float64), ("theta_stop", np.float64), ("dtheta_stop", np.float64),
    # the event searches (_taylor_events, _dop853_events, paper.events, _micro_step), _scan_contact
    ("normal_end", np.float64), ("friction_end", np.float64),
    # open_step, then _micro_step, _speed_bound
    ("v_max", np.float64),                          # bound on |Theta'| over the step
    # open_step, then have_poly: _taylor_step, _micro_step, _dop853_events, _scan_contact; micro:
    # _micro_step; peak_inside, maybe_unstable: _taylor_events, _dop853_events
    ("have_poly", np.bool_),                        # poly holds the step's polynomial
    ("micro", np.bool_),                            # this step is a brief excursion's polynomial
    ("peak_inside", np.bool_),                      # Theta' changes sign away from the base
    ("maybe_unstable", np.bool_),                   # |Theta| = 1 may be crossed for the first time
], align=True)

# --- events that end a step early (located on the step's polynomial)
EVENT_NONE, EVENT_IMPACT, EVENT_OVERTURN, EVENT_CONTACT_LOST = 0, 1, 2, 3

# --- what a function of the loop tells it: go on with this pass, try the step again, stop the run
GO_ON, RETRY, STOP = 0, 1, 2

# --- integration methods
METHOD_DOP853 = 0
METHOD_PAPER = 1
METHOD_TAYLOR = 2

# Strictest first-step fraction of a short excursion (its estimated duration 2|V|/|Theta''|).
FIRST_STEP_FRACTION = 0.25
# A step shorter than this times max(1, tau) cannot advance time: the step underflows.
STEP_FLOOR = 1e-15
# Impacts are stored in arrays of this size, doubled when full.
IMPACTS_FIRST_SIZE = 256


@njit(cache=True, _nrt=False)
def open_step(s, h, tau_new, last, y_new):
    """A step of span h to tau_new, no event found yet: it would end at y_new.

    Reads y_new[0], y_new[1]. Writes s.h, s.tau_new, s.last, s.event = EVENT_NONE, s.x_stop = 1,
    s.theta_stop, s.dtheta_stop, s.v_max = 0 and s.have_poly, s.micro, s.peak_inside,
    s.maybe_unstable = False; s.tau_stop, s.normal_end and s.friction_end are left to the event search.
    """
    s.h = h
    s.tau_new = tau_new
    s.last = last
    s.event = EVENT_NONE
    s.x_stop = 1.0
    s.theta_stop = y_new[0]
    s.dtheta_stop = y_new[1]
    s.have_poly = False
    s.micro = False
    s.peak_inside = False
    s.maybe_unstable = False
    s.v_max = 0.0
