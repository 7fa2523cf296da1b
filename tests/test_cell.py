"""The cell's paths to the kernel: ``simulate`` (every input checked), a checked cell run again, and
the sweep's cells made from a job's values checked once. They must give the same answers to the
bit, refuse what ``simulate`` refuses, and share no buffer a caller could change."""
import dataclasses
import math

import numpy as np
import pytest

import rocksweep
from rocksweep.analysis.classify import classify_cell
from rocksweep.cell import JobCells, Response, checked_cell, simulate
from rocksweep.jobspec import JobError, parse_job
from rocksweep.sweep.engine import CellRecipe
from rocksweep.validation import InvalidInput, classifier_run_problem
from rocksweep.settings import ClassifySettings

JOB = """
schema_version = 1
name = "cells"
[parameters]
Omega = 15.708
{parameters}
[grid]
A_h = [0.5, 3.0, 4.0]
{grid}
[settings]
transient = 30.0
window = 10.0
{settings}
"""


def job_cells(parameters="", grid="A_v = [0.0, 2.3, 4.5]", settings=""):
    job = parse_job(JOB.format(parameters=parameters, grid=grid, settings=settings), source="cells.toml")
    recipe = CellRecipe.from_job(job)
    return recipe, JobCells(recipe.fixed, recipe.axes, recipe.run, recipe.settings)


def same(a: Response, b: Response) -> bool:
    for f in dataclasses.fields(Response):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "run":
            continue
        if isinstance(x, np.ndarray):
            if not np.array_equal(x, y, equal_nan=True) or x.dtype != y.dtype:
                return False
        elif isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y or type(x) is not type(y):
            return False
    return list(a.parameters) == list(b.parameters)


@pytest.mark.parametrize("grid, parameters, settings", [
    ("A_v = [0.0, 2.3, 4.5]", "", ""),                                        # lift-off at A_v = 4.5
    ("psi = [0.1, 0.2, 0.3]", "", 'overturn_criterion = "over_pivot"\nrtol = 1e-9'),   # Housner's e per psi
    ("Omega_v = [10.0, 20.0]", "A_v = 1.0\nPhi_v = 0.5\ne = 0.9", 'strobe_on = "vertical"\nmethod = "dop853"'),
    ("theta0 = [-0.2, 0.3]", "dtheta0 = 0.1\ne = 0.95", 'method = "paper"\nmax_steps = 3000'),
])
def test_the_sweeps_cells_run_as_simulate_runs_them(grid, parameters, settings):
    recipe, cells = job_cells(parameters, grid, settings)
    for flat in range(int(np.prod(recipe.shape))):
        index = recipe.index(flat)
        kwargs = recipe.kwargs(index)
        cell = cells.cell(index)
        for window in (dict(strobe_from=30.0, lyapunov=True, lyapunov_from=30.0),
                       dict(strobe_from=30.0, periodic_candidates=8, candidate_after=5.0)):
            assert same(cell.simulate(40.0, **window), simulate(t_end=40.0, **kwargs, **window)), (index, window)


def test_a_response_has_every_field_of_its_class():
    # the run sets the Response's fields in one dict: none may be left out when a field is added
    cell = checked_cell(A_h=3.0, A_v=2.3, e=0.912)
    for response in (cell.simulate(5.0), checked_cell(A_h=3.0, A_v=5.0).simulate(5.0),
                     simulate(A_h=3.0, A_v=2.3, e=0.912, t_end=5.0), simulate(A_h=3.0, A_v=5.0, t_end=5.0)):
        assert set(vars(response)) == {f.name for f in dataclasses.fields(Response)}


def test_the_strobe_times_a_caller_gets_are_its_own():
    first = simulate(A_h=3.0, t_end=20.0)
    first.strobe_times[:] = -1.0          # a caller's change reaches no later run
    second = simulate(A_h=3.0, t_end=20.0)
    assert second.strobe_times[0] == 0.0 and np.array_equal(second.strobe_theta, first.strobe_theta)


