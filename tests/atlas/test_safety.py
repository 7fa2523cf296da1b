"""What a user does by accident, each ending as it should: Ctrl-C, two writers, a
grid far too large, a full disk, flipped bits, bad output paths, advice that would destroy data."""
import errno
import json
import os
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest
import xarray as xr

from rocksweep.atlas import writer as atlas_module
from rocksweep.sweep import sizing
from rocksweep.sweep import engine as sweep
from rocksweep.atlas.writer import AtlasDamaged, AtlasError, AtlasMismatch, AtlasWriter, open_atlas
from rocksweep.cli.main import main as cli
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import SLOW, TINY, same_cells, start_slow_run, tiny_job, wait_for_cells

@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("reference") / "slow.nc"
    sweep.run(parse_job(SLOW), out=path, comm=None, progress=False)
    return path


def regimes(path):
    with h5py.File(path, "r") as h5:
        return h5["regime"][...]


# --- Ctrl-C and SIGTERM ------------------------------------------------------------------------------

@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_serial_run_keeps_what_is_done_and_a_resume_is_exact(tmp_path, slow_reference, signum):
    out = tmp_path / "interrupted.nc"
    process = start_slow_run(tmp_path, out)
    wait_for_cells(process, out)
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=30)  # "a second or two" on a quiet machine
    assert process.returncode == 128 + signum, stderr
    assert f"interrupted by {signal.Signals(signum).name}" in stdout
    codes = regimes(out)
    assert not (codes == REGIMES["failed"]).any(), "an interrupted cell is not a failed cell"
    done = int(np.count_nonzero(codes))
    assert 0 < done < 40
    with h5py.File(out, "r") as h5:
        assert f"interrupted by {signal.Signals(signum).name}" in h5.attrs["history"]
    assert not (tmp_path / "interrupted.nc.lock").exists()
    summary = sweep.run(parse_job(SLOW), out=out, comm=None, progress=False)
    assert summary.cells_done_before == done and summary.cells_computed == 40 - done
    same_cells(out, slow_reference)


def test_a_chunk_cut_short_by_a_signal_leaves_its_other_cells_to_do(tmp_path, monkeypatch):
    # a worker that got the signal returns the rest of its chunk (or all of a chunk handed to it
    # afterwards) not computed: regime 0, never a code the next run would take for a result
    from rocksweep.sweep.interrupt import STOP

    recipe = sweep.CellRecipe.from_job(tiny_job())
    monkeypatch.setattr(STOP, "signum", signal.SIGINT)
    out = sweep.evaluate_chunk(recipe, np.array([3, 4, 5]))
    assert (out.columns["regime"] == REGIMES["not_computed"]).all()
    assert out.status_text() == ["not computed"] * 3 and np.isnan(out.columns["lyapunov"]).all()


def test_retry_failed_computes_the_failed_cells_again_and_the_summary_counts_them(tmp_path, monkeypatch, capsys):
    import importlib

    classify = importlib.import_module("rocksweep.analysis.classify")
    original = classify.classify_cell

    def flaky(settings=None, **kwargs):
        if kwargs["A_h"] == 2.0:
            raise RuntimeError("injected")
        return original(settings, **kwargs)

    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    out = tmp_path / "f.nc"
    monkeypatch.setattr(classify, "classify_cell", flaky)
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 0
    assert "3 failed cell(s) in the atlas (--retry_failed computes them again)" in capsys.readouterr().out
    monkeypatch.setattr(classify, "classify_cell", original)
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 0
    assert "already complete, all 12 cells done; nothing to compute" in capsys.readouterr().out  # failed cells left alone
    assert cli(["run", str(job_file), "--out", str(out), "--quiet", "--retry_failed"]) == 0
    printed = capsys.readouterr().out
    assert "3 cell(s) computed (0 failed, 3 failed cell(s) retried), 0 left" in printed
    reference = tmp_path / "reference.nc"
    sweep.run(tiny_job(), out=reference, comm=None, progress=False)
    same_cells(out, reference)


