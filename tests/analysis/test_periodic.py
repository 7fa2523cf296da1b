"""Early stop (rocksweep.analysis.periodic and classify_cell's early_stop): the online candidate test, Newton
on the n-th return map, Floquet multipliers, and labels identical to the paper's full protocol."""
import math

import numpy as np
import pytest

import rocksweep
from rocksweep import ClassifySettings, classify_cell
from rocksweep.analysis import periodic
from rocksweep.analysis.periodic import minimal_period, newton_orbit, orbit_run
from rocksweep.status import STATUS_CANDIDATE, STATUS_PERIODIC_CONFIRMED

OMEGA = 15.708
PERIOD = 2 * math.pi / OMEGA
FULL = ClassifySettings(early_stop=False)


def test_the_online_test_only_reads_the_strobe_points():
    # armed or not, the trajectory up to the candidate is the same, to the bit
    plain = rocksweep.simulate(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, strobe_from=0.0)
    armed = rocksweep.simulate(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, periodic_candidates=64)
    assert armed.status_code == STATUS_CANDIDATE and armed.candidate_period in (3, 6)
    k = armed.candidate_strobe
    assert np.array_equal(plain.strobe_theta[:k + 1], armed.strobe_theta[:k + 1])
    before = plain.impact_times < armed.t_final
    assert np.array_equal(plain.impact_times[before], armed.impact_times)
    assert (armed.theta_final, armed.dtheta_final) == (armed.strobe_theta[k], armed.strobe_dtheta[k])
    assert np.all(np.isnan(armed.strobe_theta[k + 1:]))


def test_chaotic_cells_raise_no_candidate():
    for kw in (dict(A_h=4.0, A_v=2.8, e=0.912), dict(A_h=2.0, A_v=0.0, e=1.0)):
        r = rocksweep.simulate(Omega=OMEGA, t_end=800.0, periodic_candidates=64, **kw)
        assert r.candidate_period == 0 and r.status_code == 0


def test_newton_finds_the_one_three_orbit_and_its_multipliers():
    r = rocksweep.simulate(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, periodic_candidates=64)
    cell = orbit_run(r)
    orbit = newton_orbit(cell, r.strobe_times[r.candidate_strobe], np.array([r.theta_final, r.dtheta_final]),
                         r.candidate_period)
    assert orbit.confirmed and orbit.period == 3 and orbit.impacts_per_period == 2
    assert orbit.residual <= 1e-9
    # the periodic point is a fixed point of P^3 to the integration's noise: run it once more
    from rocksweep.analysis.periodic import _return_map
    end, monodromy, _, _ = _return_map(cell, orbit.tau0, orbit.points[0], 3)
    assert np.max(np.abs(end - orbit.points[0])) < 1e-10
    assert np.allclose(np.sort_complex(np.linalg.eigvals(monodromy)), np.sort_complex(orbit.multipliers), atol=1e-8)
    # det M = e^4 (two impacts in the three cycles) whatever the orbit
    assert np.prod(orbit.multipliers).real == pytest.approx(0.912 ** 4, rel=1e-7)


def test_the_monodromy_matrix_matches_finite_differences_of_the_return_map():
    r = rocksweep.simulate(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA, t_end=800.0, periodic_candidates=64)
    cell = orbit_run(r)
    from rocksweep.analysis.periodic import _return_map
    tau0 = r.strobe_times[r.candidate_strobe]
    x = np.array([r.theta_final, r.dtheta_final])
    _, monodromy, _, _ = _return_map(cell, tau0, x, 3)
    eps = 1e-7
    columns = []
    for unit in (np.array([1.0, 0.0]), np.array([0.0, 1.0])):
        plus, _, _, _ = _return_map(cell, tau0, x + eps * unit, 3)
        minus, _, _, _ = _return_map(cell, tau0, x - eps * unit, 3)
        columns.append((plus - minus) / (2 * eps))
    assert np.allclose(monodromy, np.array(columns).T, rtol=1e-5, atol=1e-6)


def test_a_saddle_orbit_passed_near_is_rejected():
    # the (3, 2.3) cell's chaotic transient passes near a period-16 saddle orbit (|mu| ~ 11.6); which
    # saddle it passes, and when, depends on the integrator's rounding, so the test starts Newton
    # from the strobe point where one run passed it (DOP853, tau 293.999, strobe phase 0) with the
    # default method's kernel arguments
    r = rocksweep.simulate(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA, t_end=294.1, strobe_from=0.0)
    k = int(np.searchsorted(r.strobe_times, 293.99))
    passed = np.array([-0.00521547982629358, 0.07372236576723308])
    orbit = newton_orbit(orbit_run(r), r.strobe_times[k], passed, 16)
    assert orbit.converged and not orbit.confirmed
    assert np.max(np.abs(orbit.multipliers)) == pytest.approx(11.6478, abs=1e-3)
    assert np.max(np.abs(orbit.multipliers)) > 2.0 and "not attracting" in orbit.reason
    assert np.max(np.abs(orbit.points[0] - passed)) < 1e-5      # it was near the saddle


