"""The series screen of the contact scan (``contact.series_clears_step``): a step it clears is one
whose scan would change nothing, on force polynomials shaped like a Taylor step's (coefficients
falling geometrically, random signs) and on the forces' series of real Taylor steps; and the
forces' series themselves, against the §5 formula multiplied out in numpy."""
import math

import numpy as np
import pytest

from rocksweep.cell import parameter_vector
from rocksweep.kernel import contact, polynomial, taylor
from rocksweep.kernel.dynamics import contact_forces

PSI = math.atan(0.25)
DEGREE = 13          # the Taylor order at the default tolerance
DENSE = 20001        # points of the dense check on [0, x_hi]


def _random_forces(rng):
    """Rows N and F of a step's polynomials: N of order one and positive at the start, the
    coefficients falling like those of a series used at a fraction of its radius of convergence."""
    ratio = rng.uniform(0.1, 0.5)
    poly = rng.normal(size=(2, DEGREE + 1)) * ratio ** np.arange(DEGREE + 1)
    poly[0, 0] = rng.uniform(0.2, 1.5)
    return poly


def _scan(poly, x_hi, extremes):
    """The scan as the kernel runs it on a Taylor step's force series (h = 1: x is tau)."""
    par = np.zeros(16)
    return contact.scan_step(poly, 0.0, 1.0, x_hi, 1.0, par, polynomial.curvature_bound(poly, 0, x_hi),
                             polynomial.curvature_bound(poly, 1, x_hi), extremes, contact.FROM_FORCE_SERIES,
                             contact.scan_workspace())


def test_the_series_bounds_never_exceed_the_dense_extremes():
    rng = np.random.default_rng(11)
    for _ in range(300):
        poly = _random_forces(rng)
        x_hi = rng.uniform(0.05, 1.0)
        x = np.linspace(0.0, x_hi, DENSE)
        normal = np.array([polynomial.poly_value(poly, 0, xi) for xi in x])
        friction = np.array([polynomial.poly_value(poly, 1, xi) for xi in x])
        n_low, _ = polynomial.value_bounds(poly, 0, x_hi)
        f_low, f_high = polynomial.value_bounds(poly, 1, x_hi)
        assert n_low <= normal.min()
        assert f_low <= friction.min() and friction.max() <= f_high


def test_a_step_the_series_clear_is_one_whose_scan_changes_nothing():
    rng = np.random.default_rng(7)
    cleared = kept = 0
    for _ in range(600):
        poly = _random_forces(rng)
        x_hi = rng.uniform(0.05, 1.0)
        x = np.linspace(0.0, x_hi, DENSE)
        normal = np.array([polynomial.poly_value(poly, 0, xi) for xi in x])
        friction = np.array([polynomial.poly_value(poly, 1, xi) for xi in x])
        # running extremes from far below to just at the step's own: some clear, some do not
        ratio = np.abs(friction).max() / normal.min() if normal.min() > 0.0 else math.inf
        margin = 10.0 ** rng.uniform(-14.0, 0.0) * rng.choice([1.0, -1.0], p=[0.8, 0.2])
        extremes = np.array([normal.min() - margin, ratio * (1.0 + margin)])
        before = extremes.copy()
        if contact.series_clears_step(poly, x_hi, extremes):
            cleared += 1
            assert normal.min() > 0.0 and normal.min() >= extremes[0]
            assert np.all(np.abs(friction) / normal <= extremes[1])
            assert _scan(poly, x_hi, extremes) == -1.0
            assert extremes.tobytes() == before.tobytes()  # the scan found nothing new, to the bit
        else:
            kept += 1
    assert cleared > 60 and kept > 60  # both outcomes were exercised


