"""Regime classification (rocksweep.analysis.classify): synthetic sequences of known type, rocking cells whose
regime is not in doubt, the exponent's oracles and a finite-difference check of the saltation matrix.

Rocking cells run at Omega = 15.708 and psi = atan(0.25) over the default window (600-800 tau).
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from reference import reference_solution
from rocksweep import Classification, ClassifySettings, classify, classify_cell, simulate
from rocksweep.analysis.classify import RECORD_FIELDS, decide_irregular, reclassify
from rocksweep.regimes import REGIMES
from rocksweep.cell import Response
from rocksweep.status import STATUS_FELL, STATUS_LIFTOFF, STATUS_MAX_STEPS

OMEGA = 15.708
PSI = math.atan(0.25)
SETTINGS = ClassifySettings()


# --- synthetic responses -------------------------------------------------------------------------------

def synthetic(points, lyapunov=math.nan, stderr=math.nan, e=0.912, impacts_per_cycle=0.0, A_v=0.0,
              Omega_v=OMEGA, state="rocking", status="reached t_end"):
    """A Response whose window holds the given strobe points (N, 2) = (Theta, Theta'/Omega)."""
    points = np.asarray(points, dtype=float)
    period = 2.0 * math.pi / OMEGA
    strobe_times = SETTINGS.transient + period * (1 + np.arange(len(points)))
    t_end = float(strobe_times[-1])
    n_impacts = int(round(impacts_per_cycle * len(points)))
    impact_times = np.linspace(SETTINGS.transient, t_end, n_impacts, endpoint=False) + 0.01
    empty = np.empty(0)
    return Response(
        state=state, status=status, status_code=0, t_end=t_end, t_final=t_end, t_eval=empty, theta=empty,
        dtheta=empty, impact_times=impact_times, impact_velocities=np.ones(n_impacts),
        strobe_times=strobe_times, strobe_theta=points[:, 0].copy(), strobe_dtheta=OMEGA * points[:, 1],
        t_overturn=math.nan, t_unstable=math.nan, t_liftoff=math.nan,
        max_abs_theta=float(np.max(np.abs(points[:, 0]))),
        min_normal_force=0.5, mu_required=0.2, lyapunov=lyapunov, lyapunov_stderr=stderr,
        lyapunov_from=SETTINGS.transient, n_steps=1, n_rhs=1, n_rest=0, time_at_rest=0.0,
        parameters=dict(A_h=3.0, A_v=A_v, e=e, Omega=OMEGA, Omega_v=Omega_v, psi=PSI))


def rotation(omega, size=500, radius=0.05):
    angle = 2.0 * math.pi * (0.1 + omega * np.arange(size))
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


def logistic(size=500, x=0.3):
    out = np.empty(size)
    for i in range(size):
        x = 4.0 * x * (1.0 - x)
        out[i] = x
    return np.column_stack([out, 1.0 - out])


def standard_map(x, p, K, size=500):
    out = np.empty((size, 2))
    for i in range(size):
        p = p + K * math.sin(x)
        x = x + p
        out[i] = (0.1 * math.sin(x), 0.1 * math.sin(p))
    return out


PER_TAU = OMEGA / (2.0 * math.pi)  # strobe steps per unit tau


def test_period_n_map_is_periodic_with_its_mode():
    base = np.random.default_rng(0).normal(scale=0.05, size=(3, 2))
    points = base[np.arange(500) % 3]
    result = classify(synthetic(points, lyapunov=-0.15, stderr=0.01, impacts_per_cycle=2.0 / 3.0))
    assert (result.regime, result.period, result.impacts_per_period, result.mode) == ("periodic", 3, 2, "(1, 3)")
    assert result.code == REGIMES["periodic"]
    assert math.isnan(result.zero_one_K)  # not computed on periodic data


def test_irrational_rotation_is_quasi_periodic():
    result = classify(synthetic(rotation((math.sqrt(5.0) - 1.0) / 2.0), lyapunov=0.001, stderr=0.005, e=1.0))
    assert result.regime == "quasi_periodic"
    assert result.period == 0
    assert result.zero_one_K <= SETTINGS.zero_one_regular


def test_rotation_near_a_rational_is_not_called_periodic():
    # every third point is back within 3e-5 turns: an island chain's signature, not a period
    result = classify(synthetic(rotation(1.0 / 3.0 + 1e-5), lyapunov=0.001, stderr=0.005, e=1.0))
    assert result.regime == "quasi_periodic"
    assert 1e-6 < result.repeat_distance < 1e-4


def test_logistic_map_is_chaotic():
    result = classify(synthetic(logistic(), lyapunov=math.log(2.0) * PER_TAU, stderr=0.1))
    assert result.regime == "chaotic"
    assert result.zero_one_K >= SETTINGS.zero_one_chaotic


def test_standard_map_sea_is_chaotic_and_its_torus_quasi_periodic():
    sea = classify(synthetic(standard_map(0.5, 0.3, 6.0), lyapunov=1.0, stderr=0.1, e=1.0))
    torus = classify(synthetic(standard_map(1.0, 1.0, 0.3), lyapunov=0.002, stderr=0.005, e=1.0))
    assert (sea.regime, torus.regime) == ("chaotic", "quasi_periodic")


def test_disagreeing_indicators_give_undecided_with_both_values_kept():
    chaos_at_zero_exponent = classify(synthetic(logistic(), lyapunov=0.001, stderr=0.01))
    rotation_at_positive_exponent = classify(synthetic(rotation(0.3819660), lyapunov=0.5, stderr=0.05, e=1.0))
    for result in (chaos_at_zero_exponent, rotation_at_positive_exponent):
        assert result.regime == "undecided"
        assert math.isfinite(result.lyapunov) and math.isfinite(result.zero_one_K)
        assert "disagree" in result.reason


def test_contracting_but_not_repeating_is_undecided_unless_the_forcing_is_incommensurate():
    points = rotation(0.3819660)
    commensurate = classify(synthetic(points, lyapunov=-0.3, stderr=0.01, A_v=1.0))
    incommensurate = classify(synthetic(points, lyapunov=-0.3, stderr=0.01, A_v=1.0, Omega_v=OMEGA * 1.6180339887))
    assert (commensurate.regime, incommensurate.regime) == ("undecided", "quasi_periodic")


def test_without_the_exponent_the_zero_one_test_decides_alone():
    assert classify(synthetic(logistic())).regime == "chaotic"
    assert classify(synthetic(rotation(0.3819660))).regime == "quasi_periodic"


@pytest.mark.parametrize("lyapunov, stderr, K, expected", [
    (0.5, 0.05, 0.95, "chaotic"),
    (0.5, 0.05, 0.40, "undecided"),     # K in the unclear band
    (0.005, 0.004, 0.02, "quasi_periodic"),
    (0.065, 0.024, 0.11, "undecided"),  # 2.7 sigma: neither nonzero nor small enough to be zero
    (0.008, 0.001, 0.02, "quasi_periodic"),  # 8 sigma but below the floor
    (-math.inf, 0.0, 0.02, "undecided"),
    (math.nan, math.nan, 0.45, "undecided"),
])
def test_decision_table(lyapunov, stderr, K, expected):
    assert decide_irregular(lyapunov, stderr, K, SETTINGS)[0] == expected


# --- rocking cells whose regime is not in doubt ----------------------------------------------------------

def test_below_uplift_the_block_rests():
    result = classify_cell(A_h=1.0, A_v=0.0, e=0.912, Omega=OMEGA)
    assert result.regime == "rest"
    assert result.lyapunov == -math.inf
    assert result.n_impacts == 0 and np.all(result.strobe_theta == 0.0)


def test_a_block_that_comes_to_rest_inside_the_window_rests_for_good():
    # tilted, well below the uplift threshold: it rocks, chatters down and cannot start again
    settings = ClassifySettings(transient=1.0, window=60.0, early_stop=False)
    forced = classify_cell(settings, A_h=0.3, A_v=0.0, e=0.912, Omega=OMEGA, theta0=0.3)
    assert forced.regime == "rest"
    assert forced.n_impacts > 0 and "forcing periods" in forced.reason
    free = classify_cell(settings, A_h=0.0, A_v=0.0, e=0.912, Omega=OMEGA, theta0=0.3)
    assert free.regime == "rest" and "without excitation" in free.reason
    # the early stop sees the block stay down for a forcing period and stops there, at rest
    early = classify_cell(ClassifySettings(transient=1.0, window=60.0), A_h=0.3, A_v=0.0, e=0.912, Omega=OMEGA,
                          theta0=0.3)
    assert early.regime == "rest" and early.t_stopped < 61.0 and early.n_impacts == forced.n_impacts


def test_damped_horizontal_one_one_orbit_obeys_the_sum_rule():
    result = classify_cell(ClassifySettings(early_stop=False), A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA)
    assert (result.regime, result.period, result.impacts_per_period, result.mode) == ("periodic", 1, 2, "(1, 1)")
    impacts_per_tau = result.impacts_per_period / (result.period * 2.0 * math.pi / OMEGA)
    expected = impacts_per_tau * math.log(0.912)
    assert expected == pytest.approx(-0.4606, abs=5e-5)
    assert abs(result.lyapunov - expected) <= 3.0 * result.lyapunov_stderr
    assert result.lyapunov_stderr < 0.05


def test_floquet_exponent_of_the_one_one_orbit_is_nu_ln_e():
    # complex multipliers: each exponent is half the sum rule 2 nu ln e, nu = 5 impacts per tau
    result = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, dtheta0=0.1)
    nu = 2.0 / (2.0 * math.pi / OMEGA)
    assert (result.regime, result.period, result.mode) == ("periodic", 1, "(1, 1)")
    assert result.lyapunov == pytest.approx(nu * math.log(0.912), abs=1e-6)
    mu_1 = complex(result.floquet_1_re, result.floquet_1_im)
    mu_2 = complex(result.floquet_2_re, result.floquet_2_im)
    assert mu_1 == pytest.approx(mu_2.conjugate(), abs=1e-9) and abs(mu_1.imag) > 0.1
    # |mu|^2 = det M = e^4: each impact's saltation matrix has determinant e^2, the smooth flow
    # between impacts preserves area (trace J = 0), and the orbit has two impacts per period
    assert abs(mu_1) ** 2 == pytest.approx(0.912 ** 4, rel=1e-9)
    assert result.t_stopped < 60.0 and result.lyapunov_stderr == 0.0