def test_minimal_period_of_a_repeated_cycle():
    cycle = np.array([[0.1, 0.2], [0.3, -0.1], [-0.2, 0.05]])
    assert minimal_period(np.vstack([cycle, cycle]), OMEGA) == 3
    assert minimal_period(cycle, OMEGA) == 3
    assert minimal_period(np.array([[0.1, 0.2]] * 4), OMEGA) == 1


def test_a_stopped_cell_reports_its_orbit_and_the_window_holds_its_cycle():
    stopped = classify_cell(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA)
    full = classify_cell(FULL, A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA)
    assert (stopped.regime, stopped.period, stopped.mode) == (full.regime, full.period, full.mode) == \
        ("periodic", 3, "(1, 3)")
    assert stopped.status_code == STATUS_PERIODIC_CONFIRMED and stopped.t_stopped < 100.0
    assert math.isnan(full.t_stopped)
    # the window's strobe points are the cycle's, in phase with the full protocol's
    assert stopped.strobe_theta.shape == full.strobe_theta.shape
    assert np.max(np.abs(stopped.strobe_theta - full.strobe_theta)) < 1e-8
    # the exponent: exact from the multipliers, within the full protocol's window estimate
    assert abs(stopped.lyapunov - full.lyapunov) <= 3.0 * full.lyapunov_stderr
    assert stopped.lyapunov == pytest.approx(
        math.log(abs(complex(stopped.floquet_1_re, stopped.floquet_1_im))) / (3 * PERIOD), rel=1e-12)
    assert (stopped.periodic_theta, stopped.periodic_dtheta) == tuple(stopped.orbit.points[0])


def test_an_orbit_through_rest_is_superstable_and_stops_at_once():
    # the chattering cell near the uplift threshold: it rests once a cycle, and forgets perturbations
    stopped = classify_cell(A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA)
    full = classify_cell(FULL, A_h=1.03, A_v=0.0, e=0.912, Omega=OMEGA)
    assert (stopped.regime, stopped.period, stopped.mode) == (full.regime, full.period, full.mode)
    assert stopped.orbit.through_rest and stopped.lyapunov == -math.inf == full.lyapunov
    assert stopped.t_stopped < 5.0


def test_rejected_candidates_fall_back_to_the_full_protocol(monkeypatch):
    calls = []

    def reject(cell, tau0, x0, n):
        calls.append(tau0)
        orbit = periodic._failed(n, tau0, x0, 1, "rejected by the test")
        return orbit
    monkeypatch.setattr(periodic, "newton_orbit", reject)
    result = classify_cell(A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA)
    full = classify_cell(FULL, A_h=3.0, A_v=0.0, e=0.912, Omega=OMEGA)
    # three candidates (each rerun arms the test after the last), each tried at its period's divisor first
    assert len(set(calls)) == 3 and calls == sorted(calls)
    assert (result.regime, result.period, result.lyapunov) == (full.regime, full.period, full.lyapunov)
    assert math.isnan(result.t_stopped)


PAPER_STANDARD_JOB = """
schema_version = 1
name = "early-stop-check"
[block]
B = 1.0
H = 4.0
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = { values = [1.03, 2.0, 3.0, 4.0, 5.0] }
A_v = { values = [0.0, 1.0, 1.7, 2.3, 2.8] }
[settings]
transient = 600.0
window = 200.0
[output]
lyapunov = true
strobe_points = 16
"""


@pytest.mark.slow
def test_labels_equal_the_full_protocol_on_every_cell_of_a_paper_standard_job(tmp_path):
    # through the sweep and the atlas, both ways: rest, chattering, P1, P2, P3, P8 and chaos among the cells
    from rocksweep.sweep import engine as sweep
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.jobspec import parse_job
    from rocksweep.regimes import REGIMES

    full_text = PAPER_STANDARD_JOB.replace("window = 200.0", "window = 200.0\nearly_stop = false")
    sweep.run(parse_job(PAPER_STANDARD_JOB), out=tmp_path / "early.nc", comm=None, progress=False)
    sweep.run(parse_job(full_text), out=tmp_path / "full.nc", comm=None, progress=False)
    early, full = open_atlas(tmp_path / "early.nc"), open_atlas(tmp_path / "full.nc")
    try:
        assert np.array_equal(early["regime"].values, full["regime"].values)
        periodic_cells = full["regime"].values == REGIMES["periodic"]
        assert periodic_cells.sum() >= 15 and (full["regime"].values == REGIMES["chaotic"]).any()
        assert np.array_equal(early["period"].values[periodic_cells], full["period"].values[periodic_cells])
        stopped = np.isfinite(early["t_stopped"].values)
        assert stopped.sum() >= 12 and not np.isfinite(full["t_stopped"].values).any()
        # the kept strobe points of a stopped cell are its cycle's: the full protocol's, to the orbit's convergence
        both = stopped & periodic_cells & (full["repeat_distance"].values < 1e-9)
        gap = np.abs(early["strobe_theta"].values[both] - full["strobe_theta"].values[both])
        assert both.sum() >= 8 and np.nanmax(gap) < 1e-7
        import json

        assert json.loads(early.attrs["rocksweep_job_canonical"])["settings"]["early_stop"] is True
        assert json.loads(full.attrs["rocksweep_job_canonical"])["settings"]["early_stop"] is False
    finally:
        early.close()
        full.close()


