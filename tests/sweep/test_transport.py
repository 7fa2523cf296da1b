"""The MPI master's point-to-point transport (rocksweep.sweep.transport): a reply packed and
unpacked gives the result back, field for field; under mpiexec (oversubscribed), with a fake
worker through `run(evaluate=...)` whose chunks take every path a reply can take (packed, packed
with failure messages, pickled whole, a chunk that raises), the atlas equals the serial run's,
on one group and on two."""
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

from rocksweep.atlas.reader import same_values
from rocksweep.jobspec import parse_job
from rocksweep.sweep import engine as sweep
from rocksweep.sweep import transport

from sweep_jobs import MPIEXEC, TINY, mpi_env, needs_mpi, same_cells

JOB = TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = { start = 0.5, stop = 5.0, num = 10 }").replace(
    "A_v = [0.0, 2.3, 4.5]", "A_v = { start = 0.0, stop = 4.5, num = 7 }") + "chunk_size = 5\n"
# 70 cells in chunks of 5: in two parts of 35 cells (two groups) the chunks are the serial run's

# The fake worker, run as a script on every rank (so that `fake` pickles by reference, as
# __main__.fake, on the master and on the workers). Its values follow the cell's number, so that
# a cell written in the wrong place is seen; chunk by chunk it takes each path of a reply.
FAKE = '''
import sys

import numpy as np

from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES
from rocksweep.status import STATUS_FINISHED
from rocksweep.sweep import engine


def fake(recipe, cells):
    first = int(cells[0])
    if first % 3 == 1:
        raise ValueError(f"the chunk from cell {first} raised")        # a whole chunk failed
    out = engine.empty_results(recipe, cells)
    out.columns["regime"][:] = REGIMES["periodic"]
    out.columns["status_code"][:] = STATUS_FINISHED
    out.columns["period"][:] = cells % 7 + 1
    out.columns["lyapunov"][:] = -0.5 * cells
    out.columns["max_abs_theta"][:] = np.sqrt(cells + 0.5)
    out.columns["cpu_seconds"][:] = 1e-3
    out.strobe_theta[:] = cells[:, None] + np.arange(recipe.strobe_points)
    out.strobe_dtheta[:] = -out.strobe_theta
    odd = cells % 4 == 3                                                 # some cells failed, with a message
    out.columns["regime"][odd] = REGIMES["failed"]
    out.columns["failure"][odd] = (cells[odd] % 8 == 3).astype(np.int32)
    if odd.any():
        out.failures = ("failed: RuntimeError: a cell of 3 mod 8", "failed: RuntimeError: a cell of 7 mod 8")
    if first % 3 == 2:      # a column of another dtype: not the packed layout, sent pickled whole
        out.columns["period"] = out.columns["period"].astype(np.int64)
    return out


if __name__ == "__main__":
    job_path, out, per_group = sys.argv[1:4]
    summary = engine.run(parse_job(open(job_path).read()), out=out, evaluate=fake, progress=False,
                         ranks_per_group=int(per_group))
    if summary is not None:
        print(f"computed {summary.cells_computed} failed {summary.cells_failed} task bytes {summary.task_bytes}")
'''


def results(n, strobe_points=4, failures=()):
    recipe = sweep.CellRecipe.from_job(parse_job(JOB.replace("strobe_points = 4", f"strobe_points = {strobe_points}")))
    out = sweep.empty_results(recipe, np.arange(100, 100 + n))
    rng = np.random.default_rng(n)
    for name, column in out.columns.items():
        column[:] = rng.integers(-100, 100, n).astype(column.dtype)
    if strobe_points:
        out.strobe_theta[:] = rng.normal(size=(n, strobe_points))
        out.strobe_dtheta[:] = rng.normal(size=(n, strobe_points))
    out.failures = failures
    return recipe, out


@pytest.mark.parametrize("n, strobe_points", [(1, 4), (7, 0), (4096, 4)])
def test_a_packed_reply_unpacks_to_the_same_result(n, strobe_points):
    recipe, out = results(n, strobe_points)
    layout = sweep.reply_layout(recipe)
    assert layout.fits(out)
    buffer = np.full(layout.nbytes(n) + 64, 255, dtype=np.uint8)   # longer than needed, not clean
    packed = layout.pack(out, 12, buffer, transport.EXTRA_NONE)
    assert packed.nbytes == layout.nbytes(n) == 32 + n * layout.cell_bytes
    assert transport.header(packed) == (12, n, transport.EXTRA_NONE)
    back = layout.unpack(buffer, n)
    buffer[:] = 0   # the buffer is reused for the next reply: the result must not see it
    np.testing.assert_array_equal(back.cols, out.cols)
    assert list(back.columns) and set(back.columns) == set(out.columns)
    for name, column in out.columns.items():
        assert back.columns[name].dtype == column.dtype, name
        np.testing.assert_array_equal(back.columns[name], column, err_msg=name)
    if strobe_points:
        np.testing.assert_array_equal(back.strobe_theta, out.strobe_theta)
        np.testing.assert_array_equal(back.strobe_dtheta, out.strobe_dtheta)
    else:
        assert back.strobe_theta is None and back.strobe_dtheta is None


