"""The read-only helpers REPRODUCTION.md quotes for its atlas and basins numbers, on files built by
hand: `scripts/basins_numbers.py --follow` (where each attractor's starts went over a later window)
and `scripts/undecided_strip.py strip` (the strip's cells as an atlas labelled them).

Fast by design: no cell is simulated.
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from rocksweep.regimes import REGIMES

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, module)
    spec.loader.exec_module(module)
    return module


def _basins_file(path: Path, ids: np.ndarray) -> Path:
    ds = xr.Dataset({"attractor_id": (("theta0", "dtheta0"), ids.astype("int32"))},
                    coords={"theta0": np.linspace(-0.5, 0.5, ids.shape[0]),
                            "dtheta0": np.linspace(-1.0, 1.0, ids.shape[1])},
                    attrs={"rocksweep_basins_format": 1})
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def test_follow_counts_where_each_attractor_went(tmp_path, capsys):
    basins_numbers = _load("basins_numbers")
    # 0 stays 0; 1 (a transient chaos) splits into 0 (two starts) and 1 (one); falls (-5) stay falls
    short = np.array([[0, 1, 1], [1, -5, 0]])
    late = np.array([[0, 0, 1], [0, -5, 0]])
    a = _basins_file(tmp_path / "short.nc", short)
    b = _basins_file(tmp_path / "late.nc", late)
    assert basins_numbers.main(["--follow", str(a), str(b)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["-5", "(1", "starts)", "->", "-5:", "1"]
    assert lines[2].split() == ["0", "(2", "starts)", "->", "0:", "2"]
    assert lines[3].split() == ["1", "(3", "starts)", "->", "0:", "2,", "1:", "1"]


def test_follow_refuses_files_of_other_starts(tmp_path):
    basins_numbers = _load("basins_numbers")
    a = _basins_file(tmp_path / "short.nc", np.zeros((2, 3)))
    b = _basins_file(tmp_path / "late.nc", np.zeros((3, 3)))
    with pytest.raises(SystemExit, match="not the same starts"):
        basins_numbers.main(["--follow", str(a), str(b)])


def test_strip_reads_only_the_box_and_counts_bands(tmp_path, capsys):
    undecided_strip = _load("undecided_strip")
    A_h = np.round(np.arange(4.0, 4.75, 0.05), 10)
    A_v = np.round(np.arange(0.5, 1.42, 0.02), 10)
    shape = (A_h.size, A_v.size)
    regime = np.full(shape, REGIMES["periodic"], dtype="int8")
    bands = np.zeros(shape, dtype="int32")
    lyapunov = np.full(shape, -0.1)
    h, v = np.meshgrid(A_h, A_v, indexing="ij")
    inside = (h >= 4.2 - 1e-9) & (h <= 4.5 + 1e-9) & (v >= 0.6 - 1e-9) & (v <= 1.3 + 1e-9)
    six = inside & (h < 4.32)
    twelve = inside & (h > 4.38) & (v < 1.0)
    regime[six | twelve] = REGIMES["chaotic"]
    bands[six], bands[twelve] = 6, 12
    lyapunov[six], lyapunov[twelve] = 0.2, 0.05
    regime[(h > 4.6) & (v > 1.0)] = REGIMES["chaotic"]      # outside the box: not counted
    ds = xr.Dataset({"regime": (("A_h", "A_v"), regime), "bands": (("A_h", "A_v"), bands),
                     "lyapunov": (("A_h", "A_v"), lyapunov),
                     "zero_one_K": (("A_h", "A_v"), np.full(shape, 0.03)),
                     "zero_one_K_bands": (("A_h", "A_v"), np.full(shape, 0.9))},
                    coords={"A_h": A_h, "A_v": A_v})
    path = tmp_path / "atlas.nc"
    ds.to_netcdf(path)
    out = undecided_strip.strip(path)
    assert out["by_regime"]["chaotic"] == int((six | twelve).sum())
    assert sum(out["by_regime"].values()) == int(inside.sum())
    assert out["bands"] == {6: int(six.sum()), 12: int(twelve.sum())}
    assert out["lyapunov"] == (0.05, 0.2)
    assert "6 bands" in capsys.readouterr().out
