"""The cluster recipes (examples/slurm.sh, examples/pbs.sh): valid shell, every rocksweep command in
them accepted by the parser with a job file that exists; and the two things a multi-node run
relies on: an absolute --out works from ranks that start in another directory, and the master
never loads the kernel (numba) or scipy."""
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from rocksweep.cli.main import build_parser

from sweep_jobs import MPIEXEC, TINY, mpi_env, needs_mpi, same_cells

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((ROOT / "examples").glob("*.sh"))
def _defaults(text: str) -> dict[str, str]:
    """VAR=${VAR:-default} assignments of a script, each default expanded with the earlier ones."""
    values = {"PWD": str(ROOT), "SLURM_SUBMIT_DIR": str(ROOT), "PBS_O_WORKDIR": str(ROOT)}
    for name, default in re.findall(r"^([A-Z_]+)=\$\{[A-Z_]+:-(.*)\}$", text, flags=re.MULTILINE):
        values[name] = _expand(default, values)
    return values


def _expand(text: str, values: dict[str, str]) -> str:
    return re.sub(r"\$\{?([A-Z_]+)\}?", lambda m: values.get(m.group(1), "X"), text)


def _rocksweep_commands(text: str) -> list[list[str]]:
    commands = []
    for line in text.splitlines():
        line = line.split("#", 1)[0] if not line.lstrip().startswith("#") else ""
        match = re.search(r"(?:-m rocksweep|^rocksweep)\s+(.*?)(?:\s*>.*)?$", line.strip())
        if match:
            commands.append(shlex.split(_expand(match.group(1), _defaults(text))))
    return commands


def test_there_are_two_recipes():
    assert [p.name for p in SCRIPTS] == ["pbs.sh", "slurm.sh"]


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_recipe_is_valid_shell_and_its_commands_parse(script):
    done = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    text = script.read_text()
    commands = _rocksweep_commands(text)
    assert [c[0] for c in commands] == ["cell", "run", "status"], commands
    parser = build_parser()
    for argv in commands:
        parser.parse_args(argv)
    run = parser.parse_args(commands[1])
    assert Path(run.job).is_absolute() and Path(run.job).is_file(), run.job
    assert Path(run.out).is_absolute()
    assert "mpi4py -m rocksweep run" in text  # an exception on one rank aborts the job instead of hanging it


@needs_mpi
@pytest.mark.mpi
def test_absolute_out_from_ranks_that_start_elsewhere(tmp_path):
    """Ranks launched in another directory (-wdir) write the atlas at the absolute --out and nowhere
    else: the result equals the serial atlas."""
    from rocksweep.sweep import engine as sweep
    from rocksweep.jobspec import parse_job

    shared = tmp_path / "shared"
    elsewhere = tmp_path / "elsewhere"
    shared.mkdir()
    elsewhere.mkdir()
    job = shared / "tiny.toml"
    job.write_text(TINY)
    out = shared / "out" / "tiny.nc"
    done = subprocess.run([MPIEXEC, "-n", "2", "-wdir", str(elsewhere), sys.executable, "-m", "mpi4py", "-m",
                           "rocksweep", "run", str(job), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300, env=mpi_env(), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert not any(elsewhere.iterdir())
    serial = tmp_path / "serial.nc"
    sweep.run(parse_job(TINY), out=serial, comm=None, progress=False)
    same_cells(out, serial)


MASTER_PROBE = """
import sys
from rocksweep.sweep import engine as sweep
from rocksweep.jobspec import load_job

summary = sweep.run(load_job(sys.argv[1]), out=sys.argv[2], progress=False)
if summary is not None:
    print("master loaded:", "numba" in sys.modules, "scipy" in sys.modules, summary.cells_computed)
"""


@needs_mpi
@pytest.mark.mpi
def test_the_mpi_master_never_imports_numba_or_scipy(tmp_path):
    job = tmp_path / "tiny.toml"
    job.write_text(TINY)
    probe = tmp_path / "probe.py"
    probe.write_text(MASTER_PROBE)
    done = subprocess.run([MPIEXEC, "-n", "2", sys.executable, "-m", "mpi4py", str(probe), str(job),
                           str(tmp_path / "tiny.nc")], capture_output=True, text=True, timeout=300, env=mpi_env())
    assert done.returncode == 0, done.stderr
    assert "master loaded: False False 12" in done.stdout, done.stdout


@pytest.fixture(scope="module")
def shared_numba_cache():
    """The recipes' ROCKSWEEP_NUMBA_CACHE: the usual root here, where the kernel is compiled already
    (a fresh folder would cost a compilation per test run; test_cache_root_is_honoured checks the
    variable itself)."""
    import tempfile

    return Path(tempfile.gettempdir())


def test_cache_root_is_honoured(tmp_path):
    code = "import rocksweep.kernel.cache as c; print(c.kernel_cache_dir())"
    env = {**{k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}, "ROCKSWEEP_NUMBA_CACHE": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    folder = Path(done.stdout.strip())
    assert folder.parent == tmp_path and folder.name.startswith("rocksweep-numba-"), done.stderr


@needs_mpi
@pytest.mark.mpi
@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_recipe_runs_end_to_end_with_a_stand_in_launcher(script, tmp_path, shared_numba_cache):
    """The whole script, as a scheduler would start it, on the tiny job: `srun` stands in as
    `mpiexec -n 2`, PBS's node file lists two slots; the atlas is complete and `status` says so."""
    job = tmp_path / "tiny.toml"
    job.write_text(TINY)
    out = tmp_path / "shared" / "tiny.nc"
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "srun").write_text(f"#!/bin/bash\nexec {MPIEXEC} -n 2 \"$@\"\n")
    (bin_dir / "srun").chmod(0o755)
    import socket

    nodefile = tmp_path / "nodes"   # MPICH's mpiexec reads it too: this host, two slots
    nodefile.write_text(f"{socket.gethostname()}\n" * 2)
    venv = Path(sys.executable).parent.parent
    env = {**{k: v for k, v in mpi_env().items() if k != "NUMBA_CACHE_DIR"}, "JOB": str(job), "OUT": str(out), "VENV": str(venv),
           **({"PBS_NODEFILE": str(nodefile)} if script.name == "pbs.sh" else {}),
           "ROCKSWEEP_NUMBA_CACHE": str(shared_numba_cache), "SLURM_SUBMIT_DIR": str(tmp_path),
           "PBS_O_WORKDIR": str(tmp_path),
           "PATH": f"{bin_dir}:{Path(sys.executable).parent}:{os.environ.get('PATH', '')}"}
    done = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=600, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "done 12 of 12 cells (100.0 %), 0 to do" in done.stdout, done.stdout
    assert "on 1 worker(s)" in done.stdout
    assert any(shared_numba_cache.glob("rocksweep-numba-*/*/loop.simulate_cell-*.nbi"))
