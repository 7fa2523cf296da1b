"""Continuation of periodic orbits against closed forms, brute force and itself.

The closed form: a slender block (psi -> 0) obeys the linearised equation
Theta'' - Theta = -s - A_h sin(Omega tau) on side s = sign(Theta) (docs/model.md §2 with
sin(psi (1 - s Theta))/psi -> 1 - s Theta, cos -> 1). Its symmetric (1, 1) orbit impacts at tau = 0
with the forcing at phase phi and post-impact rate V, lives on the side Theta > 0 for half a period
h = pi/Omega as Theta = 1 + a cosh tau + b sinh tau + A sin(Omega tau + phi) (A = A_h/(1 + Omega^2)),
and lands with rate -V/e, so that the impact law gives back -V (Hogan 1989). The four conditions
Theta(0) = Theta(h) = 0, Theta'(0) = V, Theta'(h) = -V/e are linear in (a, b, V) given u = A sin phi
and w = A Omega cos phi; with t = tanh(h/2) they give a = -1 - u, b = t + u/t, w = -t - (1 + e) u /
(t (1 - e)), and u^2 + (w/Omega)^2 = A^2 is a quadratic in u: two orbits, which merge at the fold
A_h = A_min of docs/model.md §8. The linearised half-period map is the flow [[cosh h, sinh h],
[sinh h, cosh h]] followed by the impact's saltation matrix, and P = (that)^2: the multipliers, and
the symmetry-breaking pitchfork where an eigenvalue of the half map is +1, in closed form too.
Continuation at small psi must converge to all of them, with errors O(psi^2).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from rocksweep.analysis.continuation import SeedError, continuation

OMEGA, E = 3.0, 0.9


def linear_orbits(A_h: float, Omega: float = OMEGA, e: float = E) -> list[dict]:
    """The closed-form symmetric (1, 1) orbits (module doc): point at the strobe phase, multipliers,
    the smaller post-impact rate V first."""
    h = math.pi / Omega
    C, S, t = math.cosh(h), math.sinh(h), math.tanh(h / 2)
    A = A_h / (1 + Omega ** 2)
    w0, w1 = -t, -(1 + e) / (t * (1 - e))
    qa, qb, qc = 1 + w1 ** 2 / Omega ** 2, 2 * w0 * w1 / Omega ** 2, w0 ** 2 / Omega ** 2 - A ** 2
    disc = qb ** 2 - 4 * qa * qc
    orbits = []
    for u in ((-qb + math.sqrt(disc)) / (2 * qa), (-qb - math.sqrt(disc)) / (2 * qa)) if disc >= 0 else ():
        w = w0 + w1 * u
        phi = math.atan2(u, w / Omega)
        a, b = -1 - u, t + u / t
        V = b + w

        def theta(tau):
            return 1 + a * math.cosh(tau) + b * math.sinh(tau) + A * math.sin(Omega * tau + phi)

        def dtheta(tau):
            return a * math.sinh(tau) + b * math.cosh(tau) + A * Omega * math.cos(Omega * tau + phi)

        if V <= 0 or not all(theta(x) > 0 for x in np.linspace(0, h, 202)[1:-1]):
            continue            # a root of the quadratic that is no motion on Theta > 0
        ts = ((2 * math.pi - phi) / Omega) % (2 * h)          # the strobe: forcing phase 0
        point = np.array([theta(ts), dtheta(ts)]) if ts < h else -np.array([theta(ts - h), dtheta(ts - h)])
        a_old, a_new = -1 + A_h * math.sin(phi), 1 + A_h * math.sin(phi)
        saltation = np.array([[e, 0.0], [(a_new - e * a_old) / (-V / e), e]])
        half = saltation @ np.array([[C, S], [S, C]])
        orbits.append(dict(point=point, half=half, multipliers=np.linalg.eigvals(half) ** 2, V=V))
    return sorted(orbits, key=lambda o: o["V"])      # the small (unstable) orbit first


def a_min(Omega: float = OMEGA, e: float = E) -> float:
    t = math.tanh(math.pi / (2 * Omega))
    return (1 + Omega ** 2) * (1 - e) * t ** 2 / math.sqrt((1 + e) ** 2 + Omega ** 2 * (1 - e) ** 2 * t ** 2)


def closed_form_pitchfork(low: float = 1.0, high: float = 6.0) -> float:
    """A_h where the stable orbit's half map has an eigenvalue +1 (by bisection on the closed form)."""
    def f(A_h):
        half = linear_orbits(A_h)[-1]["half"]
        return np.linalg.det(half - np.eye(2))
    assert f(low) * f(high) < 0
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if f(low) * f(mid) > 0 else (low, mid)
    return 0.5 * (low + high)


