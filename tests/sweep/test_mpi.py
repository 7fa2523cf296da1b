"""The same job under mpiexec with 2 and 3 ranks gives the serial atlas, cell for cell."""
import importlib
import importlib.util
import signal
import subprocess
import sys

import pytest

from rocksweep.sweep import engine as sweep
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import MPI_MISSING, NEEDS_MPI, MPIEXEC, TINY, mpi_env, same_cells

pytestmark = pytest.mark.mpi

if MPI_MISSING:
    pytest.skip(NEEDS_MPI, allow_module_level=True)

MPI_JOB = TINY.replace("A_v = [0.0, 2.3, 4.5]", "A_v = [0.0, 2.3, 4.5]\npsi = [0.24497866312686414, 0.3]").replace(
    "[block]\npsi = 0.24497866312686414\n", "") + "chunk_size = 2\n"

# The cells at psi = 0.3 raise, injected on every rank (a job that parses has no cell simulate
# refuses), so that failures travel through MPI too.
FLAKY = """
import importlib
import sys

classify = importlib.import_module("rocksweep.analysis.classify")  # the package's `classify` is the function

original = classify.classify_cell


def flaky(settings=None, **kwargs):
    if kwargs["psi"] == 0.3:
        raise RuntimeError("injected failure at psi = 0.3")
    return original(settings, **kwargs)


classify.classify_cell = flaky
from rocksweep.cli.main import main

sys.exit(main(sys.argv[1:]))
"""


def inject_failures(monkeypatch):
    classify = importlib.import_module("rocksweep.analysis.classify")
    original = classify.classify_cell

    def flaky(settings=None, **kwargs):
        if kwargs["psi"] == 0.3:
            raise RuntimeError("injected failure at psi = 0.3")
        return original(settings, **kwargs)

    monkeypatch.setattr(classify, "classify_cell", flaky)


@pytest.fixture(scope="module")
def serial_atlas(tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.nc"
    with pytest.MonkeyPatch.context() as monkeypatch:
        inject_failures(monkeypatch)
        summary = sweep.run(parse_job(MPI_JOB), out=path, comm=None, progress=False)
    assert summary.cells_failed == 12
    return path


@pytest.mark.parametrize("ranks", [2, 3])
def test_mpiexec_run_equals_the_serial_run(tmp_path, serial_atlas, ranks):
    job_file = tmp_path / "mpi.toml"
    job_file.write_text(MPI_JOB)
    out = tmp_path / f"mpi{ranks}.nc"
    flaky = tmp_path / "flaky.py"
    flaky.write_text(FLAKY)
    done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "mpi4py", str(flaky), "run",
                           str(job_file), "--out", str(out)], capture_output=True, text=True, timeout=300,
                          env=mpi_env())
    assert done.returncode == 0, done.stderr
    assert "24 cell(s) computed (12 failed), 0 left" in done.stdout
    assert f"on {ranks - 1} worker(s)" in done.stdout
    assert done.stdout.count("cell(s) computed") == 1  # only the master reports
    same_cells(out, serial_atlas)
    import h5py

    with h5py.File(out, "r") as h5:
        assert h5.attrs["rocksweep_ranks"] == ranks
        assert "mpi4py" in h5.attrs["source"]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_to_mpiexec_stops_every_rank_and_a_resume_is_exact(tmp_path, signum):
    from sweep_jobs import SLOW, start_slow_run, wait_for_cells

    out = tmp_path / "mpi.nc"
    process = start_slow_run(tmp_path, out, MPIEXEC, "-n", "3")
    wait_for_cells(process, out)
    process.send_signal(signum)  # to mpiexec, which passes it on to every rank (as Ctrl-C or scancel)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signum, stderr
    assert f"interrupted by {signal.Signals(signum).name}" in stderr + stdout
    import h5py
    import numpy as np

    with h5py.File(out, "r") as h5:
        codes = h5["regime"][...]
    assert not (codes == REGIMES["failed"]).any()
    done = int(np.count_nonzero(codes))
    assert 0 < done < 40
    summary = sweep.run(parse_job(SLOW), out=out, comm=None, progress=False)
    assert summary.cells_computed == 40 - done
    reference = tmp_path / "reference.nc"
    sweep.run(parse_job(SLOW), out=reference, comm=None, progress=False)
    same_cells(out, reference)


def test_mpiexec_basins_equals_the_serial_basins(tmp_path):
    """rocksweep basins under mpiexec: the workers compute the starts, the master alone groups them
    and writes the basins file, the same as a serial run's."""
    import numpy as np

    from rocksweep.sweep.basins import default_basins_path, open_basins
    from rocksweep.cli.main import main
    from sweep_jobs import TINY_BASINS

    job_file = tmp_path / "basins.toml"
    job_file.write_text(TINY_BASINS)
    serial = tmp_path / "serial.nc"
    assert main(["basins", str(job_file), "--out", str(serial), "--quiet"]) == 0
    out = tmp_path / "mpi.nc"
    done = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "mpi4py", "-m", "rocksweep", "basins",
                           str(job_file), "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300,
                          env=mpi_env())
    assert done.returncode == 0, done.stderr
    assert "12 cell(s) computed (0 failed), 0 left" in done.stdout and "on 1 worker(s)" in done.stdout
    assert done.stdout.count("attractor(s) of the cell") == 1            # only the master groups and reports
    same_cells(out, serial)
    a, b = open_basins(default_basins_path(out)), open_basins(default_basins_path(serial))
    try:
        for name in ("attractor_id", "attractor_period", "attractor_basin_fraction", "attractor_points_theta",
                     "outcome_fraction"):
            assert np.array_equal(a[name].values, b[name].values, equal_nan=True), name
    finally:
        a.close()
        b.close()
