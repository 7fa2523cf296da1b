"""Job files: the grid forms, the defaults, the shipped jobs, and errors that name key and value."""
import dataclasses
import inspect
import math
from pathlib import Path

import numpy as np
import pytest

from rocksweep.jobspec import (CLASSIFIER_CONTROLLED, PARAMETERS, RUN_SETTINGS, JobError,
                               dumps_toml, job_from_mapping, load_job, parse_job)
from rocksweep.model import housner_restitution
from rocksweep.settings import ClassifySettings

JOBS = Path(__file__).resolve().parent.parent / "jobs"

BASE = """
schema_version = 1
name = "t"
[block]
psi = 0.25
[parameters]
Omega = 15.708
[grid]
A_h = { start = 1.0, stop = 2.0, step = 0.5 }
"""


def job(extra: str = "", base: str = BASE):
    return parse_job(base + extra, source="t.toml")


def test_step_axis_includes_a_stop_on_the_grid_and_drops_float_noise():
    spec = parse_job(BASE.replace("step = 0.5", "step = 0.02").replace("stop = 2.0", "stop = 3.0")
                     .replace("start = 1.0", "start = 0.0"))
    values = spec.axis("A_h").values
    assert len(values) == 151
    assert values[3] == 0.06 and values[-1] == 3.0


def test_num_and_list_axes_and_axis_order():
    text = BASE.replace("A_h = { start = 1.0, stop = 2.0, step = 0.5 }",
                        "A_v = [0.0, 0.5, 2.0]\nA_h = { start = 1.0, stop = 2.0, num = 5 }")
    spec = parse_job(text)
    assert spec.axis_names == ("A_v", "A_h")
    assert spec.shape == (3, 5)
    assert spec.axis("A_h").values.tolist() == [1.0, 1.25, 1.5, 1.75, 2.0]
    assert spec.n_cells == 15


def test_defaults_fill_every_parameter_an_atlas_needs():
    spec = job()
    fixed = dict(spec.fixed)
    # simulate's own single-cell default A_v = 2.3 must not leak into an atlas
    assert fixed["A_v"] == 0.0
    assert fixed["e"] == pytest.approx(housner_restitution(0.25))
    assert "Omega_v" not in fixed  # simulate makes it equal to Omega
    kwargs = spec.cell_kwargs((1,))
    assert kwargs["A_h"] == 1.5 and kwargs["psi"] == 0.25 and kwargs["Omega"] == 15.708


def test_block_from_B_and_H():
    spec = job(base=BASE.replace("psi = 0.25", "B = 1.0\nH = 4.0"))
    assert dict(spec.fixed)["psi"] == pytest.approx(math.atan(0.25))
    assert dict(spec.block)["B"] == 1.0


def test_every_simulate_keyword_has_a_place():
    from rocksweep.cell import simulate

    classifier = {field.name for field in dataclasses.fields(ClassifySettings)}
    for name in inspect.signature(simulate).parameters:
        assert name in PARAMETERS or name in RUN_SETTINGS or name in CLASSIFIER_CONTROLLED or name in classifier, name


def test_a_job_sets_the_early_stops_candidate_tolerance():
    spec = job(base=BASE + "[settings]\ncandidate_tol = 1e-6\n")
    assert spec.classify_settings().candidate_tol == 1e-6
    with pytest.raises(JobError, match=r"`settings.candidate_tol`.*0.0"):
        job(base=BASE + "[settings]\ncandidate_tol = 0.0\n")


def test_fingerprint_ignores_name_path_and_chunking_but_not_settings():
    one = job()
    renamed = parse_job(BASE.replace('name = "t"', 'name = "u"') + '[output]\npath = "x.nc"\n[sweep]\nchunk_size = 3\n')
    assert one.fingerprint() == renamed.fingerprint()
    other = job("[settings]\ntransient = 50.0\n")
    assert one.fingerprint() != other.fingerprint()


