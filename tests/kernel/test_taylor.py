"""The Taylor method (rocksweep.kernel.taylor) and the polynomial event tools (rocksweep.kernel.polynomial).

Oracles: scipy's DOP853 at rtol 1e-13 over one step (the series), the kernel's own force
evaluation on the state's polynomial (the force series), dense sampling (the coefficient bounds),
the exact free-rocking period (impact times over ten periods) and the independent impact-by-impact
scipy reference of tests/reference.py (a forced orbit).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rocksweep
from rocksweep.kernel import dynamics, polynomial, taylor
from rocksweep.cell import parameter_vector
from rocksweep.model import free_rocking_period

from reference import reference_solution

PSI = math.atan(0.25)
OMEGA = 15.708
# horizontal only, both at one frequency and phase, both at two frequencies, vertical only
FORCINGS = [(3.0, 0.0, OMEGA), (4.0, 2.8, OMEGA), (4.0, 2.8, 9.0), (0.0, 3.0, OMEGA)]


def _pivot_system(A_h, A_v, Omega_v, side, Phi_h=0.3, Phi_v=1.1):
    def f(t, y):
        horizontal = A_h * math.sin(OMEGA * t + Phi_h)
        gravity = 1.0 + A_v * PSI * math.sin(Omega_v * t + Phi_v)
        phi = PSI * (1.0 - side * y[0])
        slope = gravity * math.cos(phi) - side * PSI * horizontal * math.sin(phi)
        return [y[1], -horizontal * math.cos(phi) - side * gravity * math.sin(phi) / PSI, y[3], slope * y[2]]
    return f


def _one_step(A_h, A_v, Omega_v, side, tol, y0, t0=1.234):
    par = parameter_vector(A_h, A_v, 0.9, OMEGA, Omega_v, 0.3, 1.1, PSI)
    order = taylor.order_for(tol)
    rows = taylor.workspace(order)
    h = taylor.series(t0, y0, side, par, 4, order, rows)
    poly = np.zeros((5, order + 1))
    y_new = np.zeros(4)
    taylor.to_polynomial(rows, 4, order, h, poly, y_new)
    return par, order, rows, h, poly, y_new


@pytest.mark.parametrize("A_h, A_v, Omega_v", FORCINGS)
@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("tol", [1e-8, 1e-12])
def test_one_series_step_matches_a_tight_scipy_solution_state_and_tangent(A_h, A_v, Omega_v, side, tol):
    y0 = np.array([0.3 * side, -0.7, 0.6, 0.8])
    _, _, _, h, poly, y_new = _one_step(A_h, A_v, Omega_v, side, tol, y0)
    assert 0.01 < h < 0.2   # a fraction of the forcing period 0.4, from the radius of convergence
    f = _pivot_system(A_h, A_v, Omega_v, side)
    for x in (0.37, 1.0):
        ref = solve_ivp(f, (1.234, 1.234 + x * h), y0, rtol=1e-13, atol=1e-15, method="DOP853").y[:, -1]
        dense = np.array([polynomial.poly_value(poly, i, x) for i in range(4)])
        # Jorba & Zou's step keeps the truncation near tol (an order-one state: absolute)
        assert np.max(np.abs(dense - ref)) < 10 * tol
    assert np.allclose(y_new, [polynomial.poly_value(poly, i, 1.0) for i in range(4)], rtol=0, atol=1e-15)


def test_order_follows_the_tolerance_as_jorba_and_zou():
    assert [taylor.order_for(t) for t in (1e-8, 1e-10, 1e-12, 1e-15)] == [11, 13, 15, 19]
    assert taylor.order_for(1e-300) == taylor.MAX_ORDER and taylor.order_for(0.1) == taylor.MIN_ORDER


@pytest.mark.parametrize("Phi_v, same_angle", [(0.3, True), (1.1, False)])
def test_vertical_forcing_series_is_its_own_closed_form_whether_or_not_it_shares_the_sine(Phi_v, same_angle):
    # with one frequency and one phase the vertical forcing reuses the horizontal's sine and cosine;
    # its row must be, to the bit, what the vertical forcing alone (no horizontal: its own sine) gives
    order = taylor.order_for(1e-10)
    rows = {}
    for A_h in (3.0, 0.0):
        par = parameter_vector(A_h, 2.3, 0.9, OMEGA, OMEGA, 0.3, Phi_v, PSI)
        R = taylor.workspace(order)
        taylor.series(1.234, np.array([0.05, 0.3]), 1.0, par, 2, order, R)
        rows[A_h] = R[taylor.ROW_G, :order + 1].copy()
    angle = OMEGA * 1.234 + Phi_v
    assert (OMEGA * 1.234 + 0.3 == angle) == same_angle
    assert np.array_equal(rows[3.0], rows[0.0])
    assert rows[0.0][0] == 1.0 + 2.3 * PSI * math.sin(angle)


@pytest.mark.parametrize("A_h, A_v, Omega_v", FORCINGS)
def test_force_series_are_the_forces_of_the_series_state(A_h, A_v, Omega_v):
    for side in (1.0, -1.0):
        y0 = np.array([0.3 * side, -0.7, 1.0, 0.0])
        par, order, rows, h, poly, _ = _one_step(A_h, A_v, Omega_v, side, 1e-12, y0)
        forces = np.zeros((2, order + 1))
        taylor.force_series(rows, side, par, order, h, forces)
        for x in np.linspace(0.0, 1.0, 7):
            normal, friction = dynamics.contact_forces(1.234 + x * h, polynomial.poly_value(poly, 0, x),
                                                       polynomial.poly_value(poly, 1, x), side, par)
            assert polynomial.poly_value(forces, 0, x) == pytest.approx(normal, abs=1e-11)
            assert polynomial.poly_value(forces, 1, x) == pytest.approx(friction, abs=1e-11)


def test_coefficient_bounds_hold_on_random_polynomials():
    rng = np.random.default_rng(7)
    xs = np.linspace(0.0, 1.0, 2001)
    for _ in range(200):
        poly = rng.normal(size=(1, 1 + rng.integers(3, 16))) * rng.uniform(0.01, 2.0)
        x_hi = rng.uniform(0.2, 1.0)
        values = np.polynomial.polynomial.polyval(xs * x_hi, poly[0])
        low, high = polynomial.value_bounds(poly, 0, x_hi)
        assert low <= values.min() and values.max() <= high
        assert polynomial.lower_bound(poly, 0, -1.0, x_hi) <= (-values).min()
        second = np.polynomial.polynomial.polyval(xs * x_hi, np.polynomial.polynomial.polyder(poly[0], 2))
        assert np.abs(second).max() <= polynomial.curvature_bound(poly, 0, x_hi) * (1 + 1e-12)


def test_a_falling_step_is_searched_without_a_scan_and_finds_the_same_root():
    rng = np.random.default_rng(11)
    for _ in range(200):
        root = rng.uniform(0.05, 0.95)
        slope = -(np.abs(rng.normal(size=5)) + 0.5)      # P' < 0 throughout [0, 1]
        poly = np.concatenate([[0.0], slope / np.arange(1, 6)])[None, :]
        poly[0, 0] = -np.polynomial.polynomial.polyval(root, poly[0])
        assert polynomial.falls_throughout(poly, 0, 1.0, 1.0)
        assert polynomial.first_crossing(poly, 0, 1.0, 0.0, 1.0, True) == pytest.approx(root, abs=1e-14)
        assert polynomial.first_crossing(poly, 0, 1.0, 0.0, 0.5 * root, True) == -1.0
    wiggle = np.array([[1.0, -0.5, 0.0, 0.4]])           # falls, then rises: not monotone
    assert not polynomial.falls_throughout(wiggle, 0, 1.0, 1.0)


def test_slope_root_and_deflation():
    rng = np.random.default_rng(3)
    for _ in range(200):
        x0 = rng.uniform(0.05, 0.95)
        positive = np.abs(rng.normal(size=6)) + 0.1        # P' = (x - x0) q(x), q > 0 on [0, 1]
        slope = np.polynomial.polynomial.polymul([-x0, 1.0], positive)
        poly = np.concatenate([[0.0], slope / np.arange(1, slope.size + 1)])[None, :]
        assert polynomial.slope_root(poly, 0, 1.0, 0.0, 1.0) == pytest.approx(x0, abs=1e-14)
        assert polynomial.slope_root(-poly, 0, -1.0, 0.0, 1.0) == pytest.approx(x0, abs=1e-14)
    # a segment leaving the base returns where Theta(x)/x vanishes; its start is no root of that
    poly = np.zeros((2, 4))
    poly[0, 1:] = [1e-3, -2e-3, 0.0]          # Theta = 1e-3 x (1 - 2 x): back at the base at x = 1/2
    polynomial.deflate(poly, 0, 1)
    assert poly[1, 0] > 0.0
    assert polynomial.first_crossing(poly, 1, 1.0, 0.0, 1.0, True) == pytest.approx(0.5, abs=1e-15)


@pytest.mark.parametrize("theta0", [0.5, 0.9])
def test_free_rocking_impacts_at_the_exact_period(theta0):
    """Undamped free rocking from rest at Theta0: impacts at T/4 + k T/2, T the exact period. Near
    the separatrix (0.9) the period is sensitive to energy and errors grow fastest."""
    period = free_rocking_period(theta0, PSI)
    errors = {}
    for method, rtol in (("taylor", 1e-12), ("taylor", 1e-14), ("dop853", 1e-12)):
        r = rocksweep.simulate(A_h=0.0, e=1.0, theta0=theta0, t_end=10 * period + 0.01, method=method,
                               rtol=rtol, atol=rtol / 100)
        assert r.impact_times.size == 20
        exact = period / 4 + np.arange(20) * period / 2
        errors[method, rtol] = np.max(np.abs(r.impact_times - exact))
    # measured: 0.5: 2.6e-11 / 2.1e-14 (DOP853 1.3e-11 with 2.7x the steps); 0.9: 5.1e-10 / 1.2e-12
    # (DOP853 1.6e-8)
    assert errors["taylor", 1e-12] < {0.5: 1e-10, 0.9: 2e-9}[theta0]
    assert errors["taylor", 1e-14] < {0.5: 1e-12, 0.9: 1e-11}[theta0]
    if theta0 == 0.9:
        assert errors["taylor", 1e-12] < 0.1 * errors["dop853", 1e-12]


def test_forced_orbit_impacts_match_the_independent_reference():
    kw = dict(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA)
    _, _, ref_times, ref_velocities, _ = reference_solution(**kw, t_end=6.0, dtheta0=0.1)
    for rtol, tol in ((1e-10, 1e-9), (1e-13, 2e-11)):
        r = rocksweep.simulate(**kw, t_end=6.0, dtheta0=0.1, method="taylor", rtol=rtol, atol=rtol / 100)
        assert r.impact_times.size == len(ref_times)
        assert np.max(np.abs(r.impact_times - ref_times)) < tol
        assert np.max(np.abs(r.impact_velocities - ref_velocities)) < 10 * tol


def test_taylor_exponent_of_the_one_one_orbit_is_its_floquet_exponent():
    """On the (1, 1) orbit at A_h = 3 the largest exponent is nu ln e per tau (two impacts per
    forcing period of 0.4): the tangent series and the saltation matrix together give it."""
    r = rocksweep.simulate(A_h=3.0, e=0.912, Omega=OMEGA, t_end=400.0, lyapunov=True, lyapunov_from=200.0,
                           dtheta0=0.1, method="taylor")
    assert r.lyapunov == pytest.approx(-0.460578, abs=2e-2)
    dop = rocksweep.simulate(A_h=3.0, e=0.912, Omega=OMEGA, t_end=400.0, lyapunov=True, lyapunov_from=200.0,
                             dtheta0=0.1, method="dop853")
    assert r.lyapunov == pytest.approx(dop.lyapunov, abs=2e-3)


def test_the_exponent_does_not_change_the_taylor_trajectory():
    kw = dict(A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA, t_end=40.0, method="taylor")
    plain = rocksweep.simulate(**kw)
    with_tangent = rocksweep.simulate(**kw, lyapunov=True)
    assert np.array_equal(plain.impact_times, with_tangent.impact_times)


def test_a_slow_return_from_chattering_is_not_missed():
    """(A_h, A_v) = (0.5, 2.5): chattering with post-impact speeds ~4e-5 under a weak restoring pull
    (side * Theta'' = -0.029 at the 116th excursion, at tau 1.06854). The excursion returns at tau
    1.0730051 with Theta' = -1.372e-5 (an independent scipy solution of that excursion, rtol 1e-13);
    both kernels find that return at every tolerance (DOP853's step screen used to read end values
    and velocities only, and flew on to tau 1.184; it now bounds the excursion by max |Theta''|)."""
    for method, rtol in (("taylor", 1e-10), ("taylor", 1e-13), ("dop853", 1e-10), ("dop853", 1e-13)):
        r = rocksweep.simulate(A_h=0.5, A_v=2.5, e=0.912, t_end=1.1, rtol=rtol, atol=rtol / 100, method=method)
        t_before, v_before = r.impact_times[115], r.impact_velocities[115]
        assert t_before == pytest.approx(1.0685440805, abs=1e-8)
        side = math.copysign(1.0, v_before)
        # a slow excursion under a weak pull back to the base: what makes it easy to step over
        assert 0.912 * abs(v_before) == pytest.approx(3.89e-5, rel=1e-2)
        pull = side * dynamics.acceleration(t_before, 0.0, side, parameter_vector(0.5, 2.5, 0.912, OMEGA, OMEGA,
                                                                                 0.0, 0.0, PSI))
        assert pull == pytest.approx(-0.0291, rel=1e-2)

        def pivot(t, y):
            horizontal = 0.5 * math.sin(OMEGA * t)
            gravity = 1.0 + 2.5 * PSI * math.sin(OMEGA * t)
            phi = PSI * (1.0 - side * y[0])
            return [y[1], -horizontal * math.cos(phi) - side * gravity * math.sin(phi) / PSI]

        def back(t, y):
            return y[0]
        back.terminal, back.direction = True, -side
        ref = solve_ivp(pivot, (t_before, t_before + 0.5), [0.0, 0.912 * v_before], events=back, rtol=1e-13,
                        atol=1e-16, method="DOP853", max_step=1e-3)
        assert r.impact_times[116] == pytest.approx(ref.t_events[0][0], abs=1e-9)
        assert r.impact_velocities[116] == pytest.approx(ref.y_events[0][0][1], rel=1e-5)
