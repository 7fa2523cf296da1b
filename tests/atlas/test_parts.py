"""Writing a batch as rectangular blocks, an atlas in parts behind its index, compaction, the
chunk size from the cells' cost and the tasks' cell runs."""
import math

import h5py
import numpy as np
import pytest
import xarray as xr

from rocksweep.atlas import parts as atlas_parts
from rocksweep.atlas.compact import compact
from rocksweep.atlas.reader import AtlasError, part_files, read_status, same_values
from rocksweep.atlas.writer import (AtlasWriter, CellResults, _rectangles, decode_status, encode_status)
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES
from rocksweep.sweep import engine as sweep
from rocksweep.sweep import transport
from rocksweep.sweep.sizing import (FIRST_CHUNK_CELLS, MAX_CELLS_IN_FLIGHT, MAX_CHUNK_CELLS, TAIL_MIN_CHUNK_SECONDS,
                                    TARGET_CHUNK_SECONDS, ChunkSizer)

FIELDS = {
    "regime": ("int8", "1", "regime of the cell"),
    "lyapunov": ("float64", "1/tau", "largest Lyapunov exponent"),
    "period": ("int32", "1", "period in forcing cycles"),
    "status_code": ("int8", "1", "how the integration ended"),
}

JOB_3D = """
schema_version = 1
name = "three-axes"
[block]
psi = 0.25
[parameters]
Omega = 15.708
[grid]
A_h = { start = 1.0, stop = 2.0, num = 3 }
A_v = [0.0, 0.5, 1.0, 1.5]
e = [0.8, 0.85, 0.9, 0.95, 0.99]
[settings]
transient = 10.0
window = 5.0
[output]
strobe_points = 2
"""


FAILING = 200   # every FAILING-th cell, from cell 3 on, fails with a message that names it


def flat_results(cells, shape):
    """Results whose every value names its cell: lyapunov = the flat index, period = its last index;
    the cells 3, 3 + FAILING, ... failed with the message "cell N", the others reached t_end."""
    cells = np.asarray(cells, dtype=np.int64)
    n = cells.size
    failed = cells % FAILING == 3
    failures = tuple(f"cell {c}" for c in cells[failed])
    local = np.full(n, -1, dtype=np.int32)
    local[failed] = np.arange(int(failed.sum()))
    regime = np.where(failed, REGIMES["failed"], REGIMES["periodic"]).astype("i1")
    return CellResults(lead=None, cols=cells,
                       columns={"regime": regime, "lyapunov": cells.astype(float),
                                "period": (cells % shape[-1]).astype("i4"),
                                "status_code": np.where(failed, -1, 0).astype("i1"), "failure": local,
                                "cpu_seconds": np.full(n, 0.01)},
                       failures=failures, strobe_theta=np.stack([cells, -cells], axis=1) * 1.0,
                       strobe_dtheta=np.zeros((n, 2)))


@pytest.mark.parametrize("first,end", [(0, 60), (3, 4), (2, 17), (5, 45), (19, 41), (0, 20), (17, 23)])
def test_a_run_of_cells_is_cut_into_blocks_that_cover_it_once_in_order(first, end):
    shape = (3, 4, 5)
    covered = []
    for index, start, stop, block_shape in _rectangles(shape, first, end, offset=100):
        grid = np.arange(math.prod(shape)).reshape(shape)
        covered.extend(grid[index].reshape(-1).tolist())
        assert stop - start == math.prod(block_shape) and grid[index].shape == block_shape
        assert start - 100 == covered[-(stop - start)] - first  # its values' place in the run
    assert covered == list(range(first, end))
    assert len(_rectangles(shape, first, end, 0)) <= 5  # a partial row, whole rows per plane, a partial row


