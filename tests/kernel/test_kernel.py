"""The kernel against closed forms, an independent scipy reference, and the hard cases of docs/model.md §9."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

import rocksweep
from rocksweep import status
from rocksweep.model import free_rocking_period, uplift_threshold
from reference import reference_solution

PSI = math.atan(0.25)
OMEGA = 15.708


def energy(theta, dtheta, psi=PSI):
    return 0.5 * dtheta ** 2 + np.cos(psi * (1.0 - np.abs(theta))) / psi ** 2


# ---------------------------------------------------------------- free rocking (closed forms)

@pytest.mark.parametrize("theta0", [0.05, 0.5, 0.95])
def test_free_rocking_impact_times_match_the_energy_quadrature(theta0):
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=60.0, theta0=theta0,
                           rtol=1e-12, atol=1e-15)
    period = free_rocking_period(theta0, PSI)
    k = np.arange(r.n_impacts)
    exact = (2 * k + 1) * period / 4.0
    assert r.n_impacts == int((60.0 + period / 4) // (period / 2))
    assert np.max(np.abs(r.impact_times - exact) / exact) < 1e-10
    assert r.state == "rocking" and math.isnan(r.t_unstable)


def test_free_rocking_period_against_the_linearized_one():
    # small tilts: the pivot's restoring acceleration is sin(psi)/psi instead of 1
    small = 1e-4
    ratio = free_rocking_period(small, PSI) / (4.0 * math.acosh(1.0 / (1.0 - small)))
    assert ratio == pytest.approx(math.sqrt(PSI / math.sin(PSI)), rel=1e-4)
    # a few tenths of a percent over the whole range (docs/model.md §8)
    for theta0 in (0.1, 0.5, 0.9):
        linear = 4.0 * math.acosh(1.0 / (1.0 - theta0))
        assert 0.0 < free_rocking_period(theta0, PSI) / linear - 1.0 < 0.006


@pytest.mark.parametrize("e", [1.0, 0.7])
def test_energy_is_conserved_between_impacts(e):
    t = np.linspace(0.0, 30.0, 3001)
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=e, Omega=1.0, t_end=30.0, theta0=0.6, t_eval=t, rtol=1e-11)
    E = energy(r.theta, r.dtheta)
    segment = np.searchsorted(r.impact_times, t)
    for s in np.unique(segment)[:6]:
        inside = segment == s
        assert np.ptp(E[inside]) < 1e-8 * E[inside].mean()
    if e < 1.0:  # each impact takes (1 - e^2) of the kinetic energy at Theta = 0
        v = r.impact_velocities[:3]
        assert np.allclose(np.abs(v[1:]) / np.abs(v[:-1]), e, rtol=1e-8)


# ---------------------------------------------------------------- forced cells vs scipy

FORCED = [
    dict(A_h=3.0, A_v=2.3, e=0.912, t_end=10.0),
    dict(A_h=2.0, A_v=0.0, e=1.0, t_end=20.0),
    dict(A_h=4.0, A_v=0.3, e=0.912, t_end=20.0, Phi_h=0.7, Phi_v=-1.1),
    dict(A_h=3.0, A_v=1.0, e=0.95, t_end=15.0, Omega_v=OMEGA * math.sqrt(2.0)),  # incommensurate
    dict(A_h=1.5, A_v=0.0, e=1.0, t_end=4.0, Omega=0.5),                       # very low Omega
    dict(A_h=10.0, A_v=0.0, e=0.9, t_end=2.0, Omega=200.0),                    # very high Omega
]


@pytest.mark.parametrize("cell", FORCED, ids=lambda c: ",".join(f"{k}={v:g}" for k, v in c.items()))
def test_forced_cells_agree_with_a_tight_scipy_reference(cell):
    cell = dict(cell)
    Omega = cell.pop("Omega", OMEGA)
    t_end = cell.pop("t_end")
    A_h, A_v, e = cell.pop("A_h"), cell.pop("A_v"), cell.pop("e")
    samples = np.linspace(0.0, t_end, 7)
    th, dth, impacts, _, ref = reference_solution(A_h, A_v, e, Omega, t_end, dtheta0=0.1, t_eval=samples,
                                                  max_step=min(0.02, 1.0 / Omega), **cell)
    r = rocksweep.simulate(A_h=A_h, A_v=A_v, e=e, Omega=Omega, t_end=t_end, dtheta0=0.1, t_eval=samples,
                           rtol=1e-12, atol=1e-14, **cell)
    assert r.n_impacts == impacts.size
    assert np.max(np.abs(r.impact_times - impacts)) < 1e-8
    assert np.max(np.abs(r.theta - ref[:, 0])) < 1e-8
    assert np.max(np.abs(r.dtheta - ref[:, 1])) < 1e-7


def test_error_falls_as_the_tolerance_tightens():
    th, dth, impacts, _, _ = reference_solution(4.0, 0.3, 0.912, OMEGA, 20.0, dtheta0=0.1)
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9, 1e-11):
        r = rocksweep.simulate(A_h=4.0, A_v=0.3, e=0.912, Omega=OMEGA, t_end=20.0, dtheta0=0.1,
                               t_eval=[20.0], rtol=rtol, atol=rtol * 1e-2)
        errors.append(abs(r.theta[0] - th) + abs(r.dtheta[0] - dth))
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[0] / errors[-1] > 1e4


def test_phase_shift_by_pi_mirrors_theta_without_vertical_forcing():
    t = np.linspace(0.0, 100.0, 501)
    a = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=100.0, t_eval=t, rtol=1e-12)
    b = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=100.0, t_eval=t, rtol=1e-12,
                           Phi_h=math.pi)
    assert np.max(np.abs(a.theta + b.theta)) < 1e-8
    assert np.allclose(a.impact_times, b.impact_times, atol=1e-9)


def test_samples_are_interpolated_not_nearest_step():
    t = np.array([1.23456789, 2.0 + 1e-9, 3.3])
    th, dth, _, _, ref = reference_solution(3.0, 0.0, 0.912, OMEGA, 3.3, dtheta0=0.1, t_eval=t)
    r = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=3.3, dtheta0=0.1, t_eval=t,
                           rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(r.theta - ref[:, 0])) < 1e-10


def test_strobes_are_at_the_horizontal_phase():
    r = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=50.0, Phi_h=0.3, strobe_from=10.0)
    phases = (OMEGA * r.strobe_times + 0.3) / (2 * math.pi)
    assert np.allclose(phases, np.round(phases), atol=1e-9)
    assert r.strobe_times[0] >= 10.0 and r.strobe_times[-1] <= 50.0
    assert np.all(np.isfinite(r.strobe_theta))


# ---------------------------------------------------------------- hard cases (docs/model.md §9)

def test_start_on_the_surface_is_not_an_impact_and_brief_excursions_are_resolved():
    # Free rocking from Theta = 0 with a tiny speed: excursions of about 2|V|/|Theta''(0)|, far
    # shorter than any fixed step, each one an impact.
    v0 = 1e-6
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=1e-3, dtheta0=v0)
    excursion = 2.0 * v0 / (math.sin(PSI) / PSI)
    assert r.impact_times[0] == pytest.approx(excursion, rel=1e-6)
    assert r.n_impacts == int(1e-3 / excursion)
    assert np.allclose(np.diff(r.impact_times), excursion, rtol=1e-6)


def test_paper_scheme_misses_excursions_shorter_than_its_step():
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=1e-3, dtheta0=1e-6, method="paper")
    assert r.n_impacts < 10  # the exact answer has 495


def _grazing_speed():
    """Approach speed at which the forced trajectory from Theta = 1e-3 just touches Theta = 0."""
    A_h, phase = 10.0, -math.pi / 2  # a strong push away from the base at tau = 0

    def f(t, y):
        phi = PSI * (1.0 - y[0])
        return [y[1], -A_h * math.sin(OMEGA * t + phase) * math.cos(phi) - math.sin(phi) / PSI]

    def min_theta(v):
        sol = solve_ivp(f, (0.0, 0.05), [1e-3, -v], method="DOP853", rtol=1e-13, atol=1e-16,
                        dense_output=True)
        res = minimize_scalar(lambda t: sol.sol(t)[0], bounds=(0.0, 0.05), method="bounded",
                              options=dict(xatol=1e-12))
        return res.fun

    return brentq(min_theta, 0.05, 0.3, xtol=1e-15), A_h, phase


def test_grazing_impacts_are_found_or_missed_on_the_right_side_of_the_boundary():
    v_graze, A_h, phase = _grazing_speed()
    kw = dict(A_h=A_h, A_v=0.0, e=0.9, Omega=OMEGA, Phi_h=phase, theta0=1e-3, t_end=0.05, rtol=1e-12,
              atol=1e-16)
    crossing = rocksweep.simulate(dtheta0=-v_graze * (1 + 1e-5), **kw)
    missing = rocksweep.simulate(dtheta0=-v_graze * (1 - 1e-5), **kw)
    assert crossing.n_impacts >= 1 and abs(crossing.impact_velocities[0]) < 1e-3
    assert missing.n_impacts == 0


@pytest.mark.parametrize("e", [0.999, 0.5, 0.0])
def test_chattering_ends_at_rest_within_budget(e):
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=e, Omega=1.0, t_end=400.0, theta0=0.01, rtol=1e-12,
                           atol=1e-14, max_events=100_000)
    assert r.state == "rest" and r.status == "reached t_end"
    assert r.n_rest == 1
    rest_start = r.t_end - r.time_at_rest
    if e > 0.0:
        # docs/model.md §4: accumulation time t_k + 2 psi |V_k| / ((1 - e) sin psi), exact as V_k -> 0
        k = np.searchsorted(np.abs(r.impact_velocities) < 1e-4, True)
        V = e * abs(r.impact_velocities[k])
        predicted = r.impact_times[k] + 2 * PSI * V / ((1 - e) * math.sin(PSI))
        assert rest_start == pytest.approx(predicted, abs=1e-6)
    else:
        assert r.n_impacts == 1 and rest_start == pytest.approx(r.impact_times[0], abs=1e-12)


def test_forced_chattering_with_e_0_999_finishes_within_budget():
    # just above uplift: every forcing cycle lifts the block a little and it chatters back
    r = rocksweep.simulate(A_h=1.021, A_v=0.0, e=0.999, Omega=OMEGA, t_end=5.0, max_events=2_000_000)
    assert r.status == "reached t_end"
    assert r.n_rest >= 10 and r.max_abs_theta < 1e-4


def test_uplift_threshold_met_tangentially_does_not_lift_the_block():
    threshold = uplift_threshold(PSI)
    assert threshold == pytest.approx(1.0205, abs=1e-4)
    below = rocksweep.simulate(A_h=threshold * (1 - 1e-12), A_v=0.0, e=0.912, Omega=OMEGA, t_end=5.0)
    assert below.state == "rest" and below.n_impacts == 0 and below.n_steps == 0
    above = rocksweep.simulate(A_h=threshold * (1 + 1e-6), A_v=0.0, e=0.912, Omega=OMEGA, t_end=5.0)
    assert above.n_impacts >= 1 and 0 < above.max_abs_theta < 1e-10


def test_uplift_time_is_located_like_an_impact():
    A_h = 2.0 * uplift_threshold(PSI)  # lifts when |sin(Omega tau)| = 1/2, first at Omega tau = pi/6
    r = rocksweep.simulate(A_h=A_h, A_v=0.0, e=0.912, Omega=OMEGA, t_end=0.1)
    assert r.time_at_rest == pytest.approx(math.pi / 6 / OMEGA, abs=1e-14)
    assert r.state == "rocking"


def test_vertical_forcing_lowers_the_uplift_threshold():
    A_v = 2.0
    threshold = uplift_threshold(PSI, A_v)
    assert rocksweep.simulate(A_h=0.97 * threshold, A_v=A_v, e=0.912, Omega=OMEGA, t_end=5.0).state == "rest"
    assert rocksweep.simulate(A_h=1.03 * threshold, A_v=A_v, e=0.912, Omega=OMEGA, t_end=5.0).n_impacts > 0


def test_overturning_from_just_below_and_just_above_the_pivot():
    below = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=20.0, theta0=0.999)
    assert below.state == "rocking" and math.isnan(below.t_overturn)
    assert below.max_abs_theta == pytest.approx(0.999, rel=1e-7)
    above = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=20.0, theta0=1.001, rtol=1e-12)
    assert above.state == "overturned" and above.t_unstable == 0.0
    # the time to fall from 1.001 to pi/(2 psi), by scipy with a located event
    def fall(t, y):
        return [y[1], math.sin(PSI * (y[0] - 1.0)) / PSI]
    down = lambda t, y: y[0] - math.pi / (2 * PSI)
    down.terminal = True
    sol = solve_ivp(fall, (0, 20), [1.001, 0.0], method="DOP853", rtol=1e-13, atol=1e-14, events=down)
    assert above.t_overturn == pytest.approx(sol.t_events[0][0], rel=1e-9)
    assert np.all(np.isnan(above.theta))


def test_free_topple_from_the_top_keeps_the_normal_force_just_positive():
    # From rest at the top, N/(M g) = (1 - 3 cos phi)^2 / 4: zero at cos phi = 1/3, never negative.
    r = rocksweep.simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=1.0, t_end=30.0, theta0=1.0 + 1e-6, rtol=1e-12)
    assert r.state == "overturned"
    assert 0.0 <= r.min_normal_force < 1e-2


def test_a_block_thrown_over_the_pivot_loses_contact_while_it_falls_and_is_overturned():
    # With speed to spare at the top, N turns negative before the block lies on its side: past the
    # pivot and moving away, that is a fall (docs/model.md §5), overturned at the contact loss.
    r = rocksweep.simulate(A_h=12.0, A_v=0.0, e=0.912, Omega=5.0, t_end=50.0)
    assert r.state == "overturned" and r.status_code == status.STATUS_FELL
    assert r.min_normal_force <= 0.0
    assert 0.0 < r.t_unstable < r.t_overturn == r.t_liftoff == r.t_final < 50.0


def test_lift_off_is_flagged_not_simulated():
    certain = rocksweep.simulate(A_h=1.0, A_v=1.01 / PSI, e=0.912, Omega=OMEGA, t_end=800.0)
    assert certain.state == "invalid" and certain.n_steps == 0 and "lift-off" in certain.status
    during = rocksweep.simulate(A_h=10.0, A_v=3.0, e=0.912, Omega=OMEGA, t_end=800.0)
    assert during.state == "invalid" and during.min_normal_force <= 0.0 and during.t_final < 800.0


def test_friction_demand_at_rest_is_a_h_over_g():
    r = rocksweep.simulate(A_h=0.9, A_v=0.0, e=0.912, Omega=OMEGA, t_end=10.0)
    assert r.state == "rest"
    assert r.mu_required == pytest.approx(PSI * 0.9, rel=1e-3)
    assert r.min_normal_force == 1.0


def test_budgets_end_the_cell_with_a_status_that_says_so():
    r = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, max_steps=100)
    assert r.status.startswith("stopped: max_steps")
    r = rocksweep.simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, max_events=5)
    assert r.status.startswith("stopped: max_events") and r.n_impacts == 5


def test_asking_for_the_exponent_does_not_change_the_trajectory():
    kw = dict(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA, t_end=100.0)
    plain = rocksweep.simulate(**kw)
    tangent = rocksweep.simulate(lyapunov=True, **kw)
    assert np.array_equal(plain.strobe_theta, tangent.strobe_theta)
    assert math.isnan(plain.lyapunov) and math.isfinite(tangent.lyapunov)


def test_housner_restitution_is_the_default_for_e_none():
    r = rocksweep.simulate(A_h=3.0, e=None, t_end=1.0)
    assert r.parameters["e"] == pytest.approx(0.912, abs=1e-3)


@pytest.mark.parametrize("name,value", [
    ("A_h", math.nan), ("A_v", math.inf), ("e", 1.2), ("e", -0.1), ("psi", 0.0), ("psi", 1.6),
    ("Omega", 0.0), ("Omega", -3.0), ("Omega_v", 0.0), ("t_end", 0.0), ("t_end", -1.0), ("theta0", math.nan),
    ("rtol", 0.0), ("atol", -1.0), ("method", "rk4"), ("Phi_h", math.inf), ("overturn_angle", 0.1),
    ("strobe_from", 900.0), ("paper_step", 0.0),
])
def test_bad_parameters_raise_errors_that_name_them(name, value):
    with pytest.raises(ValueError, match=f"`{name}`"):
        rocksweep.simulate(**{"A_h": 3.0, "t_end": 800.0, name: value})


@pytest.mark.parametrize("times,message", [
    ([5.0, 1.0], r"sorted within \[0, t_end=10.0\] \(got 1.0 after 5.0 at index 1\)"),
    ([1.0, 2.0, 2.0, 1.5, 3.0], r"got 1.5 after 2.0 at index 3"),
    ([11.0], r"sorted within \[0, t_end=10.0\] \(got 11.0 at index 0\)"),
    ([-0.5, 1.0], r"got -0.5 at index 0"),
    ([1.0, math.nan, 2.0], r"finite times \(got nan at index 1\)"),     # a NaN inside: no end sees it
    ([math.nan], r"finite times \(got nan at index 0\)"),
    ([1.0, math.inf], r"finite times \(got inf at index 1\)"),
    ([-math.inf, 1.0], r"finite times \(got -inf at index 0\)"),
    # the first wrong time named, whatever is wrong with it and with the times after it
    ([5.0, 1.0, 11.0], r"got 1.0 after 5.0 at index 1"),
    ([11.0, math.nan], r"got 11.0 at index 0"),
    ([5.0, 1.0, math.nan], r"got 1.0 after 5.0 at index 1"),
    ([[1.0, 2.0], [3.0, 11.0]], r"got 11.0 at index 3"),       # by its index in the flattened times
])
def test_bad_sample_times_are_refused_naming_the_first_offender(times, message):
    with pytest.raises(ValueError, match=r"`t_eval` must .*" + message):
        rocksweep.simulate(A_h=3.0, t_end=10.0, t_eval=times)


def test_sample_times_at_the_ends_and_repeated_are_taken():
    r = rocksweep.simulate(A_h=3.0, t_end=10.0, t_eval=[0.0, 2.5, 2.5, 10.0])
    assert r.t_eval.tolist() == [0.0, 2.5, 2.5, 10.0]
    assert r.theta[1] == r.theta[2] and r.dtheta[1] == r.dtheta[2]


def test_brief_excursions_after_impacts_agree_with_the_reference():
    # A forced chattering sequence: after the first impact every excursion is shorter than
    # 1e-2/Omega and is taken by its Taylor polynomial; the impacts must still be where a tight
    # scipy integration puts them.
    kw = dict(A_h=1.0, A_v=0.5, e=0.9, Omega=OMEGA, Phi_h=0.4, Phi_v=1.1)
    _, _, impacts, velocities, _ = reference_solution(kw["A_h"], kw["A_v"], kw["e"], OMEGA, 2e-3, dtheta0=2e-4,
                                                      Phi_h=0.4, Phi_v=1.1, max_step=1e-6, atol=1e-22)
    r = rocksweep.simulate(t_end=2e-3, dtheta0=2e-4, rtol=1e-12, atol=1e-15, **kw)
    assert impacts.size >= 5 and r.n_impacts == impacts.size
    assert np.max(np.abs(r.impact_times - impacts)) < 1e-12
    assert np.max(np.abs(r.impact_velocities - velocities)) < 1e-11


def test_housner_e_is_refused_by_simulate_where_the_formula_is_negative():
    with pytest.raises(ValueError, match=r"e: Housner's 1 - 1.5 sin\^2 psi is -0.0\d+ < 0 at psi = 1.0 .* give e"):
        rocksweep.simulate(A_h=3.0, e=None, psi=1.0, t_end=1.0)
    assert rocksweep.simulate(A_h=3.0, e=0.5, psi=1.0, t_end=1.0).parameters["e"] == 0.5
