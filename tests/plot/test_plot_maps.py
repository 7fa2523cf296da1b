"""Figures of an atlas: the right kind for its axes, with the regimes' colours where the cells are; and
figures that cannot be written."""
import errno
import os
import subprocess
import sys

import numpy as np
import pytest

from rocksweep.atlas.writer import AtlasWriter, CellResults
from rocksweep.cli.main import main
from rocksweep.jobspec import parse_job
from rocksweep.plot.files import FigureError, check_figure_path, figure_path, write_figure
from rocksweep.plot.maps import REGIME_COLOURS, plot_atlas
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
                                      strobe_theta=strobes,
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

    code = "import sys, rocksweep.plot.maps, rocksweep.cli.sweep, rocksweep.sweep.engine; print('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout.strip() == "False"


def test_every_regime_has_its_own_colour_for_every_kind_of_vision():
    from rocksweep.plot.colours import (MIN_OUTCOME_SEPARATION, MIN_SEPARATION, OUTCOME_COLOURS, PERIOD_COLOURS,
                                        separation)

    assert set(REGIME_COLOURS) == set(REGIMES)
    # Delta E between the closest two, as seen normally and with protanopia, deuteranopia, tritanopia
    assert separation(REGIME_COLOURS.values())[0] >= MIN_SEPARATION
    assert separation(list(REGIME_COLOURS.values()) + ["#ffffff"])[0] >= MIN_SEPARATION   # white: no cell
    # a period map shows the periods beside every other regime
    beside = [c for name, c in REGIME_COLOURS.items() if name != "periodic"] + list(PERIOD_COLOURS.values())
    assert separation(beside)[0] >= MIN_SEPARATION
    assert separation(OUTCOME_COLOURS.values())[0] >= MIN_OUTCOME_SEPARATION


def test_branch_periods_have_their_own_colours_over_every_regime_colour():
    # the lines of rocksweep continue's figures: apart from one another, and from the regime colours
    # of the bifurcation diagram they are drawn over, for every kind of vision
    from rocksweep.plot.colours import BRANCH_COLOURS, MIN_SEPARATION, period_colour, separation

    beneath = [c for name, c in REGIME_COLOURS.items() if name not in ("not_computed", "failed")]
    assert separation(BRANCH_COLOURS.values())[0] >= MIN_SEPARATION
    assert separation(list(BRANCH_COLOURS.values()) + beneath)[0] >= MIN_SEPARATION
    cascade = [period_colour(p, BRANCH_COLOURS) for p in (1, 2, 4, 8, 16, 32)]
    assert len(set(cascade)) == 6
    # the colours they replace: the cascade's periods 4 and 16 (dark green, dark brown) fail the bar
    assert separation(["#00441b", "#7f2704"])[0] < MIN_SEPARATION


def test_the_old_palette_fails_the_colour_vision_check():
    # chaotic red beside quasi-periodic green, as a deuteranope sees them: the check can fail
    from rocksweep.plot.colours import MIN_SEPARATION, separation

    distance, vision, *_ = separation(["#d7301f", "#4dac26"])
    assert distance < MIN_SEPARATION and vision == "deuteranopia"


VALUED = {"regime": ("int8", "1", "regime"), "period": ("int16", "1", "period"),
          "lyapunov": ("float64", "1", "exponent"), "mu_required": ("float64", "1", "friction needed")}


def make_valued_atlas(path):
    """A 3 x 2 atlas: periodic cells of periods 1 and 3, one chaotic cell, one at rest (exponent -inf)."""
    job = parse_job(HEAD % ("", 0) + "A_h = [1.0, 2.0, 3.0]\nA_v = [0.0, 1.0]\n")
    regime = {(0, 0): "rest", (0, 1): "periodic", (1, 0): "periodic", (1, 1): "periodic",
              (2, 0): "chaotic", (2, 1): "periodic"}
    period = {(0, 1): 1, (1, 0): 1, (1, 1): 3, (2, 1): 3}
    with AtlasWriter.open(path, job, VALUED) as writer:
        blocks = []
        for lead, cols in writer.todo_chunks(chunk_size=1000):
            keys = [(lead[0], int(c)) for c in cols]
            blocks.append(CellResults(lead=lead, cols=cols, columns={
                "regime": np.array([REGIMES[regime[k]] for k in keys], dtype="i1"),
                "period": np.array([period.get(k, 0) for k in keys], dtype="i2"),
                "lyapunov": np.array([-np.inf if regime[k] == "rest" else (0.4 if regime[k] == "chaotic" else -0.3)
                                      for k in keys]),
                "mu_required": np.array([0.2 + 0.1 * k[0] for k in keys]),
                "cpu_seconds": np.zeros(cols.size)}))
        writer.write(blocks)
    return path