def test_scattered_cells_of_a_three_axis_grid_are_written_where_they_belong(tmp_path):
    job = parse_job(JOB_3D)
    shape = job.shape
    rng = np.random.default_rng(7)
    chosen = np.sort(rng.choice(math.prod(shape), size=37, replace=False))
    with AtlasWriter.open(tmp_path / "a.nc", job, FIELDS) as writer:
        halves = np.array_split(rng.permutation(chosen), 3)  # chunks in any order, one batch
        writer.write([flat_results(np.sort(h), shape) for h in halves])
        assert writer.count_todo() == math.prod(shape) - chosen.size
        left = np.concatenate(list(writer.todo_cells()))
    np.testing.assert_array_equal(np.sort(np.concatenate([left, chosen])), np.arange(math.prod(shape)))
    with h5py.File(tmp_path / "a.nc", "r") as h5:
        lyapunov = h5["lyapunov"][...].reshape(-1)
        regime = h5["regime"][...].reshape(-1)
        theta = h5["strobe_theta"][...].reshape(-1, 2)
        period = h5["period"][...]
    np.testing.assert_array_equal(lyapunov[chosen], chosen)
    assert np.isnan(np.delete(lyapunov, chosen)).all()
    ok = chosen % FAILING != 3
    assert (regime[chosen[ok]] == REGIMES["periodic"]).all() and (regime[chosen[~ok]] == REGIMES["failed"]).all()
    assert (np.delete(regime, chosen) == 0).all()
    np.testing.assert_array_equal(theta[chosen], np.stack([chosen, -chosen], axis=1))
    index = np.unravel_index(chosen, shape)
    np.testing.assert_array_equal(period[index], index[-1])
    status = read_status(tmp_path / "a.nc").reshape(-1)
    expected = np.where(chosen % FAILING == 3, [f"cell {c}" for c in chosen], "reached t_end")
    assert list(status[chosen]) == list(expected) and np.delete(status, chosen)[0] == "not computed"


def test_a_batch_with_a_cell_twice_is_refused(tmp_path):
    job = parse_job(JOB_3D)
    with AtlasWriter.open(tmp_path / "a.nc", job, FIELDS) as writer:
        with pytest.raises(AtlasError, match="a cell twice"):
            writer.write([flat_results([1, 2], job.shape), flat_results([2, 3], job.shape)])


def test_encoded_messages_round_trip_and_are_cut_on_a_character_boundary():
    messages = ["reached t_end", "é" * 200, "", "x" * 300]
    encoded = encode_status(messages)
    assert encoded.shape == (4, 256) and encode_status(encoded) is encoded
    back = decode_status(encoded)
    assert back[0] == "reached t_end" and back[1] == "é" * 128 and back[2] == "" and back[3] == "x" * 256


def test_parts_cut_the_first_axis_and_the_index_reads_them_in_place(tmp_path):
    job = parse_job(JOB_3D)
    assert atlas_parts.split_rows(10, 3) == [(0, 3), (3, 7), (7, 10)]
    path = tmp_path / "whole.nc"
    layout = atlas_parts.prepare(path, job, FIELDS, groups=2)
    assert [p.rows for p in layout.parts] == [(0, 2), (2, 3)]
    assert [p.offset for p in layout.parts] == [0, 40]
    assert np.array_equal(layout.parts[1].job.axes[0].values, job.axes[0].values[2:])
    # before any part exists, the whole grid reads as not computed
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds["regime"].shape == (3, 4, 5) and (ds["regime"].values == 0).all()
        np.testing.assert_array_equal(ds["e"].values, [0.8, 0.85, 0.9, 0.95, 0.99])
    part = layout.parts[1]
    with AtlasWriter.open(part.path, part.job, FIELDS, first_row=part.first_row) as writer:
        writer.write([flat_results(np.arange(3, 9), part.job.shape)])
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        lyapunov = ds["lyapunov"].values.reshape(-1)
        np.testing.assert_array_equal(lyapunov[40 + 3:40 + 9], np.arange(3, 9))
        assert np.isnan(lyapunov[:43]).all() and int((ds["regime"].values != 0).sum()) == 6
    status = read_status(path).reshape(-1)
    assert status[43] == "cell 3" and status[44] == "reached t_end"   # part 1's first failure, through the index
    # the same job finds the same parts; another job is refused; a restart on one group makes one file
    assert atlas_parts.prepare(path, job, FIELDS, groups=5).parts == layout.parts
    with pytest.raises(AtlasError, match="made by a different job"):
        atlas_parts.prepare(path, parse_job(JOB_3D.replace("window = 5.0", "window = 6.0")), FIELDS, groups=2)
    assert atlas_parts.prepare(path, job, FIELDS, groups=1, restart=True) is None
    assert not path.exists() and not atlas_parts.parts_directory(path).exists()