def test_a_result_not_in_the_layout_is_seen_so():
    recipe, out = results(5)
    layout = sweep.reply_layout(recipe)
    out.columns["period"] = out.columns["period"].astype(np.int64)
    assert not layout.fits(out)
    recipe, out = results(5)
    del out.columns["lyapunov"]
    assert not layout.fits(out)
    recipe, out = results(5)
    out.strobe_theta = None
    assert not layout.fits(out)


@pytest.fixture(scope="module")
def fake_module(tmp_path_factory):
    path = tmp_path_factory.mktemp("fake") / "fake_worker.py"
    path.write_text(FAKE)
    spec = importlib.util.spec_from_file_location("fake_worker", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return path, module


@needs_mpi
@pytest.mark.mpi
@pytest.mark.parametrize("ranks, per_group", [(3, 64), (7, 3)])
def test_every_path_of_a_reply_under_mpiexec_gives_the_serial_atlas(tmp_path, fake_module, ranks, per_group):
    script, module = fake_module
    job_file = tmp_path / "job.toml"
    job_file.write_text(JOB)
    serial = tmp_path / "serial.nc"
    summary = sweep.run(parse_job(JOB), out=serial, comm=None, progress=False, evaluate=module.fake)
    assert 0 < summary.cells_failed < summary.cells_computed == 70
    out = tmp_path / "mpi.nc"
    env = mpi_env()
    done = subprocess.run([MPIEXEC, "-n", str(ranks), sys.executable, "-m", "mpi4py", str(script), str(job_file),
                           str(out), str(per_group)], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert f"computed 70 failed {summary.cells_failed} task bytes 24" in done.stdout, done.stdout
    # every variable through h5py (an atlas in parts: its index's virtual datasets), then through
    # open_atlas for one file (the index of parts carries no _FillValue, so xarray leaves a
    # missing integer as -1 there where it reads NaN in one file: the values are the same)
    assert same_values(out, serial, ignore=("cpu_seconds",)) == []
    if per_group >= ranks:
        same_cells(out, serial)
    from rocksweep.atlas.writer import open_atlas

    with open_atlas(out) as ds:   # the messages, as texts: the chunk's own and the raised chunk's
        status = ds.regimes.status().values.ravel()
    assert "failed: ValueError: the chunk from cell 10 raised" in set(status)
    assert "failed: RuntimeError: a cell of 3 mod 8" in set(status)


# Workers whose chunks take a minute and do not look at the interrupt flag: after a signal the
# master waits INTERRUPT_GRACE seconds for them, closes the atlas and ends the job (MPI_Abort).
STUCK = '''
import sys
import time

from rocksweep.jobspec import parse_job
from rocksweep.sweep import engine


def stuck(recipe, cells):
    time.sleep(60.0)
    return engine.empty_results(recipe, cells)


if __name__ == "__main__":
    job_path, out = sys.argv[1:3]
    engine.run(parse_job(open(job_path).read()), out=out, evaluate=stuck, progress=True)
'''


@needs_mpi
@pytest.mark.mpi
def test_a_signal_with_workers_that_do_not_stop_ends_the_job_after_the_grace_period(tmp_path):
    import signal
    import time

    import h5py

    from rocksweep.regimes import REGIMES

    script = tmp_path / "stuck.py"
    script.write_text(STUCK)
    job_file = tmp_path / "job.toml"
    job_file.write_text(JOB)
    out = tmp_path / "stuck.nc"
    env = mpi_env()
    process = subprocess.Popen([MPIEXEC, "-n", "3", sys.executable, "-m", "mpi4py", str(script), str(job_file),
                                str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while process.poll() is None and time.monotonic() < deadline and not out.exists():
            time.sleep(0.05)
        time.sleep(2.0)   # the tasks handed out, every worker asleep in its first chunk
        assert process.poll() is None
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=45)   # well before the workers' minute is up
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert process.returncode == 128 + signal.SIGINT, stderr
    assert "interrupted by SIGINT: 0 cell(s) computed" in stdout + stderr
    with h5py.File(out, "r") as h5:   # closed and sound: every cell still to do
        assert (h5["regime"][...] == REGIMES["not_computed"]).all()
        assert "interrupted by SIGINT" in h5.attrs["history"]
