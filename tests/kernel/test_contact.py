"""Contact as an event (docs/model.md §5): lift-off and falls where they happen on the continuous
trajectory, and the extremes of N and |F|/N, against an independent scipy trajectory whose forces
come from the §5 formula with Theta'' substituted (tests/reference.py), not from the kernel."""
import math

import numpy as np
import pytest

import rocksweep
from rocksweep import status
from rocksweep.kernel import impact
from reference import contact_reference, normal_and_friction

PSI = math.atan(0.25)
OMEGA = 15.708


@pytest.mark.parametrize("A_h, A_v, where", [
    (6.0, 3.0, "a dip of N inside a step, before the first impact"),
    (8.0, 3.0, "N falls to zero inside a step"),
])
def test_lift_off_inside_a_step_is_located_on_the_continuous_trajectory(A_h, A_v, where):
    r = rocksweep.simulate(A_h=A_h, A_v=A_v, e=0.912, Omega=OMEGA, t_end=3.0)
    ref = contact_reference(A_h, A_v, 0.912, OMEGA, 3.0)
    assert not ref["at_impact"] and math.isfinite(ref["t_contact_lost"]), where
    assert r.state == "invalid" and r.status_code == status.STATUS_LIFTOFF
    assert r.t_liftoff == pytest.approx(ref["t_contact_lost"], abs=1e-9)
    assert r.t_final == r.t_liftoff and math.isnan(r.t_overturn)
    assert abs(r.min_normal_force) < 1e-9


def test_lift_off_right_after_an_impact_on_the_new_pivot():
    # N = +0.51 just before the impact at tau 7.49746 on the old pivot, < 0 just after on the new one
    r = rocksweep.simulate(A_h=6.0, A_v=2.94, e=0.912, Omega=OMEGA, t_end=10.0)
    ref = contact_reference(6.0, 2.94, 0.912, OMEGA, 10.0)
    assert ref["at_impact"]
    assert r.state == "invalid" and r.status_code == status.STATUS_LIFTOFF
    assert r.t_liftoff == pytest.approx(ref["t_contact_lost"], abs=1e-9)
    assert r.impact_times[-1] == r.t_liftoff
    v = r.impact_velocities[-1]          # the new pivot is on the side the block moves towards
    n_new, _ = normal_and_friction(r.t_liftoff, 0.0, 0.912 * v, np.sign(v), 6.0, 2.94, OMEGA, OMEGA, 0.0, 0.0, PSI)
    assert r.min_normal_force == pytest.approx(n_new, abs=1e-9) and n_new < 0.0


def test_the_classifier_no_longer_calls_the_lift_off_after_an_impact_periodic():
    result = rocksweep.classify_cell(A_h=6.0, A_v=2.94, e=0.912, Omega=OMEGA)
    assert result.regime == "invalid"


@pytest.mark.parametrize("A_h, A_v", [(1.6, 0.5), (3.0, 0.0)])
def test_falls_at_low_frequency_are_overturned_at_the_contact_loss(A_h, A_v):
    r = rocksweep.simulate(A_h=A_h, A_v=A_v, e=0.912, Omega=2.0, t_end=40.0)
    ref = contact_reference(A_h, A_v, 0.912, 2.0, 40.0)
    theta, dtheta = ref["state"]
    assert abs(theta) > 1.0 and theta * dtheta > 0.0      # past the pivot, moving away
    assert r.state == "overturned" and r.status_code == status.STATUS_FELL
    assert r.t_overturn == pytest.approx(ref["t_contact_lost"], abs=1e-9)
    assert r.t_liftoff == r.t_overturn
    assert r.t_unstable == pytest.approx(ref["t_over_pivot"], abs=1e-9)
    # the other criterion: overturned at the first |Theta| > 1
    early = rocksweep.simulate(A_h=A_h, A_v=A_v, e=0.912, Omega=2.0, t_end=40.0, overturn_criterion="over_pivot")
    assert early.state == "overturned" and early.status_code == status.STATUS_OVER_PIVOT
    assert early.t_overturn == pytest.approx(ref["t_over_pivot"], abs=1e-9) and early.t_overturn < r.t_overturn


