"""Periodic orbits of the strobe map: Newton on the n-th return map, Floquet multipliers, and the
checks that make an early stop safe.

The strobe map P takes the state x = (Theta, Theta') at one strobe time to the state one forcing
period later. A period-n orbit is a fixed point of P^n. From a candidate x0 (a strobe point that
the online test of the kernel found to nearly repeat after n cycles), Newton's method

    x <- x - (M - I)^-1 (P^n(x) - x),     M = dP^n/dx (the monodromy matrix)

converges quadratically to the periodic point. M comes from the tangent dynamics through the
impacts, with the saltation matrix at each one (docs/model.md §6): two kernel runs over n periods
from the two unit tangent vectors give its columns. Its eigenvalues are the orbit's Floquet
multipliers; the largest exponent of the orbit is ln max|mu| / (n T), exact, with no window
noise. An orbit that passes through rest forgets every perturbation (the block lifts off again at
a time set by the forcing alone): M = 0, its multipliers are 0 and its exponent -inf.

An orbit is *confirmed*, and a cell may stop on it, only when all of these hold:

- Newton converged: the last step and the residual |P^n(x) - x| are at most ``NEWTON_TOL``
  (max norm of (Theta, Theta'/Omega)), about the integration error of n periods at the default
  tolerances;
- both multipliers lie inside the unit circle with a margin, |mu| <= 1 - ``MULTIPLIER_MARGIN``:
  an orbit within 1 % of the unit circle is next to a bifurcation, and its label (and that of the
  full protocol) is fragile there;
- the orbit does not graze: every impact speed is at least ``GRAZING_SPEED``, every turn towards
  the base that misses it stays ``GRAZING_HEIGHT`` away in Theta, and the normal force stays
  above ``NORMAL_MARGIN`` (per unit weight). Near a grazing impact or a lift-off the return map is
  not smooth, Newton's linearisation does not describe a neighbourhood of the orbit, and a small
  perturbation can change the impact sequence. The margins are ten times the candidate tolerance
  (1e-5), the size of the neighbourhood from which the cell reached the orbit. An orbit through
  rest is exempt from the speed and height margins (its chattering impacts end in rest, which
  erases perturbations): it must repeat to ``NEWTON_TOL``, be at rest at one of its strobe points
  (the cycle restarts from rest at a time set by the forcing alone), and bring back to the same
  point starts perturbed by 1e-5 (``REST_PERTURBATION``) in each direction. A rest reached between
  strobes ends a chattering sequence whose summed tail can tip on a tiny change (near the uplift
  threshold with vertical excitation): such a cell runs the full protocol.

The Newton residuals, steps and multipliers of the orbits these margins were set against, and the
command that prints them, are in docs/calibration.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rocksweep.model import strobe_distance

if TYPE_CHECKING:  # the kernel (numba) is loaded by whoever made the run, not by importing this module
    from rocksweep.cell import CellRun, Response

NEWTON_TOL = 1e-9
# a residual this small is the integration's noise floor: no further Newton step improves it
NEWTON_FLOOR = 1e-12
NEWTON_ITERATIONS = 8
MULTIPLIER_MARGIN = 0.01
GRAZING_SPEED = 1e-4
GRAZING_HEIGHT = 1e-4
NORMAL_MARGIN = 1e-4
# the size of the neighbourhood an orbit through rest must forget (the candidate tolerance)
REST_PERTURBATION = 1e-5
# points of a cycle that agree to this are the same (the minimal period of a converged orbit)
SAME_POINT = 1e-7


@dataclass
class PeriodicOrbit:
    """A periodic orbit of the strobe map found by Newton, and whether a cell may stop on it.

    Times in tau, states (Theta, Theta'), exponents per unit tau."""

    period: int                       # n forcing cycles
    tau0: float                       # strobe time of ``points[0]``
    points: np.ndarray                # (n, 2): the cycle's strobe points, in order from tau0
    multipliers: np.ndarray           # (2,) complex Floquet multipliers of P^n
    exponent: float                   # ln max|mu| / (n T), -inf through rest
    impacts_per_period: int           # impacts over the n cycles
    residual: float                   # |P^n(x) - x| at the periodic point
    newton_iterations: int
    converged: bool
    confirmed: bool
    reason: str                       # why it is (not) confirmed
    min_impact_speed: float = math.inf
    min_turning_height: float = math.inf
    min_normal_force: float = math.inf
    mu_required: float = 0.0
    max_abs_theta: float = 0.0
    through_rest: bool = False
    rest_is_robust: bool = False      # through rest: at rest at a strobe point, perturbed starts come back
    solve_iterations: int = 0         # Newton steps of the solve on this orbit's own period (the ones
                                      # ``reason`` names; newton_iterations adds those of a multiple's)


def orbit_run(response: "Response") -> "CellRun":
    """The runs of ``newton_orbit`` for the cell of a ``Response``: its own ``CellRun``, told the force
    extremes the cell has already seen, so that the orbit's runs scan N only where it could beat them."""
    return response.run.seeded(response.min_normal_force, response.mu_required)


def stays_at_rest(run: "CellRun", tau0: float) -> bool:
    """Whether a block at rest at tau0 stays at rest through the next strobe period."""
    arrays, record = _orbit_run(run, tau0, (0.0, 0.0), 1, None)
    return record["status"] == 0 and record["state"] == 0 and record["n_steps"] == 0


# the unit tangent vectors whose images over n periods are the monodromy's columns (the kernel
# reads its tangent, never writes it: one array each serves every run)
_TANGENT_THETA = np.array([1.0, 0.0])
_TANGENT_DTHETA = np.array([0.0, 1.0])
_IDENTITY = np.eye(2)


def _orbit_strobes(run: "CellRun", tau0: float, n: int) -> np.ndarray:
    """The strobe times of a run from tau0 over n forcing periods: one at the end of each period,
    the last exactly at the run's end. The kernel only reads them: Newton's runs from one tau0
    over one n share them."""
    period = run.strobe_period
    strobes = tau0 + period * np.arange(1, n + 1, dtype=np.float64)
    strobes[-1] = tau0 + n * period
    return strobes


def _orbit_run(run: "CellRun", tau0: float, x, n: int, tangent: np.ndarray | None,
               strobes: np.ndarray | None = None):
    """The kernel from (tau0, x) over n forcing periods, strobes at each period (``strobes``: those
    of ``_orbit_strobes(run, tau0, n)``, made here when not given); the tangent from ``tangent``
    when given. Returns (arrays, the record's fields by name, as Python numbers)."""
    if strobes is None:
        strobes = _orbit_strobes(run, tau0, n)
    return run.run_fields(tau0, x, tau0 + n * run.strobe_period, strobes=strobes, lyapunov=tangent is not None,
                          lyapunov_from=tau0, tangent0=_TANGENT_THETA if tangent is None else tangent)


def _return_map(run: "CellRun", tau0: float, x: np.ndarray, n: int, monodromy: bool = True,
                strobes: np.ndarray | None = None):
    """(P^n(x), M, record of the state run, arrays of the state run); M = 0 through rest, None if
    the run did not end rocking or at rest at tau0 + nT (overturned, lift-off, budget), and None
    without ``monodromy`` (the state alone: one run instead of two). ``strobes``: as ``_orbit_run``'s."""
    if strobes is None:
        strobes = _orbit_strobes(run, tau0, n)
    if not monodromy:
        arrays, r = _orbit_run(run, tau0, x, n, None, strobes)
        if r["status"] != 0:
            return None, None, r, arrays
        return np.array([r["theta_final"], r["dtheta_final"]]), None, r, arrays
    arrays, r = _orbit_run(run, tau0, x, n, _TANGENT_THETA, strobes)
    if r["status"] != 0:
        return None, None, r, arrays
    second_arrays, second = _orbit_run(run, tau0, x, n, _TANGENT_DTHETA, strobes)
    if second["status"] != 0:
        return None, None, second, second_arrays
    end = np.array([r["theta_final"], r["dtheta_final"]])
    if r["n_rest"] > 0:
        return end, np.zeros((2, 2)), r, arrays
    monodromy = np.empty((2, 2))
    for column, record in enumerate((r, second)):
        log_growth = record["log_growth"]
        scale = math.exp(log_growth) if log_growth < 700.0 else math.inf
        monodromy[0, column] = scale * record["tangent_theta"]
        monodromy[1, column] = scale * record["tangent_dtheta"]
    return end, monodromy, r, arrays


def newton_orbit(run: "CellRun", tau0: float, x0: np.ndarray, n: int) -> PeriodicOrbit:
    """Newton on P^n from the candidate ``x0`` at strobe time ``tau0`` (module doc), and the checks.

    ``run`` is the cell's ``CellRun`` (``orbit_run(response)`` for a simulated cell): its strobe
    period is the return map's, its Omega scales Theta' in the residual.
    """
    omega = run.Omega
    x = np.array(x0, dtype=float)
    converged = False
    residual = math.inf
    iterations = 0
    end = monodromy = record = arrays = None
    x_before = x   # the point before the last Newton step (set with it; named here for the reader)
    strobes = _orbit_strobes(run, tau0, n)   # every run below starts at tau0 and runs n periods
    for iterations in range(1, NEWTON_ITERATIONS + 1):
        # once within NEWTON_TOL, the last Newton step needs only the state: M there moved by < 1e-9
        end, new_monodromy, record, arrays = _return_map(run, tau0, x, n, not converged, strobes)
        if end is None:
            return _failed(n, tau0, x, iterations, "the orbit leaves the model or a budget ran out near the candidate")
        monodromy = monodromy if new_monodromy is None else new_monodromy
        previous = residual
        residual = strobe_distance(end, x, omega)
        if converged:
            if residual > previous:          # the step made it worse: keep the point before it
                x = x_before
                end, _, record, arrays = _return_map(run, tau0, x, n, False, strobes)
                residual = previous
            break
        if residual <= NEWTON_FLOOR:
            converged = True
            break
        converged = residual <= NEWTON_TOL   # one more step from here takes it to the noise floor
        try:
            step = np.linalg.solve(monodromy - _IDENTITY, end - x)
        except np.linalg.LinAlgError:
            return _failed(n, tau0, x, iterations, "M - I is singular: a multiplier at 1")
        if not (math.isfinite(step[0]) and math.isfinite(step[1])):
            return _failed(n, tau0, x, iterations, "Newton diverged")
        x_before, x = x, x - step
    else:
        end, monodromy, record, arrays = _return_map(run, tau0, x, n, True, strobes)
        if end is None:
            return _failed(n, tau0, x, iterations, "the orbit leaves the model at the Newton point")
        residual = strobe_distance(end, x, omega)
        converged = residual <= NEWTON_TOL
    strobe_theta, strobe_dtheta = arrays[4], arrays[5]
    points = np.empty((n, 2))
    points[0] = x
    points[1:, 0] = strobe_theta[:-1]
    points[1:, 1] = strobe_dtheta[:-1]
    through_rest = record["n_rest"] > 0
    multipliers = np.linalg.eigvals(monodromy).astype(complex)
    largest = float(np.abs(multipliers).max())
    exponent = -math.inf if largest == 0.0 else math.log(largest) / (n * run.strobe_period)
    orbit = PeriodicOrbit(
        period=n, tau0=tau0, points=points, multipliers=multipliers, exponent=exponent,
        impacts_per_period=int(arrays[2].size), residual=residual, newton_iterations=iterations,
        converged=converged, confirmed=False, reason="", min_impact_speed=float(record["min_impact_speed"]),
        min_turning_height=float(record["min_turning_height"]), min_normal_force=float(record["min_normal_force"]),
        mu_required=float(record["mu_required"]), max_abs_theta=float(record["max_abs_theta"]),
        through_rest=through_rest, solve_iterations=iterations)
    if through_rest and converged:
        # trusted only when the block is at rest at one of the cycle's strobe points: the cycle then
        # restarts from rest, at a time the forcing alone sets. A rest reached between strobes ends
        # a chattering sequence whose summed tail can tip either way on a 1e-16 change (cells near
        # the uplift threshold with vertical excitation stopped on such orbits at tau 5-10 while the
        # full protocol found no period even over 1800-2000).
        at_rest = bool(np.any(np.all(points == 0.0, axis=1)))
        orbit.rest_is_robust = at_rest and _rest_is_robust(run, tau0, x, n, end, omega)
    d = minimal_period(points, omega)
    if d != n:
        # the candidate's n was a multiple of the orbit's period: Newton again on P^d from here
        shorter = newton_orbit(run, tau0, x, d)
        shorter.newton_iterations += iterations
        return shorter
    orbit.confirmed, orbit.reason = _confirm(orbit)
    return orbit


def _rest_is_robust(run: "CellRun", tau0: float, x: np.ndarray, n: int, end: np.ndarray, omega: float) -> bool:
    """An orbit through rest has multipliers 0 only if its rest does not hang on the details of a
    chattering sequence (where the kernel sums the tail of a Zeno sequence, a tiny change of the
    state can decide between rest and rocking on): starts perturbed by ``REST_PERTURBATION`` in each
    direction must all come back to the same point after n cycles."""
    for dx in ((1.0, 0.0), (-1.0, 0.0), (0.0, omega), (0.0, -omega)):
        start = x + REST_PERTURBATION * np.array(dx)
        arrays, record = _orbit_run(run, tau0, start, n, None)
        if record["status"] != 0:
            return False
        landed = np.array([record["theta_final"], record["dtheta_final"]])
        if strobe_distance(landed, end, omega) > NEWTON_TOL:
            return False
    return True


def candidate_period(strobe_theta: np.ndarray, strobe_dtheta: np.ndarray, k: int, n: int, omega: float,
                     tol: float) -> int:
    """The smallest divisor d of the candidate's n at which strobe k repeats too (within 10 tol):
    the test may fire at a multiple of the period first (complex multipliers make the residuals
    at lag 1 oscillate while those at lag n fall), and Newton on P^d costs d/n as much."""
    for d in range(1, n):
        if n % d == 0 and k - d >= 0:
            r = strobe_distance((strobe_theta[k], strobe_dtheta[k]), (strobe_theta[k - d], strobe_dtheta[k - d]), omega)
            if r <= 10.0 * tol:
                return d
    return n


def minimal_period(points: np.ndarray, omega: float) -> int:
    """The smallest d dividing n = len(points) with points[k + d] = points[k] (to ``SAME_POINT``)."""
    n = len(points)
    for d in range(1, n):
        if n % d == 0 and all(strobe_distance(points[k], points[(k + d) % n], omega) <= SAME_POINT for k in range(n)):
            return d
    return n


def _confirm(orbit: PeriodicOrbit) -> tuple[bool, str]:
    first, second = np.abs(orbit.multipliers).tolist()
    values = (f"period {orbit.period}, residual {orbit.residual:.1e} after {orbit.newton_iterations} Newton "
              f"step(s), |mu| = {first:.4g}, {second:.4g}")
    if not orbit.converged:
        return False, f"Newton did not converge ({values})"
    # (a NaN modulus passes this test, as numpy's max of the two did: NaN > x is false)
    if first == first and second == second and max(first, second) > 1.0 - MULTIPLIER_MARGIN:
        return False, f"not attracting with a margin: max |mu| > {1.0 - MULTIPLIER_MARGIN:g} ({values})"
    if orbit.min_normal_force <= NORMAL_MARGIN:
        return False, f"near lift-off: min N/(M g) = {orbit.min_normal_force:.3g} ({values})"
    if orbit.through_rest and not orbit.rest_is_robust:
        return False, f"its rest is not robust: perturbed starts do not all come back to it ({values})"
    if not orbit.through_rest:
        if orbit.min_impact_speed < GRAZING_SPEED:
            return False, f"grazing impact: speed {orbit.min_impact_speed:.3g} < {GRAZING_SPEED:g} ({values})"
        if orbit.min_turning_height < GRAZING_HEIGHT:
            return False, (f"grazing approach: |Theta| = {orbit.min_turning_height:.3g} < {GRAZING_HEIGHT:g} "
                           f"without impact ({values})")
    return True, f"confirmed by Newton: {values}" + ("; through rest" if orbit.through_rest else "")


def _failed(n: int, tau0: float, x: np.ndarray, iterations: int, reason: str) -> PeriodicOrbit:
    return PeriodicOrbit(period=n, tau0=tau0, points=np.array([x]), multipliers=np.full(2, np.nan, dtype=complex),
                         exponent=math.nan, impacts_per_period=0, residual=math.nan, newton_iterations=iterations,
                         converged=False, confirmed=False, reason=reason)


__all__ = ["PeriodicOrbit", "candidate_period", "minimal_period", "newton_orbit", "orbit_run"]
