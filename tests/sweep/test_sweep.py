"""The sweep engine, serially: every cell computed once, failures recorded, kill-and-resume exact."""
import importlib
import io
import math
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
import xarray as xr

from rocksweep.sweep import engine as sweep
from rocksweep.atlas.writer import open_atlas
from rocksweep.cli.main import main as cli
from rocksweep.jobspec import parse_job
from rocksweep.regimes import REGIMES

from sweep_jobs import SLOW, TINY, cells_done, same_cells, tiny_job

def test_serial_run_computes_every_cell_as_classify_cell_does(tmp_path):
    from rocksweep.analysis.classify import classify_cell

    job = tiny_job()
    stream = io.StringIO()
    summary = sweep.run(job, out=tmp_path / "tiny.nc", comm=None, stream=stream)
    assert summary.cells_computed == 12 and summary.cells_failed == 0 and summary.ranks == 1
    log = stream.getvalue()
    assert "12/12 cells (100.0 %)" in log and "cells/s" in log and "ETA" in log
    ds = open_atlas(tmp_path / "tiny.nc")
    assert (ds["regime"].values != REGIMES["not_computed"]).all()
    assert ds["regime"].sel(A_h=0.5, A_v=0.0) == REGIMES["rest"]
    assert ds["regime"].sel(A_h=3.0, A_v=4.5) == REGIMES["invalid"]  # A_v psi > 1: lift-off
    # one cell against the classifier called directly
    direct = classify_cell(job.classify_settings(), **job.cell_kwargs((2, 1)))
    record = direct.as_record()
    for name, value in record.items():
        stored = ds[name].values[2, 1]
        if np.dtype(type(value)).kind == "f" and np.isnan(value):
            assert np.isnan(stored), name
        else:
            assert stored == value, name
    assert ds.regimes.status().values[2, 1] == direct.status
    np.testing.assert_array_equal(ds["strobe_theta"].values[2, 1], np.asarray(direct.strobe_theta)[-4:])
    assert (ds["cpu_seconds"].values > 0).all()
    ds.close()


def test_chunking_does_not_change_a_result(tmp_path):
    sweep.run(tiny_job(), out=tmp_path / "a.nc", comm=None, progress=False)
    sweep.run(tiny_job(TINY + "chunk_size = 1\n"), out=tmp_path / "b.nc", comm=None, progress=False)
    same_cells(tmp_path / "a.nc", tmp_path / "b.nc")


def test_a_raising_cell_is_recorded_as_failed_and_the_sweep_goes_on(tmp_path, monkeypatch):
    classify_module = importlib.import_module("rocksweep.analysis.classify")
    original = classify_module.classify_cell

    def flaky(settings=None, **kwargs):
        if kwargs["A_h"] == 2.0 and kwargs["A_v"] == 0.0:
            raise RuntimeError("boom at A_h = 2")
        return original(settings, **kwargs)

    monkeypatch.setattr(classify_module, "classify_cell", flaky)
    summary = sweep.run(tiny_job(), out=tmp_path / "f.nc", comm=None, progress=False)
    assert summary.cells_failed == 1 and summary.cells_computed == 12
    ds = open_atlas(tmp_path / "f.nc")
    assert ds["regime"].values[1, 0] == REGIMES["failed"]
    assert ds.regimes.status().values[1, 0] == "failed: RuntimeError: boom at A_h = 2"
    assert np.isnan(ds["strobe_theta"].values[1, 0]).all()
    others = np.delete(ds["regime"].values.ravel(), 3)
    assert (others != REGIMES["failed"]).all() and (others != REGIMES["not_computed"]).all()
    ds.close()