def test_color_by_period_colours_periodic_cells_by_period_and_the_rest_by_regime(tmp_path):
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.plot.maps import PERIOD_COLOURS, _overlay_values

    atlas = make_valued_atlas(tmp_path / "v.nc")
    ds = open_atlas(atlas)
    try:
        index, covered = _overlay_values(ds, "A_h", "A_v", "period")
        assert covered.tolist() == [[False, True, False], [True, True, True]]   # rows along A_v
        keys = list(PERIOD_COLOURS)
        assert index[1, 1] == keys.index("P3") and index[0, 1] == keys.index("P1")
        values, defined = _overlay_values(ds, "A_h", "A_v", "lyapunov")
        assert not defined[0, 0] and defined.sum() == 5            # rest's -inf shows its regime
    finally:
        ds.close()
    seen = colours_in(plot_atlas(atlas, out=tmp_path / "p.png", color_by="period"))
    hexes = {tuple(int(c.lstrip("#")[i:i + 2], 16) for i in (0, 2, 4)) for c in (PERIOD_COLOURS["P1"], PERIOD_COLOURS["P3"])}
    assert hexes <= seen and rgb("chaotic") in seen and rgb("rest") in seen and rgb("periodic") not in seen


@pytest.mark.parametrize("color_by", ["lyapunov", "mu_required"])
def test_color_by_a_value_draws_a_scale(color_by, tmp_path):
    atlas = make_valued_atlas(tmp_path / "v.nc")
    regime_only = colours_in(plot_atlas(atlas, out=tmp_path / "r.png"))
    valued = colours_in(plot_atlas(atlas, out=tmp_path / f"{color_by}.png", color_by=color_by))
    if color_by == "lyapunov":
        assert rgb("rest") in valued                # -inf at rest: the regime shows there
    else:
        assert rgb("periodic") not in valued and rgb("chaotic") not in valued   # defined on every cell
    assert len(valued - regime_only) > 50           # the colour scale and its bar


def test_dpi_and_vector_formats(tmp_path):
    import matplotlib.image

    atlas = make_valued_atlas(tmp_path / "v.nc")
    small = matplotlib.image.imread(plot_atlas(atlas, out=tmp_path / "a.png", dpi=50))
    large = matplotlib.image.imread(plot_atlas(atlas, out=tmp_path / "b.png", dpi=100))
    assert large.shape[1] == pytest.approx(2 * small.shape[1], abs=2)
    assert plot_atlas(atlas, out=tmp_path / "m.pdf").read_bytes()[:4] == b"%PDF"
    assert b"<svg" in plot_atlas(atlas, out=tmp_path / "m.svg", color_by="period").read_bytes()[:2000]


def test_axes_are_labelled_with_their_definition(tmp_path):
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.plot.maps import _label

    ds = open_atlas(make_valued_atlas(tmp_path / "v.nc"))
    try:
        assert _label(ds, "A_h") == r"$A_h = a_h / (\psi g)$" and _label(ds, "A_v") == r"$A_v = a_v / (\psi g)$"
    finally:
        ds.close()


def test_color_by_is_refused_where_it_has_no_meaning(tmp_path):
    atlas = make_valued_atlas(tmp_path / "v.nc")
    with pytest.raises(ValueError, match="`color_by` must be one of"):
        plot_atlas(atlas, color_by="zero_one")
    with pytest.raises(ValueError, match="`color_by` colours a regimes map"):
        plot_atlas(atlas, color_by="period", kind="outcomes")


# --- writing figures (rocksweep.plot.files and the figure flags of the command line): a figure that
# cannot be written is one line naming the file and the reason, after the work is kept, and never
# blamed on the atlas; a path without an extension prints the file actually written.

