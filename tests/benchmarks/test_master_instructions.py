"""Smoke test of ``benchmarks/master_instructions.py``: on a tiny case (3 ranks, 2000 and 6000
cells, the automatic chunk size: each callgrind launch costs tens of seconds, so one chunk setting
and its repeat) it counts the master's instructions and writes what BENCHMARKS.md reads.

Skipped where valgrind (with callgrind_annotate), a C compiler or mpiexec is missing: CI installs
only the Python extras. Nothing timed is asserted; the instruction counts are, loosely: they are
the same for the same inputs whatever the load, so a run repeated agrees to well under 1 %.
"""
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
MPIEXEC = shutil.which("mpiexec") or str(Path(sys.executable).parent / "mpiexec")
MISSING = [tool for tool in ("valgrind", "callgrind_annotate") if shutil.which(tool) is None]
MISSING += [] if (shutil.which("cc") or shutil.which("gcc")) else ["a C compiler"]
MISSING += [] if Path(MPIEXEC).exists() else ["mpiexec"]


@pytest.mark.slow
@pytest.mark.mpi
@pytest.mark.skipif(bool(MISSING), reason=f"needs {', '.join(MISSING)}")
def test_master_instructions_quick_counts_the_loop_and_repeats_its_count(tmp_path):
    done = subprocess.run([sys.executable, str(BENCHMARKS / "master_instructions.py"), "--quick", "--only", "ranks",
                           "functions", "--ranks", "3", "--chunks", "automatic", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=900, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    report = json.loads((tmp_path / "master_instructions_quick.json").read_text())
    log = (tmp_path / "master_instructions_quick.log").read_text()
    assert "| instructions a cell, master's loop |" in log and "repeatability" in log

    configs = report["ranks"]["configurations"]
    assert [(c["label"], c["ranks"]) for c in configs] == [("automatic chunk", 3)]
    for config in configs:
        low, high = config["runs"]
        assert (low["cells"], high["cells"]) == tuple(report["cells"])
        assert 0 < low["loop_instructions"] < high["loop_instructions"]
        # a few thousand instructions a cell (2900 when written): a stray factor of 10 is an error
        assert 500 < config["per_cell"] < 20_000, config["per_cell"]
        assert "loop_file" not in low   # the temporary callgrind files are not in the results
    assert configs[0]["runs"][0]["chunks"] < configs[0]["runs"][1]["chunks"]    # 6000 cells take more chunks than 2000
    # one rank count per setting: no spread across rank counts
    assert report["ranks"]["spread"] == {"automatic chunk": 0.0}
    # counted instructions repeat (run again: the same inputs, another moment of the machine's load)
    assert abs(report["ranks"]["repeat"]["percent"]) < 1.0, report["ranks"]["repeat"]
    for setting in report["functions"].values():
        for kind in ("self", "inclusive"):
            assert setting[kind] and all(isinstance(r["function"], str) for r in setting[kind])
