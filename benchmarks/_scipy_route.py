"""The rocking block through ``scipy.integrate.solve_ivp``: the route a Python user would take.

Written from docs/model.md alone, sharing no code with ``rocksweep``'s kernel. Each rocking segment
is one ``solve_ivp`` call on one pivot's smooth equation (§2), ended by a terminal event at
Theta = 0 (the impact, §3); the restitution law is applied between calls. A block at rest waits
for the uplift condition (§4), found by ``brentq`` on a grid of the drive; a chattering sequence
whose post-impact speed falls below ``velocity_floor`` is summed as a geometric series and ends in
rest. At the tightest tolerance scipy accepts this is the benchmarks' reference; at looser ones
it is a contender.

Normalisation as in docs/model.md §1: Theta = theta/psi, tau = p t, accelerations in psi p^2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

TIGHTEST_RTOL = 100.0 * np.finfo(float).eps  # solve_ivp raises smaller rtol to this, with a warning
TIGHTEST_ATOL = 1e-16
VELOCITY_FLOOR = 1e-9
UPLIFT_GRID_PER_PERIOD = 256
FIRST_STEP_FRACTION = 0.25
MAX_SEGMENT_RETRIES = 60


@dataclass
class Run:
    """What one scipy integration did: the end state, impact times and velocities, cost."""

    theta: float
    dtheta: float
    impact_times: np.ndarray
    impact_velocities: np.ndarray  # pre-impact Theta'
    n_rhs: int
    n_segments: int
    rest_times: list[tuple[float, float]]  # (start, end) of each rest interval
    samples: np.ndarray  # (Theta, Theta') at the requested t_eval, shape (len(t_eval), 2)
    failed: str = ""


class Cell:
    """One pivot's equation, the uplift drive, and their constants for a given cell."""

    def __init__(self, A_h: float, A_v: float, e: float, Omega: float, psi: float,
                 Omega_v: float | None = None, Phi_h: float = 0.0, Phi_v: float = 0.0) -> None:
        self.A_h, self.A_v, self.e, self.psi = A_h, A_v, e, psi
        self.Omega_h = Omega
        self.Omega_v = Omega if Omega_v is None else Omega_v
        self.Phi_h, self.Phi_v = Phi_h, Phi_v
        self.n_rhs = 0

    def forcing(self, tau: float) -> tuple[float, float]:
        """(A_h sin(Omega_h tau + Phi_h), 1 + A_v psi sin(Omega_v tau + Phi_v))."""
        return (self.A_h * math.sin(self.Omega_h * tau + self.Phi_h),
                1.0 + self.A_v * self.psi * math.sin(self.Omega_v * tau + self.Phi_v))

    def theta_ddot(self, tau: float, theta: float, side: float) -> float:
        """Theta'' on pivot ``side`` (+1 right corner, Theta > 0), the exact equation of §2."""
        horizontal, gravity = self.forcing(tau)
        phi = self.psi * (1.0 - side * theta)
        return -horizontal * math.cos(phi) - side * gravity * math.sin(phi) / self.psi

    def rhs(self, side: float):
        def f(tau: float, y: np.ndarray) -> list[float]:
            self.n_rhs += 1
            return [y[1], self.theta_ddot(tau, y[0], side)]
        return f

    def shortest_period(self) -> float:
        periods = [2.0 * math.pi / w for a, w in ((self.A_h, self.Omega_h), (self.A_v, self.Omega_v)) if a != 0.0]
        return min(periods) if periods else math.inf

    def drive(self, tau: float, side: float) -> float:
        """side * Theta''(Theta = 0) on ``side``: at rest the block starts rocking there when > 0."""
        return side * self.theta_ddot(tau, 0.0, side)

    def uplift(self, t_start: float, t_end: float) -> tuple[float, float]:
        """First time in [t_start, t_end] at which either side's drive is positive, and that side."""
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
            found = []
            for side in (1.0, -1.0):
                if self.drive(tb, side) > 0.0:
                    root = brentq(self.drive, ta, tb, args=(side,), xtol=1e-16, rtol=4 * np.finfo(float).eps)
                    # brentq may land on the non-positive side of the root: step to the positive one.
                    while self.drive(root, side) <= 0.0:
                        root = np.nextafter(root, tb)
                    found.append((root, side))
            if found:
                return min(found)
            ta = tb
        return math.inf, 0.0


