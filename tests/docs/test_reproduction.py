"""REPRODUCTION.md's commands exist and parse: job files validate, figure images exist and are small,
the figure script answers --help, and its `invalid` reading splits by t_unstable.

Fast by design (no cell is simulated): the figures themselves are made by scripts/reproduce.py.
"""
from __future__ import annotations

import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rocksweep.cli.main import build_parser
from rocksweep.jobspec import job_from_mapping, load_job

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "REPRODUCTION.md"
SCRIPT = ROOT / "scripts" / "reproduce.py"
MAX_FIGURE_BYTES = 160 * 1024
MAX_TOTAL_BYTES = 5 * 1024 * 1024


def _script():
    spec = importlib.util.spec_from_file_location("reproduce", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("reproduce", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def reproduce():
    return _script()


def test_every_job_file_in_the_doc_exists_and_validates(doc):
    paths = sorted(set(re.findall(r"jobs/[\w.-]+\.toml", doc)))
    assert len(paths) >= 9, paths
    for path in paths:
        job = load_job(ROOT / path)
        assert job.n_cells > 0, path


def test_every_figure_in_the_doc_exists_and_is_small(doc):
    images = sorted(set(re.findall(r"docs/figures/[\w.-]+\.png", doc)))
    assert len(images) >= 20, images
    for image in images:
        size = (ROOT / image).stat().st_size
        assert size <= MAX_FIGURE_BYTES, f"{image} is {size} bytes"
    total = sum(p.stat().st_size for p in (ROOT / "docs" / "figures").glob("*.png"))
    assert total <= MAX_TOTAL_BYTES


def test_the_doc_has_a_section_per_paper_figure(doc):
    for number in range(2, 22):
        assert re.search(rf"^## Fig\. {number}\b", doc, flags=re.MULTILINE), f"no section for Fig. {number}"


def test_every_cell_command_parses():
    """The `rocksweep cell` commands of the script and of the doc are accepted by the CLI parser."""
    parser = build_parser()
    reproduce = _script()
    commands = [reproduce.cell_command(f) for f in reproduce.FIGURES.values() if f.kind == "cell"]
    quoted = re.findall(r"^rocksweep cell .*$", DOC.read_text(encoding="utf-8"), flags=re.MULTILINE)
    assert len(quoted) >= 14, quoted
    commands += [shlex.split(c) for c in quoted]
    for argv in commands:
        args = parser.parse_args(argv[1:])
        assert args.command == "cell" and not args.no_lyapunov and args.plot


def test_script_help_and_list():
    for argv in (["--help"], ["list"]):
        done = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
    assert "fig21" in done.stdout and "jobs/atlas_ah_omega.toml" in done.stdout


def test_quick_jobs_validate_and_are_coarser(reproduce):
    for figure in reproduce.FIGURES.values():
        if figure.kind not in ("bifurcation", "atlas"):
            continue
        quick = job_from_mapping(reproduce.quick_document(figure))
        full = load_job(ROOT / figure.job)
        assert quick.n_cells < full.n_cells / 2, figure.name
        assert quick.classify_settings().t_end < full.classify_settings().t_end


def test_the_script_reads_falls_and_lift_off_as_the_package_does(reproduce):
    import xarray as xr

    regime = np.array([5, 6, 5, 2], dtype="int8")
    status_code = np.array([6, 2, 1, 0], dtype="int8")          # fell, lifted off, lay flat, finished
    ds = xr.Dataset({"regime": ("A_h", regime), "status_code": ("A_h", status_code)},
                    coords={"A_h": [1.0, 2.0, 3.0, 4.0]})
    assert list(reproduce.reading(ds)) == [reproduce.FELL, reproduce.LIFTED, "overturned (lay flat)", "periodic"]
