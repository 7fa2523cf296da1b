"""The rocking block through heyoka.py's adaptive Taylor integrator: a contender and, in long double,
the benchmarks' reference.

Written from docs/model.md alone, sharing no code with ``rocksweep``'s kernel or ``_scipy_route``.
One ``heyoka.taylor_adaptive`` holds the equation of both pivots (§2): the pivot side ``s = +-1``
is a runtime parameter (``heyoka.par[PAR_SIDE]``), and so are the cell's constants, so that one
integrator, compiled once per tolerance, number type and dimension, serves every cell and run
(its construction and LLVM compilation are not timed, as numba's compile is not). The forcing
``A_h sin(Omega_h tau + Phi_h)`` and the gravity ``1 + A_v psi sin(Omega_v tau + Phi_v)`` are closed
forms of ``heyoka.time``. Events, located by heyoka on the Taylor polynomial of each step:

- impact: ``s Theta = 0`` crossed downwards, a terminal event whose Python callback applies the
  restitution law ``Theta' -> e Theta'`` (§3), sets ``Theta = 0`` exactly, flips ``s`` and, with the
  tangent on, applies the saltation matrix ``S = [[e, 0], [(a_new - e a_old)/v, e]]`` (§6; a_old,
  a_new = Theta'' at Theta = 0 on the old and new pivot at the impact, v the pre-impact Theta') and
  renormalises the tangent. Written in ``s Theta``, the event's start on the surface after an impact
  (``s Theta`` then grows from 0) is never seen as an impact; the cooldown is only
  ``IMPACT_COOLDOWN`` (see there).
- overturn: ``s Theta = overturn_angle / psi`` crossed upwards, a stopping terminal event.

Rest and chattering (§4) are handled, more simply than the kernel does: a chattering sequence
whose post-impact speed falls below ``VELOCITY_FLOOR`` (1e-9, the scipy route's) is summed as a
geometric series in the callback, which stops the integration; the driver then waits for the
uplift condition (a scan of the closed-form drive on a grid of a 256th of the shortest forcing
period, refined by bisection) and restarts the integrator there. So the grazing case runs, with
every impact down to the floor listed one by one (heyoka has no analytic tail at a looser
tolerance, unlike the kernel's ``CHATTER_AMPLITUDE_PER_ATOL``). Left out: the normal force and its
events (lift-off, falls by loss of contact: overturning is only ``|Theta|`` reaching the overturn
angle), the over-pivot criterion, the online periodicity test and the exponent's standard error;
at rest the tangent is frozen and the exponent is reported as -inf, as the kernel does.

With the tangent on, the trajectory of a chaotic cell is not the one with it off: the 4-state
system is compiled to other code, and rounding differences grow (damped chaotic cell at tol 1e-10,
tau = 800: 1634 impacts off, 1831 on; on the (1, 1) orbit both make the same 4000). Scaling the
tangent down to keep it out of heyoka's error norm did not change that (measured at 1e-6 and
1e-20), so the tangent is kept at unit length, renormalised at every impact. The kernel keeps one
trajectory for both.

Normalisation as in docs/model.md §1: Theta = theta/psi, tau = p t, accelerations in psi p^2.
``tol`` is heyoka's one tolerance (relative where |state| > 1, absolute below).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import heyoka as hy
import numpy as np

VELOCITY_FLOOR = 1e-9
# heyoka ignores an event for this long after it triggered. The direction of ``s Theta`` already
# keeps an impact from seeing its own start, but with no cooldown at all heyoka missed the next
# impact when it fell inside the first step after one (measured on the damped chaotic case); a
# thousandth of the shortest excursion before the velocity floor (2 x 1e-9 / |Theta''| >~ 1e-10)
# ignores nothing real.
IMPACT_COOLDOWN = 1e-13
UPLIFT_GRID_PER_PERIOD = 256
# After an uplift, s Theta has a double root at the start of the first step (Theta = Theta' = 0),
# which heyoka's polynomial root finder does not get past: the grazing excursion's landing was
# missed when the first step spanned it. The first step ends after this much tau (or this
# fraction of the shortest forcing period, if less), well inside any excursion that follows.
FIRST_STEP_AFTER_UPLIFT = 1e-3
FIRST_STEP_PERIOD_FRACTION = 0.01
UPLIFT_BISECTIONS = 80
LONG_DOUBLE_TOL = 1e-18   # long double's epsilon is 1.08e-19 on x86-64
# runtime parameters of the integrator, in this order
PAR_SIDE, PAR_A_H, PAR_OMEGA_H, PAR_PHI_H, PAR_A_V, PAR_OMEGA_V, PAR_PHI_V, PAR_PSI, PAR_OVERTURN = range(9)
N_PARS = 9
EVENT_IMPACT, EVENT_OVERTURN = 0, 1
TIME_LIMIT = int(hy.taylor_outcome.time_limit)  # a propagate_*() that reached its final time
CELL_KEYS = ("A_h", "A_v", "e", "Omega", "Omega_v", "Phi_h", "Phi_v", "psi")


def clock_read_seconds(count: int = 20_000) -> float:
    """CPU seconds of one ``time.process_time()`` call: a profiled callback's interval holds about one."""
    start = time.process_time()
    for _ in range(count):
        time.process_time()
    return (time.process_time() - start) / count


