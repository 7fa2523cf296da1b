"""Continued branches drawn over a bifurcation diagram: each branch's cycle at the strobe phase
against its parameter, solid where the orbit is stable and dashed where it is not, every located
bifurcation marked and named, and the branch's end marked with its reason.

Input: branch Datasets (``Branch.to_dataset()`` or files from ``rocksweep continue``) and, on
request, a one-axis atlas with strobe points (``rocksweep bifurcation``) drawn beneath in the
regime colours, so that where a start reaches an orbit stands next to where the orbit exists.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rocksweep.analysis.branch import in_words
from rocksweep.plot.colours import BRANCH_COLOURS, period_colour
from rocksweep.plot.maps import bifurcation_diagram

MARKERS = {"fold": "o", "branch_point": "s", "period_doubling": "D", "neimark_sacker": "*"}
SHORT = {"fold": "fold", "branch_point": "BP", "period_doubling": "PD", "neimark_sacker": "NS"}


def _axis_label(name: str) -> str:
    from rocksweep.vocabulary import PARAMETERS

    return PARAMETERS[name].label if name in PARAMETERS else name


def _kind_label(kind: str) -> str:
    """"PD: period doubling", or the word alone where it is its own abbreviation ("fold")."""
    short, words = SHORT.get(kind, kind), in_words(kind)
    return words if short == words else f"{short}: {words}"


def _segments(stable: np.ndarray) -> list[tuple[int, int, bool]]:
    """Runs of equal stability as (first, last + 1, stable), overlapping by one point so the line is unbroken."""
    runs, start = [], 0
    for i in range(1, stable.size + 1):
        if i == stable.size or stable[i] != stable[start]:
            runs.append((start, min(i + 1, stable.size), bool(stable[start])))
            start = i
    return runs


def _bifurcations(ds: Any) -> list[tuple[str, int, float]]:
    """(kind, point index, parameter value) of each bifurcation located on a branch Dataset."""
    return [(str(ds["bifurcation_kind"].values[k]), int(ds["bifurcation_point"].values[k]),
             float(ds["bifurcation_value"].values[k])) for k in range(ds.sizes.get("bifurcation", 0))]


def _draw_branches(ax: Any, branches: Sequence[Any], param: str, crowding: float) -> list[Any]:
    """Draw every branch, its bifurcations and its end into ``ax``; a bifurcation is named unless one
    already named lies within ``crowding`` of it in the parameter. The legend's handles, by period."""
    from matplotlib.lines import Line2D

    handles, periods_drawn, annotated = [], set(), []
    for ds in branches:
        period = int(ds.attrs["period"])
        colour = period_colour(period, BRANCH_COLOURS)   # the same period, the same colour, in every figure
        x = ds[param].values
        cycle = ds["strobe_theta"].values
        stable = ds["stable"].values.astype(bool)
        for first, last, is_stable in _segments(stable):
            for c in range(cycle.shape[1]):
                ax.plot(x[first:last], cycle[first:last, c], linestyle="-" if is_stable else "--", color=colour,
                        linewidth=1.4 if is_stable else 1.0)
        if period not in periods_drawn:
            periods_drawn.add(period)
            handles.append(Line2D([], [], color=colour, label=f"period {period} (solid: stable, dashed: unstable)"))
        for kind, i, value in _bifurcations(ds):
            ys = cycle[i]
            ax.plot(np.full(ys.size, value), ys, MARKERS.get(kind, "o"), color=colour, markerfacecolor="white",
                    markersize=6, zorder=5)
            if all(abs(value - a) > crowding for a in annotated):    # a cascade's doublings crowd: name the first
                annotated.append(value)
                ax.annotate(f"{SHORT.get(kind, kind)} {value:.5g}", (value, float(np.nanmax(ys))),
                            textcoords="offset points", xytext=(3, 6), fontsize="x-small", color=colour, rotation=60)
        end = ds.attrs.get("end", "")
        if end not in ("stop", "max_points", ""):
            ax.plot(np.full(cycle.shape[1], x[-1]), cycle[-1], "x", color=colour, markersize=7, zorder=5)
            ax.annotate(in_words(end), (x[-1], float(np.nanmin(cycle[-1]))), textcoords="offset points", xytext=(3, -10),
                        fontsize="x-small", color=colour)
    return handles


def crowded_bifurcations(branches: Sequence[Any], crowding: float) -> tuple[float, float] | None:
    """The parameter range of the largest run of three or more bifurcations, each within
    ``crowding`` of the next (a cascade's doublings, whose ratios shrink by Feigenbaum's 4.669), where
    the whole figure cannot name them; None where there is none."""
    values = np.sort([value for ds in branches for _, _, value in _bifurcations(ds)])
    best, first = None, 0
    for i in range(1, values.size + 1):
        if i == values.size or values[i] - values[i - 1] > crowding:
            if i - first >= 3 and (best is None or i - first > best[1] - best[0]):
                best = (first, i)
            first = i
    return None if best is None else (float(values[best[0]]), float(values[best[1] - 1]))


