"""rocksweep.analysis.divergence: the renormalised two-trajectory rate on linear maps whose rate is
known, the restart of a cell from a state, and the two-trajectory exponent of the (1, 1) orbit,
whose exponent is nu ln e (docs/model.md §6)."""
import math

import numpy as np
import pytest

from rocksweep import simulate
from rocksweep.analysis.divergence import (divergence_slope, divergence_time, perturbed_restarts,
                                           predicted_divergence_time, restart_cell, separation_rate,
                                           two_trajectory_exponent)

OMEGA = 15.708


def linear(matrix):
    matrix = np.asarray(matrix, dtype=float)
    return lambda x, k: matrix @ x


def test_a_diagonal_map_stretches_along_its_axis_at_the_log_of_its_eigenvalue():
    # from the fixed point 0 (a trajectory that grows as 2^k would swallow d0 in its rounding)
    rate = separation_rate(linear([[2.0, 0.0], [0.0, 0.5]]), np.zeros(2), 1e-6, 50, 1.0)
    assert rate == pytest.approx(math.log(2.0), rel=1e-12)
    # along the contracting axis the separation shrinks at ln 0.5, per unit of step_time
    rate = separation_rate(linear([[2.0, 0.0], [0.0, 0.5]]), np.zeros(2), 1e-6, 50, 0.25, offset=(0.0, 1.0))
    assert rate == pytest.approx(math.log(0.5) / 0.25, rel=1e-12)


def test_the_cat_map_separation_turns_onto_the_unstable_direction():
    # Arnold's cat map: eigenvalues (3 +- sqrt 5)/2; a separation started off the unstable direction
    # turns onto it, so the rate tends to ln((3 + sqrt 5)/2) with an error bounded by a constant / steps
    expected = math.log((3.0 + math.sqrt(5.0)) / 2.0)
    short = separation_rate(linear([[2.0, 1.0], [1.0, 1.0]]), np.zeros(2), 1e-8, 20, 1.0, offset=(0.0, 1.0))
    long = separation_rate(linear([[2.0, 1.0], [1.0, 1.0]]), np.zeros(2), 1e-8, 400, 1.0, offset=(0.0, 1.0))
    assert abs(long - expected) < 1e-2
    assert abs(long - expected) < abs(short - expected)


def test_a_rotation_keeps_the_separation_and_a_collapse_gives_minus_infinity():
    angle = 0.7
    rotation = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    assert abs(separation_rate(linear(rotation), np.array([1.0, 0.0]), 1e-6, 100, 1.0)) < 1e-9
    assert separation_rate(linear([[0.0, 0.0], [0.0, 0.0]]), np.ones(2), 1e-6, 10, 1.0) == -math.inf


def test_a_trajectory_that_leaves_the_model_gives_nan_and_bad_arguments_are_named():
    assert math.isnan(separation_rate(lambda x, k: None if k == 3 else x, np.zeros(2), 1e-6, 10, 1.0))
    for kwargs, message in ((dict(d0=0.0), "`d0` must be a finite number > 0 (got 0.0)"),
                            (dict(steps=0), "`steps` must be an integer >= 1 (got 0)"),
                            (dict(step_time=math.inf), "`step_time` must be a finite number > 0 (got inf)"),
                            (dict(offset=(0.0, 0.0)), "`offset` must be a nonzero vector")):
        arguments = {**dict(d0=1e-6, steps=5, step_time=1.0), **kwargs}
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
            separation_rate(linear(np.eye(2)), np.zeros(2), **arguments)


