"""How cells ended (rocksweep.analysis.falls): outcomes by status code, the overturning spectrum under both
criteria, and the figures and command that show them."""
import math

import numpy as np
import pytest
import xarray as xr

from rocksweep import status
from rocksweep.atlas.writer import AtlasWriter, CellResults
from rocksweep.analysis.falls import outcome_names, overturning_spectrum, uplift_threshold
from rocksweep.jobspec import parse_job
from rocksweep.plot.maps import OUTCOME_COLOURS, outcome_map, plot_atlas, spectrum_figure
from rocksweep.regimes import REGIMES

A_H = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
OMEGA = np.array([2.0, 5.0, 10.0])
# per Omega (rows) and A_h (columns): P periodic, F fall, V over the pivot and back, L lifted off
LAYOUT = ["PPFPF",      # Omega 2: falls at 3, not at 4, every cell from 5
          "PPPFF",      # Omega 5: from 4 on
          "PVPPP"]      # Omega 10: none falls; over the pivot and back at A_h 2
CODES = {"P": (REGIMES["periodic"], status.STATUS_FINISHED, math.nan),
         "F": (REGIMES["overturned"], status.STATUS_FELL, 1.0),
         "V": (REGIMES["periodic"], status.STATUS_FINISHED, 2.0),
         "L": (REGIMES["invalid"], status.STATUS_LIFTOFF, math.nan)}


def dataset(layout=LAYOUT):
    cells = np.array([[CODES[c] for c in row] for row in layout])        # (Omega, A_h, 3)
    dims = ("A_h", "Omega")
    return xr.Dataset({"regime": (dims, cells[..., 0].T.astype("i1")),
                       "status_code": (dims, cells[..., 1].T.astype("i1")),
                       "t_unstable": (dims, cells[..., 2].T)},
                      coords={"A_h": A_H[:len(layout[0])], "Omega": OMEGA[:len(layout)], "psi": math.atan(0.25),
                              "A_v": 0.0})


def test_outcomes_tell_falls_from_lift_off_by_status_code():
    ds = dataset(["PFL", "PPP"])
    ds["regime"][2, 1] = REGIMES["overturned"]
    ds["status_code"][2, 1] = status.STATUS_OVERTURNED
    names = outcome_names(ds)
    assert names[1, 0] == "overturned (lost contact while falling)"
    assert names[2, 0] == "invalid (lifted off while rocking)"
    assert names[2, 1] == "overturned (lay flat)"
    assert names[0, 0] == "periodic"


def test_old_atlases_without_status_codes_read_falls_by_t_unstable():
    ds = dataset(["PFL"]).drop_vars("status_code")
    ds["regime"][1, 0] = REGIMES["invalid"]                       # written before falls were overturned
    names = outcome_names(ds)
    assert names[1, 0] == "invalid (over the pivot, then lifted off)"
    assert names[2, 0] == "invalid"


def test_overturning_spectrum_gives_onset_and_the_value_from_which_every_cell_falls():
    spectrum = overturning_spectrum(dataset(), along="A_h")
    assert spectrum["onset"].values.tolist()[:2] == [3.0, 4.0] and math.isnan(spectrum["onset"].values[2])
    assert spectrum["all_above"].values.tolist()[:2] == [5.0, 4.0] and math.isnan(spectrum["all_above"].values[2])
    over = overturning_spectrum(dataset(), along="A_h", criterion="over_pivot")
    assert over["onset"].values.tolist() == [3.0, 4.0, 2.0]       # a block that goes over and comes back counts
    assert over["onset"].dims == ("Omega",)


def test_spectrum_refuses_what_it_cannot_draw():
    with pytest.raises(ValueError, match="`criterion` must be one of"):
        overturning_spectrum(dataset(), criterion="first_impact")
    with pytest.raises(ValueError, match="`along` must be an axis"):
        overturning_spectrum(dataset(), along="A_v")


def test_uplift_threshold_is_the_static_one_without_vertical_forcing():
    psi = math.atan(0.25)
    assert float(uplift_threshold(0.0, psi)) == pytest.approx(math.tan(psi) / psi)
    assert float(uplift_threshold(1.0 / psi, psi)) == pytest.approx(0.0, abs=1e-15)


