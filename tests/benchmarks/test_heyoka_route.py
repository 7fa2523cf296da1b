"""The heyoka.py route of the benchmarks (``benchmarks/_heyoka_route.py``) against closed forms.

Skipped where heyoka is not installed (it is the optional ``bench`` extra; CI has it not).
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("heyoka")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import _heyoka_route  # noqa: E402
from _cases import CASES_BY_NAME, PAPER_PSI, exact_free_rocking  # noqa: E402


@pytest.mark.parametrize("tol, fp_type, agreement", [(1e-15, float, 1e-12), (1e-18, np.longdouble, 1e-13)])
def test_free_rocking_impacts_and_state_match_the_exact_answer(tol, fp_type, agreement):
    case = CASES_BY_NAME["free_rocking"]
    horizon = 4 * case.extra["period"]
    theta, dtheta, times, velocities = exact_free_rocking(case, horizon)
    cell = _heyoka_route.Cell(psi=PAPER_PSI, **case.params)
    run = _heyoka_route.route(tol, False, fp_type).integrate(cell, case.theta0, case.dtheta0, horizon)
    assert not run.failed
    assert run.impact_times.size == len(times)
    assert np.max(np.abs(run.impact_times.astype(float) - times)) < agreement
    assert np.max(np.abs(run.impact_velocities.astype(float) - velocities)) < agreement
    assert abs(run.theta - theta) < agreement and abs(run.dtheta - dtheta) < agreement


def test_periodic_orbit_exponent_is_the_impact_rate_times_log_e():
    # the (1, 1) orbit has complex multipliers: both exponents equal nu ln e (docs/model.md §6)
    case = CASES_BY_NAME["periodic"]
    cell = _heyoka_route.Cell(psi=PAPER_PSI, **case.params)
    run = _heyoka_route.route(1e-12, True).integrate(cell, case.theta0, case.dtheta0, 200.0, lyapunov_from=100.0)
    rate = np.sum(run.impact_times > 100.0) / 100.0
    assert run.lyapunov == pytest.approx(rate * math.log(case.params["e"]), rel=1e-2)


def test_grazing_cell_chatters_to_rest_and_lifts_again_as_the_scipy_route_does():
    import _scipy_route

    case = CASES_BY_NAME["grazing"]
    cell = _heyoka_route.Cell(psi=PAPER_PSI, **case.params)
    run = _heyoka_route.route(1e-12).integrate(cell, 0.0, 0.0, case.horizon)
    ref = _scipy_route.integrate(_scipy_route.Cell(psi=PAPER_PSI, **case.params), 0.0, 0.0, case.horizon)
    assert not run.failed
    # lifts on either side twice a forcing cycle, chatters back to rest each time
    assert len(run.rest_times) == len(ref.rest_times) == 5
    assert np.max(np.abs(np.array(run.rest_times) - np.array(ref.rest_times, dtype=float))) < 1e-9
    assert run.impact_times.size == ref.impact_times.size
    assert np.min(np.abs(run.impact_velocities.astype(float))) < 1e-8  # down to the velocity floor


def test_overturn_stops_the_run():
    cell = _heyoka_route.Cell(A_h=0.0, A_v=0.0, e=0.912, Omega=15.708, psi=PAPER_PSI)
    run = _heyoka_route.route(1e-10).integrate(cell, 1.01, 0.0, 50.0)  # past the pivot: it falls
    assert run.failed == "overturned" and 0.0 < run.t_overturn < 50.0


@pytest.mark.parametrize("key, value, message", [
    ("e", 1.5, "`e` must be in [0, 1] (got 1.5)"),
    ("A_h", math.nan, "`A_h` must be finite (got nan)"),
    ("psi", 2.0, "`psi` must be in (0, pi/2) (got 2.0)"),
])
def test_bad_cell_parameters_name_the_key_and_value(key, value, message):
    params = {**dict(A_h=3.0, A_v=0.0, e=0.912, Omega=15.708, psi=PAPER_PSI), key: value}
    with pytest.raises(ValueError) as raised:
        _heyoka_route.Cell(**params)
    assert str(raised.value) == message


def test_bad_tolerance_names_the_value():
    with pytest.raises(ValueError, match=r"`tol` must be a positive finite number \(got -1.0\)"):
        _heyoka_route.Route(-1.0)