@pytest.mark.parametrize("text, fragments", [
    ("schema_version = 2\n", ["`schema_version`", "2"]),
    ("[grid]\nA_v = { start = 1.0, stop = 0.5, step = 0.1 }\n",
     ["`grid.A_v.stop` must be >= `grid.A_v.start` (got 0.5 < 1.0)"]),
    ("[grid]\nA_v = { start = 0.0, stop = 1.0, step = 0.0 }\n", ["`grid.A_v.step`", "> 0", "0.0"]),
    ("[grid]\nA_v = { start = 0.0, stop = 1.0 }\n", ["`grid.A_v`", "exactly one of"]),
    ("[grid]\nA_v = [0.0, 1.0, 1.0]\n", ["`grid.A_v.values` must be strictly increasing", "1.0"]),
    ("[grid]\ne = [0.5, 1.5]\n", ["`grid.e`", "[0, 1]", "1.5"]),
    ("[grid]\nOmega_v = [0.0]\n", ["`grid.Omega_v`", "a frequency in [0.001, 10000]", "0.0"]),
    ("[grid]\nfoo = [1.0]\n", ["unknown key `grid.foo`", "A_h"]),
    ("[parameters]\ne = 1.2\n", ["`parameters.e`", "[0, 1]", "1.2"]),
    ("[parameters]\nA_h = 2.0\n", ["`parameters.A_h` is also the axis `grid.A_h`"]),
    ("[parameters]\nA_v = true\n", ["`parameters.A_v` must be a number", "True"]),
    ("[parameters]\nA_v = \"big\"\n", ["`parameters.A_v` must be a number", "'big'"]),
    ("[settings]\nrtol = 2.0\n", ["`settings.rtol`", "[1e-15, 1)", "2.0"]),
    ("[settings]\nmethod = \"euler\"\n", ["`settings.method`", "dop853", "'euler'"]),
    ("[settings]\nmax_steps = 1.5\n", ["`settings.max_steps` must be an integer", "1.5"]),
    ("[settings]\nt_end = 100.0\n", ["`settings.t_end` is set by the classifier"]),
    ("[settings]\nlyapunov = false\n", ["`output.lyapunov`"]),
    ("[settings]\nbogus = 1\n", ["unknown key `settings.bogus`", "transient", "rtol"]),
    ("[output]\nstrobe_points = -1\n", ["`output.strobe_points`", "-1"]),
    ("[output]\nlyapunov = 1\n", ["`output.lyapunov` must be true or false", "1"]),
    ("[sweep]\nchunk_size = 0\n", ["`sweep.chunk_size`", ">= 1", "0"]),
    ("[sweep]\nflush_seconds = -1.0\n", ["`sweep.flush_seconds`", "-1.0"]),
    ("colour = \"red\"\n", ["unknown key `colour`", "schema_version"]),
    ("[grid\n", ["not valid TOML"]),
])
def test_errors_name_the_key_the_value_and_the_rule(text, fragments):
    # later tables of the same name would be TOML errors: patch the base instead of appending
    document = BASE + text
    if not text.startswith("["):  # a top-level key goes before the first table
        document = text + BASE.replace("schema_version = 1\n", "" if text.startswith("schema_version") else "schema_version = 1\n")
    for table in ("[grid]", "[parameters]"):
        if text.startswith(table + "\n"):  # merged into the base's table of that name
            document = BASE.replace(table + "\n", text)
    with pytest.raises(JobError) as err:
        parse_job(document, source="t.toml")
    message = str(err.value)
    assert message.startswith("t.toml: ")
    for fragment in fragments:
        assert fragment in message, message


def test_block_errors():
    with pytest.raises(JobError, match="`block`.*either `psi` or `B` and `H`"):
        job(base=BASE.replace("psi = 0.25", "psi = 0.25\nB = 1.0\nH = 4.0"))
    with pytest.raises(JobError, match=r"`block.psi` must be an angle in \(0, pi/2\) rad \(got 2.0\)"):
        job(base=BASE.replace("psi = 0.25", "psi = 2.0"))
    with pytest.raises(JobError, match="`B` must be a finite length > 0"):
        job(base=BASE.replace("psi = 0.25", "B = -1.0\nH = 4.0"))
    with pytest.raises(JobError, match="`block` must be empty when `grid.psi`"):
        job(base=BASE.replace("A_h = {", "psi = [0.1, 0.2]\nA_h = {"))


def test_required_parameters():
    with pytest.raises(JobError, match=r"give `parameters.A_h` or the axis `grid.A_h`"):
        job(base=BASE.replace("A_h = {", "A_v = {"))


def test_defaults_are_the_vocabulary_defaults():
    """One set of defaults: a job that gives only A_h gets what simulate and `rocksweep cell` get."""
    import inspect

    from rocksweep.cell import simulate
    from rocksweep.vocabulary import PAPER_PSI, PARAMETERS

    spec = parse_job('schema_version = 1\n[grid]\nA_h = [2.0, 3.0]\n')
    fixed = dict(spec.fixed)
    assert fixed["psi"] == PAPER_PSI and fixed["e"] == pytest.approx(0.9117, abs=1e-4)
    signature = inspect.signature(simulate).parameters
    assert signature["A_h"].default is inspect.Parameter.empty  # required everywhere
    for name, value in fixed.items():
        if name in ("psi", "e"):
            continue
        assert value == PARAMETERS[name].default == signature[name].default, name
    assert signature["psi"].default == PAPER_PSI and signature["e"].default is None
    assert signature["Omega_v"].default is None and "Omega_v" not in fixed  # = Omega