@dataclass
class Run:
    """What one heyoka integration did: end state, impacts, rest, samples, exponent, cost."""

    theta: float
    dtheta: float
    impact_times: np.ndarray
    impact_velocities: np.ndarray  # pre-impact Theta'
    n_steps: int
    rest_times: list[tuple[float, float]]  # (start, end) of each rest interval
    samples: np.ndarray  # (Theta, Theta') at t_eval, shape (len(t_eval), 2); 0 while at rest
    lyapunov: float | None = None  # per unit tau over [lyapunov_from, t_end]
    callback_seconds: float = 0.0  # CPU time inside the impact callback (profile=True only), less the
    # profiler's own clock reads; the C++ -> Python call into the callback is not inside it
    failed: str = ""
    t_overturn: float = math.nan


@dataclass
class Cell:
    """The constants of a cell, normalised as in docs/model.md §1 (Omega_v None: = Omega)."""

    A_h: float
    A_v: float
    e: float
    Omega: float
    psi: float
    Omega_v: float | None = None
    Phi_h: float = 0.0
    Phi_v: float = 0.0

    def __post_init__(self) -> None:
        for key in CELL_KEYS:
            value = getattr(self, key)
            if value is not None and not math.isfinite(value):
                raise ValueError(f"`{key}` must be finite (got {value!r})")
        if not 0.0 <= self.e <= 1.0:
            raise ValueError(f"`e` must be in [0, 1] (got {self.e!r})")
        if not 0.0 < self.psi < 0.5 * math.pi:
            raise ValueError(f"`psi` must be in (0, pi/2) (got {self.psi!r})")
        self._cos_psi = math.cos(self.psi)
        self._sin_psi_over_psi = math.sin(self.psi) / self.psi

    @property
    def omega_v(self) -> float:
        return self.Omega if self.Omega_v is None else self.Omega_v

    def surface_terms(self, tau: float) -> tuple[float, float]:
        """(h, g) with Theta''(Theta = 0, side s) = -h - s g (§2 with phi = psi): h the horizontal
        forcing times cos psi, g the gravity term times sin(psi)/psi."""
        horizontal = self.A_h * math.sin(self.Omega * tau + self.Phi_h)
        gravity = 1.0 + self.A_v * self.psi * math.sin(self.omega_v * tau + self.Phi_v)
        return horizontal * self._cos_psi, gravity * self._sin_psi_over_psi

    def acceleration_on_surface(self, tau: float, side: float) -> float:
        """Theta'' at Theta = 0 on pivot ``side``."""
        h, g = self.surface_terms(tau)
        return -h - side * g

    def drive(self, tau: float, side: float) -> float:
        """side * Theta''(Theta = 0) on ``side``: at rest the block starts rocking there when > 0 (§4)."""
        return side * self.acceleration_on_surface(tau, side)

    def shortest_period(self) -> float:
        periods = [2.0 * math.pi / abs(w) for a, w in ((self.A_h, self.Omega), (self.A_v, self.omega_v))
                   if a != 0.0 and w != 0.0]
        return min(periods) if periods else math.inf

    def uplift(self, t_start: float, t_end: float) -> tuple[float, float]:
        """First time in [t_start, t_end] at which a side's drive is positive, and that side; (inf, 0)
        if the block stays at rest. Scan on a grid, then bisection to the positive side of the root."""
        for side in (1.0, -1.0):
            if self.drive(t_start, side) > 0.0:
                return t_start, side
        period = self.shortest_period()
        if not math.isfinite(period):
            return math.inf, 0.0
        dt = period / UPLIFT_GRID_PER_PERIOD
        ta = t_start
        while ta < t_end:
            tb = min(ta + dt, t_end)
            found = [(self._bisect(ta, tb, side), side) for side in (1.0, -1.0) if self.drive(tb, side) > 0.0]
            if found:
                return min(found)
            ta = tb
        return math.inf, 0.0

    def _bisect(self, lo: float, hi: float, side: float) -> float:
        """Smallest float in (lo, hi] with drive > 0, given drive(lo) <= 0 < drive(hi)."""
        for _ in range(UPLIFT_BISECTIONS):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            if self.drive(mid, side) > 0.0:
                hi = mid
            else:
                lo = mid
        return hi