def test_a_restart_from_the_state_continues_the_run():
    # two incommensurate frequencies and nonzero phases: both phases must be advanced, each at its own rate
    cell = dict(A_h=3.0, A_v=0.5, e=0.912, Omega=OMEGA, Omega_v=1.3 * OMEGA, Phi_h=0.4, Phi_v=1.1, theta0=0.05)
    tau0, t_end = 20.3, 50.0
    whole = simulate(t_end=t_end, t_eval=np.array([tau0, t_end]), **cell)
    restarted = simulate(t_end=t_end - tau0, t_eval=np.array([t_end - tau0]),
                         **restart_cell(cell, tau0, whole.theta[0], whole.dtheta[0]))
    assert whole.state == restarted.state == "rocking"
    assert restarted.theta[0] == pytest.approx(whole.theta[1], abs=1e-7)
    assert restarted.dtheta[0] == pytest.approx(whole.dtheta[1], abs=1e-6)
    phases = restart_cell(dict(Omega=2.0), 10.0, 0.0, 0.0)
    assert phases["Phi_h"] == pytest.approx(20.0 % (2 * math.pi)) and phases["Phi_v"] == phases["Phi_h"]


def test_two_trajectory_exponent_of_the_1_1_orbit_is_nu_ln_e():
    # A_h = 3, e = 0.912: the symmetric (1, 1) orbit, two impacts per forcing period and complex
    # multipliers, so that both exponents are nu ln e with nu = 2 Omega / (2 pi) impacts per tau
    expected = 2.0 * OMEGA / (2.0 * math.pi) * math.log(0.912)
    exponent = two_trajectory_exponent(dict(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA), 1e-6, 100.0, 200.0)
    assert exponent == pytest.approx(expected, abs=5e-3)


def test_a_cell_that_falls_gives_nan_and_one_that_comes_to_rest_minus_infinity():
    # Omega = 2: at tau = 2 the block rocks past its pivot (|Theta| 2.2) and falls by tau 3.6
    assert math.isnan(two_trajectory_exponent(dict(A_h=3.0, A_v=0.0, e=0.912, Omega=2.0), 1e-6, 2.0, 20.0))
    # from rest, the copy tilted by 1e-6 comes to rest within the first period and lifts off with
    # the block that never moved, at a time set by the forcing alone: the separation is erased
    assert two_trajectory_exponent(dict(A_h=3.0, A_v=0.0, e=0.912, Omega=2.0), 1e-6, 0.0, 20.0) == -math.inf


def test_divergence_time_of_an_exponential_separation():
    t = np.linspace(0.0, 40.0, 40001)
    lam, delta0 = 0.8, 1e-8
    b = delta0 * np.exp(lam * t)
    expected = predicted_divergence_time(delta0, 0.1, lam)
    assert expected == pytest.approx(math.log(0.1 / delta0) / lam)
    assert divergence_time(t, np.zeros_like(t), b, 0.1) == pytest.approx(expected, abs=1e-3)
    assert math.isnan(divergence_time(t, np.zeros_like(t), np.full_like(t, 1e-3), 0.1))   # never
    gone = np.where(t < 5.0, 0.0, np.nan)                                              # left the model at 5
    assert divergence_time(t, np.zeros_like(t), gone, 0.1) == pytest.approx(5.0, abs=1e-3)
    assert math.isnan(predicted_divergence_time(delta0, 0.1, -0.2))


def test_the_divergence_slope_of_exact_times_is_one_over_the_exponent():
    lam, deltas = 0.8, [1e-12, 1e-10, 1e-8, 1e-6]
    times = [1.5 + math.log(0.1 / d) / lam for d in deltas]
    slope, error = divergence_slope(deltas, times, 0.1)
    assert slope == pytest.approx(1.0 / lam, rel=1e-10) and error < 1e-8
    with pytest.raises(ValueError, match="need three or more"):
        divergence_slope(deltas[:2], times[:2], 0.1)


def test_perturbations_of_a_stable_orbit_never_diverge_and_shrink():
    cell = dict(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA)
    reference = simulate(t_end=100.0, t_eval=np.array([100.0]), **cell)
    t = np.linspace(0.0, 20.0, 2001)
    times, separations = perturbed_restarts(cell, 100.0, reference.theta[0], reference.dtheta[0], [1e-6, 1e-4], t, 0.1)
    assert all(math.isnan(time) for time in times)
    for delta0, separation in zip((1e-6, 1e-4), separations):
        assert separation[0] == pytest.approx(delta0, rel=1e-6)
        assert separation[-100:].max() < 1e-2 * delta0          # exp(-0.46 * 20) ~ 1e-4
