"""One set of rules for simulate and the job parser: a job that parses cannot fail in every cell."""
import math

import numpy as np
import pytest

import rocksweep
from rocksweep.jobspec import JobError, parse_job
from rocksweep.validation import (MAX_AMPLITUDE, MAX_FREQUENCY, MAX_PHASE, MAX_RATE, MIN_FREQUENCY, PARAMETER_RULES,
                                  RULES, InvalidInput, check, problem)

PSI = 0.25
JOB = """
schema_version = 1
name = "v"
[block]
psi = 0.25
[parameters]
Omega = 15.708
{parameters}
[grid]
A_h = [1.0, 2.0]
[settings]
transient = 0.5
window = 0.5
{settings}
"""


def parses(parameters: str = "", settings: str = "") -> bool:
    try:
        parse_job(JOB.format(parameters=parameters, settings=settings), source="v.toml")
    except JobError:
        return False
    return True


def simulates(**kwargs) -> bool:
    try:
        rocksweep.simulate(**{"A_h": 2.0, "A_v": 0.0, "e": 0.9, "Omega": 15.708, "t_end": 1.0, "psi": PSI,
                              **kwargs})
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("name, value", [
    ("overturn_angle", 3.0), ("overturn_angle", 0.2), ("overturn_angle", 0.3), ("overturn_angle", math.pi / 2),
    ("paper_step", 5.0), ("paper_step", 1.0), ("paper_step", 0.004), ("rtol", 1e-16), ("rtol", 1e-15),
    ("atol", 1.0), ("atol", 1e-12), ("max_steps", 0), ("max_steps", 10 ** 13), ("max_steps", 100),
    ("max_events", -1), ("max_events", 0), ("method", "paper"), ("method", "rk4"), ("strobe_on", "vertical"),
])
def test_a_run_setting_parses_exactly_when_simulate_takes_it(name, value):
    text = f'{name} = "{value}"' if isinstance(value, str) else f"{name} = {value!r}"
    assert parses(settings=text) == simulates(**{name: value}), (name, value)


@pytest.mark.parametrize("name, value", [
    ("A_v", 1e200), ("A_v", -2.0), ("A_v", 1000.0), ("A_v", 1000.5), ("e", 1.0), ("e", 1.01),
    ("Omega_v", 0.0), ("Omega_v", 1e-3), ("Omega_v", 2e4), ("Phi_h", 1e4), ("Phi_v", -3.0),
    ("theta0", 6.0), ("theta0", 6.3), ("dtheta0", 1e3), ("dtheta0", -1e4),
])
def test_a_parameter_parses_exactly_when_simulate_takes_it(name, value):
    assert parses(parameters=f"{name} = {value!r}") == simulates(**{name: value}), (name, value)


def test_absurd_amplitudes_are_refused_with_key_and_value():
    # A_h = 1e200 once ended in a "step size underflow" in every cell
    with pytest.raises(JobError, match=r"`grid.A_h` must hold only a number in \[-1000, 1000\].*1e\+200"):
        parse_job(JOB.format(parameters="", settings="").replace("A_h = [1.0, 2.0]", "A_h = [1.0, 1e200]"))
    with pytest.raises(ValueError, match=r"`A_h` must be a number in \[-1000, 1000\] .*\(got 1e\+200\)"):
        rocksweep.simulate(A_h=1e200, t_end=1.0)


def test_rules_that_depend_on_psi_are_checked_at_the_largest_psi_of_the_grid():
    text = JOB.format(parameters="", settings="overturn_angle = 0.28").replace("[block]\npsi = 0.25\n", "")
    text = text.replace("A_h = [1.0, 2.0]", "A_h = [1.0, 2.0]\npsi = [0.2, 0.3]")
    with pytest.raises(JobError) as err:
        parse_job(text, source="v.toml")
    assert "`settings.overturn_angle` must be an angle in (psi, pi/2] rad, at the job's largest psi, 0.3" \
           " (got 0.28)" in str(err.value)
    assert parse_job(text.replace("overturn_angle = 0.28", "overturn_angle = 0.31"))


def test_the_run_length_is_checked_at_parse_time():
    with pytest.raises(JobError, match=r"`settings.transient \+ settings.window` must be a time in \(0, 1e\+07\]"):
        parse_job(JOB.format(parameters="", settings="").replace("transient = 0.5", "transient = 2e7"))


def test_check_names_the_input_and_converts_it():
    assert check("max_steps", 5.0) == 5 and isinstance(check("max_steps", 5.0), int)
    with pytest.raises(InvalidInput) as err:
        check("paper_step", "fast")
    assert (err.value.name, err.value.value) == ("paper_step", "fast")
    assert set(RULES) >= {"A_h", "A_v", "e", "Omega", "psi", "overturn_angle", "paper_step", "t_end"}


def test_the_defaults_simulate_does_not_check_again_obey_their_rules_at_every_psi():
    # check_cell skips an input that *is* the caller's default: each must obey its rule at any psi
    from rocksweep.cell import _CHECKED_CELL_DEFAULTS

    for name, default in _CHECKED_CELL_DEFAULTS.items():
        if default is None:      # e, Omega_v: derived, not checked
            continue
        for psi in (1e-3, 0.25, math.pi / 2 - 1e-3):
            assert check(name, default, psi) == default, (name, psi)


def test_the_extended_windows_double_and_start_where_the_last_ended():
    from rocksweep.settings import ClassifySettings

    ends = [t + w for t, w in ClassifySettings().extended_windows()]
    assert ends == [1200.0, 2000.0, 3600.0, 6800.0]   # the classifier's docstring: at most four more runs
    assert list(ClassifySettings(max_window=200.0).extended_windows()) == []


@pytest.mark.parametrize("name", sorted(PARAMETER_RULES))
def test_every_parameter_rule_is_an_interval(name):
    """The job parser and rocksweep.cell.JobCells check an axis by its smallest and largest values
    alone: right only if every value between two that obey a parameter's rule obeys it too."""
    rng = np.random.default_rng(7)
    bounds = [float(b) for b in (0.0, 1.0, math.pi / 2, MAX_AMPLITUDE, MAX_PHASE, MIN_FREQUENCY, MAX_FREQUENCY, MAX_RATE)]
    samples = np.concatenate([rng.uniform(-2e4, 2e4, 4000), rng.uniform(-2.0, 2.0, 4000), bounds, np.negative(bounds),
                              np.nextafter(bounds, math.inf), np.nextafter(bounds, -math.inf)])
    samples.sort()
    for psi in (None, 0.01, 0.245, 1.5):
        ok = np.array([problem(name, float(v), psi) is None for v in samples])
        inside = np.flatnonzero(ok)
        assert inside.size, (name, psi)
        assert ok[inside[0]:inside[-1] + 1].all(), (name, psi, samples[inside[0]], samples[inside[-1]])
