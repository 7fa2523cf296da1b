"""rocksweep basins: a (theta0, dtheta0) plane of one cell through the sweep engine, its starts grouped
by rocksweep.analysis.attractors' rules, the basins file, its figure, and a resumed run.

The cell is A_h = 5 horizontal only at e = 0.912, where the (1, 1), (1, 3) and (1, 5) orbits
coexist (tests/analysis/test_attractors.py) and fast starts overturn; the window is short (100 + 50 tau),
so that the whole plane costs well under a second once the kernel is compiled."""
import numpy as np
import pytest

import rocksweep
from rocksweep.sweep import engine as sweep
from rocksweep.sweep.basins import basins_from_atlas, check_basins_job, default_basins_path, open_basins
from rocksweep.cli.main import main
from rocksweep.jobspec import JobError, parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import TINY_BASINS


def run_basins(tmp_path, name="b", *extra):
    job_file = tmp_path / "tiny_basins.toml"
    job_file.write_text(TINY_BASINS)
    atlas = tmp_path / f"{name}.nc"
    assert main(["basins", str(job_file), "--out", str(atlas), "--quiet", *extra]) == 0
    return atlas, default_basins_path(atlas)


@pytest.fixture(scope="module")
def basins(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("basins")
    atlas, path = run_basins(tmp_path)
    ds = open_basins(path)
    ds.load()
    ds.close()
    return atlas, path, ds


def test_the_ids_are_those_of_rocksweep_attractors_on_the_same_starts(basins):
    atlas, _, ds = basins
    job = parse_job(TINY_BASINS)
    result = basins_from_atlas(atlas, job)
    direct = rocksweep.attractors(initial_conditions=result.initial_conditions, settings=job.classify_settings(),
                                  **result.cell)
    assert np.array_equal(result.attractor_id, direct.attractor_id)
    assert [(a.regime, a.period, a.mode, a.count) for a in result.attractors] == \
        [(a.regime, a.period, a.mode, a.count) for a in direct.attractors]
    assert np.array_equal(ds["attractor_id"].values.ravel(), result.attractor_id)
    # the starts are the grid, in the job's axis order
    assert result.initial_conditions[1].tolist() == [-0.3, -0.5] and len(result.initial_conditions) == 12


def test_the_plane_holds_several_orbits_and_falls_and_the_fractions_sum_to_1(basins):
    _, _, ds = basins
    periods = set(ds["attractor_period"].values.tolist())
    assert {1, 3} <= periods                                          # the (1, 1) and (1, 3) orbits coexist
    assert (ds["attractor_regime"].values == REGIMES["periodic"]).all()
    assert ds["outcome_regime"].values.tolist() == [REGIMES["overturned"]]   # Theta0' = -1 throws it over
    total = ds["attractor_basin_fraction"].values.sum() + ds["outcome_fraction"].values.sum()
    assert total == pytest.approx(1.0, abs=1e-12)
    ids = ds["attractor_id"].values
    assert ds["attractor_count"].values.sum() + ds["outcome_count"].values.sum() == ids.size
    for i, count in zip(ds["attractor"].values, ds["attractor_count"].values):
        assert np.count_nonzero(ids == i) == count
    assert np.count_nonzero(ids == -REGIMES["overturned"]) == ds["outcome_count"].values[0]
    p1 = int(np.flatnonzero(ds["attractor_period"].values == 1)[0])
    assert ds["attractor_lyapunov"].values[p1] == pytest.approx(-0.460578, abs=1e-5)   # Floquet's, nu ln e
    assert ds["attractor_confirmed"].values[p1] == 1
    assert str(ds["attractor_mode"].values[p1]) == "(1, 1)"
    assert np.isfinite(ds["attractor_points_theta"].values[p1]).sum() == 1          # a (1, 1) cycle: one point
    assert ds.attrs["rocksweep_job_name"] == "tiny_basins" and "attractor(s) of the cell" in ds.attrs["summary"]


def test_a_resumed_basins_run_computes_only_what_is_left_and_gives_the_same_file(tmp_path, basins):
    _, _, whole = basins
    job = parse_job(TINY_BASINS)
    atlas = tmp_path / "partial.nc"

    def first_row_only(recipe, cells):
        first_row = cells[cells < recipe.shape[1]]
        if first_row.size == cells.size:
            return sweep.evaluate_chunk(recipe, cells)
        return sweep.empty_results(recipe, cells)   # as a run killed after the first row leaves it

    sweep.run(job, out=atlas, comm=None, progress=False, evaluate=first_row_only)
    with pytest.raises(ValueError, match="8 start\\(s\\) not computed yet"):
        basins_from_atlas(atlas, job)
    job_file = tmp_path / "tiny_basins.toml"
    job_file.write_text(TINY_BASINS)
    assert main(["basins", str(job_file), "--out", str(atlas), "--quiet"]) == 0
    resumed = open_basins(default_basins_path(atlas))
    try:
        for name in ("attractor_id", "attractor_period", "attractor_count", "attractor_basin_fraction",
                     "outcome_fraction"):
            assert np.array_equal(resumed[name].values, whole[name].values), name
    finally:
        resumed.close()
    history = rocksweep.open_atlas(atlas)
    try:
        assert "8 cell(s) computed, 0 not computed" in history.attrs["history"]
    finally:
        history.close()


def test_the_command_prints_the_table_and_draws_the_map(tmp_path, capsys):
    figure = tmp_path / "basins.png"
    atlas, path = run_basins(tmp_path, "drawn", "--basins", str(tmp_path / "mine.nc"), "--plot", str(figure))
    out = capsys.readouterr().out
    assert "starts: Theta0 in [-0.3, 0.3] (3 values) x Theta0' in [-1, 0.5] (4 values) = 12" in out
    assert "(1, 1)" in out and "overturned" in out and f"figure: {figure}" in out
    assert (tmp_path / "mine.nc").exists() and not path.exists()
    assert figure.stat().st_size > 10_000
    again = tmp_path / "again.png"
    assert main(["plot", str(tmp_path / "mine.nc"), "--out", str(again)]) == 0   # plot knows a basins file
    assert again.stat().st_size > 10_000


@pytest.mark.parametrize("old, new, fragment", [
    ("theta0 = [-0.3, 0.0, 0.3]", "A_v = [0.0, 1.0]", "must be exactly the axes `theta0` and `dtheta0`"),
    ("strobe_points = 256", "strobe_points = 10",
     "`output.strobe_points` must be >= `settings.max_period_extended` = 256, so that every cycle is kept whole; "
     "all of the window's (up to 126) for chaotic clouds (got 10)"),
    # without the window extension, the periods sought over the window itself
    ("window = 50.0\n[output]\nstrobe_points = 256", "window = 50.0\nmax_window = 50.0\n[output]\nstrobe_points = 10",
     "`output.strobe_points` must be >= `settings.max_period` = 64, so that every cycle is kept whole; all of the "
     "window's (up to 126) for chaotic clouds (got 10)"),
])
def test_a_job_that_is_no_basins_job_is_refused_before_any_work(tmp_path, capsys, old, new, fragment):
    with pytest.raises(JobError) as raised:
        check_basins_job(parse_job(TINY_BASINS.replace(old, new)))
    assert fragment in str(raised.value)
    job_file = tmp_path / "bad.toml"
    job_file.write_text(TINY_BASINS.replace(old, new))
    assert main(["basins", str(job_file), "--out", str(tmp_path / "bad.nc"), "--quiet"]) == 2
    assert fragment in capsys.readouterr().err and not (tmp_path / "bad.nc").exists()