def _equations(tangent: bool) -> tuple[list[tuple[Any, Any]], Any, Any]:
    """The ODE of both pivots (pivot side a parameter) and the left-hand sides of the two events."""
    theta, dtheta = hy.make_vars("theta", "dtheta")
    side = hy.par[PAR_SIDE]
    psi = hy.par[PAR_PSI]
    phi = psi * (1.0 - side * theta)
    horizontal = hy.par[PAR_A_H] * hy.sin(hy.par[PAR_OMEGA_H] * hy.time + hy.par[PAR_PHI_H])
    gravity = 1.0 + hy.par[PAR_A_V] * psi * hy.sin(hy.par[PAR_OMEGA_V] * hy.time + hy.par[PAR_PHI_V])
    acceleration = -horizontal * hy.cos(phi) - side * gravity * hy.sin(phi) / psi
    system = [(theta, dtheta), (dtheta, acceleration)]
    if tangent:
        tangent_theta, tangent_dtheta = hy.make_vars("tangent_theta", "tangent_dtheta")
        stiffness = hy.diff(acceleration, theta)  # dTheta''/dTheta, the Jacobian's lower-left entry
        system += [(tangent_theta, tangent_dtheta), (tangent_dtheta, stiffness * tangent_theta)]
    return system, side * theta, side * theta - hy.par[PAR_OVERTURN]


