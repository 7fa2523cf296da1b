"""Runs in groups of ranks under mpiexec (oversubscribed): the atlas in parts is the serial atlas,
cell for cell; a group's master killed mid-run is resumed exactly; status, verify, compact."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from rocksweep.atlas.reader import part_files, same_values
from rocksweep.cli.main import main as cli
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES
from rocksweep.sweep import engine as sweep

from sweep_jobs import MPI_MISSING, NEEDS_MPI, MPIEXEC, SLOW, SLOWER, TINY, cells_done, mpi_env, same_cells

pytestmark = pytest.mark.mpi

if MPI_MISSING:
    pytest.skip(NEEDS_MPI, allow_module_level=True)

# six rows of A_h: three parts of two rows for three groups
GROUP_JOB = TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]")


@pytest.fixture(scope="module")
def serial_atlas(tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.nc"
    sweep.run(parse_job(GROUP_JOB), out=path, comm=None, progress=False)
    return path


def test_nine_ranks_in_three_groups_write_three_parts_read_as_the_serial_atlas(tmp_path, serial_atlas, capsys):
    job_file = tmp_path / "groups.toml"
    job_file.write_text(GROUP_JOB)
    out = tmp_path / "grouped.nc"
    done = subprocess.run([MPIEXEC, "-n", "9", sys.executable, "-m", "mpi4py", "-m", "rocksweep", "run",
                           str(job_file), "--out", str(out), "--ranks_per_group", "3", "--quiet"],
                          capture_output=True, text=True, timeout=300, env=mpi_env())
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("cell(s) computed") == 1          # rank 0 reports for every group
    assert "18 cell(s) computed (0 failed), 0 left" in done.stdout and "on 6 worker(s)" in done.stdout
    parts = part_files(out)
    assert [p.name for p in parts] == [f"part-{i:04d}-of-0003.nc" for i in range(3)]
    for part in parts:  # each part is an atlas of its own rows, written by its own group
        with h5py.File(part, "r") as h5:
            assert h5["regime"].shape == (2, 3) and h5.attrs["rocksweep_ranks"] == 9
            assert not h5["regime"].is_virtual
    same_cells(out, serial_atlas)                                # through open_atlas, cell for cell
    assert same_values(out, serial_atlas) == []                  # through h5py, the index's virtual datasets
    capsys.readouterr()
    assert cli(["status", str(out)]) == 0
    status = capsys.readouterr().out
    assert "done 18 of 18 cells" in status and "in 3 part(s)" in status
    assert cli(["verify", str(out)]) == 0
    assert capsys.readouterr().out.count("no damage found in 6 cells") == 3

    # a resume of the whole on any number of ranks (here serially) finds nothing to do
    summary = sweep.run(parse_job(GROUP_JOB), out=out, comm=None, progress=False)
    assert summary.cells_computed == 0 and summary.cells_done_before == 18

    # compacted: one ordinary file, the same cells, the parts gone
    assert cli(["compact", str(out)]) == 0
    assert "compacted" in capsys.readouterr().out
    assert not parts[0].parent.exists() and part_files(out) == []
    same_cells(out, serial_atlas)


def test_a_damaged_part_is_found_by_verify_of_the_whole(tmp_path, serial_atlas, capsys):
    job_file = tmp_path / "groups.toml"
    job_file.write_text(GROUP_JOB)
    out = tmp_path / "grouped.nc"
    done = subprocess.run([MPIEXEC, "-n", "4", sys.executable, "-m", "mpi4py", "-m", "rocksweep", "run",
                           str(job_file), "--out", str(out), "--ranks_per_group", "2", "--quiet"],
                          capture_output=True, text=True, timeout=300, env=mpi_env())
    assert done.returncode == 0, done.stderr
    second = part_files(out)[1]
    with h5py.File(second, "r") as h5:
        offset = h5["lyapunov"].id.get_chunk_info(0).byte_offset
    with open(second, "r+b") as f:  # flip bytes inside the chunk: its checksum no longer matches
        f.seek(offset + 3)
        f.write(b"\xff\xfe\xfd")
    capsys.readouterr()
    assert cli(["verify", str(out)]) == 1
    report = capsys.readouterr().out
    assert f"{second}: 9 damaged cell(s)" in report and "damage found" in report
    # the next run recomputes exactly the damaged cells of that part
    summary = sweep.run(parse_job(GROUP_JOB), out=out, comm=None, progress=False)
    assert summary.cells_computed == 9 and summary.cells_repaired == 9
    same_cells(out, serial_atlas)


def _rank_pid(out: Path, rank: int) -> int | None:
    """The pid of the process of MPI rank ``rank`` of the run writing ``out``."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes()
            environ = (entry / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if str(out).encode() in command and f"PMI_RANK={rank}".encode() in environ and b"mpi4py" in command:
            return int(entry.name)
    return None


def test_a_group_master_killed_mid_run_then_resumed_equals_an_uninterrupted_run(tmp_path):
    job_file = tmp_path / "slow.toml"
    job_file.write_text(SLOW)
    script = tmp_path / "slower.py"
    script.write_text(SLOWER)
    out = tmp_path / "killed.nc"
    # six ranks in three groups of a master and one worker; the second group's master is rank 2
    process = subprocess.Popen([MPIEXEC, "-n", "6", sys.executable, "-m", "mpi4py", str(script), "run", str(job_file),
                                "--out", str(out), "--ranks_per_group", "2", "--quiet"], env=mpi_env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while process.poll() is None and time.monotonic() < deadline:
            if out.exists() and len(part_files(out)) == 3 and cells_done(part_files(out)[1]) >= 2:
                break
            time.sleep(0.02)
        assert process.poll() is None, process.communicate()
        pid = _rank_pid(out, 2)
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        process.communicate(timeout=120)  # mpiexec ends the job when a rank dies
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    done = sum(cells_done(p) for p in part_files(out) if p.exists())
    assert 0 < done < 40, "the run must be killed mid-run"
    with h5py.File(out, "r") as h5:  # the index reads the whole grid, the parts' cells in place
        assert int(np.count_nonzero(h5["regime"][...] != REGIMES["not_computed"])) == done
    summary = sweep.run(parse_job(SLOW), out=out, comm=None, progress=False)
    assert summary.cells_done_before == done and summary.cells_computed == 40 - done
    reference = tmp_path / "reference.nc"
    sweep.run(parse_job(SLOW), out=reference, comm=None, progress=False)
    same_cells(out, reference)


def test_ctrl_c_to_mpiexec_stops_every_group_and_a_resume_is_exact(tmp_path):
    job_file = tmp_path / "slow.toml"
    job_file.write_text(SLOW)
    script = tmp_path / "slower.py"
    script.write_text(SLOWER)
    out = tmp_path / "interrupted.nc"
    process = subprocess.Popen([MPIEXEC, "-n", "4", sys.executable, "-m", "mpi4py", str(script), "run", str(job_file),
                                "--out", str(out), "--ranks_per_group", "2"], env=mpi_env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while process.poll() is None and time.monotonic() < deadline:
        if out.exists() and len(part_files(out)) == 2 and all(cells_done(p) >= 1 for p in part_files(out)):
            break
        time.sleep(0.02)
    assert process.poll() is None, process.communicate()
    process.send_signal(signal.SIGINT)  # to mpiexec, which passes it on to every rank, as Ctrl-C does
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGINT, stderr
    assert "interrupted by SIGINT" in stdout + stderr
    done = sum(cells_done(p) for p in part_files(out))
    assert 0 < done < 40
    for part in part_files(out):  # no cell cut short is taken for a result
        with h5py.File(part, "r") as h5:
            assert not (h5["regime"][...] == REGIMES["failed"]).any()
            assert "interrupted by SIGINT" in h5.attrs["history"]
    summary = sweep.run(parse_job(SLOW), out=out, comm=None, progress=False)
    assert summary.cells_computed == 40 - done
    reference = tmp_path / "reference.nc"
    sweep.run(parse_job(SLOW), out=reference, comm=None, progress=False)
    same_cells(out, reference)