# --- one writer at a time ----------------------------------------------------------------------------

def test_a_second_run_is_refused_at_once_naming_the_first_and_readers_are_not_blocked(tmp_path, capsys):
    out = tmp_path / "busy.nc"
    first = start_slow_run(tmp_path, out)
    try:
        wait_for_cells(first, out)
        second = subprocess.run([sys.executable, "-m", "rocksweep", "run", str(tmp_path / "slow.toml"), "--out",
                                 str(out), "--quiet"], capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        assert f"is being written by another run: pid {first.pid} on " in second.stderr
        assert "started 20" in second.stderr and len(second.stderr.strip().splitlines()) == 1
        ds = open_atlas(out)  # a reader, while the first run writes
        assert int((ds["regime"] != 0).sum()) >= 2
        ds.close()
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    with h5py.File(out, "r") as h5:
        history = h5.attrs["history"]
    assert history.count(": rocksweep ") == 1 and "run 1 interrupted" in history  # only the first run wrote


def test_the_lock_of_a_killed_run_is_taken_over(tmp_path):
    out = tmp_path / "stale.nc"
    sweep.run(tiny_job(), out=out, comm=None, progress=False)
    # what a SIGKILL leaves: the lock file, held by nobody, naming a process that is gone
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    holder = {"host": "vm", "pid": int(dead.stdout), "started": "2026-01-01T00:00:00+00:00", "command": "x"}
    (tmp_path / "stale.nc.lock").write_text(json.dumps(holder))
    summary = sweep.run(tiny_job(), out=out, comm=None, progress=False, restart=True)
    assert summary.cells_computed == 12
    with h5py.File(out, "r") as h5:
        assert f"took over the lock of a run that is gone (pid {holder['pid']}" in h5.attrs["history"]
    assert not (tmp_path / "stale.nc.lock").exists()


# --- size ----------------------------------------------------------------------------------------------

def test_a_grid_one_digit_short_is_refused_before_anything_is_written(tmp_path, capsys):
    job_file = tmp_path / "typo.toml"
    text = TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = { start = 0.0, stop = 10.0, step = 0.00001 }").replace(
        "A_v = [0.0, 2.3, 4.5]", "A_v = [0.0, 1.0, 2.0, 2.3, 4.5, 5.0, 6.0, 7.0, 8.0, 9.0]")
    job_file.write_text(text)
    assert cli(["run", str(job_file), "--out", str(tmp_path / "typo.nc"), "--quiet"]) == 2
    err = capsys.readouterr().err
    gib = sizing.estimate(parse_job(text), sweep.record_fields()).skeleton_bytes / 2 ** 30
    assert gib > 2.0  # what the typo would have written
    assert f"10000010 cells, a {gib:.1f} GiB skeleton" in err and "above the default limit of 1000000 cells" in err
    assert "--yes" in err and "sweep.max_cells = 10000010" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["typo.toml"]


def test_sweep_max_cells_is_a_real_limit_and_yes_confirms(tmp_path, capsys):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY + "max_cells = 10\n")
    out = tmp_path / "t.nc"
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 2
    assert "above `sweep.max_cells` of 10 cells" in capsys.readouterr().err and not out.exists()
    assert cli(["run", str(job_file), "--out", str(out), "--quiet", "--yes"]) == 0
    job_file.write_text(TINY + "max_cells = 12\n")
    assert cli(["run", str(job_file), "--out", str(out), "--quiet", "--restart"]) == 0


def test_the_skeleton_byte_limit_is_computed_from_the_job(tmp_path, monkeypatch, capsys):
    job = tiny_job(TINY.replace("strobe_points = 4", "strobe_points = 100000"))
    est = sizing.estimate(job, sweep.record_fields())
    assert est.skeleton_bytes > 12 * 100000 * 16  # two strobe variables of float64
    monkeypatch.setattr(sizing, "MAX_SKELETON_BYTES", 12 * 100000 * 16)
    with pytest.raises(sizing.TooLarge, match="check `output.strobe_points`"):
        sweep.run(job, out=tmp_path / "s.nc", comm=None, progress=False)
    assert not list(tmp_path.iterdir())