def test_damped_horizontal_multistability_at_A_h_5():
    # from rest: the (1, 3) orbit; continued from the A_h = 3 (1, 1) orbit: the (1, 1) orbit
    from_rest = classify_cell(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA)
    assert (from_rest.regime, from_rest.mode) == ("periodic", "(1, 3)")
    assert from_rest.lyapunov < -3.0 * from_rest.lyapunov_stderr
    theta, dtheta = 0.0, 0.0
    for A_h in (3.0, 3.5, 4.0, 4.5):
        run = simulate(A_h=A_h, A_v=0.0, e=0.912, Omega=OMEGA, t_end=100.0, strobe_from=90.0,
                       theta0=theta, dtheta0=dtheta)
        theta, dtheta = run.strobe_theta[-1], run.strobe_dtheta[-1]
    continued = classify_cell(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA, theta0=theta, dtheta0=dtheta)
    assert (continued.regime, continued.mode) == ("periodic", "(1, 1)")


def test_full_protocol_reports_the_minimal_period_of_a_spiral_onto_a_one_one_orbit():
    # from rest the strobes spiral onto the (1, 1) orbit with multipliers near the cube roots of
    # unity: over the whole window lag 3 shrinks first; the tail repeats at lag 1
    full = classify_cell(ClassifySettings(early_stop=False), A_h=4.75, A_v=0.9, e=0.912, Omega=OMEGA)
    early = classify_cell(A_h=4.75, A_v=0.9, e=0.912, Omega=OMEGA)
    assert (full.regime, full.period, full.mode) == ("periodic", 1, "(1, 1)")
    assert "minimal period" in full.reason and full.repeat_distance <= SETTINGS.period_tol
    assert (early.period, early.mode) == (full.period, full.mode)