def test_a_job_simulate_would_refuse_in_some_cell_is_refused_before_any_work(tmp_path, capsys):
    # overturn_angle must exceed psi: valid for psi = 0.15, refused by simulate for psi = 0.3, so the
    # parser refuses it (this job used to run and record every psi = 0.3 cell as failed)
    text = TINY.replace("[block]\npsi = 0.24497866312686414\n", "").replace(
        "A_v = [0.0, 2.3, 4.5]", "psi = [0.15, 0.3]").replace("[settings]", "[settings]\noverturn_angle = 0.2")
    job_file = tmp_path / "k.toml"
    job_file.write_text(text)
    assert cli(["run", str(job_file), "--out", str(tmp_path / "k.nc"), "--quiet"]) == 2
    assert "`settings.overturn_angle` must be an angle in (psi, pi/2] rad" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.nc")) and not list(tmp_path.glob(".*"))


@pytest.mark.slow
def test_sigkill_mid_run_then_resume_equals_an_uninterrupted_run(tmp_path):
    job_file = tmp_path / "slow.toml"
    job_file.write_text(SLOW)
    killed = tmp_path / "killed.nc"
    log = tmp_path / "killed.log"
    with open(log, "wb") as stderr, subprocess.Popen(
            [sys.executable, "-m", "rocksweep", "run", str(job_file), "--out", str(killed), "--quiet"],
            stdout=subprocess.DEVNULL, stderr=stderr) as process:
        try:
            deadline = time.monotonic() + 120
            while cells_done(killed) < 3 and process.poll() is None and time.monotonic() < deadline:
                time.sleep(0.01)
            # the live file is a valid dataset while the sweep writes it
            live = xr.open_dataset(killed, engine="h5netcdf")
            assert live["regime"].dtype == np.int8
            live.close()
        finally:
            os.kill(process.pid, signal.SIGKILL)
            process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL, log.read_text()
    done = cells_done(killed)
    assert 0 < done < 40, "the sweep must be killed mid-run"

    # the killed file opens, and the resumed run computes only the cells not done
    partial = open_atlas(killed)
    assert int((partial["regime"] != 0).sum()) == done
    partial.close()
    summary = sweep.run(parse_job(SLOW, source=str(job_file)), out=killed, comm=None, progress=False)
    assert summary.cells_done_before == done and summary.cells_computed == 40 - done

    reference = tmp_path / "reference.nc"
    sweep.run(parse_job(SLOW), out=reference, comm=None, progress=False)
    same_cells(killed, reference)
    with h5py.File(killed, "r") as h5:
        assert "run 2:" in h5.attrs["history"]