def test_a_fall_past_contact_loss_lies_flat_soon_after():
    # the physics behind calling it a fall: integrated on with no lift-off check from the state at
    # contact loss, the block reaches |theta| = pi/2 within a fraction of a tau (docs/model.md §5)
    from scipy.integrate import solve_ivp

    ref = contact_reference(3.0, 0.0, 0.912, 2.0, 40.0)
    theta, dtheta = ref["state"]
    side = math.copysign(1.0, theta)

    def f(t, y):
        return [y[1], -3.0 * math.sin(2.0 * t) * math.cos(PSI * (1 - side * y[0]))
                - side * math.sin(PSI * (1 - side * y[0])) / PSI]
    flat = lambda t, y: abs(y[0]) - math.pi / (2 * PSI)
    flat.terminal = True
    t0 = ref["t_contact_lost"]
    sol = solve_ivp(f, (t0, t0 + 5.0), [theta, dtheta], events=flat, rtol=1e-10, atol=1e-12)
    assert sol.t_events[0].size and sol.t_events[0][0] - t0 < 1.0


def test_extremes_of_the_forces_are_those_of_the_continuous_trajectory():
    ref = contact_reference(6.0, 2.2, 0.912, OMEGA, 8.0, samples_per_unit=int(400 * OMEGA / (2 * math.pi)) + 1)
    values = []
    for rtol in (1e-10, 1e-13):
        r = rocksweep.simulate(A_h=6.0, A_v=2.2, e=0.912, Omega=OMEGA, t_end=8.0, rtol=rtol, atol=rtol * 1e-2)
        assert r.state == "rocking" and r.n_impacts == len(ref["impacts"])
        # the continuous extremes bound the sampled ones and lie within 0.5 % of them
        assert ref["max_ratio"] <= r.mu_required <= ref["max_ratio"] * 1.005
        assert ref["min_normal"] * 0.995 <= r.min_normal_force <= ref["min_normal"]
        values.append((r.mu_required, r.min_normal_force))
    (mu_a, n_a), (mu_b, n_b) = values
    assert mu_a == pytest.approx(mu_b, rel=1e-6) and n_a == pytest.approx(n_b, rel=1e-6)


@pytest.mark.parametrize("Phi_h", [0.1, 0.7])
def test_friction_demand_at_rest_is_the_peak_of_the_forcing_not_a_grid_value(Phi_h):
    r = rocksweep.simulate(A_h=0.9, A_v=0.0, e=0.912, Omega=OMEGA, Phi_h=Phi_h, t_end=10.0)
    assert r.state == "rest"
    assert r.mu_required == pytest.approx(PSI * 0.9, rel=1e-10)


def test_forces_at_rest_with_vertical_forcing_reach_their_analytic_extremes():
    # in phase, |F|/N = psi A_h |s| / (1 + psi A_v s) peaks at s = -1, N is smallest there too
    r = rocksweep.simulate(A_h=0.5, A_v=1.0, e=0.912, Omega=OMEGA, Phi_h=0.3, Phi_v=0.3, t_end=10.0)
    assert r.state == "rest"
    assert r.mu_required == pytest.approx(PSI * 0.5 / (1.0 - PSI), rel=1e-10)
    assert r.min_normal_force == pytest.approx(1.0 - PSI, rel=1e-10)


def test_negative_vertical_amplitude_beyond_gravity_is_invalid_too():
    r = rocksweep.simulate(A_h=1.0, A_v=-1.01 / PSI, e=0.912, Omega=OMEGA, t_end=10.0)
    assert r.state == "invalid" and r.status_code == status.STATUS_LIFTOFF_PRECHECK
    # 1 - 1.01 sin(Omega tau) first reaches zero at sin = 1/1.01
    assert r.t_liftoff == pytest.approx(math.asin(1.0 / 1.01) / OMEGA, rel=1e-12)