def test_minimal_period_rule_keeps_a_genuine_period_three_orbit():
    # three distinct points 1e-4 apart (closer than converging_tol) that never shrink: period 3
    orbit = np.array([[0.1, 0.0], [0.1001, 0.0], [0.1, 0.0001]])
    result = classify(synthetic(np.tile(orbit, (170, 1)), impacts_per_cycle=2.0 / 3.0))
    assert (result.regime, result.period) == ("periodic", 3)


def test_slowly_contracting_period_eight_orbit_is_periodic():
    # A_h = 3, A_v = 2.3 (the paper's Fig. 18 cell): exponent near -0.02 per tau, residuals 1e-5 -> 4e-7
    result = classify_cell(ClassifySettings(early_stop=False), A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA)
    assert (result.regime, result.period) == ("periodic", 8)
    assert SETTINGS.period_tol < result.repeat_distance <= SETTINGS.converging_tol


def test_newton_confirms_the_slow_period_eight_orbit_long_before_it_converges():
    result = classify_cell(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA)
    assert (result.regime, result.period, result.mode) == ("periodic", 8, "(2, 8)")
    assert result.t_stopped < 600.0 and result.repeat_distance <= 1e-9
    moduli = sorted([abs(complex(result.floquet_1_re, result.floquet_1_im)),
                     abs(complex(result.floquet_2_re, result.floquet_2_im))])
    assert moduli[1] < 0.99
    # the orbit's exponent over 8 cycles, against the window estimate of the full protocol
    assert result.lyapunov == pytest.approx(math.log(moduli[1]) / (8 * 2 * math.pi / OMEGA), rel=1e-12)
    assert -0.03 < result.lyapunov < -0.01