def integrate(cell: Cell, theta0: float, dtheta0: float, t_end: float, *, method: str = "DOP853",
              rtol: float = TIGHTEST_RTOL, atol: float = TIGHTEST_ATOL, max_step: float = math.inf,
              velocity_floor: float = VELOCITY_FLOOR, max_impacts: int = 1_000_000, t_eval=()) -> Run:
    """Integrate from tau = 0 to ``t_end`` with ``solve_ivp(method=...)`` and terminal impact events.

    ``t_eval``: sorted times in [0, t_end] at which (Theta, Theta') is sampled (0 while at rest).
    """
    cell.n_rhs = 0
    t_eval = np.asarray(t_eval, dtype=float)
    samples = np.full((t_eval.size, 2), np.nan)

    def done(failed: str = "") -> Run:
        return Run(float(y[0]), float(y[1]), np.array(impacts), np.array(velocities), cell.n_rhs, n_segments,
                   rest_times, samples, failed)

    impacts: list[float] = []
    velocities: list[float] = []
    rest_times: list[tuple[float, float]] = []
    n_segments = 0
    t = 0.0
    at_rest = theta0 == 0.0 and dtheta0 == 0.0
    side = 1.0 if (theta0 > 0.0 or (theta0 == 0.0 and dtheta0 > 0.0)) else -1.0
    y = np.array([theta0, dtheta0], dtype=float)
    on_surface = theta0 == 0.0  # a segment that starts at Theta = 0 must not see its start as an impact

    while t < t_end:
        if at_rest:
            t_up, side_up = cell.uplift(t, t_end)
            rest_times.append((t, min(t_up, t_end)))
            samples[(t_eval >= t) & (t_eval <= min(t_up, t_end))] = 0.0
            if t_up >= t_end:
                y = np.zeros(2)
                break
            t, side, y, at_rest, on_surface = t_up, side_up, np.zeros(2), False, True
            continue
        if len(impacts) >= max_impacts:
            return done("max_impacts")

        def impact(tau: float, state: np.ndarray) -> float:
            return state[0]
        impact.terminal = True
        impact.direction = -side

        first_step = None
        if on_surface:
            a0 = side * cell.theta_ddot(t, 0.0, side)
            if a0 < 0.0 and y[1] != 0.0:
                # the excursion lasts about 2|V|/|Theta''|: the first step must end inside it
                first_step = FIRST_STEP_FRACTION * 2.0 * abs(y[1]) / -a0
            else:
                first_step = min(1e-3, 0.01 * cell.shortest_period())
            first_step = min(first_step, t_end - t)
        inside = np.flatnonzero((t_eval >= t) & (t_eval < t_end))
        # with t_eval, solve_ivp returns only those points: t_end is appended for the end state
        segment_eval = np.append(t_eval[inside], t_end) if t_eval.size else None
        for _ in range(MAX_SEGMENT_RETRIES):
            sol = solve_ivp(cell.rhs(side), (t, t_end), y, method=method, rtol=rtol, atol=atol,
                            events=[impact], first_step=first_step, max_step=max_step, t_eval=segment_eval)
            n_segments += 1
            hit = sol.status == 1 and sol.t_events[0].size > 0
            if not (on_surface and hit and sol.t_events[0][0] <= t):
                break
            first_step = 0.5 * (first_step if first_step is not None else 1e-3)  # saw its own start
        else:
            return done("zero-length segment")
        reached = min(inside.size, np.size(sol.t))  # sol.t is a plain [] when no t_eval point was reached
        if reached:
            samples[inside[:reached]] = sol.y[:, :reached].T
        if sol.status == -1:
            return done(sol.message)
        if not hit:
            t, y = t_end, sol.y[:, -1]
            samples[t_eval == t_end] = y
            break
        t = float(sol.t_events[0][0])
        v = float(sol.y_events[0][0][1])
        impacts.append(t)
        velocities.append(v)
        new_side = -side
        speed = cell.e * abs(v)
        if speed <= velocity_floor:
            # Chattering: excursions alternate sides with speeds e^k V and durations 2 V_k / |Theta''(0)|;
            # the rest of the series is summed and the block rests (if both sides pull it back).
            a_new = new_side * cell.theta_ddot(t, 0.0, new_side)
            a_old = side * cell.theta_ddot(t, 0.0, side)
            if a_new < 0.0 and a_old < 0.0 and cell.e < 1.0:
                t += 2.0 * speed * (1.0 / -a_new + cell.e / -a_old) / (1.0 - cell.e ** 2)
            at_rest = True
            y = np.zeros(2)
            continue
        side = new_side
        y = np.array([0.0, cell.e * v])
        on_surface = True
    return done()
