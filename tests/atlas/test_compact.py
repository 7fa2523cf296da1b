"""``rocksweep compact``: every value back to the bit, in zlib chunks of whole rows up to 1 MiB;
``verify`` on a compacted atlas, a damaged compressed chunk found; a codec this HDF5 cannot decode
named in one line instead of read as damage."""
import math

import h5py
import numpy as np
import pytest

from rocksweep.atlas import check as atlas_check
from rocksweep.atlas.compact import COMPACT_CHUNK_BYTES, ZLIB_LEVEL, compact, compact_chunks
from rocksweep.atlas.reader import AtlasError, open_atlas
from rocksweep.atlas.writer import COMPACTED_ATTRIBUTE, AtlasWriter, CellResults
from rocksweep.cli.main import main
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import RECORD_FIELDS

FIELDS = {name: field for name, field in RECORD_FIELDS.items() if name != "converged"}

JOB = """
schema_version = 1
name = "compact"
[block]
psi = 0.25
[parameters]
Omega = 15.708
e = 0.9
[grid]
A_h = { start = 1.0, stop = 2.0, num = 60 }
A_v = { start = 0.0, stop = 1.0, num = 400 }
[settings]
transient = 10.0
window = 5.0
[output]
strobe_points = 3
"""


def random_results(n, seed=0):
    """Every cell periodic, its float fields random to the last bit (as an orbit's are), some NaN,
    one NaN with a payload of its own: nothing that a lossy step could keep by luck."""
    rng = np.random.default_rng(seed)
    lyapunov = rng.standard_normal(n)
    lyapunov[::7] = np.nan
    lyapunov[5] = np.frombuffer(np.uint64(0x7FF8_0000_0000_0ABC).tobytes(), dtype=np.float64)[0]
    return CellResults(lead=None, cols=np.arange(n),
                       columns={"regime": np.full(n, REGIMES["periodic"], dtype="i1"), "lyapunov": lyapunov,
                                "period": rng.integers(1, 9, n).astype("i4"), "status_code": np.zeros(n, "i1"),
                                "failure": np.full(n, -1, "i4"), "cpu_seconds": rng.random(n)},
                       strobe_theta=rng.standard_normal((n, 3)), strobe_dtheta=rng.standard_normal((n, 3)))


@pytest.fixture
def finished(tmp_path):
    """A finished atlas of 24 000 cells and an untouched copy of it."""
    job = parse_job(JOB)
    path, kept = tmp_path / "a.nc", tmp_path / "kept.nc"
    with AtlasWriter.open(path, job, FIELDS) as writer:
        writer.write([random_results(math.prod(job.shape))])
    kept.write_bytes(path.read_bytes())
    return path, kept


def test_compaction_gives_back_every_value_to_the_bit_in_whole_rows_of_zlib(finished):
    path, kept = finished
    compact(path)
    with h5py.File(path, "r") as small, h5py.File(kept, "r") as whole:
        names = atlas_check.cell_variables(whole)
        assert set(names) >= {"lyapunov", "strobe_theta", "cpu_seconds", "regime"}
        assert names == atlas_check.cell_variables(small)
        for name in names:
            a, b = whole[name][...], small[name][...]
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), name   # NaN payloads too
            dset = small[name]
            assert dset.compression == "gzip" and dset.compression_opts == ZLIB_LEVEL
            assert dset.shuffle and dset.fletcher32
            chunk_bytes = dset.dtype.itemsize * math.prod(dset.chunks)
            assert chunk_bytes <= COMPACT_CHUNK_BYTES and dset.chunks[1:] == dset.shape[1:], name  # whole rows
            assert math.prod(dset.chunks) >= math.prod(whole[name].chunks)
        assert small["lyapunov"].chunks == (60, 400)   # 192 KB: the whole variable in one chunk
        how = small.attrs[COMPACTED_ATTRIBUTE]
        assert f"zlib level {ZLIB_LEVEL}" in (how.decode() if isinstance(how, bytes) else how)


@pytest.mark.parametrize("shape,itemsize,n_grid,expected", [
    ((60, 400), 8, 2, (60, 400)),                    # smaller than a chunk: whole
    ((10_000, 10_000), 8, 2, (13, 10_000)),          # 13 rows of 80 000 B
    ((100, 1_000_000), 8, 2, (1, 131_072)),          # a row longer than a chunk: cut
    ((50, 40, 30, 64), 8, 3, (1, 40, 30, 64)),       # strobe points of a 3-D grid, a cell's own axis whole
    ((7, 3), 1, 2, (7, 3)),
])
def test_compacted_chunks_are_whole_rows_up_to_a_mebibyte(shape, itemsize, n_grid, expected):
    chunks = compact_chunks(shape, itemsize, n_grid)
    assert chunks == expected
    assert itemsize * math.prod(chunks) <= COMPACT_CHUNK_BYTES


def test_verify_reads_a_compacted_atlas_and_finds_a_damaged_compressed_chunk(finished, capsys):
    path, _ = finished
    compact(path)
    assert main(["verify", str(path)]) == 0
    assert "no damage found in 24000 cells" in capsys.readouterr().out
    with h5py.File(path, "r") as h5:
        info = h5["lyapunov"].id.get_chunk_info(0)
    with open(path, "r+b") as f:   # one byte in the middle of the compressed chunk
        f.seek(info.byte_offset + info.size // 2)
        byte = f.read(1)
        f.seek(-1, 1)
        f.write(bytes([byte[0] ^ 0xFF]))
    assert main(["verify", str(path)]) != 0
    out = capsys.readouterr()
    assert "lyapunov: 24000 cell(s)" in out.out + out.err


def test_a_codec_this_hdf5_cannot_decode_is_named_in_one_line_not_taken_for_damage(finished):
    if h5py.h5z.filter_avail(32015):
        pytest.skip("this process has the zstd filter (hdf5plugin imported?)")
    path, _ = finished
    compact(path)
    with h5py.File(path, "r+") as h5:   # lyapunov as another tool would write it: zstd (id 32015)
        values, attrs = h5["lyapunov"][...], dict(h5["lyapunov"].attrs)
        dims = [dim[0] for dim in h5["lyapunov"].dims]
        del h5["lyapunov"]
        dset = h5.create_dataset("lyapunov", data=values, chunks=values.shape, compression=32015,
                                 compression_opts=(9,), allow_unknown_filter=True)
        for key, value in attrs.items():
            if key not in ("DIMENSION_LIST", "REFERENCE_LIST"):
                dset.attrs[key] = value
        for i, scale in enumerate(dims):
            dset.dims[i].attach_scale(scale)
    with pytest.raises(AtlasError) as raised:
        open_atlas(path)
    message = str(raised.value)
    assert "\n" not in message
    assert "`lyapunov` is compressed with the HDF5 filter zstd (id 32015)" in message
    assert "import hdf5plugin" in message and "netCDF4" in message
    with h5py.File(path, "r") as h5, pytest.raises(AtlasError, match="filter zstd"):
        atlas_check.scan(h5, path)   # what verify and a run's repair read: not 24 000 damaged cells
