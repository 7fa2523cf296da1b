"""A job with a 10^6-long axis: it parses into an array, runs a few real cells, resumes, and its
atlas keeps the axis's recipe instead of 16 MB of listed values (atlases that list them still resume)."""
import json

import h5py
import numpy as np
import pytest

from rocksweep.analysis.classify import classify_cell
from rocksweep.atlas.writer import AtlasMismatch, check_matches, open_atlas
from rocksweep.jobspec import parse_job
from rocksweep.sweep import engine as sweep

N = 1_000_000
LONG = f"""
schema_version = 1
name = "long"
[block]
psi = 0.245
[parameters]
A_v = 0.0
Omega = 15.708
[grid]
A_h = {{ start = 0.0, stop = 5.0, num = {N} }}
[settings]
transient = 20.0
window = 10.0
[sweep]
max_cells = {N}
chunk_size = 8192      # the cells left not computed cost nothing: the automatic size would stay at its first
"""


def only(first: int, stop: int):
    """A worker that computes the cells in [first, stop) and leaves the others not computed (as a
    run stopped there leaves them)."""
    def evaluate(recipe, cells):
        inside = (cells >= first) & (cells < stop)
        if not inside.any():
            return sweep.empty_results(recipe, cells)
        out = sweep.empty_results(recipe, cells)
        done = sweep.evaluate_chunk(recipe, cells[inside])
        rows = np.flatnonzero(inside)
        for name, column in done.columns.items():
            out.columns[name][rows] = column
        return out
    return evaluate


def test_a_long_axis_job_runs_a_few_cells_resumes_and_keeps_its_recipe(tmp_path):
    job = parse_job(LONG, source="long.toml")
    axis = job.axis("A_h")
    assert isinstance(axis.values, np.ndarray) and axis.values.dtype == np.float64 and not axis.values.flags.writeable
    assert axis.size == N and axis.recipe == (("start", 0.0), ("stop", 5.0), ("num", N))
    atlas = tmp_path / "long.nc"
    first = sweep.run(job, out=atlas, comm=None, progress=False, evaluate=only(0, 3))
    assert first.cells_computed == 3
    again = parse_job(LONG, source="long.toml")   # a later run parses the job anew
    second = sweep.run(again, out=atlas, comm=None, progress=False, evaluate=only(3, 5))
    assert second.cells_done_before == 3 and second.cells_computed == 2
    ds = open_atlas(atlas)
    try:
        assert ds.attrs["rocksweep_job_fingerprint"] == job.fingerprint()
        stored = ds.attrs["rocksweep_job_canonical"]
        assert len(stored) < 2000 and json.loads(stored)["axes"]["A_h"] == {"start": 0.0, "stop": 5.0, "num": N}
        assert ds["A_h"].values.tobytes() == axis.values.tobytes()
        regime = ds["regime"].values
        assert np.count_nonzero(regime) == 5 and np.all(regime[:5] != 0)
        settings = job.classify_settings()
        for i in range(5):   # each cell as the classifier gives it alone
            alone = classify_cell(settings, **job.cell_kwargs((i,)))
            assert ds["lyapunov"].values[i] == alone.lyapunov or (np.isnan(alone.lyapunov)
                                                                   and np.isnan(ds["lyapunov"].values[i]))
    finally:
        ds.close()


def test_an_atlas_that_lists_the_axis_resumes_and_a_changed_recipe_is_named(tmp_path):
    """An atlas made before (its canonical form lists every value) resumes: the fingerprint is the
    same. A job whose axis changed is refused with both axes described."""
    text = LONG.replace(f"num = {N}", "num = 2000")
    job = parse_job(text, source="long.toml")
    atlas = tmp_path / "listed.nc"
    sweep.run(job, out=atlas, comm=None, progress=False, evaluate=only(0, 0))
    listed = {k: ({n: v.tolist() for n, v in value.items()} if k == "axes" else value) for k, value in job.canonical().items()}
    with h5py.File(atlas, "r+") as h5:   # as an atlas of a65d2d6 stored it
        h5.attrs["rocksweep_job_canonical"] = json.dumps(listed, sort_keys=True)
    assert check_matches(atlas, job) == check_matches(atlas, parse_job(text, source="again.toml"))
    summary = sweep.run(job, out=atlas, comm=None, progress=False, evaluate=only(0, 2))
    assert summary.cells_computed == 2
    for stored in ("listed", "recipe"):
        if stored == "recipe":
            with h5py.File(atlas, "r+") as h5:
                h5.attrs["rocksweep_job_canonical"] = job.stored_canonical_text()
        other = parse_job(text.replace("num = 2000", "num = 2001"), source="other.toml")
        with pytest.raises(AtlasMismatch, match=r"grid.A_h: atlas 2000 values from 0.0 to 5.0, job 2001 values "
                                                r"from 0.0 to 5.0"):
            check_matches(atlas, other)
        other = parse_job(text.replace("window = 10.0", "window = 11.0"), source="other.toml")
        with pytest.raises(AtlasMismatch) as refused:
            check_matches(atlas, other)
        assert "grid.A_h" not in str(refused.value) and "settings.window: atlas 10.0, job 11.0" in str(refused.value)