def test_a_parts_job_keeps_the_recipe_of_its_rows_and_the_fingerprint_of_its_values(tmp_path):
    """A part's first axis is rows of the job's: its atlas keeps the recipe and the rows, not the
    values; its fingerprint is of the values, as when they were a list; pickled (to the other
    ranks) it stays a read-only array."""
    import hashlib
    import json
    import pickle

    from rocksweep.jobspec import stored_axis_values

    job = parse_job(JOB_3D.replace("num = 3", "num = 1001"))
    part = atlas_parts.part_job(job, (400, 701))
    axis = part.axes[0]
    assert axis.rows == (400, 701) and axis.size == 301 and np.array_equal(axis.values, job.axes[0].values[400:701])
    stored = json.loads(part.stored_canonical_text())["axes"]["A_h"]
    assert stored == {"start": 1.0, "stop": 2.0, "num": 1001, "rows": [400, 701]}
    assert stored_axis_values("A_h", stored).tobytes() == axis.values.tobytes()
    assert atlas_parts.part_job(part, (1, 3)).axes[0].rows == (401, 403)   # rows of rows
    listed = {k: ({n: v.tolist() for n, v in value.items()} if k == "axes" else value)
              for k, value in part.canonical().items()}
    assert part.fingerprint() == hashlib.sha256(json.dumps(listed, sort_keys=True, allow_nan=True).encode()).hexdigest()
    again = pickle.loads(pickle.dumps(part))
    assert again == part and again.fingerprint() == part.fingerprint() and not again.axes[0].values.flags.writeable


def test_compact_keeps_every_value_in_a_smaller_file_that_a_run_rewrites_uncompressed(tmp_path):
    job = parse_job(JOB_3D.replace("e = [0.8, 0.85, 0.9, 0.95, 0.99]", "e = { start = 0.5, stop = 0.99, num = 200 }"))
    path = tmp_path / "a.nc"
    n = math.prod(job.shape)
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([flat_results(np.arange(n - 1), job.shape)])
    with pytest.raises(AtlasError, match="1 of 2400 cells not computed yet"):
        compact(path)
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([flat_results([n - 1], job.shape)])
    kept = tmp_path / "kept.nc"
    kept.write_bytes(path.read_bytes())
    result = compact(path)
    assert result.bytes_after < result.bytes_before / 2
    assert same_values(path, kept, ignore=()) == []
    with h5py.File(path, "r") as h5:
        assert h5["lyapunov"].compression == "gzip" and h5["lyapunov"].shuffle and h5["lyapunov"].fletcher32
        assert "compacted" in h5.attrs["history"]
    with xr.open_dataset(path) as ds:  # plain xarray, its default engine
        failures = [t for t in ds["failure_message"].values if t]
        assert failures == [f"cell {c}" for c in range(3, n, FAILING)]
        assert ds["failure"].values.reshape(-1)[3 + FAILING] == 1
    assert read_status(path).reshape(-1)[3 + FAILING] == f"cell {3 + FAILING}"
    # a run of the job (with cells to retry, say) rewrites it uncompressed first, keeping every value
    with AtlasWriter.open(path, job, FIELDS) as writer:
        assert any("uncompressed" in note for note in writer.notes)
    assert same_values(path, kept, ignore=()) == []
    with h5py.File(path, "r") as h5:
        assert h5["lyapunov"].compression is None


