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


def plot_branches(branches: Sequence[Any], out: str | Path | None, atlas: Any = None, title: str | None = None,
                  dpi: float = 150.0) -> Any:
    """Draw ``branches`` (Datasets) into ``out`` (PNG, PDF or SVG; None: return the figure)."""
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

    handles, periods_drawn, annotated = [], set(), []
    span = max(float(np.nanmax(ds[param].values)) for ds in branches) - min(float(np.nanmin(ds[param].values)) for ds in branches)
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
        for k in range(ds.sizes.get("bifurcation", 0)):
            kind = str(ds["bifurcation_kind"].values[k])
            i = int(ds["bifurcation_point"].values[k])
            value = float(ds["bifurcation_value"].values[k])
            ys = cycle[i]
            ax.plot(np.full(ys.size, value), ys, MARKERS.get(kind, "o"), color=colour, markerfacecolor="white",
                    markersize=6, zorder=5)
            if all(abs(value - a) > 0.03 * span for a in annotated):    # a cascade's doublings crowd: name the first
                annotated.append(value)
                ax.annotate(f"{SHORT.get(kind, kind)} {value:.5g}", (value, float(np.nanmax(ys))),
                            textcoords="offset points", xytext=(3, 6), fontsize="x-small", color=colour, rotation=60)
        end = ds.attrs.get("end", "")
        if end not in ("stop", "max_points", ""):
            ax.plot(np.full(cycle.shape[1], x[-1]), cycle[-1], "x", color=colour, markersize=7, zorder=5)
            ax.annotate(in_words(end), (x[-1], float(np.nanmin(cycle[-1]))), textcoords="offset points", xytext=(3, -10),
                        fontsize="x-small", color=colour)
    kinds = sorted({str(k) for ds in branches for k in (ds["bifurcation_kind"].values if "bifurcation_kind" in ds else [])})
    handles += [Line2D([], [], marker=MARKERS.get(k, "o"), linestyle="none", color="#444444", markerfacecolor="white",
                       label=_kind_label(k)) for k in kinds]
    ax.legend(handles=handles, fontsize="x-small", loc="best")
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


__all__ = ["MARKERS", "plot_bifurcation_curves", "plot_branches"]