def test_damped_chaotic_cell_is_chaotic_and_its_exponent_stable():
    # A_h = 4, A_v = 2.8 (the paper's Fig. 19 cell)
    base = classify_cell(A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA)
    tight = classify_cell(A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA, rtol=1e-12, atol=1e-14)
    long = classify_cell(ClassifySettings(window=600.0), A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA)
    for result in (base, tight, long):
        assert result.regime == "chaotic"
        assert result.zero_one_K >= SETTINGS.zero_one_chaotic
        assert result.lyapunov > 5.0 * result.lyapunov_stderr
    for other in (tight, long):
        assert abs(other.lyapunov - base.lyapunov) <= 3.0 * math.hypot(other.lyapunov_stderr, base.lyapunov_stderr)


def test_undamped_forced_cell_is_chaotic():
    result = classify_cell(A_h=3.0, A_v=0.0, e=1.0, Omega=OMEGA)
    assert result.regime == "chaotic"


def test_undamped_island_chain_is_quasi_periodic_not_periodic():
    # Start on the (1, 3) attractor of e = 0.99, then take e = 1: the orbit circles the elliptic
    # (1, 3) orbit in a chain of three islands; every third strobe point comes back near itself.
    attractor = simulate(A_h=5.0, A_v=0.0, e=0.99, Omega=OMEGA, t_end=2000.0, strobe_from=1990.0)
    result = classify_cell(A_h=5.0, A_v=0.0, e=1.0, Omega=OMEGA, theta0=attractor.strobe_theta[-1],
                           dtheta0=attractor.strobe_dtheta[-1])
    points = np.column_stack([result.strobe_theta, result.strobe_dtheta / OMEGA])
    third = np.max(np.abs(points[3:] - points[:-3]))
    first = np.max(np.abs(points[1:] - points[:-1]))
    assert third < 0.1 * first  # an island chain of period 3 ...
    assert result.regime == "quasi_periodic"  # ... that does not repeat
    assert result.period == 0


def test_two_frequency_damped_response_is_quasi_periodic():
    result = classify_cell(A_h=3.0, A_v=1.0, e=0.912, Omega=OMEGA, Omega_v=OMEGA * 1.6180339887)
    assert result.regime == "quasi_periodic"
    assert result.lyapunov < 0.0


def test_overturning_cell():
    result = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=3.0)
    assert result.regime == "overturned"
    assert result.t_overturn > result.t_unstable > 0.0


def test_lift_off_cells_are_invalid():
    beyond = classify_cell(A_h=3.0, A_v=4.5, e=0.912, Omega=OMEGA)  # A_v psi = 1.10 > 1
    assert beyond.regime == "invalid"
    assert beyond.min_normal_force < 0.0
    # N < 0 right after the impact at tau 7.497, on the new pivot (docs/model.md §5): lift-off while rocking
    rocked_off = classify_cell(A_h=6.0, A_v=2.94, e=0.912, Omega=OMEGA)
    assert rocked_off.regime == "invalid" and rocked_off.status_code == STATUS_LIFTOFF
    assert rocked_off.t_liftoff == pytest.approx(7.49746, abs=1e-5)