def test_the_estimate_of_the_skeleton_is_its_size(tmp_path):
    job = tiny_job()
    sweep.run(job, out=tmp_path / "t.nc", comm=None, progress=False)
    est = sizing.estimate(job, sweep.record_fields())
    assert (tmp_path / "t.nc").stat().st_size <= est.skeleton_bytes


def test_leftover_skeletons_of_killed_runs_are_removed_by_the_next_run(tmp_path):
    leftover = tmp_path / ".t.nc.skeleton-999999"
    leftover.write_bytes(b"\0" * 4096)
    sweep.run(tiny_job(), out=tmp_path / "t.nc", comm=None, progress=False)
    assert not leftover.exists()
    with h5py.File(tmp_path / "t.nc", "r") as h5:
        assert "removed .t.nc.skeleton-999999 (4096 bytes), the skeleton of a killed run" in h5.attrs["history"]


def test_no_room_on_the_disk_is_one_line_before_writing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(sizing.shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(10**9, 10**9 - 1000, 1000))
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(tmp_path / "t.nc"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no room for the atlas" in err and "1000 bytes free" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]


# --- a full disk, a read-only file system ----------------------------------------------------------

@pytest.fixture()
def small_tmpfs(tmp_path):
    """A 64 KiB tmpfs (as root, where mount works), else skip: the simulated ENOSPC tests run anyway."""
    mount = tmp_path / "small"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_disk_that_fills_while_the_skeleton_is_written_is_one_line_not_a_segfault(small_tmpfs, tmp_path):
    # the free-space check is fooled (another process fills the disk after it): the write itself fails
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY.replace("strobe_points = 4", "strobe_points = 2000"))
    fooled = ("import sys, shutil; from rocksweep.sweep import sizing; "
              "sizing.shutil.disk_usage = lambda p: shutil._ntuple_diskusage(10**12, 0, 10**12); "
              "from rocksweep.cli.main import main; sys.exit(main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", fooled, "run", str(job_file), "--out", str(small_tmpfs / "t.nc"),
                           "--quiet"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr  # it was 139, a segfault
    assert done.stderr.strip().splitlines() == [done.stderr.strip()]
    assert "t.nc: cannot write the atlas's skeleton" in done.stderr and "No space left on device" in done.stderr
    assert list(small_tmpfs.iterdir()) == []


def test_a_full_disk_found_by_the_check_and_an_atlas_left_as_it_was(small_tmpfs, tmp_path, capsys):
    out = small_tmpfs / "t.nc"
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 2
    assert "no room for the atlas" in capsys.readouterr().err


def test_a_simulated_full_disk_keeps_the_atlas_as_it_was(tmp_path, monkeypatch, capsys):
    out = tmp_path / "t.nc"
    sweep.run(tiny_job(), out=out, comm=None, progress=False)
    before = out.read_bytes()

    def full(tmp, job, fields, *first_row):
        tmp.write_bytes(b"half a skeleton")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atlas_module, "build_skeleton", full)
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(out), "--quiet", "--restart"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}: cannot write the atlas's skeleton" in err
    assert "No space left on device; nothing was changed" in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.nc", "tiny.toml"]


