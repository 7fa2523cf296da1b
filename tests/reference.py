"""An independent reference for the tests: scipy's solve_ivp (DOP853) with located terminal events.

Written from PHYSICS.md alone, sharing no code with the kernel: each rocking segment is one
solve_ivp call with the impact (Theta = 0, crossing away from the pivot's side) and overturning as
terminal events; the impact law is applied between calls.
"""
import math

import numpy as np
from scipy.integrate import solve_ivp


def reference_solution(A_h, A_v, e, Omega, t_end, *, Omega_v=None, Phi_h=0.0, Phi_v=0.0,
                       psi=math.atan(0.25), theta0=0.0, dtheta0=0.0, rtol=1e-13, atol=1e-15,
                       max_step=0.02, method="DOP853", t_eval=()):
    """Return (theta(t_end), dtheta(t_end), impact_times, impact_velocities, samples at t_eval)."""
    Omega_v = Omega if Omega_v is None else Omega_v
    if theta0 == 0.0 and dtheta0 == 0.0:
        raise ValueError("the reference starts rocking, not at rest")
    side = 1.0 if (theta0 > 0 or (theta0 == 0 and dtheta0 > 0)) else -1.0
    t, y = 0.0, np.array([theta0, dtheta0], dtype=float)
    impacts, velocities = [], []
    t_eval = np.asarray(t_eval, dtype=float)
    samples = np.full((t_eval.size, 2), np.nan)
    while t < t_end:
        def f(tau, state, s=side):
            phi = psi * (1.0 - s * state[0])
            horizontal = A_h * math.sin(Omega * tau + Phi_h)
            gravity = 1.0 + A_v * psi * math.sin(Omega_v * tau + Phi_v)
            return [state[1], -horizontal * math.cos(phi) - s * gravity * math.sin(phi) / psi]

        def impact(tau, state):
            return state[0]
        impact.terminal = True
        impact.direction = -side

        sol = solve_ivp(f, (t, t_end), y, method=method, rtol=rtol, atol=atol, events=[impact],
                        dense_output=True, max_step=max_step)
        t_stop = sol.t[-1]
        inside = (t_eval >= t) & (t_eval <= t_stop)
        if inside.any():
            samples[inside] = sol.sol(t_eval[inside]).T
        if sol.status == 1 and sol.t_events[0].size:
            t = float(sol.t_events[0][0])
            v = float(sol.y_events[0][0][1])
            impacts.append(t)
            velocities.append(v)
            side = -side
            y = np.array([0.0, e * v])
        else:
            t = t_stop
            y = sol.y[:, -1]
    return y[0], y[1], np.array(impacts), np.array(velocities), samples