def test_a_fall_is_overturned_not_invalid():
    # past the pivot and moving away when N reaches zero: the block falls (docs/model.md §5); at
    # Omega = 2 the first push tips it over (tau 3.5241, tests/kernel/test_contact.py), whatever the method
    fell = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=2.0)
    assert fell.regime == "overturned" and fell.status_code == STATUS_FELL
    assert fell.t_overturn == fell.t_liftoff and fell.t_unstable < fell.t_overturn


def test_the_classifier_decides_on_status_codes_not_on_their_words():
    reworded = synthetic(np.tile([[0.1, 0.02]], (200, 1)), status="ran out of steps (reworded)")
    budget = dataclasses.replace(reworded, status_code=STATUS_MAX_STEPS)
    assert classify(budget, SETTINGS).regime == "undecided"
    assert classify(reworded, SETTINGS).regime == "periodic"


def test_exhausted_budget_is_undecided():
    result = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, max_steps=200)
    assert result.regime == "undecided"
    assert "max_steps" in result.reason


# --- the exponent's oracles --------------------------------------------------------------------------------

def test_free_undamped_rocking_exponent_tends_to_zero():
    # an integrable flow: tangent vectors grow linearly, lambda(T) ~ ln(T)/T
    rates = [simulate(A_h=0.0, A_v=0.0, e=1.0, Omega=OMEGA, theta0=0.5, t_end=T, lyapunov=True,
                      lyapunov_from=0.0).lyapunov for T in (3200.0, 12800.0)]
    assert 0.0 < rates[0] < 2.0 * math.log(3200.0) / 3200.0
    assert rates[1] < 0.5 * rates[0]


def _variational(A_h, A_v, e, side, t0, t1, state):
    """Flow of state and its 2x2 Jacobian from t0 to t1 on pivot ``side`` (scipy, rtol 1e-13)."""
    def f(tau, y):
        phi = PSI * (1.0 - side * y[0])
        h = A_h * math.sin(OMEGA * tau)
        g = 1.0 + A_v * PSI * math.sin(OMEGA * tau)
        slope = g * math.cos(phi) - side * PSI * h * math.sin(phi)
        jac = np.array([[0.0, 1.0], [slope, 0.0]])
        return np.concatenate([[y[1], -h * math.cos(phi) - side * g * math.sin(phi) / PSI],
                               (jac @ y[2:].reshape(2, 2)).ravel()])
    y0 = np.concatenate([state, np.eye(2).ravel()])
    sol = solve_ivp(f, (t0, t1), y0, method="DOP853", rtol=1e-13, atol=1e-15)
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


CELL = dict(A_h=3.0, A_v=0.5, e=0.912, theta0=0.05, dtheta0=0.0)


def _finite_difference_jacobian(T, step=1e-6):
    columns = []
    for k in range(2):
        ends = []
        for sign in (1.0, -1.0):
            x0 = np.array([CELL["theta0"], CELL["dtheta0"]])
            x0[k] += sign * step
            theta, dtheta, impacts, _, _ = reference_solution(CELL["A_h"], CELL["A_v"], CELL["e"], OMEGA, T,
                                                              theta0=x0[0], dtheta0=x0[1])
            assert impacts.size == 1
            ends.append(np.array([theta, dtheta]))
        columns.append((ends[0] - ends[1]) / (2.0 * step))
    return np.column_stack(columns)


def _one_impact_window():
    _, _, impacts, velocities, _ = reference_solution(CELL["A_h"], CELL["A_v"], CELL["e"], OMEGA, 2.0,
                                                      theta0=CELL["theta0"], dtheta0=CELL["dtheta0"])
    return impacts[0], velocities[0], 0.5 * (impacts[0] + impacts[1])


