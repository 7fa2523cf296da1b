"""A batch written as one HDF5 selection a variable (``writer._BatchSelection``) against the
per-block write it replaced (kept in benchmarks/master_ceiling.py, not in the package, as the reference): out-of-order and
gapped batches on grids of one, two and three axes, with strobe points, compared cell for cell."""
import math
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from rocksweep.atlas.writer import AtlasWriter, CellResults, _BatchSelection, _pack
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import RECORD_FIELDS

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
# the per-block write the selection replaced, as master_ceiling's writes section times it
from master_ceiling import block_by_block_write as reference_write  # noqa: E402

FIELDS = RECORD_FIELDS

HEAD = """
schema_version = 1
name = "batch-write"
[block]
psi = 0.25
[parameters]
Omega = 15.708
{fixed}
[grid]
{grid}
[settings]
transient = 10.0
window = 5.0
[output]
strobe_points = 3
"""

GRIDS = {
    "one axis": ("e = 0.9", "A_h = { start = 1.0, stop = 2.0, num = 300 }"),
    "two axes": ("e = 0.9", "A_h = { start = 1.0, stop = 2.0, num = 23 }\nA_v = { start = 0.0, stop = 1.5, num = 13 }"),
    "three axes": ("", "A_h = { start = 1.0, stop = 2.0, num = 5 }\nA_v = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]\n"
                       "e = { start = 0.8, stop = 0.99, num = 11 }"),
}


def chunk_results(cells, shape):
    """Results whose every value names its cell (lyapunov the flat index, period the last grid
    index, the strobe points +-cell and 2 x cell); every seventh cell failed with a message that
    names its chunk's first cell."""
    cells = np.asarray(cells, dtype=np.int64)
    n = cells.size
    failed = cells % 7 == 2
    local = np.where(failed, 0, -1).astype(np.int32)
    return CellResults(
        lead=None, cols=cells,
        columns={"regime": np.where(failed, REGIMES["failed"], REGIMES["periodic"]).astype("i1"),
                 "lyapunov": cells + 0.5, "period": np.unravel_index(cells, shape)[-1].astype("i4"),
                 "status_code": np.where(failed, -1, 1).astype("i1"), "converged": (cells % 2).astype("i1"),
                 "failure": local, "cpu_seconds": (cells * 1e-3).astype("f4")},
        failures=(f"failed: chunk of {cells[0]}",) if failed.any() else (),
        strobe_theta=np.stack([cells, -cells, 2 * cells], axis=1) * 1.0,
        strobe_dtheta=np.stack([-cells, cells, cells], axis=1) * 0.25)