def test_a_checked_cell_checks_each_runs_window():
    cell = checked_cell(A_h=3.0)
    with pytest.raises(InvalidInput, match="`t_end` must be"):
        cell.simulate(-1.0)
    with pytest.raises(ValueError, match="`strobe_from` must lie in"):
        cell.simulate(10.0, strobe_from=11.0)
    with pytest.raises(ValueError, match="`candidate_tol` must be > 0"):
        cell.simulate(10.0, periodic_candidates=4, candidate_tol=0.0)
    with pytest.raises(ValueError, match="`lyapunov_from` must lie in"):
        cell.simulate(10.0, lyapunov=True, lyapunov_from=10.0)
    with pytest.raises(InvalidInput, match=r"`theta0` must be .* \(got 7.0\)"):
        cell.with_start(7.0, 0.0)


def test_simulate_still_names_the_key_and_the_value():
    with pytest.raises(InvalidInput, match=r"`rtol` must be a number in \[1e-15, 1\) \(got 2.0\)"):
        rocksweep.simulate(A_h=3.0, rtol=2.0)
    with pytest.raises(InvalidInput, match=r"`psi` must be an angle in \(0, pi/2\) rad \(got 2.0\)"):
        rocksweep.simulate(A_h=3.0, psi=2.0)
    with pytest.raises(InvalidInput, match=r"`max_steps` must be an integer .* \(got 1.5\)"):
        rocksweep.simulate(A_h=3.0, max_steps=1.5)
    with pytest.raises(InvalidInput, match="`A_h` must be"):
        rocksweep.simulate(A_h=True)


def test_a_jobs_cells_are_checked_once_and_refuse_what_simulate_refuses():
    recipe, _ = job_cells()
    bad_axis = tuple((name, tuple(values) + (2e3,)) if name == "A_h" else (name, values) for name, values in recipe.axes)
    with pytest.raises(InvalidInput, match=r"`A_h` must be .* \(got 2000.0\)"):
        JobCells(recipe.fixed, bad_axis, recipe.run, recipe.settings)
    # the first value that breaks the rule is named, not the largest; a NaN and a text are refused too
    for values, got in (((0.5, 2e3, 5e3, 1.0), "2000.0"), ((0.5, math.nan, 1.0), "nan"), ((0.5, "big"), "'big'")):
        axes = tuple((name, values) if name == "A_h" else (name, v) for name, v in recipe.axes)
        with pytest.raises(InvalidInput, match=rf"`A_h` must be .* \(got {got}\)"):
            JobCells(recipe.fixed, axes, recipe.run, recipe.settings)
    # a rule that depends on psi, at the job's largest psi
    with pytest.raises(InvalidInput, match="`theta0` must be"):
        JobCells(recipe.fixed + (("theta0", 6.0),), recipe.axes + (("psi", (0.1, 0.3)),), recipe.run)
    with pytest.raises(InvalidInput, match="`overturn_angle` must be"):
        JobCells(recipe.fixed, recipe.axes, recipe.run + (("overturn_angle", 0.2),))
    with pytest.raises(InvalidInput, match="`candidate_tol` must be a number > 0"):
        JobCells(recipe.fixed, recipe.axes, recipe.run, ClassifySettings(candidate_tol=0.0))


@pytest.mark.parametrize("settings, key", [
    ("max_window = 1e8", "settings.max_window"),
    ("confirm_chaos_until = 2e7", "settings.confirm_chaos_until"),
])
def test_the_parser_refuses_classifier_runs_that_simulate_would_refuse(settings, key):
    with pytest.raises(JobError, match=f"`{key}` must be"):
        job_cells(settings=settings)


def test_classifier_runs_within_their_rules_pass():
    assert classifier_run_problem(ClassifySettings()) is None
    assert classifier_run_problem(ClassifySettings(candidate_tol=0.0, early_stop=False)) is None
    # the longest extension at the defaults: windows to tau 1200, 2000, 3600, 6800
    assert classifier_run_problem(ClassifySettings(transient=1e7 - 6800.0 + 600.0)) is None
    assert classifier_run_problem(ClassifySettings(transient=1e7 - 6800.0 + 601.0))[0] == "max_window"


