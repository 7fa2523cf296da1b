"""Figures of an atlas: the right kind for its axes, with the regimes' colours where the cells are."""
import sys

import numpy as np
import pytest

from rocksweep.atlas import AtlasWriter, CellResults
from rocksweep.jobspec import parse_job
from rocksweep.plot_maps import REGIME_COLOURS, plot_atlas
from rocksweep.regimes import REGIMES

FIELDS = {"regime": ("int8", "1", "regime of the cell"), "lyapunov": ("float64", "1", "largest Lyapunov exponent")}
HEAD = """
schema_version = 1
name = "plot-test"
[block]
psi = 0.25
[parameters]
Omega = 15.708
%s[output]
strobe_points = %d
[grid]
"""


def make_atlas(path, grid, regimes_of, strobe_points=0):
    """An atlas whose cell (lead, col) has regime regimes_of(lead, col) and strobe values col/10."""
    fixed_A_h = "" if "A_h" in grid else "A_h = 3.0\n"
    job = parse_job(HEAD % (fixed_A_h, strobe_points) + grid)
    with AtlasWriter.open(path, job, FIELDS) as writer:
        blocks = []
        for lead, cols in writer.todo_chunks(chunk_size=1000):
            codes = np.array([regimes_of(lead, c) for c in cols], dtype="i1")
            strobes = np.repeat((cols / 10.0)[:, None], strobe_points, axis=1) if strobe_points else None
            if strobe_points:
                strobes[codes == REGIMES["overturned"]] = np.nan
            blocks.append(CellResults(lead=lead, cols=cols, columns={"regime": codes, "lyapunov": np.zeros(cols.size),
                                                                     "cpu_seconds": np.zeros(cols.size)},
                                      status=["ok"] * cols.size, strobe_theta=strobes,
                                      strobe_dtheta=None if strobes is None else strobes.copy()))
        writer.write(blocks)
    return path


def colours_in(png):
    import matplotlib.image

    pixels = (matplotlib.image.imread(png)[..., :3] * 255).round().astype(int)
    return {tuple(p) for p in pixels.reshape(-1, 3)}


def rgb(name):
    hexcode = REGIME_COLOURS[name].lstrip("#")
    return tuple(int(hexcode[i:i + 2], 16) for i in (0, 2, 4))


def test_two_axes_give_a_regime_map(tmp_path):
    atlas = make_atlas(tmp_path / "map.nc", "A_h = [1.0, 2.0, 3.0]\nA_v = [0.0, 1.0]\n",
                       lambda lead, c: REGIMES["chaotic"] if lead[0] == 2 else REGIMES["periodic"])
    png = plot_atlas(atlas)
    assert png == atlas.with_suffix(".png")
    seen = colours_in(png)
    assert rgb("chaotic") in seen and rgb("periodic") in seen and rgb("quasi_periodic") not in seen


def test_three_axes_give_one_map_per_value(tmp_path):
    atlas = make_atlas(tmp_path / "maps.nc", "e = [0.9, 1.0]\nA_h = [1.0, 2.0]\nA_v = [0.0, 1.0, 2.0]\n",
                       lambda lead, c: REGIMES["rest"] if lead[0] == 0 else REGIMES["overturned"])
    png = plot_atlas(atlas, out=tmp_path / "by_e.png", x="A_h", y="A_v")
    seen = colours_in(png)
    assert rgb("overturned") in seen
    with pytest.raises(ValueError, match="`Omega` is not an axis"):
        plot_atlas(atlas, by="Omega")


def test_one_axis_with_strobes_gives_a_bifurcation_diagram_with_gaps(tmp_path):
    atlas = make_atlas(tmp_path / "bif.nc", "A_v = { start = 0.0, stop = 3.0, step = 0.1 }\n",
                       lambda lead, c: REGIMES["overturned"] if c > 20 else REGIMES["quasi_periodic"], strobe_points=5)
    png = plot_atlas(atlas)
    assert rgb("quasi_periodic") in colours_in(png)
    no_strobes = make_atlas(tmp_path / "strip.nc", "A_v = [0.0, 1.0]\n", lambda lead, c: REGIMES["undecided"])
    assert rgb("undecided") in colours_in(plot_atlas(no_strobes))


def test_importing_rocksweep_does_not_import_matplotlib():
    import subprocess

    code = "import sys, rocksweep.plot_maps, rocksweep.cli_sweep, rocksweep.sweep; print('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"
