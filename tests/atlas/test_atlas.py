"""The atlas file: skeleton, partial fill, CF attributes, resume, refusal of another job's atlas."""
import subprocess
import sys

import h5py
import numpy as np
import pytest
import xarray as xr

from rocksweep.atlas import writer as atlas_module
from rocksweep.atlas.reader import read_status
from rocksweep.atlas.writer import (FAILURE_LENGTH, AtlasError, AtlasMismatch, AtlasWriter, CellResults, encode_status,
                             open_atlas)
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIME_NAMES, REGIMES

from sweep_jobs import RECORD_FIELDS

FIELDS = RECORD_FIELDS

JOB = """
schema_version = 1
name = "atlas-test"
[block]
psi = 0.25
[parameters]
Omega = 15.708
e = 0.9
[grid]
A_h = { start = 1.0, stop = 2.0, num = 3 }
A_v = [0.0, 0.5, 1.0, 1.5]
[settings]
transient = 10.0
window = 5.0
[output]
strobe_points = 2
"""


def results(lead, cols, regime=REGIMES["periodic"], k=2):
    cols = np.asarray(cols, dtype=np.int64)
    n = cols.size
    return CellResults(lead=lead, cols=cols,
                       columns={"regime": np.full(n, regime, dtype="i1"), "lyapunov": -0.5 - cols.astype(float),
                                "period": np.full(n, 3, dtype="i4"), "converged": np.ones(n, dtype="i1"),
                                "status_code": np.zeros(n, dtype="i1"), "failure": np.full(n, -1, dtype="i4"),
                                "cpu_seconds": np.full(n, 0.01)},
                       strobe_theta=np.full((n, k), 0.25),
                       strobe_dtheta=np.full((n, k), -1.0))


@pytest.fixture()
def job():
    return parse_job(JOB, source="atlas-test.toml")


def test_skeleton_opens_in_xarray_with_every_cell_not_computed(tmp_path, job):
    path = tmp_path / "a.nc"
    AtlasWriter.open(path, job, FIELDS).close()
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert dict(ds.sizes) == {"A_h": 3, "A_v": 4, "strobe": 2, "failure_row": 16}
    assert ds["regime"].dtype == np.int8
    assert (ds["regime"].values == REGIMES["not_computed"]).all()
    assert np.isnan(ds["lyapunov"].values).all()
    assert (read_status(path) == "not computed").all()
    assert (ds["failure_message"].values == "").all()
    assert np.isnan(ds["strobe_theta"].values).all()
    np.testing.assert_array_equal(ds["A_v"].values, [0.0, 0.5, 1.0, 1.5])
    ds.close()
    assert not list(tmp_path.glob(".*skeleton*"))


def test_cf_attributes_and_provenance(tmp_path, job):
    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.begin_run("rocksweep run atlas-test.toml", ranks=3)
    with h5py.File(path, "r") as h5:
        for name, var in h5.items():
            if name in ("failure_row", "message_length", "failure_message"):  # dimensions, a table of texts
                continue
            assert "units" in var.attrs and "long_name" in var.attrs, name
        for axis in ("A_h", "A_v", "strobe"):
            assert "_FillValue" not in h5[axis].attrs
        regime = h5["regime"].attrs
        assert "_FillValue" not in regime
        assert regime["flag_values"].dtype == np.int8
        assert list(regime["flag_values"]) == sorted(REGIME_NAMES)
        assert regime["flag_meanings"].split() == [REGIME_NAMES[c] for c in sorted(REGIME_NAMES)]
        assert np.isnan(h5["lyapunov"].attrs["_FillValue"]).all()
        assert (h5["period"].attrs["_FillValue"] == -1).all()
        assert list(h5["converged"].attrs["flag_meanings"].split()) == ["false", "true"]
        attrs = h5.attrs
        assert attrs["Conventions"] == "CF-1.10"
        assert attrs["rocksweep_job_text"] == JOB
        assert attrs["rocksweep_job_fingerprint"] == job.fingerprint()
        assert attrs["rocksweep_ranks"] == 3
        assert attrs["rocksweep_command"] == "rocksweep run atlas-test.toml"
        assert "numba" in attrs["source"] and "HDF5" in attrs["source"]
        assert "run 1: rocksweep run atlas-test.toml (3 rank(s))" in attrs["history"]
    ds = open_atlas(path)
    for name in ("e", "Omega", "psi", "A_v"):
        assert name in ds.coords
    assert ds["e"].attrs["units"] == "1" and ds["psi"].attrs["units"] == "rad"
    ds.close()