def colours_in(png):
    import matplotlib.image

    pixels = (matplotlib.image.imread(png)[..., :3] * 255).round().astype(int)
    return {tuple(p) for p in pixels.reshape(-1, 3)}


def rgb(hex_colour):
    return tuple(int(hex_colour[i:i + 2], 16) for i in (1, 3, 5))


def test_outcome_map_draws_falls_and_lift_off_in_their_own_colours(tmp_path):
    ds = dataset(["PFL", "PPP", "LLF"])
    out = outcome_map(ds, "A_h", "Omega", tmp_path / "outcomes.png")
    seen = colours_in(out)
    assert rgb(OUTCOME_COLOURS["overturned (lost contact while falling)"]) in seen
    assert rgb(OUTCOME_COLOURS["invalid (lifted off while rocking)"]) in seen
    assert rgb(OUTCOME_COLOURS["invalid (|A_v| psi >= 1)"]) not in seen


def test_spectrum_figure_is_written(tmp_path):
    out = spectrum_figure(dataset(), tmp_path / "spectrum.png")
    assert out.exists() and out.stat().st_size > 10_000


FIELDS = {"regime": ("int8", "1", "regime"), "status_code": ("int8", "1", "status code"),
          "t_unstable": ("float64", "1", "first |Theta| > 1")}
JOB = """
schema_version = 1
name = "falls-test"
[block]
psi = 0.25
[parameters]
e = 0.912
[grid]
A_h = { start = 1.0, stop = 5.0, step = 1.0 }
Omega = { values = [2.0, 5.0, 10.0] }
"""


def test_plot_command_draws_outcomes_and_the_spectrum_of_a_real_atlas(tmp_path):
    from rocksweep.cli.main import main

    path = tmp_path / "falls.nc"
    ds = dataset()
    with AtlasWriter.open(path, parse_job(JOB), FIELDS) as writer:
        blocks = []
        for lead, cols in writer.todo_chunks(chunk_size=1000):
            columns = {name: ds[name].values[lead][cols] for name in FIELDS}
            columns["cpu_seconds"] = np.zeros(cols.size)
            blocks.append(CellResults(lead=lead, cols=cols, columns=columns))
        writer.write(blocks)
    for kind in ("outcomes", "spectrum"):
        assert main(["plot", str(path), "--kind", kind, "--out", str(tmp_path / f"{kind}.png")]) == 0
        assert (tmp_path / f"{kind}.png").stat().st_size > 10_000
    assert plot_atlas(path, tmp_path / "default.png").exists()
    with pytest.raises(ValueError, match="`kind` must be one of"):
        plot_atlas(path, tmp_path / "x.png", kind="basins")


def _spectrum_texts(ds):
    ax = spectrum_figure(ds, None).axes[0]
    legend = ax.get_legend()
    return [t.get_text() for t in ax.texts], [t.get_text() for t in legend.get_texts()] if legend else []


def test_a_spectrum_where_nothing_falls_says_so_instead_of_an_empty_legend():
    texts, legend = _spectrum_texts(dataset(["PPPPP", "PPPPP"]))
    assert any("no cell overturns" in t for t in texts) and legend == []


def test_a_spectrum_marks_onsets_cut_off_by_the_grid():
    # at Omega 2 every A_h falls, from the grid's first one: the onset may lie below it; at Omega 10
    # none falls up to A_h 5: beyond the grid
    texts, legend = _spectrum_texts(dataset(["FFFFF", "PPPFF", "PPPPP"]))
    assert texts == []
    assert any("the onset may lie below" in t for t in legend) and any("beyond the grid" in t for t in legend)
    _, plain = _spectrum_texts(dataset(["PPFFF", "PPPFF"]))
    assert not any("may lie below" in t or "beyond the grid" in t for t in plain)


def test_outcome_map_has_the_regime_maps_limits():
    # the grid's cells, half a cell beyond each end (as the regime map), not the uplift line's length
    # (the grid from A_h = 3: the uplift threshold, 1.02, lies outside it)
    ds = dataset().assign_coords(A_h=A_H + 2.0)
    ax = outcome_map(ds, "A_h", "Omega", None).axes[0]
    assert ax.get_xlim() == pytest.approx((2.5, 7.5)) and ax.get_ylim() == pytest.approx((0.5, 12.5))
