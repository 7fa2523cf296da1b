"""The curvature screen's bounds on a Taylor step (``contact.curvature_coefficients``,
``contact.phase_bound``, ``contact.screen_curvatures``): with the angle's factors at their global
bounds they are at least ``contact.force_curvature_bounds`` (the DOP853 path's, unchanged), and
with the angle bounded on the step they still bound |N''| and |F''| on real Taylor steps, read
densely from the forces' own series."""
import math

import numpy as np
import pytest

from rocksweep.cell import parameter_vector
from rocksweep.kernel import contact, polynomial, taylor

PSI = math.atan(0.25)
OMEGA = 15.708


def test_the_run_coefficients_at_the_global_angle_bounds_are_the_old_bounds_or_above():
    rng = np.random.default_rng(4)
    for _ in range(500):
        par = parameter_vector(rng.uniform(0.0, 8.0) * (rng.random() < 0.8),
                               rng.uniform(-3.0, 12.0) * (rng.random() < 0.7), 0.9, rng.uniform(1.0, 30.0),
                               rng.uniform(1.0, 30.0), 0.0, 0.0, rng.uniform(0.05, 0.6))
        coefficients = contact.curvature_coefficients(par)
        for v_max in (0.0, 1e-3, 0.1, 1.0, 3.0, 10.0):
            old = contact.force_curvature_bounds(par, v_max)
            # phi_max >= 1: |sin cos| <= 1/2 and sin^2 <= 1, the old bound's factors
            new = contact.screen_curvatures(*coefficients, v_max, 1.0 + rng.uniform(0.0, 2.0))
            for a, b in zip(old, new):
                assert a <= b <= a * (1.0 + 1e-11)



@pytest.mark.parametrize("A_h, A_v", [(3.0, 0.0), (3.0, 2.3), (0.0, 0.0), (6.0, 2.2), (2.0, 3.9), (1.03, 0.0)])
def test_the_step_bounds_hold_on_real_taylor_steps(A_h, A_v):
    rng = np.random.default_rng(int(10 * A_h + 100 * A_v))
    order = taylor.order_for(1e-10)
    x = np.linspace(0.0, 1.0, 2001)
    tightest = 0.0
    for _ in range(200):
        par = parameter_vector(A_h, A_v, 0.9, OMEGA, OMEGA * rng.choice([1.0, 1.3]), rng.uniform(0, 6),
                               rng.uniform(0, 6), PSI)
        theta = rng.uniform(-0.4, 0.4) if rng.random() < 0.8 else rng.uniform(-1.0, 1.0)
        dtheta = rng.uniform(-2.0, 2.0)
        side = 1.0 if theta > 0.0 or (theta == 0.0 and dtheta > 0.0) else -1.0
        rows = taylor.workspace(order)
        h_max = 1.0 if A_h == A_v == 0.0 else 0.1
        h = min(taylor.series(rng.uniform(0.0, 50.0), np.array([theta, dtheta]), side, par, 2, order, rows), h_max)
        state = np.zeros((2, order + 1))
        y_new = np.zeros(2)
        taylor.to_polynomial(rows, 2, order, h, state, y_new)
        v_max = max(abs(dtheta), abs(y_new[1])) + 0.5 * h * contact.acceleration_bound(par)
        forces = np.zeros((2, order + 1))
        taylor.force_series(rows, side, par, order, h, forces)
        phi_max = contact.phase_bound(PSI, side, theta, v_max * h)
        curv_normal, curv_friction = contact.screen_curvatures(*contact.curvature_coefficients(par), v_max, phi_max)
        n2 = np.abs([polynomial.poly_curvature(forces, 0, xi) for xi in x]).max() / h ** 2
        f2 = np.abs([polynomial.poly_curvature(forces, 1, xi) for xi in x]).max() / h ** 2
        assert n2 <= curv_normal and f2 <= curv_friction
        tightest = max(tightest, n2 / curv_normal, f2 / curv_friction)
    assert tightest > 0.1  # not vacuous: some step comes within a factor of 10 of the bound
