"""The analytically summed chattering tail (rocksweep.kernel.impact) against the impacts followed
one by one with scipy, on a forced cell where Theta''(0) changes over the tail."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rocksweep.cell import parameter_vector
from rocksweep.kernel import impact
from tests.reference import pivot_equation

PSI = math.atan(0.25)
# the grazing cell of benchmarks/_cases.py; at TAU0 both sides pull the block back, one weakly
# (Theta''(0) = -0.365 there on the left), and that changes by 34 times itself per unit tau
A_H, E, OMEGA = 1.03, 0.912, 15.708
TAU0 = 0.157
PAR = parameter_vector(A_H, 0.0, E, OMEGA, OMEGA, 0.0, 0.0, PSI)


def excursions_followed(tau0, speed, new_side, stop_below=1e-5):
    """The accumulation time after an impact at tau0 with post-impact ``speed`` onto ``new_side``:
    each excursion integrated by solve_ivp (DOP853, rtol 1e-13) with its landing as a located
    event, the restitution law applied between them, until the speed is ``stop_below`` of the
    first; the frozen sum of what is left is then below 1e-20.

    Each excursion is integrated in its own scaled variables, s = (tau - tau_k) / V_k and
    Theta = V_k^2 X, so that it lasts ~ 1 and the event's absolute tolerance is relative; the
    time since tau0 is kept apart from tau0."""
    side = new_side
    elapsed = 0.0
    v = speed
    while v > stop_below * speed:
        f, _ = pivot_equation(side, A_H, 0.0, OMEGA, OMEGA, OMEGA * (tau0 + elapsed), 0.0, PSI)
        scale = v

        def scaled(s, x, f=f, scale=scale):
            return [x[1], f(scale * s, [scale * scale * x[0], scale * x[1]])[1]]

        def landing(s, x, side=side):
            return x[0]
        landing.terminal = True
        landing.direction = -side
        sol = solve_ivp(scaled, (0.0, 100.0), [0.0, side], method="DOP853", rtol=1e-13, atol=1e-20,
                        events=[landing])
        assert sol.status == 1, "an excursion did not land"
        elapsed += scale * float(sol.t_events[0][0])
        v = E * scale * abs(float(sol.y_events[0][0][1]))
        side = -side
    a_new = impact.micro_terms(tau0 + elapsed, 0.0, side, PAR)[0]
    a_old = impact.micro_terms(tau0 + elapsed, 0.0, -side, PAR)[0]
    return tau0 + elapsed + impact.accumulation_time(0.0, v, E, a_new, a_old)


def summed(tau0, speed, new_side):
    """(frozen, drifting) accumulation times of the kernel's closed forms."""
    a_new, rate_new = impact.micro_terms(tau0, 0.0, new_side, PAR)[:2]
    a_old, rate_old = impact.micro_terms(tau0, 0.0, -new_side, PAR)[:2]
    return (impact.accumulation_time(tau0, speed, E, a_new, a_old),
            impact.drifting_accumulation_time(tau0, speed, E, a_new, a_old, rate_new, rate_old))


@pytest.mark.parametrize("new_side", [1.0, -1.0])
def test_the_drifting_tail_is_second_order_where_the_frozen_one_is_first(new_side):
    for side in (1.0, -1.0):
        assert impact.micro_terms(TAU0, 0.0, side, PAR)[0] < 0.0  # both sides restoring: it chatters
    errors = {}
    for speed in (3e-8, 1e-7, 3e-7):
        followed = excursions_followed(TAU0, speed, new_side)
        frozen, drifting = summed(TAU0, speed, new_side)
        errors[speed] = (frozen - followed, drifting - followed)
    # the frozen sum is off by ~ A' V^2 / A^3: 1e-11 at the smallest speed, growing as V^2
    assert abs(errors[3e-8][0]) > 1e-12
    assert errors[3e-7][0] / errors[3e-8][0] == pytest.approx(100.0, rel=0.05)
    # the drifting sum to 1e-14 at the speeds atol 1e-17 sums from (benchmarks/grazing_tail.py),
    # its error of the next order, ~ V^3 (a tenth of the frozen one's ratio for a third the speed)
    assert abs(errors[3e-8][1]) < 1e-14
    assert abs(errors[1e-7][1]) < 1e-3 * abs(errors[1e-7][0])
    assert abs(errors[3e-7][1]) < 1e-3 * abs(errors[3e-7][0])
    assert abs(errors[3e-7][1]) / abs(errors[1e-7][1]) == pytest.approx(27.0, rel=0.3)


DEFAULT_AMPLITUDE = impact.CHATTER_AMPLITUDE_PER_ATOL * 1e-12   # the summed amplitude at atol 1e-12


def fastest_summed(tau0, amplitude):
    """The largest post-impact speed whose excursions are below ``amplitude`` on both sides."""
    weakest = min(-impact.micro_terms(tau0, 0.0, side, PAR)[0] for side in (1.0, -1.0))
    return 0.99 * math.sqrt(2.0 * weakest * amplitude)


def test_the_drifting_tail_is_used_at_every_tolerance():
    speed, new_side = 1e-7, 1.0
    frozen, drifting = summed(TAU0, speed, new_side)
    extremes = np.array([math.inf, 0.0])
    for amplitude in (1e2 * DEFAULT_AMPLITUDE, DEFAULT_AMPLITUDE, 1e-2 * DEFAULT_AMPLITUDE):  # atol 1e-10 ... 1e-14
        assert impact.chatter_completes(TAU0, speed, E, PAR, new_side, amplitude, extremes.copy()) == drifting
    assert frozen != drifting


@pytest.mark.parametrize("new_side", [1.0, -1.0])
def test_at_the_default_tolerance_the_rest_time_is_the_drifting_sums(new_side):
    # the fastest sequence atol 1e-12 sums (8.5e-6): the frozen sum is 9e-7 off, the grazing cell's
    # 3.3e-6 over its four rests; following the rate leaves the second order, 7e-9
    speed = fastest_summed(TAU0, DEFAULT_AMPLITUDE)
    followed = excursions_followed(TAU0, speed, new_side)
    frozen, _ = summed(TAU0, speed, new_side)
    kernel = impact.chatter_completes(TAU0, speed, E, PAR, new_side, DEFAULT_AMPLITUDE, np.array([math.inf, 0.0]))
    assert abs(frozen - followed) > 5e-7
    assert abs(kernel - followed) < 1e-8
    assert abs(kernel - followed) < 2e-2 * abs(frozen - followed)


def test_a_tail_whose_pull_drifts_too_fast_for_first_order_is_followed():
    # where the weak side's pull is 0.08 and drifts by 80 times itself per tau, at excursions of
    # atol 1e-8 the rate moves the sum by more than DRIFT_TRUSTED_BELOW of itself: no sum
    tau0, amplitude = 0.127, 1e4 * DEFAULT_AMPLITUDE
    speed = fastest_summed(tau0, amplitude)
    frozen, drifting = summed(tau0, speed, 1.0)
    assert abs(drifting - frozen) > impact.DRIFT_TRUSTED_BELOW * (frozen - tau0)
    assert impact.chatter_completes(tau0, speed, E, PAR, 1.0, amplitude, np.array([math.inf, 0.0])) == -1.0
    # and at the default's (a hundredth the speed, the drift's share a hundredth: 1.5e-2) it is summed
    slower = fastest_summed(tau0, DEFAULT_AMPLITUDE)
    assert impact.chatter_completes(tau0, slower, E, PAR, 1.0, DEFAULT_AMPLITUDE,
                                    np.array([math.inf, 0.0])) == summed(tau0, slower, 1.0)[1]