@pytest.mark.parametrize("A_h, A_v, theta, dtheta, tau0", [
    (3.0, 0.0, 0.05, 0.3, 0.4),      # rocking on the (1,1) orbit's scale
    (3.0, 2.3, -0.2, -0.9, 1.7),     # with vertical forcing
    (0.0, 0.0, 0.5, 0.0, 0.0),       # free rocking from rest at Theta0 = 0.5
    (6.0, 3.0, 0.01, 1.5, 0.2),      # N low: the forcing lifts the block almost
])
def test_the_force_series_bound_holds_on_real_taylor_steps(A_h, A_v, theta, dtheta, tau0):
    par = parameter_vector(A_h, A_v, 0.912, 15.708, 15.708, 0.0, 0.0, PSI)
    order = taylor.order_for(1e-10)
    rows = taylor.workspace(order)
    side = 1.0 if theta > 0.0 or (theta == 0.0 and dtheta > 0.0) else -1.0
    h = taylor.series(tau0, np.array([theta, dtheta]), side, par, 2, order, rows)
    state_poly = np.zeros((2, order + 1))
    taylor.to_polynomial(rows, 2, order, h, state_poly, np.zeros(2))
    force_poly = np.zeros((2, order + 1))
    taylor.force_series(rows, side, par, order, h, force_poly)
    x = np.linspace(0.0, 1.0, 2001)
    # the forces along the step's state (an independent evaluation): within the bound, to truncation
    exact = np.array([contact_forces(tau0 + xi * h, polynomial.poly_value(state_poly, 0, xi),
                                     polynomial.poly_value(state_poly, 1, xi), side, par) for xi in x])
    n_low, n_high = polynomial.value_bounds(force_poly, 0, 1.0)
    f_low, f_high = polynomial.value_bounds(force_poly, 1, 1.0)
    assert n_low - 1e-9 <= exact[:, 0].min() and exact[:, 0].max() <= n_high + 1e-9
    assert f_low - 1e-9 <= exact[:, 1].min() and exact[:, 1].max() <= f_high + 1e-9
    # cleared against extremes just outside the step's bounds, and not against the step's own minimum
    n_min = exact[:, 0].min()
    ratio_max = (np.abs(exact[:, 1]) / exact[:, 0]).max()
    assert contact.series_clears_step(force_poly, 1.0,
                                      np.array([n_low - 1e-6, 1.001 * max(abs(f_low), abs(f_high)) / (n_low - 1e-6)]))
    assert not contact.series_clears_step(force_poly, 1.0, np.array([n_min + 1e-6, ratio_max]))


def _cauchy(a, b):
    """The first len(a) coefficients of the product of two series."""
    return np.array([np.dot(a[:k + 1], b[k::-1]) for k in range(len(a))])


@pytest.mark.parametrize("A_h, A_v, Omega_v", [(3.0, 0.0, 15.708), (3.0, 2.3, 15.708), (0.0, 0.0, 15.708),
                                                (0.0, 1.5, 20.0), (2.5, 1.2, 20.0)])
def test_the_force_series_is_the_forces_of_section_5_multiplied_out(A_h, A_v, Omega_v):
    # the forces as docs/model.md §5 writes them, N = G (1 - 3/4 S^2) - 3/4 s psi H S C - 3/4 psi^2 Theta'^2 C
    # and F = psi H (1 - 3/4 C^2) - 3/4 s G S C + 3/4 s psi^2 Theta'^2 S, multiplied out from the
    # step's own series of S, C, H, G and Theta' (in numpy, not from the kernel's rows' products)
    rng = np.random.default_rng(3)
    for tol in (1e-8, 1e-12):
        order = taylor.order_for(tol)
        for _ in range(20):
            par = parameter_vector(A_h, A_v, 0.912, 15.708, Omega_v, rng.uniform(0, 6), rng.uniform(0, 6), PSI)
            rows = taylor.workspace(order)
            side = rng.choice([1.0, -1.0])
            y = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-1.5, 1.5)])
            h = min(taylor.series(rng.uniform(0.0, 50.0), y, side, par, 2, order, rows), 1.0)
            m = order + 1
            S, C = rows[taylor.ROW_SIN, :m], rows[taylor.ROW_COS, :m]
            H = rows[taylor.ROW_H, :m] if A_h else np.zeros(m)
            G = rows[taylor.ROW_G, :m] if A_v else np.eye(1, m)[0]
            dtheta = np.arange(1, m + 1) * rows[taylor.ROW_THETA, 1:m + 1]
            W = _cauchy(dtheta, dtheta)
            SS, SC, CC = _cauchy(S, S), _cauchy(S, C), _cauchy(C, C)
            normal = G - 0.75 * _cauchy(G, SS) - 0.75 * side * PSI * _cauchy(H, SC) - 0.75 * PSI ** 2 * _cauchy(W, C)
            friction = (PSI * (H - 0.75 * _cauchy(H, CC)) - 0.75 * side * _cauchy(G, SC)
                        + 0.75 * side * PSI ** 2 * _cauchy(W, S))
            forces = np.zeros((2, m))
            taylor.force_series(rows, side, par, order, h, forces)
            powers = h ** np.arange(m)
            scale = 1.0 + np.abs(normal * powers).sum() + np.abs(friction * powers).sum()
            assert np.abs(forces[0] - normal * powers).max() <= 1e-14 * scale
            assert np.abs(forces[1] - friction * powers).max() <= 1e-14 * scale