def test_partial_atlas_opens_and_selects_by_regime(tmp_path, job):
    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([results((0,), [0, 1]), results((2,), [3], regime=REGIMES["chaotic"])])
        assert writer.count_todo() == 12 - 3
    ds = open_atlas(path)
    assert ds["regime"].dtype == np.int8
    assert ds["regime"].values[0, 1] == REGIMES["periodic"]
    assert ds["lyapunov"].values[0, 1] == -1.5
    assert ds.regimes.status().values[2, 3] == "reached t_end"
    assert ds.regimes.status().values[1, 1] == "not computed"
    np.testing.assert_array_equal(ds["strobe_theta"].values[0, 0], [0.25, 0.25])
    counts = ds.regimes.counts()
    assert counts["periodic"] == 2 and counts["chaotic"] == 1 and counts["not_computed"] == 9
    assert ds.regimes.fractions()["periodic"] == pytest.approx(2 / 3)
    chaotic = ds.regimes.select("chaotic")
    assert int(np.isfinite(chaotic["lyapunov"].values).sum()) == 1
    assert ds.regimes.names().values[2, 3] == "chaotic"
    assert int(ds.regimes.mask("periodic", "chaotic").sum()) == 3
    with pytest.raises(ValueError, match="unknown regime 'choatic'"):
        ds.regimes.mask("choatic")
    ds.close()


def test_live_atlas_opens_in_another_process(tmp_path, job):
    path = tmp_path / "a.nc"
    code = ("import sys, xarray as xr; ds = xr.open_dataset(sys.argv[1], engine='h5netcdf'); "
            "print(int((ds.regime != 0).sum()))")
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([results((1,), [0, 1, 2])])
        seen = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert seen.returncode == 0, seen.stderr
    assert seen.stdout.strip() == "3"


def test_resume_offers_only_cells_not_done(tmp_path, job):
    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([results((0,), [0, 1, 2, 3]), results((1,), [1, 3])])
    with AtlasWriter.open(path, job, FIELDS) as writer:
        assert writer.count_todo() == 6
        chunks = list(writer.todo_chunks(chunk_size=3))
    cells = [(lead + (int(c),)) for lead, cols in chunks for c in cols]
    assert cells == [(1, 0), (1, 2), (2, 0), (2, 1), (2, 2), (2, 3)]
    assert all(len(cols) <= 3 for _, cols in chunks)
    ds = open_atlas(path)
    assert ds["lyapunov"].values[0, 3] == -3.5  # kept from the first run
    ds.close()


def test_restart_starts_over(tmp_path, job):
    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([results((0,), [0, 1])])
    with AtlasWriter.open(path, job, FIELDS, restart=True) as writer:
        assert writer.count_todo() == 12


def test_atlas_of_another_job_is_refused_with_the_difference(tmp_path, job):
    path = tmp_path / "a.nc"
    AtlasWriter.open(path, job, FIELDS).close()
    other = parse_job(JOB.replace("transient = 10.0", "transient = 20.0").replace("num = 3", "num = 5"),
                      source="other.toml")
    with pytest.raises(AtlasMismatch) as err:
        AtlasWriter.open(path, other, FIELDS)
    message = str(err.value)
    assert "settings.transient: atlas 10.0, job 20.0" in message
    assert "grid.A_h: atlas" in message and "--restart" in message
    # a job that differs only in name, path or chunking is the same job
    same = parse_job(JOB.replace('name = "atlas-test"', 'name = "renamed"') + "[sweep]\nchunk_size = 2\n")
    AtlasWriter.open(path, same, FIELDS).close()


def test_a_file_that_is_not_an_atlas_is_refused(tmp_path, job):
    path = tmp_path / "plain.nc"
    with h5py.File(path, "w") as h5:
        h5["x"] = np.arange(3)
    with pytest.raises(AtlasError, match="not a rocksweep atlas"):
        AtlasWriter.open(path, job, FIELDS)
    with pytest.raises(AtlasError, match="not a rocksweep atlas"):
        open_atlas(path)
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(b"not hdf5 at all")
    with pytest.raises(AtlasError, match="cannot open as an atlas"):
        AtlasWriter.open(garbage, job, FIELDS)


def test_rows_are_read_in_slabs_without_losing_cells(tmp_path, monkeypatch):
    # a 3-axis job, with slabs forced smaller than one row: every cell comes out once, in C order
    monkeypatch.setattr(atlas_module, "SLAB_BYTES", 3)
    text = JOB.replace("[grid]", "[grid]\ne = [0.5, 0.9]").replace("e = 0.9\n", "")
    job3 = parse_job(text)
    path = tmp_path / "a3.nc"
    with AtlasWriter.open(path, job3, FIELDS) as writer:
        writer.write([results((1, 2), [1, 2])])
        chunks = list(writer.todo_chunks(chunk_size=2))
    cells = [lead + (int(c),) for lead, cols in chunks for c in cols]
    expected = [i for i in np.ndindex(2, 3, 4) if i not in ((1, 2, 1), (1, 2, 2))]
    assert cells == expected