def test_the_early_stop_with_a_short_window_finds_the_paper_window_attractor():
    # (2, 2) with the small job's short window (100 + 50): Newton confirms the P2 orbit that the
    # paper-standard window (600-800) sees, at every tolerance and with either method, while the full
    # protocol on the short window depends on where the transient is at tau 100 (it read P4 with
    # DOP853 at rtol 1e-9 before the event search changed, undecided after)
    short = dict(transient=100.0, window=50.0)
    for method in ("taylor", "dop853"):
        for rtol in (1e-9, 1e-10, 1e-11):
            kw = dict(A_h=2.0, A_v=2.0, e=0.912, Omega=OMEGA, rtol=rtol, atol=rtol / 100, method=method)
            early = classify_cell(ClassifySettings(**short), **kw)
            assert early.period == 2 and early.orbit is not None and early.orbit.confirmed
    assert classify_cell(FULL, A_h=2.0, A_v=2.0, e=0.912, Omega=OMEGA).period == 2


def test_early_stop_false_in_a_job_runs_the_full_protocol():
    from rocksweep.jobspec import default_job_text, parse_job

    SMALL_JOB_TEXT = default_job_text()

    text = SMALL_JOB_TEXT.replace("[settings]", "[settings]\nearly_stop = false")
    assert "early_stop = false" in text
    assert parse_job(text).classify_settings().early_stop is False
    assert parse_job(SMALL_JOB_TEXT).classify_settings().early_stop is True


@pytest.mark.slow
def test_a_rest_that_hangs_on_a_chattering_sequence_is_not_trusted():
    # (0.5, 2.5): near the uplift threshold with vertical excitation, the block chatters, rests now
    # and then, and the strobe points never settle (the full protocol: P64 by its convergence rule).
    # An orbit through rest found near tau 4 is not robust to 1e-5 perturbations: no early stop.
    kw = dict(A_h=0.5, A_v=2.5, e=0.912, Omega=OMEGA)
    stopped = classify_cell(**kw)
    full = classify_cell(FULL, **kw)
    assert math.isnan(stopped.t_stopped)
    assert (stopped.regime, stopped.period) == (full.regime, full.period)


@pytest.mark.parametrize("A_h, A_v", [(0.9, 0.9), (0.5, 2.58)])
def test_an_orbit_through_rest_between_strobes_does_not_stop_the_cell(A_h, A_v):
    # near the uplift threshold with vertical excitation: the cell's strobe points repeat to 1e-16
    # for a few cycles through a chattering rest, then drift; the full protocol finds no period
    stopped = classify_cell(A_h=A_h, A_v=A_v, e=0.912, Omega=OMEGA)
    full = classify_cell(FULL, A_h=A_h, A_v=A_v, e=0.912, Omega=OMEGA)
    assert math.isnan(stopped.t_stopped)
    assert (stopped.regime, stopped.period) == (full.regime, full.period)


@pytest.mark.parametrize("A_h,A_v,code,first", [(0.5, 2.8, 10, 1), (9.0 / 7.0, 1.4, 10, 2), (0.5, 2.1, 11, 1),
                                               (0.5, 0.0, 12, 0)])
def test_an_early_stops_status_text_is_remade_from_its_stored_record(A_h, A_v, code, first):
    """The atlas stores an early stop's status as its code and fields: the text remade from the
    record (at the stored dtypes) is the classifier's, and the words it had as free text."""
    from rocksweep.status import cell_status

    label = classify_cell(ClassifySettings(transient=100.0, window=40.0), A_h=A_h, A_v=A_v, e=0.912, psi=0.245)
    assert label.status_code == code and label.floquet_first == first
    assert cell_status(label.as_record()) == label.status
    if label.orbit is not None:   # a periodic orbit: the words of "periodic orbit {orbit.reason}"
        assert label.status == f"stopped early at tau {label.t_stopped:.6g}: periodic orbit {label.orbit.reason}"
        assert label.newton_steps == label.orbit.solve_iterations > 0
    else:
        assert label.status == (f"stopped early at tau {label.t_stopped:.6g}: at rest for good (no uplift over a "
                                "forcing period)")