def test_default_job_is_package_data_and_jobs_small():
    from rocksweep.jobspec import default_job_text

    assert (JOBS / "small.toml").read_text() == default_job_text()


def test_missing_file_is_a_job_error(tmp_path):
    with pytest.raises(JobError, match="cannot read the job file"):
        load_job(tmp_path / "absent.toml")


    assert load_job(None).fingerprint() == load_job(JOBS / "small.toml").fingerprint()


@pytest.mark.parametrize("name, axis, size, first, last, fixed", [
    ("fig02", "A_h", 181, 1.0, 10.0, {"e": 1.0, "A_v": 0.0, "Omega": 15.708}),
    ("fig08", "A_v", 151, 0.0, 3.0, {"e": 1.0, "A_h": 2.0, "Omega": 15.708}),
    ("fig09", "A_v", 151, 0.0, 3.0, {"e": 1.0, "A_h": 3.0, "Omega": 15.708}),
    ("fig12", "A_h", 181, 1.0, 10.0, {"e": 0.912, "A_v": 0.0, "Omega": 15.708}),
    ("fig13", "A_v", 151, 0.0, 3.0, {"e": 0.912, "A_h": 3.0, "Omega": 15.708}),
    ("fig14", "A_v", 151, 0.0, 3.0, {"e": 0.912, "A_h": 4.0, "Omega": 15.708}),
])
def test_paper_bifurcation_jobs(name, axis, size, first, last, fixed):
    spec = load_job(JOBS / f"{name}.toml")
    assert spec.axis_names == (axis,)
    values = spec.axis(axis).values
    assert (len(values), values[0], values[-1]) == (size, first, last)
    for key, value in fixed.items():
        assert dict(spec.fixed)[key] == value
    assert dict(spec.fixed)["psi"] == pytest.approx(math.atan(0.25))
    assert spec.output.strobe_points > 0


@pytest.mark.parametrize("name, axes", [
    ("atlas_ah_av_e1", ("A_h", "A_v")), ("atlas_ah_av_e0912", ("A_h", "A_v")), ("atlas_ah_omega", ("A_h", "Omega")),
])
def test_atlas_jobs_are_at_least_200_by_150(name, axes):
    spec = load_job(JOBS / f"{name}.toml")
    assert spec.axis_names == axes
    assert spec.shape[0] >= 200 and spec.shape[1] >= 150


def test_generated_jobs_round_trip_through_toml():
    document = {"schema_version": 1, "name": "gen", "block": {"psi": 0.25}, "parameters": {"A_h": 2.0, "Omega": 15.708, "e": "housner"},
                "grid": {"A_v": {"start": 0.0, "stop": 0.1, "step": 0.05}}, "output": {"path": "o.nc", "strobe_points": 3}}
    spec = job_from_mapping(document)
    assert spec.text == dumps_toml(document)
    assert spec.axis("A_v").values.tolist() == [0.0, 0.05, 0.1]
    assert dict(spec.fixed)["e"] == pytest.approx(housner_restitution(0.25))
    with pytest.raises(JobError, match="non-finite"):
        dumps_toml({"x": math.inf})



def test_dtheta0_joins_theta0_as_a_grid_axis():
    """The starts of a basins job: both initial conditions on the grid, each cell's simulate keywords
    carrying its own pair."""
    spec = job(base=BASE.replace("A_h = { start = 1.0, stop = 2.0, step = 0.5 }",
                                 "theta0 = [-0.5, 0.0, 0.5]\ndtheta0 = { start = -1.0, stop = 1.0, num = 5 }")
               .replace("Omega = 15.708", "Omega = 15.708\nA_h = 3.0"))
    assert spec.axis_names == ("theta0", "dtheta0") and spec.shape == (3, 5)
    assert spec.axis("dtheta0").units == "1" and "dTheta/dtau" in spec.axis("dtheta0").long_name
    kwargs = spec.cell_kwargs((2, 1))
    assert (kwargs["theta0"], kwargs["dtheta0"], kwargs["A_h"]) == (0.5, -0.5, 3.0)
    with pytest.raises(JobError) as raised:
        job(base=BASE.replace("A_h = { start = 1.0, stop = 2.0, step = 0.5 }", "dtheta0 = [0.0, 2000.0]")
            .replace("Omega = 15.708", "Omega = 15.708\nA_h = 3.0"))
    assert "`grid.dtheta0` must hold only a rate in [-1000, 1000] (got 2000.0 at [1])" in str(raised.value)