def test_compact_single_precision_rounds_the_float64_fields_and_no_run_resumes_it(tmp_path):
    job = parse_job(JOB_3D)
    path = tmp_path / "a.nc"
    n = math.prod(job.shape)
    results = flat_results(np.arange(n), job.shape)
    results.columns["lyapunov"] = np.arange(n) / 3.0       # not a float32: the rounding shows
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([results])
    kept = tmp_path / "kept.nc"
    kept.write_bytes(path.read_bytes())
    plain = tmp_path / "plain.nc"
    plain.write_bytes(path.read_bytes())
    rounded, full = compact(path, single_precision=True), compact(plain)
    assert rounded.bytes_after < full.bytes_after
    with xr.open_dataset(path) as small, xr.open_dataset(kept) as whole:
        for name in ("lyapunov", "strobe_theta"):
            assert whole[name].dtype == np.float64 and small[name].dtype == np.float32
            np.testing.assert_array_equal(small[name].values, whole[name].values.astype(np.float32))
        assert float(small["lyapunov"].values.reshape(-1)[1]) != 1.0 / 3.0   # rounded, as it says
        for name in ("regime", "period", "status_code", "failure", "failure_message"):
            np.testing.assert_array_equal(small[name].values, whole[name].values)
        assert "float32" in small.attrs["rocksweep_single_precision"]
    assert read_status(path).reshape(-1)[3] == "cell 3"
    with pytest.raises(AtlasError, match="--single_precision.*--restart"):
        AtlasWriter.open(path, job, FIELDS).__enter__()


def test_the_chunk_size_follows_the_measured_cost_and_shrinks_at_the_end():
    sizer = ChunkSizer(workers=4)
    assert sizer.next_size(10 ** 6) == FIRST_CHUNK_CELLS
    for _ in range(4):  # each worker's first chunk (compiling the kernel) does not count
        sizer.observe(FIRST_CHUNK_CELLS, 30.0)
    assert sizer.next_size(10 ** 6) == FIRST_CHUNK_CELLS
    sizer.observe(100, 100 * 2.5e-3)   # 2.5 ms a cell
    assert sizer.next_size(10 ** 6) == int(TARGET_CHUNK_SECONDS / 2.5e-3)
    assert sizer.next_size(800) == 800 // (4 * 4)   # the last cells in short chunks
    assert sizer.next_size(3) == int(TAIL_MIN_CHUNK_SECONDS / 2.5e-3)   # not below 20 ms of CPU
    sizer.observe(1000, 0.0)  # cells that cost nothing measurable: the cap
    assert ChunkSizer(workers=1, fixed=7).next_size(10 ** 6) == 7
    cheap = ChunkSizer(workers=1)
    cheap.observe(1, 0.0)
    cheap.observe(10, 1e-6)
    assert cheap.next_size(10 ** 9) == MAX_CHUNK_CELLS
    many = ChunkSizer(workers=1000, in_flight=2)  # the replies a master may hold stay bounded
    for _ in range(1001):
        many.observe(10, 1e-6)
    assert many.next_size(10 ** 9) == MAX_CELLS_IN_FLIGHT // 2000


def test_a_task_carries_the_runs_of_its_cells():
    cells = np.array([3, 4, 5, 9, 11, 12])
    runs = transport.cell_runs(cells)
    np.testing.assert_array_equal(runs, [[3, 6], [9, 10], [11, 13]])
    np.testing.assert_array_equal(transport.cells_of_runs(runs), cells)
    assert transport.cell_runs(np.arange(10 ** 6)).shape == (1, 2)


def test_a_recipe_gives_every_cell_its_grid_values():
    job = parse_job(JOB_3D)
    recipe = sweep.CellRecipe.from_job(job)
    for cell in (0, 7, 59):
        index = recipe.index(cell)
        assert index == tuple(int(i) for i in np.unravel_index(cell, job.shape))
        assert recipe.kwargs(index) == job.cell_kwargs(index)