def test_a_write_refused_during_the_run_is_one_line_and_the_atlas_keeps_what_was_written(tmp_path):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY + "chunk_size = 3\n")
    failing = ("import errno, sys; from rocksweep.atlas.writer import AtlasWriter; original = AtlasWriter._write\n"
               "calls = []\n"
               "def write(self, results):\n"
               "    calls.append(1)\n"
               "    if len(calls) == 2:\n"
               "        raise OSError(errno.ENOSPC, 'No space left on device')\n"
               "    original(self, results)\n"
               "AtlasWriter._write = write\n"
               "from rocksweep.cli.main import main; sys.exit(main(sys.argv[1:]))\n")
    out = tmp_path / "t.nc"
    done = subprocess.run([sys.executable, "-c", failing, "run", str(job_file), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0 and "No space left on device" in done.stderr
    assert "cannot write results into the atlas" in done.stderr
    kept = int(np.count_nonzero(regimes(out)))
    assert 0 < kept < 12
    summary = sweep.run(tiny_job(), out=out, comm=None, progress=False)  # the lock is taken over
    assert summary.cells_computed == 12 - kept


@pytest.fixture()
def read_only_dir(tmp_path):
    target = tmp_path / "ro"
    target.mkdir()
    if os.geteuid() == 0:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(target)], capture_output=True)
        if done.returncode != 0:
            pytest.skip("root, and cannot mount a read-only file system here")
        yield target
        subprocess.run(["umount", str(target)], check=True)
        return
    target.chmod(0o555)
    yield target
    target.chmod(0o755)