class _Impact:
    """The impact event's callback: restitution, pivot switch, saltation, chattering's end.

    heyoka deep-copies an event's callback; ``__deepcopy__`` returns this object so that the
    integrator calls the one the route resets and reads. The integrator's state and parameter
    arrays are views of its own buffers, fixed in size: they are fetched once (``bind``), not at
    every impact, the cheapest a Python callback can be made here.
    """

    def __init__(self, number: type, tangent: bool) -> None:
        self.number = number
        self.tangent = tangent
        self.cell: Cell | None = None
        self.e = number(1.0)
        self.state = self.pars = None
        self.reset(None)

    def bind(self, ta: Any) -> None:
        self.state = ta.state
        self.pars = ta.pars

    def __deepcopy__(self, memo: dict) -> "_Impact":
        return self

    def reset(self, cell: Cell | None, profile: bool = False) -> None:
        self.cell = cell
        if cell is not None:
            self.e = self.number(cell.e)
        self.times: list[Any] = []
        self.velocities: list[Any] = []
        self.log_growth = 0.0
        self.rest_from: float | None = None  # set when a chattering sequence ends in rest
        self.profile = profile
        self.seconds = 0.0

    def __call__(self, ta: Any, d_sgn: int) -> bool:
        start = time.process_time() if self.profile else 0.0
        state = self.state
        pars = self.pars
        tau = ta.time
        v = state[1]
        side = pars[PAR_SIDE]
        self.times.append(tau)
        self.velocities.append(v)
        cell = self.cell
        speed = self.e * abs(v)
        if self.tangent:
            # saltation: a_new - e a_old with a_old = -h - s g, a_new = -h + s g
            h, g = cell.surface_terms(float(tau))
            e = cell.e
            dx, dv = float(state[2]), float(state[3])
            s_g = float(side) * g
            dv = ((-h + s_g - e * (-h - s_g)) / float(v) * dx if v != 0.0 else 0.0) + e * dv
            dx = e * dx
            norm = math.hypot(dx, dv)
            if norm > 0.0:
                self.log_growth += math.log(norm)
                dx, dv = dx / norm, dv / norm
            state[2], state[3] = dx, dv
        if speed <= VELOCITY_FLOOR:
            # Chattering: excursions alternate sides with speeds e^k V and durations 2 V_k / |Theta''(0)|;
            # the rest of the series is summed and the block rests.
            t = float(tau)
            a_new = -side * cell.acceleration_on_surface(t, float(-side))
            a_old = side * cell.acceleration_on_surface(t, float(side))
            if a_new < 0.0 and a_old < 0.0 and cell.e < 1.0:
                t += 2.0 * float(speed) * (1.0 / -a_new + cell.e / -a_old) / (1.0 - cell.e ** 2)
            self.rest_from = t
            if self.profile:
                self.seconds += time.process_time() - start
            return False
        state[0] = 0.0
        state[1] = self.e * v
        pars[PAR_SIDE] = -side
        if self.profile:
            self.seconds += time.process_time() - start
        return True