class _Refusing:
    """A figure whose save fails as a file system would."""

    def __init__(self, code):
        self.code = code

    def savefig(self, path, dpi=None):
        path.write_bytes(b"half a PNG")
        raise OSError(self.code, os.strerror(self.code), str(path))


@pytest.fixture()
def read_only_tmpfs(tmp_path):
    """A read-only tmpfs (as root, where mount works), else skip: the simulated EACCES tests run anyway."""
    mount = tmp_path / "ro"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k,ro", "tmpfs", str(mount)], capture_output=True)
    if done.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield mount
    subprocess.run(["umount", str(mount)], check=True)


def test_a_path_without_extension_gets_png_and_says_so():
    assert figure_path("out/fig").name == "fig.png"
    assert figure_path("out/fig.PDF").name == "fig.PDF"
    with pytest.raises(FigureError, match=r"fig.txt: cannot write a figure as `.txt`; use one of .png"):
        figure_path("fig.txt")


@pytest.mark.parametrize("code", [errno.EACCES, errno.EROFS, errno.ENOSPC])
def test_a_refused_write_is_one_line_and_leaves_no_partial_file(code, tmp_path):
    with pytest.raises(FigureError) as caught:
        write_figure(_Refusing(code), tmp_path / "x.png")
    message = str(caught.value)
    assert message.startswith(f"{tmp_path / 'x.png'}: cannot write the figure: {os.strerror(code)}")
    assert "\n" not in message
    assert not (tmp_path / "x.png").exists()


