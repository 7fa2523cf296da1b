"""The same job under mpiexec with 2 and 3 ranks gives the serial atlas, cell for cell."""
import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from rocksweep import sweep
from rocksweep.jobspec import parse_job

from test_sweep import TINY, same_cells

pytestmark = pytest.mark.mpi

MPIEXEC = shutil.which("mpiexec") or shutil.which("mpiexec", path=str(Path(sys.executable).parent))
if MPIEXEC is None or importlib.util.find_spec("mpi4py") is None:
    pytest.skip("needs mpiexec and mpi4py (pip install 'rocksweep[mpi]')", allow_module_level=True)

# one cell raises on every path (overturn_angle below psi = 0.3), so failures travel through MPI too
MPI_JOB = TINY.replace("A_v = [0.0, 2.3, 4.5]", "A_v = [0.0, 2.3, 4.5]\npsi = [0.24497866312686414, 0.3]").replace(
    "[block]\npsi = 0.24497866312686414\n", "").replace("[settings]", "[settings]\noverturn_angle = 0.29") \
    + "chunk_size = 2\n"


@pytest.fixture(scope="module")
def serial_atlas(tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.nc"
    summary = sweep.run(parse_job(MPI_JOB), out=path, comm=None, progress=False)
    assert summary.cells_failed == 12
    return path


@pytest.mark.parametrize("ranks", [2, 3])
def test_mpiexec_run_equals_the_serial_run(tmp_path, serial_atlas, ranks):
    job_file = tmp_path / "mpi.toml"
    job_file.write_text(MPI_JOB)
    out = tmp_path / f"mpi{ranks}.nc"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "mpi4py", "-m", "rocksweep", "run",
                           str(job_file), "--out", str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert "24 cell(s) computed (12 failed), 0 left" in done.stdout
    assert f"on {ranks - 1} worker(s)" in done.stdout
    assert done.stdout.count("cell(s) computed") == 1  # only the master reports
    same_cells(out, serial_atlas)
    import h5py

    with h5py.File(out, "r") as h5:
        assert h5.attrs["rocksweep_ranks"] == ranks
        assert "mpi4py" in h5.attrs["source"]
