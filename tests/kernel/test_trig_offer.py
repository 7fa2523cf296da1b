"""A Taylor step's end hands its sines and cosines to the next step's series: the same numbers the
series would compute, so the same bits, and taken only where their arguments are the series' own."""
import math

import numpy as np
import pytest

from rocksweep.cell import parameter_vector
from rocksweep.kernel import dynamics, taylor

PSI = math.atan(0.25)
ORDER = taylor.order_for(1e-10)


def _par(A_h, A_v, omega_v=15.708, phi_h=0.0, phi_v=0.0):
    return parameter_vector(A_h, A_v, 0.912, 15.708, omega_v, phi_h, phi_v, PSI)


CELLS = {
    "in phase": _par(3.0, 2.3),
    "horizontal only": _par(3.0, 0.0),
    "vertical only, in phase": _par(0.0, 2.3),
    "vertical at its own frequency": _par(3.0, 2.3, omega_v=9.1),
    "vertical at its own phase": _par(3.0, 2.3, phi_v=0.4),
    "horizontal with a phase": _par(3.0, 2.3, phi_h=0.7, phi_v=0.7),
    "free rocking": _par(0.0, 0.0),
}


@pytest.mark.parametrize("name", list(CELLS))
def test_the_forces_with_their_trigonometry_are_contact_forces_to_the_bit(name):
    par = CELLS[name]
    rng = np.random.default_rng(5)
    for _ in range(3000):
        tau = rng.uniform(0.0, 2000.0)
        theta, dtheta = rng.uniform(-1.2, 1.2), rng.uniform(-3.0, 3.0)
        side = 1.0 if rng.random() < 0.5 else -1.0
        normal, friction, sin_h, cos_h, sin_phi, cos_phi = dynamics.contact_forces_and_trig(tau, theta, dtheta,
                                                                                            side, par)
        assert (normal, friction) == dynamics.contact_forces(tau, theta, dtheta, side, par)
        phi = PSI * (1.0 - side * theta)
        assert (sin_phi, cos_phi) == (math.sin(phi), math.cos(phi))
        if par[dynamics.I_A_H] != 0.0 or par[dynamics.I_IN_PHASE] != 0.0:
            angle = par[dynamics.I_OMEGA_H] * tau + par[dynamics.I_PHI_H]
            assert (sin_h, cos_h) == (math.sin(angle), math.cos(angle))


def _series_rows(par, tau0, y, side, offer=None):
    R = taylor.workspace(ORDER)
    if offer is not None:
        taylor.offer_trigonometry(R, *offer)
    taylor.series(tau0, y, side, par, y.size, ORDER, R)
    return R[:taylor.ROW_TRIG]


@pytest.mark.parametrize("name", [n for n in CELLS if CELLS[n][dynamics.I_PHI_H] == 0.0])
def test_a_series_given_the_end_of_the_last_step_has_the_bits_it_computes_itself(name):
    """The offer as the loop makes it (the forcing's angle only without a phase): the same rows,
    with and without the tangent."""
    par = CELLS[name]
    rng = np.random.default_rng(8)
    for _ in range(400):
        tau0 = rng.uniform(0.0, 2000.0)
        y = np.array([rng.uniform(-0.9, 0.9), rng.uniform(-2.0, 2.0), 0.3, -0.7][:2 if rng.random() < 0.5 else 4])
        side = 1.0 if y[0] > 0.0 else -1.0
        _, _, sin_h, cos_h, sin_phi, cos_phi = dynamics.contact_forces_and_trig(tau0, y[0], y[1], side, par)
        forcing_tau = tau0 if par[dynamics.I_A_H] != 0.0 else math.nan
        given = _series_rows(par, tau0, y, side, (forcing_tau, sin_h, cos_h, y[0], side, sin_phi, cos_phi))
        fresh = _series_rows(par, tau0, y, side)
        assert np.array_equal(given, fresh, equal_nan=True)


def test_the_series_takes_what_is_offered_only_where_the_arguments_are_its_own():
    """Numbers that are not the sines (so that taking them shows): taken at the offered tau, Theta
    and side, ignored when any differs."""
    par = CELLS["in phase"]
    y = np.array([0.05, 0.3])
    wrong = (0.25, 0.5, 0.125, 0.75)
    taken = _series_rows(par, 1.5, y, 1.0, (1.5, wrong[0], wrong[1], 0.05, 1.0, wrong[2], wrong[3]))
    fresh = _series_rows(par, 1.5, y, 1.0)
    assert taken[taylor.ROW_SIN, 0] == 0.125 and taken[taylor.ROW_COS, 0] == 0.75
    assert taken[taylor.ROW_H, 0] == par[dynamics.I_A_H] * 0.25
    for offer in [(1.5 + 1e-12, *wrong[:2], 0.05 + 1e-15, 1.0, *wrong[2:]),   # another tau, another Theta
                  (math.nan, *wrong[:2], 0.05, -1.0, *wrong[2:])]:            # none, the other pivot
        assert np.array_equal(_series_rows(par, 1.5, y, 1.0, offer), fresh, equal_nan=True)


def test_the_loop_offers_the_forcing_only_without_a_phase():
    """With a phase, Omega_h tau + Phi_h rounds once in the series (a fused multiply-add) and twice
    in the forces: those numbers differ, and the run must not offer them (its phi pair is still
    offered: side Theta is exact, so phi rounds alike)."""
    from rocksweep.kernel import loop
    from rocksweep.kernel.records import RUN

    for name, par in CELLS.items():
        runs = np.zeros(1, dtype=RUN)
        loop._settings(runs[0], par, 2, 10.0, 7.5, 1e-10, 1e-12, 6.0, False, loop.METHOD_TAYLOR, 0.004)
        expected = par[dynamics.I_A_H] != 0.0 and par[dynamics.I_PHI_H] == 0.0
        assert bool(runs[0]["offer_forcing"]) == expected, name


def test_with_a_phase_the_forces_angle_is_not_the_series_own():
    """Why the guard: offered anyway, the forces' sines with a phase move some series' bits."""
    par = CELLS["horizontal with a phase"]
    rng = np.random.default_rng(13)
    moved = 0
    for _ in range(200):
        tau0 = rng.uniform(0.0, 2000.0)
        y = np.array([0.05, 0.3])
        _, _, sin_h, cos_h, sin_phi, cos_phi = dynamics.contact_forces_and_trig(tau0, y[0], y[1], 1.0, par)
        given = _series_rows(par, tau0, y, 1.0, (tau0, sin_h, cos_h, y[0], 1.0, sin_phi, cos_phi))
        moved += not np.array_equal(given, _series_rows(par, tau0, y, 1.0), equal_nan=True)
    assert moved > 0