def batches(n_cells, rng):
    """Batches of chunks of consecutive cells, each batch's chunks in a shuffled order and with
    gaps that later batches fill, a lone cell, and last a batch of the grid's first and last cells
    (spread wider than a box: written against the flat memory space). Every cell once in all."""
    cuts = np.sort(rng.choice(np.arange(1, n_cells - 1), size=min(60, n_cells // 5), replace=False))
    chunks = [c for c in np.split(np.arange(1, n_cells - 1), cuts) if c.size]
    rng.shuffle(chunks)
    out = [chunks[k:k + 6] for k in range(0, len(chunks), 6)]
    out.append([np.array([0]), np.array([n_cells - 1])])
    return out


@pytest.mark.parametrize("grid", sorted(GRIDS))
@pytest.mark.parametrize("strobes_in_box", [True, False])
def test_a_batch_written_as_one_selection_equals_the_block_by_block_write(tmp_path, monkeypatch, grid,
                                                                          strobes_in_box):
    if not strobes_in_box:   # as when the strobe points' box would pass BOX_BYTES: flat, the others boxed
        in_box = _BatchSelection.in_box
        monkeypatch.setattr(_BatchSelection, "in_box", lambda self, trailing, itemsize:
                            not trailing and in_box(self, trailing, itemsize))
    fixed, axes = GRIDS[grid]
    job = parse_job(HEAD.format(fixed=fixed, grid=axes), source="batch-write.toml")
    shape, n_cells = job.shape, math.prod(job.shape)
    rng = np.random.default_rng(11)
    plan = batches(n_cells, rng)
    boxed = []
    with AtlasWriter.open(tmp_path / "one.nc", job, FIELDS) as one, \
            AtlasWriter.open(tmp_path / "blocks.nc", job, FIELDS) as blocks:
        for k, batch in enumerate(plan):
            results = [chunk_results(c, shape) for c in batch]
            pieces, _, flat = _pack(shape, results)
            boxed.append(_BatchSelection(shape, pieces, flat).boxed)
            one.write(results)
            reference_write(blocks, [chunk_results(c, shape) for c in batch])
            if k == 1:  # mid-run: the cells written so far, and only those, are done in both
                assert one.count_todo() == blocks.count_todo() == n_cells - sum(c.size for b in plan[:2] for c in b)
        assert one.count_todo() == blocks.count_todo() == 0
    assert any(boxed) and not all(boxed)   # both memory layouts were written
    with h5py.File(tmp_path / "one.nc", "r") as a, h5py.File(tmp_path / "blocks.nc", "r") as b:
        names = [n for n, o in a.items() if isinstance(o, h5py.Dataset)]
        assert {"strobe_theta", "failure_message", "converged", "cpu_seconds"} <= set(names)
        for name in names:
            np.testing.assert_array_equal(a[name][...], b[name][...], err_msg=name)
        # and the values are the cells' own (not merely the same mistake twice)
        cells = np.arange(n_cells)
        np.testing.assert_array_equal(a["lyapunov"][...].reshape(-1), cells + 0.5)
        np.testing.assert_array_equal(a["period"][...], np.indices(shape)[-1])
        np.testing.assert_array_equal(a["strobe_theta"][...].reshape(-1, 3), np.stack([cells, -cells, 2 * cells], 1))
        np.testing.assert_array_equal(a["strobe_dtheta"][...].reshape(-1, 3), np.stack([-cells, cells, cells], 1) / 4)
        np.testing.assert_array_equal(a["converged"][...].reshape(-1), cells % 2)
        regime = a["regime"][...].reshape(-1)
        assert (regime[cells % 7 == 2] == REGIMES["failed"]).all() and (regime[cells % 7 != 2] == REGIMES["periodic"]).all()


def test_a_gapped_batch_leaves_the_cells_between_its_blocks_as_they_were(tmp_path):
    job = parse_job(HEAD.format(fixed="e = 0.9", grid=GRIDS["two axes"][1]), source="batch-write.toml")
    shape = job.shape
    first = [np.arange(10, 30), np.arange(40, 41), np.arange(45, 70)]   # gaps 30-39 and 41-44
    with AtlasWriter.open(tmp_path / "a.nc", job, FIELDS) as writer:
        writer.write([chunk_results(c, shape) for c in reversed(first)])
        pieces, _, flat = _pack(shape, [chunk_results(c, shape) for c in first])
        assert _BatchSelection(shape, pieces, flat).boxed   # laid out in its box
    with h5py.File(tmp_path / "a.nc", "r") as h5:
        lyapunov = h5["lyapunov"][...].reshape(-1)
        regime = h5["regime"][...].reshape(-1)
        theta = h5["strobe_theta"][...].reshape(-1, 3)
    written = np.concatenate(first)
    np.testing.assert_array_equal(lyapunov[written], written + 0.5)
    np.testing.assert_array_equal(theta[written, 2], 2 * written)
    untouched = np.setdiff1d(np.arange(math.prod(shape)), written)
    assert np.isnan(lyapunov[untouched]).all() and np.isnan(theta[untouched]).all()
    assert (regime[untouched] == REGIMES["not_computed"]).all()
