"""One vocabulary: each parameter, record field and method is named, described and defaulted once
(rocksweep/vocabulary.py), and the kernel's Python layer, the CLI, the job parser, the atlas and the
plots all say the same."""
import inspect

import pytest

from rocksweep import vocabulary
from rocksweep.cli.main import build_parser
from rocksweep.jobspec import parse_job


def test_methods_are_the_vocabularys():
    from rocksweep.cell import METHOD_CODES, simulate

    assert set(METHOD_CODES) == set(vocabulary.METHODS)
    assert inspect.signature(simulate).parameters["method"].default == vocabulary.DEFAULT_METHOD


def test_record_fields_are_the_classifiers_and_the_atlas():
    import importlib

    from rocksweep.atlas.writer import cell_variables

    classify = importlib.import_module("rocksweep.analysis.classify")  # the package's `classify` is the function

    assert classify.RECORD_FIELDS is vocabulary.RECORD_FIELDS
    attrs = {v.name: v.attrs for v in cell_variables(vocabulary.RECORD_FIELDS, 0)}
    for name, (_, units, long_name) in vocabulary.RECORD_FIELDS.items():
        assert attrs[name]["units"] == units and attrs[name]["long_name"] == long_name


@pytest.mark.parametrize("command", ["cell", "bifurcation"])
def test_every_parameter_is_a_flag_with_its_units_and_default(command, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([command, "--help"])
    text = capsys.readouterr().out
    flat = "".join(text.split())   # argparse wraps lines, also after a hyphen
    for name in vocabulary.PARAMETERS:
        assert f"--{name} X" in text, name
        assert "".join(vocabulary.parameter_help(name).split()) in flat, name


def test_the_atlas_describes_parameters_in_the_vocabularys_words(tmp_path):
    import h5py

    from rocksweep.atlas.writer import create_skeleton

    job = parse_job("schema_version = 1\n[grid]\nA_h = [1.0, 2.0]\n")
    path = tmp_path / "a.nc"
    create_skeleton(path, job, vocabulary.RECORD_FIELDS)
    with h5py.File(path, "r") as h5:
        for name in ("A_h", "A_v", "Omega", "psi"):
            attrs = h5[name].attrs
            assert attrs["long_name"] == vocabulary.PARAMETERS[name].long_name
            assert attrs["units"] == vocabulary.PARAMETERS[name].units


def test_overturn_criteria_are_the_vocabularys_everywhere():
    from rocksweep.analysis.falls import CRITERIA
    from rocksweep.validation import problem

    assert CRITERIA == tuple(vocabulary.OVERTURN_CRITERIA)
    assert all(problem("overturn_criterion", c, 0.25) is None for c in vocabulary.OVERTURN_CRITERIA)
    assert problem("overturn_criterion", "tipped", 0.25) is not None