ROBUST = "[robustness]\nstarts = 4\ntheta0 = [-0.2, 0.2]\ndtheta0 = [-0.5, 0.5]\nseed = 3\n"


def test_robustness_table_gives_the_same_seeded_starts_in_the_box():
    spec = job(ROBUST)
    r = spec.robustness
    assert (r.starts, r.theta0, r.dtheta0, r.seed) == (4, (-0.2, 0.2), (-0.5, 0.5), 3)
    starts = r.initial_conditions()
    assert starts.shape == (4, 2) and np.array_equal(starts, job(ROBUST).robustness.initial_conditions())
    assert np.all(np.abs(starts[:, 0]) <= 0.2) and np.all(np.abs(starts[:, 1]) <= 0.5)
    assert spec.canonical()["robustness"] == {"starts": 4, "theta0": [-0.2, 0.2], "dtheta0": [-0.5, 0.5], "seed": 3}
    assert spec.fingerprint() != job(ROBUST.replace("seed = 3", "seed = 4")).fingerprint()
    # defaults: rocksweep.analysis.attractors' box and seed 0; a job without the table keeps its old canonical form
    from rocksweep.starts import DEFAULT_BOX

    default = job("[robustness]\n").robustness
    assert (default.starts, (default.theta0, default.dtheta0), default.seed) == (3, DEFAULT_BOX, 0)
    assert job().robustness is None and "robustness" not in job().canonical()


@pytest.mark.parametrize("extra, fragment", [
    ("[robustness]\nstarts = 0\n", "`robustness.starts` must be an integer in [1, 1000] (got 0)"),
    ("[robustness]\nstarts = 2.5\n", "`robustness.starts` must be an integer (got 2.5)"),
    ("[robustness]\nseed = -1\n", "`robustness.seed` must be an integer >= 0 (got -1)"),
    ("[robustness]\ntheta0 = [0.2, -0.2]\n", "`robustness.theta0` must be a range [min, max] with min <= max"),
    ("[robustness]\ndtheta0 = 0.5\n", "`robustness.dtheta0` must be a range [min, max] of dtheta0 (got 0.5)"),
    ("[robustness]\ntheta0 = [-0.1, 7.0]\n", "`robustness.theta0[1]` must be a tilt with |theta0| psi <= pi/2"),
    ("[robustness]\nk = 3\n", "unknown key `robustness.k`; expected one of: starts, theta0, dtheta0, seed"),
])
def test_robustness_errors_name_the_key_and_the_value(extra, fragment):
    with pytest.raises(JobError) as raised:
        job(extra)
    assert fragment in str(raised.value)


def test_robustness_refuses_an_initial_condition_axis():
    with pytest.raises(JobError) as raised:
        job(ROBUST, base=BASE.replace("A_h = { start = 1.0, stop = 2.0, step = 0.5 }",
                                      "A_h = [1.0, 2.0]\ntheta0 = [0.0, 0.1]"))
    assert "`grid.theta0` cannot be swept with `[robustness]`" in str(raised.value)


def test_housner_e_is_refused_where_it_is_negative_for_a_fixed_psi_and_for_a_psi_axis():
    from rocksweep.model import HOUSNER_PSI_LIMIT

    assert housner_restitution(HOUSNER_PSI_LIMIT) == pytest.approx(0.0, abs=1e-15)
    with pytest.raises(JobError, match=r"`block.psi` must be at most 0.9553 rad .* give `parameters.e` \(got 1.2\)"):
        job(base=BASE.replace("psi = 0.25", "psi = 1.2"))
    with pytest.raises(JobError, match=r"`grid.psi` must be at most 0.9553 rad .*\(got 1.0\)"):
        job("psi = [0.2, 0.6, 1.0]\n", base=BASE.replace("[block]\npsi = 0.25\n", "[block]\n"))
    # with e given, a squat block is a block like any other
    assert job(base=BASE.replace("psi = 0.25", "psi = 1.2").replace("Omega = 15.708", "Omega = 15.708\ne = 0.5"))
    assert job("psi = [0.2, 0.6, 0.95]\n", base=BASE.replace("[block]\npsi = 0.25\n", "[block]\n"))