@pytest.fixture(scope="module")
def slender_branches():
    """The (1, 1) branch from its unstable orbit at A_h = 1, through the fold, for three psi."""
    out = {}
    for psi in (0.04, 0.02, 0.01):
        seed = linear_orbits(1.0)[0]["point"]
        out[psi] = continuation("A_h", 0.05, point=tuple(seed), period=1, A_h=1.0, Omega=OMEGA, e=E, psi=psi,
                                max_points=400)
    return out


def test_closed_form_orbit_and_multipliers_are_the_limit_as_psi_goes_to_zero(slender_branches):
    exact = linear_orbits(1.0)[0]
    errors = []
    for psi, branch in slender_branches.items():
        errors.append(max(abs(branch.theta[0] - exact["point"][0]), abs(branch.dtheta[0] - exact["point"][1]) / OMEGA))
        mu = np.sort(np.abs(branch.multipliers[0]))
        assert mu == pytest.approx(np.sort(np.abs(exact["multipliers"])), rel=50 * psi ** 2)
    assert errors[2] < 1e-5
    # second order in psi: halving psi divides the error by about 4
    assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5


def test_the_fold_converges_to_the_existence_boundary_and_the_pitchfork_to_its_closed_form(slender_branches):
    boundary, pitchfork = a_min(), closed_form_pitchfork()
    fold_errors, pitchfork_errors = [], []
    for psi, branch in slender_branches.items():
        kinds = [b.kind for b in branch.bifurcations]
        assert kinds[:2] == ["fold", "branch_point"], branch.summary()
        fold, branch_point = branch.bifurcations[:2]
        # a fold: the stable and unstable orbits merge, one multiplier is 1 and det M = e^(2k) = e^4
        assert fold.multipliers[0].real == pytest.approx(1.0, abs=1e-6)
        assert fold.multipliers[1].real == pytest.approx(E ** 4, rel=1e-6)
        assert fold.precision < 1e-8 and branch_point.precision < 1e-8
        fold_errors.append(abs(fold.value - boundary))
        pitchfork_errors.append(abs(branch_point.value - pitchfork))
    assert fold_errors[2] < 1e-5 and pitchfork_errors[2] < 2e-3
    for errors in (fold_errors, pitchfork_errors):
        assert 3.5 < errors[0] / errors[1] < 4.5 and 3.5 < errors[1] / errors[2] < 4.5


def test_stability_changes_exactly_at_the_fold_and_the_branch_point(slender_branches):
    branch = slender_branches[0.01]
    fold, branch_point = branch.bifurcations[:2]
    stable = branch.stable
    between = (np.arange(len(branch)) > fold.index) & (np.arange(len(branch)) < branch_point.index)
    assert stable[between].all() and not stable[:fold.index].any() and not stable[branch_point.index + 1:].any()
    # Liouville: the flow keeps areas and each impact's saltation matrix has determinant e^2
    det = (branch.multipliers[:, 0] * branch.multipliers[:, 1]).real
    assert det == pytest.approx(E ** (2 * branch.impacts), rel=1e-7)
