"""The zoom of a branch figure: where a cascade's doublings crowd, an inset draws them apart and
names each one the whole figure could not; a figure without such a run has no inset."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from rocksweep.plot.branches import crowded_bifurcations, plot_branches


def _branch(period: int, start: float, stop: float, doublings: list[float], offset: float = 0.0) -> xr.Dataset:
    """A branch Dataset as ``Branch.to_dataset`` writes it: a straight cycle of ``period`` points
    over [start, stop] in A_v, stable up to its first doubling."""
    value = np.linspace(start, stop, 60)
    cycle = offset + 0.01 * np.arange(period)[None, :] + 0.001 * (value[:, None] - start)
    stable = value < (doublings[0] if doublings else np.inf)
    points = [int(np.argmin(np.abs(value - d))) for d in doublings]
    return xr.Dataset(
        {"A_v": ("point", value), "strobe_theta": (("point", "cycle"), cycle), "stable": ("point", stable.astype(np.int8)),
         "bifurcation_kind": ("bifurcation", np.array(["period_doubling"] * len(doublings), dtype=str)),
         "bifurcation_point": ("bifurcation", np.array(points, dtype=np.int64)),
         "bifurcation_value": ("bifurcation", np.array([value[i] for i in points]))},
        attrs={"param": "A_v", "period": period, "end": "stop"})


def _cascade() -> list[xr.Dataset]:
    # Fig. 13's doublings: 1.6537, then 2.1840, 2.2278, 2.2356, 2.2371 (ratios 5.6, 5.1)
    return [_branch(1, 0.0, 3.0, [1.6537]), _branch(2, 1.6537, 2.24, [2.1840]), _branch(4, 2.1840, 2.24, [2.2278]),
            _branch(8, 2.2278, 2.24, [2.2356]), _branch(16, 2.2356, 2.24, [2.2371])]


def _names(ax) -> list[str]:
    return [t.get_text() for t in ax.texts if t.get_text().startswith("PD ")]


def test_a_cascade_is_found_and_a_lone_doubling_is_not():
    values = [float(ds["bifurcation_value"].values[0]) for ds in _cascade()]
    lo, hi = crowded_bifurcations(_cascade(), 0.03 * 3.0)
    assert lo == pytest.approx(values[1]) and hi == pytest.approx(values[4])
    # a zoom is for a run of three or more: two close doublings lose one name, not worth an inset
    assert crowded_bifurcations(_cascade()[:3], 0.09) is None
    assert crowded_bifurcations([_branch(1, 0.0, 3.0, [1.0]), _branch(2, 1.0, 3.0, [2.0])], 0.09) is None


def test_the_inset_names_the_doublings_the_whole_figure_drops():
    figure = plot_branches(_cascade(), None)
    ax = figure.axes[0]
    (inset,) = ax.child_axes
    whole, zoomed = _names(ax), _names(inset)
    assert len(whole) < 5                      # the crowding rule drops names in the whole figure
    assert set(whole) < set(["PD 1.6537", *zoomed]) and len(zoomed) >= 3
    x0, x1 = inset.get_xlim()
    assert x0 < 2.184 and x1 > 2.2371 and x1 - x0 < 0.2
    # the inset and the legend take two different quarters of the axes
    figure.canvas.draw()
    legend_box = ax.get_legend().get_window_extent()
    assert not legend_box.overlaps(inset.get_window_extent()), (legend_box, inset.get_window_extent())


def test_no_inset_without_a_crowded_run_or_when_asked_not_to(tmp_path):
    plain = [_branch(1, 0.0, 3.0, [1.0]), _branch(2, 1.0, 3.0, [2.2])]
    assert plot_branches(plain, None).axes[0].child_axes == []
    assert plot_branches(_cascade(), None, zoom=False).axes[0].child_axes == []
    assert plot_branches(_cascade(), tmp_path / "cascade.png").stat().st_size > 10_000