def test_cli_run_resume_mismatch_and_restart(tmp_path, capsys):
    job_file = tmp_path / "tiny.toml"
    job_file.write_text(TINY)
    out = tmp_path / "cli.nc"
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 0
    assert "12 cell(s) computed (0 failed), 0 left" in capsys.readouterr().out
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 0
    assert "already complete, all 12 cells done; nothing to compute" in capsys.readouterr().out

    job_file.write_text(TINY.replace("window = 10.0", "window = 12.0"))
    assert cli(["run", str(job_file), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "made by a different job" in err and "settings.window: atlas 10.0, job 12.0" in err
    assert cli(["run", str(job_file), "--out", str(out), "--restart", "--quiet"]) == 0
    assert "12 cell(s) computed" in capsys.readouterr().out

    job_file.write_text(TINY.replace("e = 0.912", "e = 2.0"))
    assert cli(["run", str(job_file), "--out", str(out)]) == 2
    assert "`parameters.e` must be a number in [0, 1] (got 2.0)" in capsys.readouterr().err


def test_cli_bifurcation_keeps_strobe_points_and_draws_them(tmp_path, capsys):
    out, png = tmp_path / "bif.nc", tmp_path / "bif.png"
    code = cli(["bifurcation", "--param", "A_v", "--start", "0", "--stop", "0.4", "--step", "0.2", "--A_h", "3",
                "--e", "0.912", "--Omega", "15.708", "--transient", "20", "--window", "4", "--out", str(out),
                "--plot", str(png), "--quiet"])
    assert code == 0, capsys.readouterr().err
    ds = open_atlas(out)
    assert ds["A_v"].values.tolist() == [0.0, 0.2, 0.4]
    # every strobe of the window is kept: floor(4 * 15.708 / (2 pi)) + 1
    assert ds.sizes["strobe"] == 11
    assert float(ds["A_h"]) == 3.0 and float(ds["e"]) == 0.912
    assert "[grid]" in ds.attrs["rocksweep_job_text"]
    ds.close()
    assert png.stat().st_size > 0
    assert cli(["bifurcation", "--param", "A_v", "--start", "0", "--stop", "1", "--num", "2", "--A_v", "1",
                "--A_h", "3", "--Omega", "15.708", "--out", str(out)]) == 2
    assert "`--A_v` is the swept `--param`" in capsys.readouterr().err


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _progress(total: int, chunks: list[tuple[int, float, float]]):
    """A Progress fed (cells, cost per cell, wall seconds) chunks on a fake clock."""
    import io

    from rocksweep.sweep.progress import Progress

    clock = _Clock()
    bar = Progress(total, 0, stream=io.StringIO(), enabled=False, clock=clock)
    for cells, cost, wall in chunks:
        clock.now += wall
        bar.update(cells, np.full(cells, cost))
    return bar


def test_eta_is_unknown_before_a_few_chunks():
    bar = _progress(100, [(10, 0.1, 1.0), (10, 0.1, 1.0)])
    assert math.isnan(bar.eta_seconds()) and "ETA ?" in bar.line()


def test_eta_weights_cells_by_their_recent_cost():
    # 200 cheap cells then 200 ten times dearer, one worker busy all the time (the first chunk, a
    # worker's warm-up, left out of the costs): the next cells (two "rows" of a 500-cell line,
    # 2 x 22) cost as the last ones did, the 56 farther ones the geometric mean of the whole run's
    # cost (weight 3/4) and the last region's (1/4); by count the 100 left would take 5.5 s
    chunks = [(10, 0.01, 0.1)] * 20 + [(10, 0.1, 1.0)] * 20
    bar = _progress(500, chunks)
    whole = (19 * 10 * 0.01 + 20 * 10 * 0.1) / 390
    far = math.exp(0.75 * math.log(whole) + 0.25 * math.log(0.1))
    assert bar.eta_seconds() == pytest.approx(44 * 0.1 + 56 * far, rel=1e-9)
    assert "ETA 0m08s" in bar.line()


def test_eta_caps_a_chunk_that_compiled_the_kernel():
    # the first chunk carries 12 s of compilation: the cost per cell leaves it out, the
    # throughput (CPU per wall second) keeps it
    chunks = [(8, 12.0 / 8 + 0.05, 12.4)] + [(8, 0.05, 0.4)] * 10
    bar = _progress(8 * 11 + 80, chunks)
    throughput = (12.0 + 0.05 * 88) / (12.4 + 4.0)
    assert bar.eta_seconds() == pytest.approx(80 * 0.05 / throughput, rel=1e-9)


def test_the_kernel_is_loaded_once_per_process_before_any_cell_is_timed(monkeypatch):
    """The first cell of a process must not carry the kernel's compile or cache load in its
    cpu_seconds: the kernel is loaded before the first cell's clock starts, and only once."""
    import rocksweep.analysis.classify as classify
    import rocksweep.cell
    from rocksweep.sweep.engine import CellRecipe

    order = []
    real_classify, real_simulate = classify.classify_cell, rocksweep.cell.simulate

    def simulate(*args, **kwargs):
        if kwargs == {"A_h": 0.0, "t_end": 0.01}:
            order.append("load")
        return real_simulate(*args, **kwargs)

    def classify_cell(*args, **kwargs):
        order.append("cell")
        return real_classify(*args, **kwargs)

    monkeypatch.setattr(sweep, "_KERNEL_LOADED", False)
    monkeypatch.setattr(rocksweep.cell, "simulate", simulate)
    monkeypatch.setattr(classify, "classify_cell", classify_cell)
    recipe = CellRecipe.from_job(tiny_job())
    sweep.evaluate_chunk(recipe, np.array([0, 1]))
    sweep.evaluate_chunk(recipe, np.array([2]))
    assert order == ["load", "cell", "cell", "cell"]
