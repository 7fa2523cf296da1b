"""The atlas of a small job is the one the tree before the axes became arrays (a65d2d6) wrote: every
cell's values, the coordinates, the job's text and fingerprint; its canonical form differs only in
keeping each axis's recipe, whose values are the listed ones of the old atlas."""
import json
import os
import subprocess
import sys
import tarfile
from pathlib import Path

import numpy as np
import pytest

from rocksweep.atlas.writer import open_atlas
from rocksweep.jobspec import parse_job, stored_axis_values
from rocksweep.sweep import engine as sweep
from sweep_jobs import TINY, same_cells

BASE_COMMIT = "a65d2d6542d5171cd0a5d3001b5f22d06cb9d3f8"
ROOT = Path(__file__).resolve().parents[2]
JOB = TINY.replace("A_h = [0.5, 2.0, 3.0, 5.0]", "A_h = { start = 0.5, stop = 5.0, num = 4 }").replace(
    "A_v = [0.0, 2.3, 4.5]", "A_v = { start = 0.0, stop = 4.5, step = 1.5 }")
RUN = ("import sys; from rocksweep.jobspec import parse_job; from rocksweep.sweep import engine; "
       "engine.run(parse_job(open(sys.argv[1]).read(), source='tiny.toml'), out=sys.argv[2], comm=None, progress=False)")


def base_tree(tmp_path: Path) -> Path:
    tree = tmp_path / "base"
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", BASE_COMMIT], capture_output=True)
    if archive.returncode != 0:
        pytest.skip(f"commit {BASE_COMMIT[:7]} is not in this repository: {archive.stderr.decode()[:200]}")
    tree.mkdir()
    (tmp_path / "base.tar").write_bytes(archive.stdout)
    with tarfile.open(tmp_path / "base.tar") as tar:
        tar.extractall(tree, filter="data")
    return tree


def test_a_small_jobs_atlas_is_the_one_the_tree_before_wrote(tmp_path):
    tree = base_tree(tmp_path)
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(JOB)
    before, now = tmp_path / "before.nc", tmp_path / "now.nc"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PMI_", "OMPI_", "PMIX_"))}
    env["PYTHONPATH"] = str(tree)
    done = subprocess.run([sys.executable, "-c", RUN, str(job_file), str(before)], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    job = parse_job(JOB, source="tiny.toml")
    sweep.run(job, out=now, comm=None, progress=False)
    same_cells(before, now)
    a, b = open_atlas(before), open_atlas(now)
    try:
        for name in ("A_h", "A_v"):
            assert a[name].values.tobytes() == b[name].values.tobytes()
        for key in ("rocksweep_job_fingerprint", "rocksweep_job_text"):
            assert a.attrs[key] == b.attrs[key], key
        listed, kept = json.loads(a.attrs["rocksweep_job_canonical"]), json.loads(b.attrs["rocksweep_job_canonical"])
        assert kept["axes"] == {"A_h": {"start": 0.5, "stop": 5.0, "num": 4}, "A_v": {"start": 0.0, "stop": 4.5, "step": 1.5}}
        for name, values in listed["axes"].items():
            assert np.array_equal(stored_axis_values(name, kept["axes"][name]), values)
        assert {k: v for k, v in listed.items() if k != "axes"} == {k: v for k, v in kept.items() if k != "axes"}
    finally:
        a.close()
        b.close()
