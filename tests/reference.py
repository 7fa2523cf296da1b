"""An independent reference for the tests: scipy's solve_ivp (DOP853) with located terminal events.

Written from docs/model.md alone, sharing no code with the kernel: each rocking segment is one
solve_ivp call with the impact (Theta = 0, crossing away from the pivot's side) and overturning as
terminal events; the impact law is applied between calls.
"""
import math

import numpy as np
from scipy.integrate import solve_ivp


def pivot_equation(side, A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi):
    """The smooth equation of pivot ``side`` (docs/model.md §2) and the impact event that ends its
    segment (Theta = 0, crossed away from the side), for solve_ivp."""
    def f(tau, state):
        phi = psi * (1.0 - side * state[0])
        horizontal = A_h * math.sin(Omega * tau + Phi_h)
        gravity = 1.0 + A_v * psi * math.sin(Omega_v * tau + Phi_v)
        return [state[1], -horizontal * math.cos(phi) - side * gravity * math.sin(phi) / psi]

    def impact(tau, state):
        return state[0]
    impact.terminal = True
    impact.direction = -side
    return f, impact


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
        f, impact = pivot_equation(side, A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi)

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


# ---------------------------------------------------------------- contact forces, independently

def normal_and_friction(tau, theta, dtheta, side, A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi):
    """N/(M g) and F/(M g) on pivot ``side`` from docs/model.md §5 with Theta'' substituted (the form
    the kernel does not use: it evaluates the unsubstituted one)."""
    phi = psi * (1.0 - np.abs(theta))
    s_h = np.sin(Omega * tau + Phi_h)
    s_v = np.sin(Omega_v * tau + Phi_v)
    gravity = 1.0 + psi * A_v * s_v
    sin_phi, cos_phi = np.sin(phi), np.cos(phi)
    w2 = psi ** 2 * dtheta ** 2
    normal = (gravity * (1.0 - 0.75 * sin_phi ** 2) - 0.75 * side * psi * A_h * s_h * sin_phi * cos_phi
              - 0.75 * w2 * cos_phi)
    friction = (psi * A_h * s_h * (1.0 - 0.75 * cos_phi ** 2) - 0.75 * side * gravity * sin_phi * cos_phi
                + 0.75 * side * w2 * sin_phi)
    return normal, friction


def uplift_time(A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi, t_end, samples_per_unit=20000):
    """First tau at which a block at rest starts rocking, and onto which side (docs/model.md §4)."""
    from scipy.optimize import brentq

    def drive(t, s):
        phi = psi
        return s * (-A_h * math.sin(Omega * t + Phi_h) * math.cos(phi)
                    - s * (1.0 + A_v * psi * math.sin(Omega_v * t + Phi_v)) * math.sin(phi) / psi)

    grid = np.linspace(0.0, t_end, int(t_end * samples_per_unit) + 1)
    for a, b in zip(grid[:-1], grid[1:]):
        for s in (1.0, -1.0):
            if drive(a, s) <= 0.0 < drive(b, s):
                return brentq(drive, a, b, args=(s,), xtol=1e-15, rtol=1e-15), s
    return math.inf, 0.0


def contact_reference(A_h, A_v, e, Omega, t_end, *, Omega_v=None, Phi_h=0.0, Phi_v=0.0, psi=math.atan(0.25),
                      theta0=0.0, dtheta0=0.0, samples_per_unit=4000, rtol=1e-13, atol=1e-15, max_step=0.002):
    """A tight scipy trajectory (rocking segments and the impact law, as ``reference_solution``),
    from rest through its uplift time, with N and F evaluated by ``normal_and_friction`` on a fine
    sample grid of every segment and right after every impact on the new pivot.

    Returns a dict: ``t_contact_lost`` (first N = 0, a root of N on the dense output, or the impact
    time where N jumps below 0 on the new pivot; NaN if never), ``state`` (theta, dtheta) there,
    ``at_impact`` (whether N jumped below 0 at an impact), ``t_over_pivot`` (first |Theta| = 1),
    ``min_normal`` and ``max_ratio`` (min N and max |F|/N over the samples before contact was lost),
    ``impacts``, and ``segments`` (t_a, t_b, side, dense solution).
    """
    from scipy.optimize import brentq

    Omega_v = Omega if Omega_v is None else Omega_v
    forcing = dict(A_h=A_h, A_v=A_v, Omega=Omega, Omega_v=Omega_v, Phi_h=Phi_h, Phi_v=Phi_v, psi=psi)
    if theta0 == 0.0 and dtheta0 == 0.0:
        t, side = uplift_time(A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi, t_end)
    else:
        t = 0.0
        side = 1.0 if (theta0 > 0 or (theta0 == 0 and dtheta0 > 0)) else -1.0
    y = np.array([theta0, dtheta0], dtype=float)
    out = dict(t_contact_lost=math.nan, state=(math.nan, math.nan), at_impact=False, t_over_pivot=math.nan,
               min_normal=math.inf, max_ratio=0.0, impacts=[], segments=[])
    flat = math.pi / (2.0 * psi)
    while t < t_end:
        f, impact = pivot_equation(side, A_h, A_v, Omega, Omega_v, Phi_h, Phi_v, psi)

        def lies_flat(tau, state):
            return abs(state[0]) - flat
        lies_flat.terminal = True

        sol = solve_ivp(f, (t, t_end), y, method="DOP853", rtol=rtol, atol=atol, events=[impact, lies_flat],
                        dense_output=True, max_step=max_step)
        t_stop = float(sol.t[-1])
        out["segments"].append((t, t_stop, side, sol.sol))
        grid = np.linspace(t, t_stop, max(3, int((t_stop - t) * samples_per_unit) + 1))
        theta, dtheta = sol.sol(grid)
        normal, friction = normal_and_friction(grid, theta, dtheta, side, **forcing)
        over = np.nonzero(np.abs(theta) >= 1.0)[0]
        if math.isnan(out["t_over_pivot"]) and over.size and over[0] > 0:
            k = over[0]
            out["t_over_pivot"] = brentq(lambda s_: abs(sol.sol(s_)[0]) - 1.0, grid[k - 1], grid[k], xtol=1e-15)
        lost = np.nonzero(normal <= 0.0)[0]
        keep = slice(0, lost[0]) if lost.size else slice(None)
        if normal[keep].size:
            out["min_normal"] = min(out["min_normal"], float(normal[keep].min()))
            out["max_ratio"] = max(out["max_ratio"], float(np.max(np.abs(friction[keep]) / normal[keep])))
        if lost.size:
            k = lost[0]

            def n_of(s_):
                th, dth = sol.sol(s_)
                return normal_and_friction(s_, th, dth, side, **forcing)[0]
            root = brentq(n_of, grid[k - 1], grid[k], xtol=1e-15, rtol=1e-15)
            out["t_contact_lost"] = root
            out["state"] = tuple(float(v) for v in sol.sol(root))
            return out
        if sol.status == 1 and sol.t_events[0].size:
            t = float(sol.t_events[0][0])
            v = float(sol.y_events[0][0][1])
            out["impacts"].append(t)
            side = -side
            y = np.array([0.0, e * v])
            n_new, f_new = normal_and_friction(t, 0.0, e * v, side, **forcing)
            if n_new <= 0.0:
                out.update(t_contact_lost=t, state=(0.0, e * v), at_impact=True)
                return out
            out["min_normal"] = min(out["min_normal"], float(n_new))
            out["max_ratio"] = max(out["max_ratio"], float(abs(f_new) / n_new))
        else:
            break
    return out
