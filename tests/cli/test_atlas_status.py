"""`rocksweep status ATLAS`: job, progress, fractions so far, and the time left of a running run."""
import datetime
import re

import h5py
import numpy as np

from rocksweep.sweep import engine as sweep
from rocksweep.cli.main import main
from rocksweep.jobspec import parse_job
from rocksweep.cli.status import atlas_status

from sweep_jobs import TINY


def test_status_of_a_finished_atlas(tmp_path, capsys):
    out = tmp_path / "tiny.nc"
    sweep.run(parse_job(TINY), out=out, comm=None, progress=False)
    assert main(["status", str(out)]) == 0
    text = capsys.readouterr().out
    assert "axes A_h (4) x A_v (3) = 12 cells" in text
    assert "done 12 of 12 cells (100.0 %), 0 to do" in text
    assert "regimes of the cells done:" in text and "invalid" in text
    assert "running" not in text


def test_status_of_a_running_atlas_estimates_the_time_left(tmp_path):
    out = tmp_path / "tiny.nc"
    sweep.run(parse_job(TINY), out=out, comm=None, progress=False)
    with h5py.File(out, "r+", locking=False) as h5:  # as a run that has done 8 of 12 cells
        regime = h5["regime"][...]
        regime.ravel()[8:] = 0
        h5["regime"][...] = regime
        cpu = np.full(regime.shape, np.nan)
        cpu.ravel()[:8] = 1.5
        h5["cpu_seconds"][...] = cpu
        h5.attrs["rocksweep_end_time"] = "running"
        h5.attrs["rocksweep_ranks"] = 3
        start = datetime.datetime(2026, 1, 1, tzinfo=datetime.timezone.utc)
        h5.attrs["rocksweep_start_time"] = start.isoformat()
    text = atlas_status(out, now=start + datetime.timedelta(seconds=90))
    assert "done 8 of 12 cells (66.7 %), 4 to do" in text
    assert "(1m30s ago)" in text
    # 4 cells at 1.5 s each over 2 workers
    assert "time left about 0m03s at the costs of the cells done by region, on 2 worker(s)" in text


def test_the_time_left_goes_by_region_not_by_the_mean():
    """A run that has just entered a costly region (cells 40-59 of a 10 x 10 grid at 1 s, the 40
    before at 1 ms): the next two rows cost what the last region did, so the cells left take at
    least 20 s of CPU, where the mean cost of the cells done (0.33 s) says 13 s; and the range,
    from the cheapest region to the dearest, is shown."""
    from rocksweep.cli.status import _time_left
    from rocksweep.regimes import REGIMES

    regime = np.full(100, REGIMES["periodic"], dtype=np.int8)
    regime[60:] = REGIMES["not_computed"]
    cpu = np.full(100, np.nan)
    cpu[:40], cpu[40:60] = 1e-3, 1.0
    text = _time_left(regime, cpu, 100, [10, 10], workers=1)
    minutes, seconds = map(int, re.match(r"about (\d+)m(\d+)s", text).groups())
    assert 20 <= 60 * minutes + seconds <= 40
    assert re.search(r"about \d+m\d+s \(\d+m\d+s to \d+m\d+s\) at the costs of the cells done by region", text)
    assert _time_left(regime, np.full(100, np.nan), 100, [10, 10], workers=1) == "unknown until cells are done"


def test_status_of_a_file_that_is_not_an_atlas(tmp_path, capsys):
    bad = tmp_path / "x.nc"
    bad.write_bytes(b"not hdf5")
    assert main(["status", str(bad)]) == 2
    assert "cannot open as an atlas" in capsys.readouterr().err