def test_asking_for_the_exponent_keeps_the_grazing_cells_excursions():
    # the brief excursions carry their own tangent map, so the exponent no longer switches them off
    plain = rocksweep.simulate(A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA, t_end=60.0)
    tangent = rocksweep.simulate(A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA, t_end=60.0, lyapunov=True,
                                 lyapunov_from=10.0)
    assert plain.n_impacts > 1000
    assert np.array_equal(plain.impact_times, tangent.impact_times)
    assert plain.n_steps == tangent.n_steps and plain.time_at_rest == tangent.time_at_rest


def test_excursion_tangent_map_matches_finite_differences():
    # d(state after a brief excursion)/d(state before), by the kernel's series against two nearby
    # excursions of the kernel's Taylor polynomial integrated by scipy from perturbed starts
    from scipy.integrate import solve_ivp

    par = rocksweep.cell.parameter_vector(3.0, 2.0, 0.912, OMEGA, OMEGA, 0.0, 0.0, PSI)
    tau0, speed, side, d = 0.37, 2e-3, 1.0, 3e-4

    def f(t, y):
        phi = PSI * (1 - side * y[0])
        return [y[1], -3.0 * math.sin(OMEGA * t) * math.cos(phi)
                - side * (1 + 2.0 * PSI * math.sin(OMEGA * t)) * math.sin(phi) / PSI]

    def flow(y0):
        return solve_ivp(f, (tau0, tau0 + d), y0, method="DOP853", rtol=3e-14, atol=1e-18).y[:, -1]
    eps = 1e-7
    for dx, dv in ((1.0, 0.0), (0.0, 1.0)):
        plus = flow([eps * dx, speed + eps * dv])
        minus = flow([-eps * dx, speed - eps * dv])
        fd = (plus - minus) / (2 * eps)
        series = impact.micro_tangent(tau0, speed, side, par, d, dx, dv)
        assert series == pytest.approx(tuple(fd), rel=1e-6, abs=1e-9)


def test_excursion_fourth_derivative_has_the_right_curvature_terms():
    # c4 = u'''' of the excursion, against finite differences of the pivot's equation g(tau, u)
    par = rocksweep.cell.parameter_vector(3.0, 2.0, 0.912, OMEGA, OMEGA, 0.0, 0.0, PSI)
    side, tau0, speed = -1.0, 0.21, 0.8

    def g(t, u):
        return (-side * 3.0 * math.sin(OMEGA * t) * math.cos(PSI * (1 - u))
                - (1 + 2.0 * PSI * math.sin(OMEGA * t)) * math.sin(PSI * (1 - u)) / PSI)
    h = 1e-4
    g0 = g(tau0, 0.0)
    g_t = (g(tau0 + h, 0) - g(tau0 - h, 0)) / (2 * h)
    g_u = (g(tau0, h) - g(tau0, -h)) / (2 * h)
    g_tt = (g(tau0 + h, 0) - 2 * g0 + g(tau0 - h, 0)) / h ** 2
    g_uu = (g(tau0, h) - 2 * g0 + g(tau0, -h)) / h ** 2
    g_tu = (g(tau0 + h, h) - g(tau0 + h, -h) - g(tau0 - h, h) + g(tau0 - h, -h)) / (4 * h * h)
    c2, c3, c4, k0, k1 = impact.micro_terms(tau0, speed, side, par)
    assert c2 == pytest.approx(g0, rel=1e-12)
    assert c3 == pytest.approx(g_t + g_u * speed, rel=1e-6)
    assert c4 == pytest.approx(g_tt + 2 * g_tu * speed + g_uu * speed ** 2 + g_u * g0, rel=1e-5)
    assert (k0, k1) == pytest.approx((g_u, g_tu + g_uu * speed), rel=1e-5)