def test_saltation_matrix_against_two_nearby_trajectories():
    t_impact, v, T = _one_impact_window()
    A_h, A_v, e = CELL["A_h"], CELL["A_v"], CELL["e"]
    before_state, before = _variational(A_h, A_v, e, 1.0, 0.0, t_impact, [CELL["theta0"], CELL["dtheta0"]])
    assert before_state[0] == pytest.approx(0.0, abs=1e-10)
    h = A_h * math.sin(OMEGA * t_impact)
    g = 1.0 + A_v * PSI * math.sin(OMEGA * t_impact)
    a_old = -h * math.cos(PSI) - g * math.sin(PSI) / PSI   # Theta'' at Theta = 0 on the right corner
    a_new = -h * math.cos(PSI) + g * math.sin(PSI) / PSI   # ... and on the left one
    saltation = np.array([[e, 0.0], [(a_new - e * a_old) / v, e]])
    _, after = _variational(A_h, A_v, e, -1.0, t_impact, T, [0.0, e * v])
    predicted = after @ saltation @ before
    measured = _finite_difference_jacobian(T)
    assert np.allclose(predicted, measured, rtol=1e-6, atol=1e-6 * np.abs(measured).max())
    # without the saltation term the prediction is wrong by far more than that
    plain = after @ np.diag([e, e]) @ before
    assert not np.allclose(plain, measured, rtol=1e-2)


def test_kernel_tangent_growth_across_an_impact_matches_nearby_trajectories():
    # The kernel's exponent over [0, T] is (G(T) - G(t1)) / (T - t1), G the log growth of the tangent
    # vector (1, 1)/sqrt(2) and t1 the end of its first step. Fit (t1, G(t1)) to three end times
    # (one before the impact, two after) and ask the fourth to agree with the finite differences.
    t_impact, _, T_after = _one_impact_window()
    v0 = np.array([1.0, 1.0]) / math.sqrt(2.0)
    ends = [0.5 * t_impact, t_impact + 0.25 * (T_after - t_impact), t_impact + 0.6 * (T_after - t_impact), T_after]
    growth, rates = [], []
    for T in ends:
        growth.append(math.log(np.linalg.norm(_finite_difference_jacobian(T) @ v0)) if T > t_impact
                      else math.log(np.linalg.norm(_variational(CELL["A_h"], CELL["A_v"], CELL["e"], 1.0, 0.0, T,
                                                                [CELL["theta0"], 0.0])[1] @ v0)))
        rates.append(simulate(A_h=CELL["A_h"], A_v=CELL["A_v"], e=CELL["e"], Omega=OMEGA, theta0=CELL["theta0"],
                              t_end=T, lyapunov=True, lyapunov_from=0.0, rtol=1e-13, atol=1e-15).lyapunov)
    # rates_i t1 - G1 = rates_i T_i - G(T_i)
    matrix = np.array([[rate, -1.0] for rate in rates[:3]])
    rhs = np.array([rate * T - g for rate, T, g in zip(rates[:3], ends[:3], growth[:3])])
    (t1, g1), residual, _, _ = np.linalg.lstsq(matrix, rhs, rcond=None)
    assert 0.0 < t1 < 0.1   # a first step: at most a quarter forcing period
    assert rates[3] * (ends[3] - t1) == pytest.approx(growth[3] - g1, abs=1e-6)
    assert residual.size == 1 and math.sqrt(residual[0]) < 1e-6  # the three fitted ends agree too


# --- records, settings, re-classification -----------------------------------------------------------------

def test_record_has_exactly_the_record_fields_with_their_dtypes():
    record = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA).as_record()
    assert list(record) == list(RECORD_FIELDS)
    for name, (dtype, units, long_name) in RECORD_FIELDS.items():
        assert record[name].dtype == np.dtype(dtype), name
        assert units and long_name
    assert record["regime"] == REGIMES["periodic"]


def test_reclassify_reproduces_and_moves_with_the_thresholds():
    chaotic = classify(synthetic(logistic(), lyapunov=0.3, stderr=0.05)).as_record()
    periodic = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA).as_record()
    assert reclassify(chaotic) == REGIMES["chaotic"]
    assert reclassify(chaotic, ClassifySettings(lyapunov_sigmas=10.0)) == REGIMES["undecided"]
    assert reclassify(periodic, ClassifySettings(lyapunov_sigmas=100.0)) == REGIMES["periodic"]
    budget = Classification(regime="undecided", code=REGIMES["undecided"], reason="budget").as_record()
    assert reclassify(budget) == REGIMES["undecided"]
    with pytest.raises(ValueError, match="regime"):
        reclassify(dict(chaotic, regime=42))


def test_failed_classification_record():
    failed = Classification.failed("failed: RuntimeError: boom")
    record = failed.as_record()
    assert record["regime"] == REGIMES["failed"]
    assert failed.status == "failed: RuntimeError: boom"
    assert math.isnan(record["lyapunov"])