# an inset's box in each corner of the axes (axes fractions: left, bottom, width, height), clear of the tick labels
INSET_SIZE = (0.4, 0.38)
_CORNERS = {"lower left": (0.06, 0.06), "lower right": (0.54, 0.06), "upper left": (0.06, 0.56), "upper right": (0.54, 0.56)}


def _atlas_points(ax: Any) -> list[tuple[np.ndarray, np.ndarray, Any]]:
    """The atlas's points the bifurcation diagram drew on ``ax`` (marker-only lines): x, y and the line."""
    out = []
    for line in ax.lines:
        if line.get_linestyle() in ("None", "none", "") and line.get_marker() not in ("None", "none", "", None):
            out.append((np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float), line))
    return out


def _drawn_points(ax: Any, branches: Sequence[Any], param: str, atlas_points: list) -> tuple[np.ndarray, np.ndarray]:
    """Every branch point and atlas point drawn on ``ax``, in axes fractions."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    xs = [ds[param].values.repeat(ds["strobe_theta"].shape[1]) for ds in branches] + [x for x, _, _ in atlas_points]
    ys = [ds["strobe_theta"].values.ravel() for ds in branches] + [y for _, y, _ in atlas_points]
    return (np.concatenate(xs) - x0) / (x1 - x0), (np.concatenate(ys) - y0) / (y1 - y0)


def _count_inside(points: tuple[np.ndarray, np.ndarray], box: tuple[float, float, float, float]) -> int:
    fx, fy = points
    left, bottom, width, height = box
    return int(np.count_nonzero((fx >= left) & (fx <= left + width) & (fy >= bottom) & (fy <= bottom + height)))


def _place_legend(ax: Any, handles: list, points: tuple[np.ndarray, np.ndarray], taken: str) -> None:
    """The legend in the corner, other than ``taken``, over which the fewest points lie (its size
    measured by drawing it once)."""
    legend = ax.legend(handles=handles, fontsize="x-small", loc="upper left")
    ax.figure.canvas.draw()
    box = legend.get_window_extent().transformed(ax.transAxes.inverted())
    width, height = box.width + 0.02, box.height + 0.02
    boxes = {"lower left": (0.0, 0.0), "lower right": (1.0 - width, 0.0), "upper left": (0.0, 1.0 - height),
             "upper right": (1.0 - width, 1.0 - height)}
    corner = min((c for c in boxes if c != taken), key=lambda c: _count_inside(points, (*boxes[c], width, height)))
    ax.legend(handles=handles, fontsize="x-small", loc=corner)


def _zoom_inset(ax: Any, branches: Sequence[Any], param: str, lo: float, hi: float, corner: str,
                atlas_points: list) -> Any:
    """An inset over ``corner`` of ``ax`` drawing the branches over [lo, hi] widened by a quarter on
    each side, every bifurcation there named, the atlas points beneath copied (larger: the inset
    spreads them); its frame marked on ``ax``."""
    width = hi - lo
    x0, x1 = lo - 0.25 * width, hi + 0.25 * width
    inset = ax.inset_axes([*_CORNERS[corner], *INSET_SIZE])
    for x, y, line in atlas_points:
        inside = (x >= x0) & (x <= x1)
        inset.plot(x[inside], y[inside], line.get_marker(), markersize=2.0 * line.get_markersize(), markeredgewidth=0,
                   linestyle="none", color=line.get_color(), alpha=line.get_alpha(), rasterized=True)
    _draw_branches(inset, branches, param, crowding=0.03 * (x1 - x0))
    # the height of the branches whose bifurcations crowd (not of every line crossing the range)
    ys = [ds["strobe_theta"].values[(ds[param].values >= x0) & (ds[param].values <= x1)].ravel()
          for ds in branches if any(lo <= value <= hi for _, _, value in _bifurcations(ds))]
    ys = np.concatenate(ys) if ys else np.array([0.0])
    y0, y1 = float(np.nanmin(ys)), float(np.nanmax(ys))
    pad = 0.15 * (y1 - y0) or 0.01
    inset.set_xlim(x0, x1)
    inset.set_ylim(y0 - pad, y1 + 2.5 * pad)                 # room above for the names
    inset.tick_params(labelsize="x-small")
    symbol = _axis_label(param).split(" = ")[0].strip("$")     # "A_v" of "$A_v = a_v / (\\psi g)$"
    inset.set_title(f"${x0:.4g} \\leq {symbol} \\leq {x1:.4g}$", fontsize="x-small")
    ax.indicate_inset_zoom(inset, edgecolor="0.35")
    return inset


def plot_branches(branches: Sequence[Any], out: str | Path | None, atlas: Any = None, title: str | None = None,
                  dpi: float = 150.0, zoom: bool = True) -> Any:
    """Draw ``branches`` (Datasets) into ``out`` (PNG, PDF or SVG; None: return the figure). Where
    three or more bifurcations crowd (a period-doubling cascade) and ``zoom``, an inset draws them
    apart, each named."""
    if not branches:
        raise ValueError("`branches` must hold at least one branch")
    param = branches[0].attrs["param"]
    for ds in branches:
        if ds.attrs["param"] != param:
            raise ValueError(f"every branch must be continued in the same parameter (got {param!r} and "
                             f"{ds.attrs['param']!r})")
    if atlas is not None:
        if param not in atlas.dims:
            raise ValueError(f"the atlas must be a one-axis atlas over `{param}` (its axes: {', '.join(atlas.dims)})")
        figure = bifurcation_diagram(atlas, param, None, title=title)
        ax = figure.axes[0]
    else:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        figure = Figure(figsize=(8.0, 5.0), dpi=150, layout="constrained")
        FigureCanvasAgg(figure)
        ax = figure.subplots()
        ax.set_xlabel(_axis_label(param))
        ax.set_ylabel(r"$\Theta = \theta/\psi$ at the strobe phase")
        ax.set_title(title or f"branches in {param}", fontsize="small")
    from matplotlib.lines import Line2D

    span = max(float(np.nanmax(ds[param].values)) for ds in branches) - min(float(np.nanmin(ds[param].values)) for ds in branches)
    atlas_points = _atlas_points(ax)       # before the branches' own lines are drawn
    handles = _draw_branches(ax, branches, param, crowding=0.03 * span)
    kinds = sorted({kind for ds in branches for kind, _, _ in _bifurcations(ds)})
    handles += [Line2D([], [], marker=MARKERS.get(k, "o"), linestyle="none", color="#444444", markerfacecolor="white",
                       label=_kind_label(k)) for k in kinds]
    crowded = crowded_bifurcations(branches, 0.03 * span) if zoom else None
    if crowded is None:
        ax.legend(handles=handles, fontsize="x-small", loc="best")
    else:
        ax.autoscale_view()
        points = _drawn_points(ax, branches, param, atlas_points)
        corner = min(_CORNERS, key=lambda c: _count_inside(points, (*_CORNERS[c], *INSET_SIZE)))
        _zoom_inset(ax, branches, param, *crowded, corner=corner, atlas_points=atlas_points)
        _place_legend(ax, handles, points, taken=corner)
    if out is None:
        return figure
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=dpi)
    return out


def plot_bifurcation_curves(curves: Sequence[Any], out: str | Path | None, atlas: Any = None,
                            title: str | None = None, color_by: str = "period", dpi: float = 150.0) -> Any:
    """Two-parameter curves (``BifurcationCurve.to_dataset()``) over a map of ``atlas`` coloured by
    ``color_by`` (the period by default: a period doubling shows as a change of colour) with the
    curves' two parameters as its axes, or on their own axes; into ``out`` (None: the figure)."""
    if not curves:
        raise ValueError("`curves` must hold at least one curve")
    param, second = curves[0].attrs["param"], curves[0].attrs["second"]
    if atlas is not None:
        from rocksweep.plot.maps import regime_map

        missing = [a for a in (param, second) if a not in atlas.dims]
        if missing:
            raise ValueError(f"the atlas has no axis {', '.join(missing)} (its axes: {', '.join(atlas.dims)})")
        figure = regime_map(atlas, second, param, None, title=title, color_by=color_by)
        ax = figure.axes[0]
    else:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        figure = Figure(figsize=(7.5, 5.0), dpi=150, layout="constrained")
        FigureCanvasAgg(figure)
        ax = figure.subplots()
        ax.set_xlabel(second)
        ax.set_ylabel(param)
        ax.set_title(title or "bifurcation curves", fontsize="small")
    from matplotlib import patheffects

    for ds in curves:
        kind, period = ds.attrs["kind"], int(ds.attrs["period"])
        colour = period_colour(period, BRANCH_COLOURS)
        x, y = ds[second].values, ds[param].values
        order = np.argsort(x)
        # a white halo, so that a curve stays visible over any regime colour of the map beneath
        ax.plot(x[order], y[order], "-", marker=MARKERS.get(kind, "o"), markersize=3.5, color=colour, linewidth=1.6,
                label=f"{in_words(kind)} of the period-{period} orbit",
                path_effects=[patheffects.withStroke(linewidth=3.4, foreground="white")])
    ax.legend(fontsize="x-small", loc="lower right")
    if out is None:
        return figure
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=dpi)
    return out


__all__ = ["MARKERS", "crowded_bifurcations", "plot_bifurcation_curves", "plot_branches"]