def test_a_read_only_output_is_one_line(read_only_dir, tmp_path, capsys):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(read_only_dir / "t.nc"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(read_only_dir) in err
    assert "Read-only file system" in err or "Permission denied" in err


def test_an_output_that_is_a_directory_is_one_line(tmp_path, capsys):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    (tmp_path / "out").mkdir()
    assert cli(["run", str(job_file), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a directory: give the atlas a file name" in err


def test_a_dangling_symlink_output_is_followed_not_replaced(tmp_path):
    link = tmp_path / "link.nc"
    (tmp_path / "data").mkdir()
    link.symlink_to(tmp_path / "data" / "real.nc")
    summary = sweep.run(tiny_job(), out=link, comm=None, progress=False)
    assert summary.cells_computed == 12
    assert link.is_symlink() and (tmp_path / "data" / "real.nc").is_file()
    sweep.run(tiny_job(), out=link, comm=None, progress=False, restart=True)
    assert link.is_symlink()
    assert int(np.count_nonzero(regimes(link))) == 12


# --- flipped bits ------------------------------------------------------------------------------------

def flip_byte(path, variable, chunk=0, at=3):
    """Flip one byte inside a stored chunk of ``variable``, found from HDF5's chunk offsets; return
    the chunk's index tuple."""
    with h5py.File(path, "r") as h5:
        dset = h5[variable]
        info = dset.id.get_chunk_info(chunk)
        region = tuple(slice(o, min(o + c, n)) for o, c, n in zip(info.chunk_offset, dset.chunks, dset.shape))
    with open(path, "r+b") as f:
        f.seek(info.byte_offset + at)
        byte = f.read(1)[0]
        f.seek(info.byte_offset + at)
        f.write(bytes([byte ^ 0x5A]))
    return region


@pytest.fixture()
def finished(tmp_path):
    path = tmp_path / "done.nc"
    sweep.run(tiny_job(), out=path, comm=None, progress=False)
    reference = tmp_path / "reference.nc"
    shutil.copy(path, reference)
    return path, reference


@pytest.mark.parametrize("variable", ["regime", "lyapunov", "strobe_theta", "A_v"])
def test_a_flipped_byte_is_found_named_and_recomputed(finished, variable, capsys):
    path, reference = finished
    flip_byte(path, variable)
    if variable in ("regime", "A_v"):  # what open_atlas reads at once is checked at once
        with pytest.raises(AtlasDamaged, match="damaged.*rocksweep verify"):
            open_atlas(path)
        assert cli(["plot", str(path), "--out", str(path.with_suffix(".png"))]) == 2  # one line, no traceback
        assert "damaged" in capsys.readouterr().err
    else:
        with pytest.raises(OSError, match="filter returned failure"):  # not read back: HDF5 refuses it
            xr.open_dataset(path, engine="h5netcdf")[variable].values
    assert cli(["verify", str(path)]) == 1
    printed = capsys.readouterr().out
    assert "damaged cell(s)" in printed and f"{variable}: " in printed and "checksum mismatch" in printed
    summary = sweep.run(tiny_job(), out=path, comm=None, progress=False)
    if variable == "A_v":  # a coordinate: rewritten from the job, no cell is lost
        assert summary.cells_repaired == 0 and "rewritten from the job" in printed
    else:
        assert summary.cells_repaired > 0
    assert summary.cells_computed == summary.cells_repaired
    same_cells(path, reference)
    assert cli(["verify", str(path)]) == 0
    assert "no damage found in 12 cells" in capsys.readouterr().out


def test_a_regime_code_outside_the_flag_table_is_damage_not_a_regime(finished, capsys):
    path, reference = finished
    with h5py.File(path, "r+") as h5:  # written through HDF5: the checksum is right, the code is not
        h5["regime"][1, 2] = 99
    with pytest.raises(AtlasDamaged, match=r"regime code\(s\) \[99\] outside the flag table"):
        open_atlas(path)
    assert cli(["verify", str(path)]) == 1
    assert "1 cell(s) at A_h = 2, A_v = 4.5" in capsys.readouterr().out
    summary = sweep.run(tiny_job(), out=path, comm=None, progress=False)
    assert summary.cells_repaired == 1 and summary.cells_computed == 1
    same_cells(path, reference)


def test_a_run_moves_no_chunk_and_grows_no_file(tmp_path):
    # the design that survives kill -9: after the skeleton only raw bytes at fixed offsets change
    path = tmp_path / "t.nc"
    job = tiny_job()
    AtlasWriter.open(path, job, sweep.record_fields()).close()

    def layout():
        with h5py.File(path, "r") as h5:
            return {name: [h5[name].id.get_chunk_info(i).byte_offset for i in range(h5[name].id.get_num_chunks())]
                    for name in h5 if h5[name].chunks}

    before, size = layout(), path.stat().st_size
    with h5py.File(path, "r") as h5:
        assert all(h5[name].fletcher32 for name in before)
    sweep.run(job, out=path, comm=None, progress=False)
    assert layout() == before
    assert path.stat().st_size - size <= 8192  # the provenance attributes of one run, nothing else


# --- advice that is safe -----------------------------------------------------------------------------

def test_an_atlas_open_in_xarray_opens_in_rocksweep_too_and_never_suggests_restart(finished, capsys):
    path, _ = finished
    ds = xr.open_dataset(path, engine="h5netcdf")
    try:
        mine = open_atlas(path)  # was "file locking flag values don't match ... use --restart"
        assert int((mine["regime"] != 0).sum()) == 12
        mine.close()
        job_file = path.parent / "tiny.toml"
        job_file.write_text(TINY)
        assert cli(["run", str(job_file), "--out", str(path), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "is already open in this process" in err and "--restart" not in err
        assert cli(["plot", str(path), "--out", str(path.parent / "p.png")]) == 0
    finally:
        ds.close()


def test_plot_and_run_on_a_file_that_is_not_an_atlas_never_suggest_restart(tmp_path, capsys):
    garbage = tmp_path / "g.nc"
    garbage.write_bytes(b"not hdf5")
    assert cli(["plot", str(garbage)]) == 2
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(garbage), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--restart" not in err and "cannot open as an atlas" in err and "--out" in err
    assert garbage.read_bytes() == b"not hdf5"


def test_a_job_that_changed_is_named_in_the_job_files_words(tmp_path, capsys):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    out = tmp_path / "t.nc"
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 0
    job_file.write_text(TINY.replace("e = 0.912", "e = 0.9").replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = [0.5, 2.0]"))
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "grid.A_h: atlas [0.5, 2.0, 3.0, 5.0], job [0.5, 2.0]" in err
    assert "parameters.e: atlas 0.912, job 0.9" in err
    assert "axes." not in err and "fixed." not in err
    assert "holds 12 computed cell(s)" in err and "--restart discards them" in err


def test_open_atlas_counts_never_drop_a_code(finished):
    path, _ = finished
    ds = xr.open_dataset(path, engine="h5netcdf")
    atlas_module._register_accessor()
    ds["regime"].values[0, 0] = 99
    assert ds.regimes.counts()["unknown"] == 1
    assert sum(ds.regimes.counts().values()) == 12
    ds.close()


def test_a_file_that_is_not_writable_as_a_lock_is_one_line(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(atlas_module.WriterLock, "acquire", refuse)
    with pytest.raises(AtlasError, match=r"cannot create the atlas's lock file: Permission denied"):
        sweep.run(tiny_job(), out=tmp_path / "t.nc", comm=None, progress=False)


def test_an_atlas_of_format_2_still_reads_and_a_resume_of_it_is_refused_in_one_line(tmp_path, capsys):
    from rocksweep.atlas.reader import read_status
    from rocksweep.atlas.writer import STATUS_LENGTH, decode_status, encode_status

    path = tmp_path / "old.nc"
    sweep.run(tiny_job(), out=path, comm=None, progress=False)
    texts = read_status(path)
    with h5py.File(path, "r+") as h5:  # what format 2 wrote: the status a 128-byte UTF-8 text a cell
        h5.attrs["rocksweep_atlas_format"] = 2
        del h5["failure"], h5["failure_message"]
        h5.create_dataset("status", data=encode_status(list(texts.ravel()), STATUS_LENGTH).reshape(
            texts.shape + (STATUS_LENGTH,)))
    # format 2 cut the texts to 128 bytes (an early stop's is longer): format 3 remakes them whole
    cut = np.array(decode_status(encode_status(list(texts.ravel()), STATUS_LENGTH))).reshape(texts.shape)
    assert (read_status(path) == cut).all() and (cut != texts).any()
    with pytest.raises(AtlasMismatch, match="atlas format 2 .*a run cannot resume it; --restart"):
        sweep.run(tiny_job(), out=path, comm=None, progress=False)
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    assert cli(["run", str(job_file), "--out", str(path), "--quiet"]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "atlas format 2" in error[0]
    summary = sweep.run(tiny_job(), out=path, comm=None, progress=False, restart=True)
    assert summary.cells_computed == 12 and (read_status(path) == texts).all()


def test_without_flock_the_lock_text_decides(tmp_path, monkeypatch):
    import socket

    from rocksweep.atlas import lock as atlas_lock

    monkeypatch.setattr(atlas_lock, "fcntl", None)  # a file system without flock
    atlas = tmp_path / "n.nc"
    lock = atlas_lock.lock_path(atlas)
    mine = {"host": socket.gethostname(), "pid": os.getpid(), "started": "2026-01-01T00:00:00+00:00"}
    lock.write_text(json.dumps(mine))
    with pytest.raises(atlas_lock.AtlasBusy, match=f"pid {os.getpid()} on {socket.gethostname()}"):
        atlas_lock.WriterLock(atlas).acquire()
    lock.write_text(json.dumps({**mine, "host": "elsewhere"}))
    with pytest.raises(atlas_lock.AtlasBusy, match="a run on another host .*if it does not, delete"):
        atlas_lock.WriterLock(atlas).acquire()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    lock.write_text(json.dumps({**mine, "pid": int(dead.stdout)}))
    taken = atlas_lock.WriterLock(atlas).acquire()
    assert f"pid {int(dead.stdout)}" in taken.taken_over
    taken.release()
    assert not lock.exists()


def test_plot_meeting_a_damaged_chunk_is_one_line(finished, monkeypatch, capsys):
    path, _ = finished
    import rocksweep.plot.maps as plot_maps

    def unreadable(*args, **kwargs):
        raise OSError("Can't synchronously read data (filter returned failure during read)")

    monkeypatch.setattr(plot_maps, "plot_atlas", unreadable)
    assert cli(["plot", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "filter returned failure" in err and f"rocksweep verify {path}" in err
