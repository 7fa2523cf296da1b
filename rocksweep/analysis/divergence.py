"""How fast two nearby trajectories separate: the two-trajectory exponent and divergence times.

The paper estimates its exponents the way an experimenter would: run a second trajectory a small
distance d0 from the first, let both run one forcing period, take the log of their separation over
d0, put the second trajectory back at distance d0 along the separation, and average the logs
(Benettin's renormalisation with finite differences instead of tangent dynamics). For an orbit
whose tangent dynamics is smooth this gives the largest exponent (per unit tau, the same number as
the kernel's tangent-dynamics exponent, docs/model.md §6) once d0 is small enough; for a
non-smooth system run on a fixed-step scheme it need not (a step that straddles an impact
separates the copies by an amount set by the step, not by d0).

- ``separation_rate``: the renormalised separation rate of any map advanced step by step (the
  method, with no simulation: tested on linear maps whose rate is known).
- ``two_trajectory_exponent``: that rate for a rocking cell, each forcing period one kernel run
  restarted from the state (``restart_cell``).
- ``perturbed_restarts``: a cell restarted from one state and from copies displaced by delta0 in
  Theta, and when each copy's Theta first differs by more than a threshold.
- ``divergence_time``: when two time histories first differ by more than a threshold, and
  ``predicted_divergence_time`` the time ln(threshold / delta0) / lambda it takes an exponential
  separation from delta0; ``divergence_slope`` fits measured times against ln(threshold/delta0)
  (slope 1/lambda, in tau).

States are (Theta, Theta') = (theta/psi, dTheta/dtau); separations are Euclidean in that plane
(the paper's choice), times in tau, rates per unit tau.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from rocksweep.vocabulary import PAPER_OMEGA

LEFT_THE_MODEL = ("invalid", "overturned")


def separation_rate(advance: Callable[[np.ndarray, int], np.ndarray | None], start: np.ndarray, d0: float,
                    steps: int, step_time: float, offset: Sequence[float] | None = None) -> float:
    """The mean log stretching per unit time of a separation renormalised to ``d0`` after every step.

    ``advance(x, k)`` maps the state x (a 1-D array) over step k (k = 0 .. steps - 1, each of
    ``step_time`` time units) and returns the new state, or None when the trajectory left the
    model (then NaN). The second trajectory starts at ``start + d0 * offset / |offset|`` (``offset``
    None: along the first coordinate). Returns sum_k ln(|b_k - a_k| / d0) / (steps * step_time);
    -inf if the two coincide after a step (a map that collapses the separation, e.g. through rest).
    """
    if not (math.isfinite(d0) and d0 > 0.0):
        raise ValueError(f"`d0` must be a finite number > 0 (got {d0!r})")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"`steps` must be an integer >= 1 (got {steps!r})")
    if not (math.isfinite(step_time) and step_time > 0.0):
        raise ValueError(f"`step_time` must be a finite number > 0 (got {step_time!r})")
    a = np.asarray(start, dtype=float)
    direction = np.zeros_like(a)
    if offset is None:
        direction[0] = 1.0
    else:
        direction = np.asarray(offset, dtype=float)
        norm = float(np.linalg.norm(direction))
        if direction.shape != a.shape or not norm > 0.0:
            raise ValueError(f"`offset` must be a nonzero vector of the state's shape {a.shape} (got {offset!r})")
        direction = direction / norm
    b = a + d0 * direction
    total = 0.0
    for k in range(int(steps)):
        ends = []
        for state in (a, b):
            end = advance(state, k)
            if end is None:
                return math.nan
            ends.append(np.asarray(end, dtype=float))
        a, b = ends
        # hypot in the (Theta, Theta') plane: no overflow or underflow in the squares
        gap = float(np.hypot(*(b - a))) if a.size == 2 else float(np.linalg.norm(b - a))
        if gap == 0.0:
            return -math.inf
        total += math.log(gap / d0)
        b = a + (b - a) * (d0 / gap)
    return total / (int(steps) * step_time)


def restart_cell(cell: Mapping[str, Any], tau0: float, theta: float, dtheta: float) -> dict[str, Any]:
    """The parameters of a run that continues ``cell`` from the state (theta, dtheta) at ``tau0``:
    the same forcing with both phases advanced to tau0 (rad, in [0, 2 pi)), so that the new run's
    tau = 0 is the old run's tau0. ``cell``: keyword arguments of ``rocksweep.simulate``."""
    Omega = float(cell.get("Omega", PAPER_OMEGA))
    Omega_v = cell.get("Omega_v")
    Omega_v = Omega if Omega_v is None else float(Omega_v)
    out = dict(cell)
    out.update(theta0=float(theta), dtheta0=float(dtheta),
               Phi_h=(float(cell.get("Phi_h", 0.0)) + Omega * tau0) % (2.0 * math.pi),
               Phi_v=(float(cell.get("Phi_v", 0.0)) + Omega_v * tau0) % (2.0 * math.pi))
    return out