def test_every_rocksweep_command_of_the_cluster_page_parses():
    import re
    import shlex
    from pathlib import Path

    from rocksweep.cli.main import build_parser

    text = (Path(__file__).resolve().parents[2] / "docs" / "cluster.md").read_text(encoding="utf-8")
    commands = [shlex.split(line.split("-m rocksweep", 1)[-1] if "-m rocksweep" in line else line[len("rocksweep"):])
                for line in re.findall(r"^(?:mpiexec .*-m rocksweep .*|rocksweep \w+ .*)$", text, flags=re.MULTILINE)]
    assert len(commands) >= 3
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)


def test_run_compact_leaves_one_compressed_atlas_of_the_same_cells(tmp_path, capsys):
    from rocksweep.cli.main import main

    from sweep_jobs import TINY, same_cells

    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    plain, small = tmp_path / "plain.nc", tmp_path / "small.nc"
    assert main(["run", str(job_file), "--out", str(plain), "--quiet"]) == 0
    assert main(["run", str(job_file), "--out", str(small), "--quiet", "--compact"]) == 0
    assert f"{small}: compacted" in capsys.readouterr().out
    same_cells(plain, small)
    with h5py.File(small, "r") as h5:
        assert h5["regime"].compression == "gzip"


def test_ranks_per_group_falls_back_from_the_keyword_to_the_environment_to_the_default(monkeypatch):
    monkeypatch.delenv("ROCKSWEEP_RANKS_PER_GROUP", raising=False)
    assert sweep.resolve_ranks_per_group() == sweep.DEFAULT_RANKS_PER_GROUP
    monkeypatch.setenv("ROCKSWEEP_RANKS_PER_GROUP", "64")
    assert sweep.resolve_ranks_per_group() == 64 and sweep.resolve_ranks_per_group(8) == 8
    with pytest.raises(ValueError, match=r"`ranks_per_group` must be >= 2: a master and at least one worker \(got 1\)"):
        sweep.resolve_ranks_per_group(1)
    monkeypatch.setenv("ROCKSWEEP_RANKS_PER_GROUP", "many")
    with pytest.raises(ValueError, match="ROCKSWEEP_RANKS_PER_GROUP must be an integer >= 2 \\(got 'many'\\)"):
        sweep.resolve_ranks_per_group()


def test_an_atlas_in_parts_resumes_retries_its_failed_cells_and_keeps_its_lock_serially(tmp_path, monkeypatch):
    """The parts' path without MPI: an index made for two groups, then serial runs over it."""
    import importlib

    from rocksweep.atlas.lock import AtlasBusy
    from rocksweep.sweep.engine import record_fields

    from sweep_jobs import TINY, same_cells

    job = parse_job(TINY)
    whole = tmp_path / "whole.nc"
    layout = atlas_parts.prepare(whole, job, record_fields(job), groups=2)
    assert [p.rows for p in layout.parts] == [(0, 2), (2, 4)]
    classify = importlib.import_module("rocksweep.analysis.classify")
    original = classify.classify_cell

    def flaky(settings=None, **kwargs):
        if kwargs["A_h"] == 3.0:  # the second part's first row
            raise RuntimeError("injected at A_h = 3")
        return original(settings, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(classify, "classify_cell", flaky)
        summary = sweep.run(job, out=whole, comm=None, progress=False)
    assert summary.cells_computed == 12 and summary.cells_failed == 3 and summary.cells_failed_total == 3
    status = read_status(whole)
    assert status[2, 0] == "failed: RuntimeError: injected at A_h = 3"
    # a part held by another writer keeps a run of the whole out
    with AtlasWriter.open(layout.parts[1].path, layout.parts[1].job, record_fields(job)):
        with pytest.raises(AtlasBusy):
            sweep.run(job, out=whole, comm=None, progress=False, retry_failed=True)
    summary = sweep.run(job, out=whole, comm=None, progress=False, retry_failed=True)
    assert summary.cells_retried == 3 and summary.cells_computed == 3 and summary.cells_failed_total == 0
    reference = tmp_path / "reference.nc"
    sweep.run(job, out=reference, comm=None, progress=False)
    same_cells(whole, reference)
    assert part_files(whole) == [p.path for p in layout.parts]