def test_classify_cell_labels_a_checked_cell_as_its_keywords():
    recipe, cells = job_cells()
    for flat in (1, 4, 8):   # (A_h, A_v) = (0.5, 2.3), (3, 2.3) and (4, 4.5), a lift-off
        index = recipe.index(flat)
        by_keywords = classify_cell(recipe.settings, **recipe.kwargs(index))
        checked = classify_cell(recipe.settings, cell=cells.cell(index))
        for f in dataclasses.fields(by_keywords):
            if f.name == "orbit":
                continue
            x, y = getattr(by_keywords, f.name), getattr(checked, f.name)
            if isinstance(x, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), (index, f.name)
            else:
                assert x == y or (x != x and y != y), (index, f.name)


def test_classify_cell_refuses_a_time_history():
    with pytest.raises(ValueError, match="`t_eval` asks for a time history"):
        classify_cell(A_h=3.0, t_eval=[0.0, 1.0])


def test_an_orbit_map_makes_its_run_description_once_per_period():
    from rocksweep.analysis.orbit_map import OrbitMap

    orbit_map = OrbitMap.from_cell(A_h=3.0, Omega=3.0)
    point = orbit_map.evaluate(np.array([0.0395, 0.8325]), 1, monodromy=True)
    again = OrbitMap.from_cell(A_h=3.0, Omega=3.0).evaluate(np.array([0.0395, 0.8325]), 1, monodromy=True)
    assert point.ok and len(orbit_map._cell_runs) == 1 and orbit_map.runs == 2
    assert np.array_equal(point.monodromy, again.monodromy) and np.array_equal(point.end, again.end)


def test_the_kernels_record_is_made_and_read_as_a_numpy_record_would_be():
    """``new_result`` and ``record_values`` rely on the record's layout (8-byte int64 and float64
    fields, no padding): the record is zeroed, numba sees the type of ``np.zeros`` of the dtype (no
    second compilation), and the values read are ``record.item()``'s, field by field and type by type."""
    from numba import typeof

    from rocksweep.cell import new_result, record_values
    from rocksweep.kernel import loop

    assert all(loop.RESULT[name].itemsize == 8 and loop.RESULT[name] in (np.int64, np.float64)
               for name in loop.RESULT.names)
    result, buffer = new_result()
    reference = np.zeros(1, dtype=loop.RESULT)
    assert result.dtype == loop.RESULT and result.tobytes() == reference.tobytes() == bytes(buffer)
    result["n_steps"], result["lyapunov"] = 7, -0.5
    assert record_values(buffer) == result[0].item()
    assert typeof(result) == typeof(reference)
    response = simulate(3.0, 2.3, 0.912, t_end=5.0, lyapunov=True)
    run = response.run
    _, record = run.from_state(0.0, (0.0, 0.0), 5.0, lyapunov=True, lyapunov_from=3.75)
    _, values = run.run_values(0.0, (0.0, 0.0), 5.0, lyapunov=True, lyapunov_from=3.75)
    _, fields = run.run_fields(0.0, (0.0, 0.0), 5.0, lyapunov=True, lyapunov_from=3.75)
    expected = record.item()
    assert record["n_steps"] > 0 and math.isfinite(record["lyapunov"])
    same = lambda items: [(type(v), repr(v)) for v in items]    # repr: exact, and NaN equals NaN
    assert same(values) == same(expected)
    assert list(fields) == list(loop.RESULT.names) and same(fields.values()) == same(expected)
    assert response.n_steps == record["n_steps"] and response.lyapunov == record["lyapunov"]


def test_simulates_cell_defaults_are_checked_cells():
    """``simulate`` passes its own default objects to the checks as known-good (not checked again):
    they must be checked_cell's values, whose rules tests/test_validation.py checks at every psi."""
    from rocksweep.cell import _CHECKED_CELL_DEFAULTS, _SIMULATE_DEFAULTS

    assert set(_SIMULATE_DEFAULTS) == set(_CHECKED_CELL_DEFAULTS)
    assert all(_SIMULATE_DEFAULTS[name] == _CHECKED_CELL_DEFAULTS[name] for name in _CHECKED_CELL_DEFAULTS)


