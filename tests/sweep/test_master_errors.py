"""A master that fails mid-run (its disk full, say) ends the whole MPI job, with its error, instead
of leaving its workers waiting, also when launched without ``python -m mpi4py`` (whose abort on an
unhandled exception would otherwise be the only way out), and the atlas it leaves resumes to the
serial atlas.

The job's cells rest (instant) and keep 64 strobe points, so that a reply is megabytes: a worker's
send of it completes only when the master receives it, which a failed master never did."""
import subprocess
import sys

import pytest

from rocksweep.jobspec import parse_job
from rocksweep.sweep import engine as sweep

from sweep_jobs import MPI_MISSING, MPIEXEC, NEEDS_MPI, TINY, mpi_env, same_cells

pytestmark = pytest.mark.mpi

if MPI_MISSING:
    pytest.skip(NEEDS_MPI, allow_module_level=True)

RESTING = (TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = { start = 0.1, stop = 0.9, num = 200 }")
           .replace("A_v = [0.0, 2.3, 4.5]", "A_v = { start = 0.0, stop = 0.5, num = 50 }")
           .replace("strobe_points = 4", "strobe_points = 64"))

# the master's second write of results fails as a full disk would, on every rank that writes
FULL_DISK = """
import sys

from rocksweep.atlas import writer

original = writer.AtlasWriter.write
calls = [0]


def write(self, results):
    calls[0] += 1
    if calls[0] == 2:
        raise OSError(28, "No space left on device (injected)")
    return original(self, results)


writer.AtlasWriter.write = write
from rocksweep.cli.main import main

sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("ranks, per_group", [(3, None), (5, 2)])
def test_a_master_that_fails_ends_the_job_and_the_atlas_resumes(tmp_path, ranks, per_group):
    job_file = tmp_path / "resting.toml"
    job_file.write_text(RESTING)
    script = tmp_path / "full_disk.py"
    script.write_text(FULL_DISK)
    out = tmp_path / "atlas.nc"
    groups = [] if per_group is None else ["--ranks_per_group", str(per_group)]
    try:
        done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, str(script), "run", str(job_file),
                               "--out", str(out)] + groups, capture_output=True, text=True, timeout=180,
                              env=mpi_env())
    except subprocess.TimeoutExpired as timeout:
        pytest.fail(f"the job did not end after its master failed: {timeout.stderr}")
    assert done.returncode != 0
    assert "No space left on device (injected)" in done.stderr
    # the atlas is sound and what is left is computed by a run without the failure
    resumed = sweep.run(parse_job(RESTING), out=out, comm=None, progress=False)
    assert resumed.cells_done_before > 0 and resumed.cells_left == 0
    serial = tmp_path / "serial.nc"
    sweep.run(parse_job(RESTING), out=serial, comm=None, progress=False)
    same_cells(out, serial)