def two_trajectory_exponent(cell: Mapping[str, Any], d0: float, start: float, window: float,
                            **simulate_kwargs: Any) -> float:
    """The largest exponent (per tau) of ``cell`` by the two-trajectory method, from ``start`` for
    ``window`` (tau; ``start`` 0: from the cell's initial state): the state at ``start`` and a copy d0 away in Theta, both advanced one forcing
    period 2 pi / Omega at a time (``separation_rate``), each period a kernel run restarted from the
    state. ``cell`` and ``simulate_kwargs`` (method, paper_step, rtol, ...) go to ``rocksweep.simulate``;
    NaN if either trajectory falls or lifts off."""
    from rocksweep.cell import simulate   # the kernel (numba) only where a cell is run

    Omega = float(cell.get("Omega", PAPER_OMEGA))
    period = 2.0 * math.pi / Omega
    if start > 0.0:
        reference = simulate(t_end=start, t_eval=np.array([start]), **cell, **simulate_kwargs)
        state = np.array([reference.theta[0], reference.dtheta[0]])
    else:   # from the cell's own start
        state = np.array([float(cell.get("theta0", 0.0)), float(cell.get("dtheta0", 0.0))])

    def advance(x: np.ndarray, k: int) -> np.ndarray | None:
        tau0 = start + k * period
        r = simulate(t_end=period, t_eval=np.array([period]), **restart_cell(cell, tau0, x[0], x[1]),
                     **simulate_kwargs)
        if r.state in LEFT_THE_MODEL:
            return None
        return np.array([r.theta[0], r.dtheta[0]])

    return separation_rate(advance, state, d0, int(round(window / period)), period)


def perturbed_restarts(cell: Mapping[str, Any], tau0: float, theta: float, dtheta: float,
                       delta0s: Sequence[float], t: np.ndarray, threshold: float,
                       **simulate_kwargs: Any) -> tuple[list[float], list[np.ndarray]]:
    """Restart ``cell`` at ``tau0`` from (theta, dtheta) and from (theta + delta0, dtheta) for each
    delta0, Theta sampled at ``t`` (tau after the restart): for each delta0 the ``divergence_time``
    to |Delta Theta| > ``threshold`` (tau after the restart) and the separation |Delta Theta|(t)."""
    from rocksweep.cell import simulate   # the kernel (numba) only where a cell is run

    restart = restart_cell(cell, tau0, theta, dtheta)
    span = float(np.asarray(t)[-1])
    base = simulate(t_end=span, t_eval=t, **restart, **simulate_kwargs)
    times, separations = [], []
    for delta0 in delta0s:
        other = simulate(t_end=span, t_eval=t, **{**restart, "theta0": restart["theta0"] + delta0}, **simulate_kwargs)
        separations.append(np.abs(other.theta - base.theta))
        times.append(divergence_time(t, base.theta, other.theta, threshold))
    return times, separations


def divergence_time(t: np.ndarray, a: np.ndarray, b: np.ndarray, threshold: float) -> float:
    """The first time of ``t`` (tau) at which |a - b| exceeds ``threshold`` (a sample that is not
    finite, a trajectory that left the model, counts as diverged); NaN if never."""
    gap = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    over = np.flatnonzero(~(gap <= threshold))
    return float(np.asarray(t)[over[0]]) if over.size else math.nan


def predicted_divergence_time(delta0: float, threshold: float, lyapunov: float) -> float:
    """ln(threshold / delta0) / lambda (tau): the time an exponential separation from delta0 at the
    rate lambda (per tau) takes to reach threshold; NaN unless lambda > 0."""
    return math.log(threshold / delta0) / lyapunov if lyapunov > 0 else math.nan


def divergence_slope(delta0s: Sequence[float], times: Sequence[float], threshold: float) -> tuple[float, float]:
    """Least-squares slope b (tau) of times = a + b ln(threshold / delta0) and its standard error:
    b = 1/lambda for an exponential separation. Needs three points or more."""
    x = [math.log(threshold / d) for d in delta0s]
    if len(x) < 3 or len(x) != len(times):
        raise ValueError(f"need three or more (delta0, time) pairs of equal count (got {len(x)} and {len(times)})")
    (slope, _), cov = np.polyfit(x, list(times), 1, cov=True)
    return float(slope), math.sqrt(cov[0, 0])