def test_simulates_parameters_are_in_the_order_of_the_others():
    from rocksweep.cell import PARAMETER_KEYS

    assert list(simulate(A_h=3.0, t_end=1.0).parameters) == list(PARAMETER_KEYS)
    assert list(checked_cell(A_h=3.0).simulate(1.0).parameters) == list(PARAMETER_KEYS)


def test_a_cell_run_made_from_its_settings_is_the_dataclass_one():
    """``cell_run`` and a cell's runs make their CellRun from fields shared per set of settings,
    without the dataclass's ``__init__``: every field, and the kernel's converted arguments, must
    be what the constructor makes, for each psi and overturn criterion (the threshold depends on both)."""
    from rocksweep.cell import CellRun, cell_run, parameter_vector

    for psi, criterion, method in ((0.245, "fall", "taylor"), (0.1, "fall", "dop853"), (0.1, "over_pivot", "paper")):
        par = parameter_vector(3.0, 2.3, 0.912, 15.708, 15.708, 0.0, 0.0, psi)
        made = cell_run(par, method=method, overturn_criterion=criterion, max_steps=3000, strobe_period=0.4)
        threshold = 1.0 if criterion == "over_pivot" else math.pi / 2 / psi
        by_hand = CellRun(par, made.method, made.rtol, made.atol, threshold, criterion == "over_pivot", 3000,
                          2_000_000, made.paper_step, 15.708, 0.4)
        assert vars(made) == vars(by_hand) and list(vars(made)) == list(vars(by_hand)), (psi, criterion)
        assert made == made and made != by_hand     # eq=False: identity, as the dataclass's
        seeded = made.seeded(0.5, 0.25)
        again = CellRun(*[getattr(made, f.name) for f in dataclasses.fields(CellRun)][:-1], (0.5, 0.25))
        assert np.array_equal(seeded._force_seed, again._force_seed) and seeded.force_seed == again.force_seed
        assert {k: v for k, v in vars(seeded).items() if k != "_force_seed"} == \
            {k: v for k, v in vars(again).items() if k != "_force_seed"}
        assert made.force_seed == (math.inf, 0.0)      # seeding made a new run, not a changed one


BAD_INPUTS = dict(A_h=2e3, A_v=-2e3, e=1.5, Omega=0.0, Omega_v=2e4, Phi_h=2e3, Phi_v=-2e3, psi=2.0, theta0=7.0,
                  dtheta0=2e3, rtol=2.0, atol=0.0, method="rk4", overturn_angle=0.1, overturn_criterion="tilt",
                  strobe_on="both", paper_step=5.0, max_steps=0, max_events=-1)


@pytest.mark.parametrize("key", list(BAD_INPUTS))
def test_simulate_refuses_each_bad_input_as_checked_cell_does(key):
    """simulate checks its inputs positionally, checked_cell by keywords: the same key, value and
    words for each bad input, and, with two bad inputs, the same one named first."""
    given = dict(A_h=3.0) if key != "A_h" else {}
    messages = {}
    for name, make in (("simulate", lambda **kw: simulate(t_end=1.0, **kw)), ("checked_cell", checked_cell)):
        with pytest.raises(InvalidInput) as err:
            make(**given, **{key: BAD_INPUTS[key]})
        assert err.value.name == key and err.value.value == BAD_INPUTS[key]
        found = [str(err.value)]
        for other in BAD_INPUTS:
            if other not in (key, "A_h", "psi"):   # psi = 2 makes the psi-dependent rules moot
                with pytest.raises(InvalidInput) as both:
                    make(**given, **{key: BAD_INPUTS[key], other: BAD_INPUTS[other]})
                found.append(str(both.value))
        messages[name] = found
    assert messages["simulate"] == messages["checked_cell"]