def test_a_message_is_cut_on_a_character_boundary():
    long = "é" * FAILURE_LENGTH
    encoded = encode_status([long, "ok"])
    text = b"".join(encoded[0]).decode("utf-8")
    assert text == "é" * (FAILURE_LENGTH // 2)
    assert b"".join(encoded[1]).rstrip(b"\0") == b"ok"


def failing(lead, cols, messages):
    """Results of failed cells, the i-th with ``messages[i]``."""
    out = results(lead, cols, regime=REGIMES["failed"])
    distinct = tuple(dict.fromkeys(messages))
    out.columns["failure"] = np.array([distinct.index(m) for m in messages], dtype="i4")
    out.columns["status_code"][:] = -1
    out.failures = distinct
    return out


def test_failure_messages_are_kept_once_each_in_a_fixed_table_that_a_resume_goes_on_filling(tmp_path, job):
    from rocksweep.atlas.writer import overflow_message

    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([failing((0,), [0, 1, 2], ["failed: A", "failed: B", "failed: A"])])
        writer.write([failing((1,), [0], ["failed: B"])])
    with h5py.File(path, "r") as h5:
        np.testing.assert_array_equal(h5["failure"][0, :3], [0, 1, 0])
        assert h5["failure"][1, 0] == 1 and h5["failure"][2, 0] == -1
        assert h5["failure_message"].shape == (16, 256)
    with AtlasWriter.open(path, job, FIELDS) as writer:   # a resume finds the rows taken
        writer.write([failing((1,), [1], ["failed: A"])] + [failing((2,), [c], [f"failed: {c}"]) for c in range(4)])
        writer.write([failing((1,), [2, 3], ["failed: again A", "failed: A"])])
    status = read_status(path)
    assert list(status[0, :3]) == ["failed: A", "failed: B", "failed: A"] and status[1, 1] == "failed: A"
    assert list(status[2]) == [f"failed: {c}" for c in range(4)] and status[1, 3] == "failed: A"
    assert status[1, 2] == "failed: again A"
    # the table full (16 rows: 15 messages and the one that says it is full), a new message is not kept
    many = [failing((0,), [3], [f"failed: more {i}"]) for i in range(12)]
    with AtlasWriter.open(path, job, FIELDS) as writer:
        for one in many:
            writer.write([one])
    with h5py.File(path, "r") as h5:
        assert h5["failure"][0, 3] == 15
    assert read_status(path)[0, 3] == overflow_message(16) and "full (15 distinct ones)" in overflow_message(16)
    assert read_status(path)[0, 0] == "failed: A"


def test_the_status_codes_and_their_texts_are_in_the_atlas_for_a_plain_netcdf_reader(tmp_path, job):
    from rocksweep.status import STATUS_MESSAGES, STATUS_WORDS

    path = tmp_path / "a.nc"
    AtlasWriter.open(path, job, FIELDS).close()
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        attrs = ds["status_code"].attrs
        assert list(attrs["flag_values"]) == [-1] + list(range(len(STATUS_MESSAGES)))
        assert attrs["flag_meanings"].split()[1:] == list(STATUS_WORDS)
        for code, message in enumerate(STATUS_MESSAGES):
            assert f"{code}: {message}" in attrs["comment"]


def test_a_damaged_row_of_the_failure_table_resets_the_cells_that_name_it(tmp_path, job):
    from rocksweep.atlas import check as atlas_check

    path = tmp_path / "a.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([failing((0,), [0, 1], ["failed: A", "failed: B"]), results((1,), [0])])
    with h5py.File(path, "r") as h5:
        chunk = h5["failure_message"].id.get_chunk_info(0)
    with open(path, "r+b") as f:
        f.seek(chunk.byte_offset + 3)
        byte = f.read(1)
        f.seek(chunk.byte_offset + 3)
        f.write(bytes([byte[0] ^ 0xFF]))
    with h5py.File(path, "r") as h5:
        report = atlas_check.scan(h5, path)
    assert report.damaged == 2 and report.mask[0, 0] and report.mask[0, 1] and not report.mask[1, 0]
    assert any("failure_message" in line and "computed again" in line for line in report.describe())
    with AtlasWriter.open(path, job, FIELDS) as writer:  # the repair: those two cells to compute again
        assert writer.count_todo() == 12 - 1
