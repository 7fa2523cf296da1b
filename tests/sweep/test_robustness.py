"""A job's [robustness] table: extra starts per cell, n_attractors and label_agreement in the atlas,
grouped by rocksweep.analysis.attractors' rules, and the multistable cells marked on the map."""
import numpy as np
import pytest

import rocksweep
from rocksweep.sweep import engine as sweep
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES
from rocksweep.vocabulary import ROBUSTNESS_FIELDS

# A_h = 5 (horizontal only): the (1, 1), (1, 3), (1, 5) orbits coexist; A_h = 0.5: below uplift, at rest
ROBUST = """
schema_version = 1
name = "robust"
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = [0.5, 5.0]
A_v = [0.0]
[settings]
transient = 100.0
window = 50.0
[robustness]
starts = 6
seed = 0
[sweep]
flush_seconds = 0.05
"""


@pytest.fixture(scope="module")
def atlas(tmp_path_factory):
    path = tmp_path_factory.mktemp("robust") / "robust.nc"
    sweep.run(parse_job(ROBUST), out=path, comm=None, progress=False)
    ds = rocksweep.open_atlas(path)
    ds.load()
    ds.close()
    return path, ds


def test_the_fields_are_there_with_units_and_long_names(atlas):
    _, ds = atlas
    for name, (_, units, long_name) in ROBUSTNESS_FIELDS.items():
        assert ds[name].attrs["units"] == units and ds[name].attrs["long_name"] == long_name
        assert ds[name].dims == ("A_h", "A_v")


def test_values_are_sane_and_those_of_rocksweep_attractors(atlas):
    _, ds = atlas
    job = parse_job(ROBUST)
    n = ds["n_attractors"].values[:, 0]
    agreement = ds["label_agreement"].values[:, 0]
    assert np.all((n >= 0) & (n <= 7)) and np.all((agreement >= 0) & (agreement <= 1))
    assert np.all(np.isclose(agreement * 6, np.round(agreement * 6)))      # a fraction of the 6 extra starts
    starts = [(0.0, 0.0)] + [tuple(s) for s in job.robustness.initial_conditions()]
    for i, A_h in enumerate(ds["A_h"].values):
        direct = rocksweep.attractors(initial_conditions=starts, settings=job.classify_settings(), A_h=float(A_h),
                                      A_v=0.0, e=0.912, Omega=15.708)
        assert n[i] == len(direct.attractors)
        labels = {a.id: (a.regime, a.period) for a in direct.attractors}
        reached = [labels.get(k, (r, 0)) for k, r in zip(direct.attractor_id, direct.regime)]
        assert agreement[i] == pytest.approx(sum(1 for label in reached[1:] if label == reached[0]) / 6)
    assert n[1] > 1 and agreement[1] < 1.0                                 # A_h = 5 is multistable
    # below the uplift threshold the block stays at rest from rest (a disturbed start may keep
    # rocking: how many do depends on the draw, and the loop above checks what they reached)
    assert ds["regime"].values[0, 0] == REGIMES["rest"]


def test_a_job_without_robustness_has_no_such_fields(tmp_path):
    path = tmp_path / "plain.nc"
    sweep.run(parse_job(ROBUST.split("[robustness]")[0] + "[sweep]\nflush_seconds = 0.05\n"), out=path, comm=None,
              progress=False)
    ds = rocksweep.open_atlas(path)
    try:
        assert "n_attractors" not in ds and "label_agreement" not in ds
    finally:
        ds.close()


def test_the_map_marks_multistable_cells(atlas, tmp_path):
    from rocksweep.plot.maps import _multistable, _multistable_key, plot_atlas

    path, ds = atlas
    marked = _multistable(ds, "A_h", "A_v")                               # rows A_v, columns A_h
    assert marked.tolist() == (ds["n_attractors"].transpose("A_v", "A_h").values > 1).tolist()
    assert marked[0, 1]                                                   # A_h = 5 among them
    assert [h.get_label() for h in _multistable_key(ds, "A_h", "A_v")] == ["multistable: n_attractors > 1"]
    out = plot_atlas(path, out=tmp_path / "robust.png")
    assert out.stat().st_size > 10_000


def test_the_map_coloured_by_n_attractors(atlas, tmp_path):
    from rocksweep.plot.maps import _value_key, _value_scale, plot_atlas

    path, ds = atlas
    out = plot_atlas(path, out=tmp_path / "n.png", color_by="n_attractors")
    assert out.stat().st_size > 10_000
    labels = [h.get_label() for h in _value_key(None, None, "n_attractors", _value_scale(ds, "n_attractors"), ds)]
    present = {int(v) for v in ds["n_attractors"].values.ravel()}
    assert len(labels) == len(present) and "1 attractor" in labels


def test_status_counts_the_multistable_cells(atlas):
    from rocksweep.cli.status import atlas_status

    path, ds = atlas
    multistable = int((ds["n_attractors"].values > 1).sum())
    assert f"robustness: multistable (n_attractors > 1) in {multistable} of 2 cells" in atlas_status(path)
