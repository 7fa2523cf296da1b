"""Small jobs and helpers that the sweep, atlas, MPI, CLI and example tests share."""
import importlib.util
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from rocksweep.atlas.writer import open_atlas
from rocksweep.jobspec import parse_job

# mpiexec: the system's, or the one the `mpich` wheel of the [mpi] extra puts beside this Python
MPIEXEC = shutil.which("mpiexec") or shutil.which("mpiexec", path=str(Path(sys.executable).parent))
MPI_MISSING = MPIEXEC is None or importlib.util.find_spec("mpi4py") is None
NEEDS_MPI = "needs mpiexec and mpi4py (pip install 'rocksweep[mpi]')"
needs_mpi = pytest.mark.skipif(MPI_MISSING, reason=NEEDS_MPI)


def mpi_env() -> dict[str, str]:
    """This process's environment without an MPI launcher's variables, for an mpiexec of its own."""
    return {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}

# A record of each kind the classifier may give (int8 regime, float, signed int, bool), for the
# atlas tests that write results of their own without a classifier
RECORD_FIELDS = {
    "regime": ("int8", "1", "regime of the cell"),
    "lyapunov": ("float64", "1/tau", "largest Lyapunov exponent"),
    "period": ("int32", "1", "period in forcing cycles"),
    "status_code": ("int8", "1", "how the integration ended"),
    "converged": ("bool", "1", "whether the exponent converged"),
}

TINY = """
schema_version = 1
name = "tiny"
[block]
psi = 0.24497866312686414
[parameters]
e = 0.912
Omega = 15.708
[grid]
A_h = [0.5, 2.0, 3.0, 5.0]
A_v = [0.0, 2.3, 4.5]
[settings]
transient = 30.0
window = 10.0
[output]
strobe_points = 4
[sweep]
flush_seconds = 0.05
"""


def tiny_job(text=TINY, **replace):
    for old, new in replace.items():
        text = text.replace(old, new)
    return parse_job(text, source="tiny.toml")


def same_cells(path_a, path_b):
    """Every variable equal, NaN where NaN, except cpu_seconds (a measurement); the failed cells'
    messages compared as texts (their rows in the failure table follow the order the failures
    were written in, and an atlas in parts has a table a part)."""
    a, b = open_atlas(path_a), open_atlas(path_b)
    try:
        assert set(a.variables) == set(b.variables)
        for name in a.variables:
            if name in ("cpu_seconds", "failure", "failure_message"):
                continue
            x, y = a[name].values, b[name].values
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), name
        assert (a.regimes.status().values == b.regimes.status().values).all()
    finally:
        a.close()
        b.close()


SLOW = TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = { start = 2.0, stop = 5.0, num = 10 }").replace(
    "A_v = [0.0, 2.3, 4.5]", "A_v = [0.0, 1.0, 2.3, 2.6]").replace(
    "transient = 30.0", "transient = 150.0").replace(
    # the full protocol: slow enough to be killed mid-run (early-stopped cells take a millisecond)
    "window = 10.0", "window = 50.0\nearly_stop = false") + "chunk_size = 1\n"


def cells_done(path):
    """Cells with a regime written in the atlas at ``path`` (0 if it cannot be read yet)."""
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(np.count_nonzero(h5["regime"][...]))
    except (OSError, KeyError):
        return 0


# Each cell simulated ten times over: slow enough to be interrupted mid-run, with the time
# spent inside numba (where Python's KeyboardInterrupt used to turn into a failed cell).
SLOWER = """
import importlib
import sys

classify = importlib.import_module("rocksweep.analysis.classify")
original = classify.classify_cell


def slower(settings=None, **kwargs):
    for _ in range(10):
        result = original(settings, **kwargs)
    return result


classify.classify_cell = slower
from rocksweep.cli.main import main

sys.exit(main(sys.argv[1:]))
"""


def start_slow_run(tmp_path, out, *launcher):
    job_file = tmp_path / "slow.toml"
    job_file.write_text(SLOW)
    script = tmp_path / "slower.py"
    script.write_text(SLOWER)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    command = list(launcher) + ([sys.executable, "-m", "mpi4py"] if launcher else [sys.executable])
    return subprocess.Popen(command + [str(script), "run", str(job_file), "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def wait_for_cells(process, out, cells=2):
    deadline = time.monotonic() + 120
    while cells_done(out) < cells and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert process.poll() is None, process.communicate()


TINY_BASINS = """
schema_version = 1
name = "tiny_basins"
[parameters]
A_h = 5.0
e = 0.912
Omega = 15.708
[grid]
theta0 = [-0.3, 0.0, 0.3]
dtheta0 = [-1.0, -0.5, 0.0, 0.5]
[settings]
transient = 100.0
window = 50.0
[output]
strobe_points = 256
[sweep]
flush_seconds = 0.05
chunk_size = 2
"""