def test_a_read_only_place_is_refused_before_the_work(read_only_tmpfs, capsys):
    with pytest.raises(FigureError, match="Read-only file system"):
        check_figure_path(read_only_tmpfs / "x.png")
    # rocksweep cell refuses before it simulates: one line, no traceback
    assert main(["cell", "--A_h", "3", "--t_end", "20", "--plot", str(read_only_tmpfs / "x.png")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "cannot write the figure: Read-only file system" in captured.err


def test_plot_to_a_read_only_place_blames_the_image_not_the_atlas(read_only_tmpfs, tmp_path, capsys):
    atlas = tmp_path / "a.nc"
    make_atlas(atlas, "A_h = [1.0, 2.0]\nA_v = [0.0, 1.0]\n", lambda lead, col: 2)
    assert main(["plot", str(atlas), "--out", str(read_only_tmpfs / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Read-only file system" in err
    assert "verify" not in err and "cannot read" not in err


def test_plot_that_fails_as_it_writes_blames_the_image(tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    atlas = tmp_path / "a.nc"
    make_atlas(atlas, "A_h = [1.0, 2.0]\nA_v = [0.0, 1.0]\n", lambda lead, col: 2)

    def refuse(self, path, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    monkeypatch.setattr(Figure, "savefig", refuse)
    assert main(["plot", str(atlas), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{tmp_path / 'x.png'}: cannot write the figure: Permission denied" in err
    assert "verify" not in err


def test_plot_without_extension_prints_the_file_written_and_a_new_folder(tmp_path, capsys):
    atlas = tmp_path / "a.nc"
    make_atlas(atlas, "A_h = [1.0, 2.0]\nA_v = [0.0, 1.0]\n", lambda lead, col: 2)
    assert main(["plot", str(atlas), "--out", str(tmp_path / "new" / "map")]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(tmp_path / "new" / "map.png")
    assert (tmp_path / "new" / "map.png").exists()
    assert f"creating the folder {tmp_path / 'new'}" in captured.err


def test_bifurcation_keeps_its_atlas_when_the_figure_cannot_be_written(tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    def refuse(self, path, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    monkeypatch.setattr(Figure, "savefig", refuse)
    out = tmp_path / "b.nc"
    argv = ["bifurcation", "--param", "A_h", "--start", "2", "--stop", "3", "--num", "2", "--transient", "20",
            "--window", "10", "--out", str(out), "--plot", str(tmp_path / "b.png"), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Permission denied" in err and f"the atlas {out} is complete" in err
    assert out.exists()


# --- the cell figure's parts ----------------------------------------------------------------------

def test_cycle_envelope_is_the_range_of_each_block():
    from rocksweep.plot.cell import cycle_envelope

    t = np.linspace(0.0, 10.0, 10_001)
    theta = np.exp(-0.1 * t) * np.sin(2.0 * np.pi * 3.0 * t)   # 3 oscillations per unit block, decaying
    low, high, middle = cycle_envelope(t, theta, 1.0)
    assert middle.tolist() == pytest.approx([k + 0.5 for k in range(10)] + [10.5])
    assert high[:10] == pytest.approx(np.exp(-0.1 * (np.arange(10) + 1 / 12.0)), rel=2e-3)
    assert np.all(low[:10] < 0.0) and np.all(high[:10] > -low[:10] * 0.9)


def test_cell_title_names_the_block_the_start_and_the_window():
    from rocksweep import ClassifySettings, classify_cell, simulate
    from rocksweep.plot.cell import cell_title

    label = classify_cell(ClassifySettings(transient=60.0, window=20.0), A_h=3.0, e=0.912)
    response = simulate(A_h=3.0, e=0.912, t_end=80.0, strobe_from=60.0)
    title = cell_title(response, label)
    assert "($B/H$ = 1/4), from rest" in title and "labelled over $\\tau$ = 60-80" in title
    assert "periodic, period 1, mode (1, 1)" in title
    fell = simulate(A_h=3.0, A_v=5.0)
    assert "left the model at once" in cell_title(fell) and "labelled over" not in cell_title(fell)



def test_basins_refuses_a_read_only_figure_before_its_runs(read_only_tmpfs, tmp_path, capsys):
    from sweep_jobs import TINY_BASINS

    job = tmp_path / "b.toml"
    job.write_text(TINY_BASINS)
    out = tmp_path / "b.nc"
    assert main(["basins", str(job), "--out", str(out), "--plot", str(read_only_tmpfs / "b.png"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the figure: Read-only file system" in err
    assert not out.exists()   # refused before any start was run


def test_title_counts_cells_labelled_over_later_windows():
    """A map's title says which window its labels come from and how many cells were labelled over
    an extended one (and to which tau), since those cells' labels are not from tau 600-800."""
    import json

    import xarray as xr

    from rocksweep.plot.maps import _scalar_note

    settings = {"transient": 600.0, "window": 200.0, "max_window": 3200.0}
    ds = xr.Dataset({"window": ("A_h", np.array([200.0, 400.0, 800.0, np.nan]))},
                    coords={"A_h": [1.0, 2.0, 3.0, 4.0], "e": 0.912},
                    attrs={"rocksweep_job_canonical": json.dumps({"settings": settings})})
    note = _scalar_note(ds, ("A_h",))
    # windows of 400 and 800 run over 800-1200 and 1200-2000
    assert note.endswith("labels over $\\tau$ = 600-800, 2 cells over later windows (to $\\tau$ = 2000)")
    ds["window"][:] = [200.0, 200.0, np.nan, np.nan]
    assert _scalar_note(ds, ("A_h",)).endswith("labels over $\\tau$ = 600-800")


def test_bifurcation_strip_tells_how_the_falls_ended(tmp_path, monkeypatch):
    """The points of fallen cells are all near-black; the strip under a bifurcation diagram tells a
    block that came to lie on its side from one that lost contact while falling."""
    import xarray as xr

    import rocksweep.plot.maps as maps
    from rocksweep.analysis.falls import STATUS_FELL, STATUS_OVERTURNED
    from rocksweep.regimes import REGIMES

    drawn = {}
    monkeypatch.setattr(maps, "_save", lambda figure, out: drawn.setdefault("figure", figure) and out)
    regime = np.array([REGIMES["periodic"], REGIMES["overturned"], REGIMES["overturned"], REGIMES["chaotic"]])
    ds = xr.Dataset({"regime": ("A_v", regime.astype(np.int8)),
                     "status_code": ("A_v", np.array([0, STATUS_OVERTURNED, STATUS_FELL, 0], dtype=np.int16)),
                     "strobe_theta": (("A_v", "strobe"), np.array([[0.1, 0.1], [np.nan, np.nan], [np.nan, np.nan],
                                                                   [0.2, -0.1]]))},
                    coords={"A_v": [0.0, 1.0, 2.0, 3.0]})
    maps.bifurcation_diagram(ds, "A_v", tmp_path / "b.png")
    labels = [t.get_text() for legend in drawn["figure"].legends for t in legend.get_texts()]
    assert "overturned (lay flat)" in labels and "overturned (lost contact while falling)" in labels
    assert "periodic" in labels and "chaotic" in labels