class Route:
    """One heyoka integrator of the rocking block for a tolerance, a number type and a dimension.

    tol         heyoka's tolerance (relative and absolute, see the module's docstring)
    tangent     integrate the tangent (dTheta, dTheta') too, for the largest Lyapunov exponent
    fp_type     float (double) or numpy.longdouble (the reference)
    compact_mode  heyoka's compact mode (smaller, slower code; the default for long double here,
                whose high Taylor order makes the full expansion slow to compile)
    """

    def __init__(self, tol: float, tangent: bool = False, fp_type: type = float,
                 compact_mode: bool | None = None) -> None:
        if not (math.isfinite(tol) and tol > 0.0):
            raise ValueError(f"`tol` must be a positive finite number (got {tol!r})")
        if fp_type not in (float, np.longdouble):
            raise ValueError(f"`fp_type` must be float or numpy.longdouble (got {fp_type!r})")
        self.tol, self.tangent, self.fp_type = tol, tangent, fp_type
        number = np.longdouble if fp_type is np.longdouble else float
        self.number = number
        if compact_mode is None:
            compact_mode = fp_type is np.longdouble
        system, impact, overturn = _equations(tangent)
        self.impact = _Impact(number, tangent)
        event_class = hy.t_event_ldbl if fp_type is np.longdouble else hy.t_event
        zero = number(0.0)
        events = [event_class(impact, callback=self.impact, direction=hy.event_direction.negative,
                              cooldown=number(IMPACT_COOLDOWN)),
                  event_class(overturn, direction=hy.event_direction.positive, cooldown=zero)]
        self.dim = len(system)  # 2, or 4 with the tangent
        start = time.perf_counter()
        self.ta = hy.taylor_adaptive(system, np.zeros(self.dim, dtype=fp_type), tol=number(tol),
                                     pars=np.zeros(N_PARS, dtype=fp_type), t_events=events, fp_type=fp_type,
                                     compact_mode=compact_mode, time=zero)
        self.build_seconds = time.perf_counter() - start
        self.order = self.ta.order
        self.impact.bind(self.ta)

    def integrate(self, cell: Cell, theta0: float, dtheta0: float, t_end: float, *,
                  t_eval: Sequence[float] = (), lyapunov_from: float | None = None,
                  overturn_angle: float = 0.5 * math.pi, profile: bool = False) -> Run:
        """Integrate from tau = 0 to ``t_end``; sample (Theta, Theta') at the sorted ``t_eval``.

        With the tangent on, the largest exponent is the tangent's log growth over
        [``lyapunov_from`` (None: 0.75 t_end), t_end] per unit tau.
        ``profile``: also measure the CPU time spent inside the impact callback.
        """
        if not (math.isfinite(t_end) and t_end > 0.0):
            raise ValueError(f"`t_end` must be a positive finite time (got {t_end!r})")
        t_eval = np.asarray(t_eval, dtype=float)
        if t_eval.size and (t_eval[0] < 0.0 or t_eval[-1] > t_end or np.any(np.diff(t_eval) < 0.0)):
            raise ValueError(f"`t_eval` must be sorted within [0, t_end={t_end}]")
        if lyapunov_from is None:
            lyapunov_from = 0.75 * t_end
        number = self.number
        ta = self.ta
        self.impact.reset(cell, profile)
        pars = ta.pars
        pars[PAR_A_H], pars[PAR_OMEGA_H], pars[PAR_PHI_H] = cell.A_h, cell.Omega, cell.Phi_h
        pars[PAR_A_V], pars[PAR_OMEGA_V], pars[PAR_PHI_V] = cell.A_v, cell.omega_v, cell.Phi_v
        pars[PAR_PSI] = cell.psi
        pars[PAR_OVERTURN] = overturn_angle / cell.psi
        pars[PAR_SIDE] = 1.0 if (theta0 > 0.0 or (theta0 == 0.0 and dtheta0 > 0.0)) else -1.0
        state = self.impact.state
        state[0], state[1] = theta0, dtheta0
        if self.tangent:
            state[2], state[3] = 1.0, 0.0
        ta.time = number(0.0)
        ta.reset_cooldowns()
        samples = np.full((t_eval.size, 2), np.nan)
        rest_times: list[tuple[float, float]] = []
        n_steps = 0
        at_rest = theta0 == 0.0 and dtheta0 == 0.0
        log_at_from: float | None = None
        rested_in_window = False
        failed = ""
        t_overturn = math.nan
        i_sample = 0
        first_stop: float | None = None  # the end of the first step after an uplift
        stops = sorted({min(float(lyapunov_from), t_end), float(t_end)}) if self.tangent else [float(t_end)]
        if self.tangent and lyapunov_from <= 0.0:
            log_at_from = 0.0
        while True:
            t = float(ta.time)
            if at_rest:
                t_up, side_up = cell.uplift(t, t_end)
                t_rest_end = min(t_up, t_end)
                rest_times.append((t, t_rest_end))
                while i_sample < t_eval.size and t_eval[i_sample] <= t_rest_end:
                    samples[i_sample] = 0.0
                    i_sample += 1
                if self.tangent and t_rest_end > lyapunov_from:
                    rested_in_window = True
                if t_up >= t_end:
                    state[0], state[1] = 0.0, 0.0
                    ta.time = number(t_end)
                    break
                state[0], state[1] = 0.0, 0.0
                pars[PAR_SIDE] = side_up
                ta.time = number(t_up)
                ta.reset_cooldowns()
                at_rest = False
                first_stop = t_up + min(FIRST_STEP_AFTER_UPLIFT, FIRST_STEP_PERIOD_FRACTION * cell.shortest_period())
                continue
            # rocking: through the samples ahead and on to the next stop (the exponent's start, t_end)
            target = next(s for s in stops if s > t)
            if first_stop is not None:
                target, first_stop = min(target, first_stop), None
            grid_end = i_sample
            while grid_end < t_eval.size and t_eval[grid_end] <= target:
                grid_end += 1
            code = TIME_LIMIT
            if grid_end > i_sample:
                # heyoka's grid must start at the current time: that first row is dropped
                grid = np.concatenate(([ta.time], np.asarray(t_eval[i_sample:grid_end], dtype=self.fp_type)))
                outcome, _, _, steps, _, out = ta.propagate_grid(grid)
                n_steps += steps
                code = int(outcome)
                reached = max(0, out.shape[0] - 1)
                samples[i_sample:i_sample + reached] = np.asarray(out[1:, :2], dtype=float)
                i_sample += reached
            if code == TIME_LIMIT and float(ta.time) < target:
                outcome, _, _, steps, _, _ = ta.propagate_until(number(target))
                n_steps += steps
                code = int(outcome)
            if code == TIME_LIMIT:
                if self.tangent and target == lyapunov_from and log_at_from is None:
                    log_at_from = self._log_tangent()
                if target >= t_end:
                    break
                continue  # the next stop
            if code == -1 - EVENT_IMPACT and self.impact.rest_from is not None:
                rest_start = min(self.impact.rest_from, t_end)
                self.impact.rest_from = None
                state[0], state[1] = 0.0, 0.0
                if self.tangent and log_at_from is None and rest_start >= lyapunov_from:
                    log_at_from = self._log_tangent()
                if rest_start >= t_end:
                    ta.time = number(t_end)
                    while i_sample < t_eval.size:
                        samples[i_sample] = 0.0
                        i_sample += 1
                    break
                ta.time = number(rest_start)
                at_rest = True
                continue
            if code == -1 - EVENT_OVERTURN:
                t_overturn = float(ta.time)
                failed = "overturned"
                break
            failed = f"heyoka stopped with outcome {outcome!r} at tau={float(ta.time)!r}"
            break
        lyapunov = None
        if self.tangent:
            if rested_in_window:
                lyapunov = -math.inf
            elif log_at_from is not None:
                log_end = self._log_tangent()
                lyapunov = (log_end - log_at_from) / (t_end - lyapunov_from)
        callback_seconds = 0.0
        if profile:
            calls = len(self.impact.times)
            callback_seconds = max(0.0, self.impact.seconds - calls * clock_read_seconds())
        return Run(float(state[0]), float(state[1]), np.array(self.impact.times, dtype=self.fp_type),
                   np.array(self.impact.velocities, dtype=self.fp_type), n_steps, rest_times, samples,
                   lyapunov, callback_seconds, failed, t_overturn)

    def _log_tangent(self) -> float:
        """log of the tangent's length, counting the renormalisations at impacts."""
        state = self.ta.state
        return self.impact.log_growth + math.log(math.hypot(float(state[2]), float(state[3])))


_ROUTES: dict[tuple[float, bool, type], Route] = {}


def route(tol: float, tangent: bool = False, fp_type: type = float) -> Route:
    """The integrator for (tol, tangent, fp_type), built on first use and reused thereafter."""
    key = (float(tol), bool(tangent), fp_type)
    if key not in _ROUTES:
        _ROUTES[key] = Route(tol, tangent, fp_type)
    return _ROUTES[key]


def long_double_reference(cell: Cell, theta0: float, dtheta0: float, t_end: float, **kwargs: Any) -> Run:
    """heyoka in long double at tol ``LONG_DOUBLE_TOL``: the benchmarks' reference when heyoka is installed."""
    return route(LONG_DOUBLE_TOL, False, np.longdouble).integrate(cell, theta0, dtheta0, t_end, **kwargs)