@pytest.mark.parametrize("field, value", [("window", 0.0), ("transient", -1.0), ("max_period", 0),
                                          ("converging_ratio", 1.0), ("zero_one_regular", 0.7),
                                          ("period_tol", math.nan), ("max_window", -1.0),
                                          ("max_period_extended", 0)])
def test_settings_reject_bad_values_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        ClassifySettings(**{field: value})


def test_classify_cell_refuses_the_window_keys_and_classify_a_short_run():
    with pytest.raises(ValueError, match="t_end"):
        classify_cell(A_h=3.0, t_end=50.0)
    short = simulate(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=100.0)
    with pytest.raises(ValueError, match="transient"):
        classify(short)


def test_a_contracting_sequence_with_a_positive_exponent_is_not_a_converging_period():
    # the slow-convergence rule describes an attracting orbit, whose exponent is negative
    k = np.arange(500)
    base = np.random.default_rng(5).normal(scale=0.05, size=(4, 2))
    points = base[k % 4] + (1e-5 * (-0.99) ** (k // 4))[:, None]
    contracting = classify(synthetic(points, lyapunov=-0.02, stderr=0.005))
    positive = classify(synthetic(points, lyapunov=0.3, stderr=0.01))
    assert (contracting.regime, contracting.period) == ("periodic", 4)
    assert positive.regime != "periodic"


def test_banded_sequence_with_a_positive_exponent_is_chaotic_in_bands():
    # four bands visited in turn (the logistic map at r = 3.58 beyond its cascade)
    x, out = 0.3, []
    for i in range(1500):
        x = 3.58 * x * (1.0 - x)
        if i >= 1000:
            out.append(x)
    points = 0.05 * np.column_stack([out, np.roll(out, 1)])
    banded = classify(synthetic(points, lyapunov=0.1, stderr=0.01))
    assert (banded.regime, banded.bands) == ("chaotic", 4)
    assert banded.zero_one_K < SETTINGS.zero_one_chaotic <= banded.zero_one_K_bands
    assert "4 bands" in banded.reason
    # the same sequence with a zero exponent is not made chaotic by its bands
    assert classify(synthetic(points, lyapunov=0.001, stderr=0.01)).regime != "chaotic"
    record = banded.as_record()
    assert reclassify(record) == REGIMES["chaotic"]
    assert reclassify({**record, "zero_one_K_bands": 0.1}) == REGIMES["undecided"]


def test_window_extension_is_off_at_max_window_and_never_for_a_budget():
    off = classify_cell(ClassifySettings(max_window=0.0, early_stop=False), A_h=4.4, A_v=0.9, e=0.912, Omega=OMEGA)
    assert (off.regime, off.window) == ("undecided", 200.0)
    budget = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA, max_steps=200)
    assert (budget.regime, budget.window) == ("undecided", 200.0)   # not run again: the budget decides
    assert "a run to tau" not in budget.reason


def test_a_fall_after_the_window_leaves_an_extended_cell_undecided(monkeypatch):
    import rocksweep.cell
    from rocksweep.analysis.classify import _extend_window

    undecided = classify(synthetic(rotation(0.3819660), lyapunov=0.5, stderr=0.05, e=1.0))
    assert undecided.regime == "undecided"
    fell = synthetic(rotation(0.3819660), state="overturned", status="fell")
    monkeypatch.setattr(rocksweep.cell, "simulate", lambda **kwargs: fell)
    extended = _extend_window(undecided, SETTINGS, dict(A_h=3.0, Omega=OMEGA))
    assert extended.regime == "undecided" and extended.window == undecided.window
    assert "a run to tau 1200 ended: fell" in extended.reason


def test_settings_as_attributes_are_flat_numbers():
    attributes = SETTINGS.as_attributes()
    assert attributes["classify_period_tol"] == SETTINGS.period_tol
    assert attributes["classify_lyapunov"] == 1


def test_classify_cell_points_a_classifier_setting_to_classify_settings():
    with pytest.raises(TypeError, match=r"`transient` is a classifier setting.*ClassifySettings\(transient=900\)"):
        classify_cell(A_h=3.0, transient=900)
    with pytest.raises(TypeError, match=r"unknown cell keyword `Omega_h` \(got Omega_h=15.0\).*A_h"):
        classify_cell(A_h=3.0, Omega_h=15.0)
