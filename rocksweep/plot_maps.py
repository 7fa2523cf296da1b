"""Figures of an atlas: regime maps and bifurcation diagrams.

matplotlib is imported only inside the drawing functions, and figures are drawn on the Agg
canvas without pyplot, so that neither importing rocksweep nor plotting touches a display.

- ``regime_map``: the regime of every cell over two axes (one panel).
- ``regime_maps``: one such panel per value of a third axis.
- ``bifurcation_diagram``: the kept strobe Theta values against one axis, coloured by the cell's
  regime, with gaps where the block overturned (no strobe points are left there), and a strip
  under it with each cell's regime.
- ``outcome_map``: a regime map with overturned and invalid cells split by how they ended
  (``rocksweep.falls``: lay flat, lost contact while falling, lifted off while rocking, ...).
- ``spectrum_figure``: the overturning spectrum, the smallest A_h that overturns the block
  against the other axis (Omega or A_v), under both criteria, with the uplift threshold.
- ``plot_atlas``: picks one of these from the atlas's dimensions.

Where A_h is an axis of a map, the uplift threshold (1 - psi A_v) tan(psi)/psi is drawn as a
dashed line (vertical forcing in phase, at the same frequency, or none).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rocksweep.jobspec import PARAMETERS
from rocksweep.regimes import REGIME_NAMES

REGIME_COLOURS: dict[str, str] = {
    "not_computed": "#dddddd",
    "rest": "#f2f2f2",
    "periodic": "#2166ac",
    "quasi_periodic": "#4dac26",
    "chaotic": "#d7301f",
    "overturned": "#252525",
    "invalid": "#7b3294",
    "undecided": "#f1a340",
    "failed": "#e7298a",
}
STROBE_VARIABLE = "strobe_theta"


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _regime_cmap() -> tuple[Any, Any]:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    codes = sorted(REGIME_NAMES)
    cmap = ListedColormap([REGIME_COLOURS[REGIME_NAMES[c]] for c in codes])
    norm = BoundaryNorm(np.arange(min(codes) - 0.5, max(codes) + 1.5), cmap.N)
    return cmap, norm


def _label(ds: Any, name: str) -> str:
    units = ds[name].attrs.get("units", PARAMETERS[name].units if name in PARAMETERS else "")
    return name if units in ("", "1") else f"{name} ({units})"


def _legend(figure: Any, codes_present: Sequence[int], ax: Any = None) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=REGIME_COLOURS[REGIME_NAMES[c]], edgecolor="#777777", label=REGIME_NAMES[c])
               for c in sorted(set(int(c) for c in codes_present))]
    axes = [ax] if ax is not None else figure.axes[:1]
    lines = [h for a in axes for h in a.get_legend_handles_labels()[0]]
    figure.legend(handles=handles + lines[:1], loc="outside right upper", fontsize="small", frameon=False)


def _draw_map(ax: Any, ds: Any, x: str, y: str) -> np.ndarray:
    regime = ds["regime"].transpose(y, x).values
    cmap, norm = _regime_cmap()
    ax.pcolormesh(ds[x].values, ds[y].values, regime, cmap=cmap, norm=norm, shading="nearest")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    _draw_uplift(ax, ds, x, y)
    return np.unique(regime)


def _psi(ds: Any) -> float:
    if "psi" in ds.coords and ds["psi"].ndim == 0:
        return float(ds["psi"])
    if "psi" in ds.attrs:
        return float(ds.attrs["psi"])
    import math

    return math.atan(0.25)


def _uplift_applies(ds: Any) -> bool:
    """The threshold (1 - psi A_v) tan(psi)/psi holds for in-phase vertical forcing at the same frequency."""
    for name in ("Omega_v", "Phi_v", "Phi_h"):
        if name in ds.dims:
            return False
    if "Omega_v" in ds.coords and "Omega" in ds.coords and ds["Omega_v"].ndim == 0 and ds["Omega"].ndim == 0:
        if float(ds["Omega_v"]) != float(ds["Omega"]):
            return "A_v" not in ds.dims and ("A_v" not in ds.coords or float(ds["A_v"]) == 0.0)
    return True


def _draw_uplift(ax: Any, ds: Any, x: str, y: str) -> None:
    """The uplift threshold as a dashed line where A_h is an axis of the map."""
    from rocksweep.falls import uplift_threshold

    if "A_h" not in (x, y) or not _uplift_applies(ds):
        return
    psi = _psi(ds)
    other = y if x == "A_h" else x
    if other == "A_v":
        A_v = ds["A_v"].values
        line = uplift_threshold(A_v, psi)
        xs, ys = (line, A_v) if x == "A_h" else (A_v, line)
    else:
        A_v = float(ds["A_v"]) if "A_v" in ds.coords and ds["A_v"].ndim == 0 else 0.0
        value = float(uplift_threshold(A_v, psi))
        span = ds[other].values
        xs, ys = ([value, value], [span[0], span[-1]]) if x == "A_h" else ([span[0], span[-1]], [value, value])
    ax.plot(xs, ys, color="#000000", lw=0.8, ls="--", label="uplift threshold (1 - psi A_v) tan(psi)/psi")


def _scalar_note(ds: Any, skip: Sequence[str]) -> str:
    parts = []
    for name in ("e", "Omega", "Omega_v", "A_h", "A_v", "Phi_h", "Phi_v", "psi", "theta0", "dtheta0"):
        if name in ds.coords and name not in skip and ds[name].ndim == 0:
            value = float(ds[name])
            if value == 0.0 and name in ("Phi_h", "Phi_v", "theta0", "dtheta0"):
                continue  # the defaults: in phase, from rest
            parts.append(f"{name} = {value:.6g}")
    return ", ".join(parts)


def regime_map(ds: Any, x: str, y: str, out: str | Path, title: str | None = None) -> Path:
    """One regime map of the 2-D atlas ``ds`` (x and y are two of its axes); writes a PNG."""
    figure = _figure(7.5, 5.0)
    ax = figure.subplots()
    present = _draw_map(ax, ds, x, y)
    ax.set_title(title or f"{ds.attrs.get('rocksweep_job_name', 'atlas')}: {_scalar_note(ds, (x, y))}",
                 fontsize="small")
    _legend(figure, present)
    return _save(figure, out)


def regime_maps(ds: Any, x: str, y: str, by: str, out: str | Path, columns: int = 3) -> Path:
    """One regime map over (x, y) per value of the axis ``by``; writes a PNG."""
    values = ds[by].values
    rows = int(np.ceil(values.size / columns))
    ncols = min(columns, values.size)
    figure = _figure(3.6 * ncols + 1.6, 3.0 * rows + 0.4)
    axes = np.atleast_1d(figure.subplots(rows, ncols, squeeze=False)).ravel()
    present: set[int] = set()
    for ax, value in zip(axes, values):
        present.update(int(c) for c in _draw_map(ax, ds.sel({by: value}), x, y))
        ax.set_title(f"{by} = {value:.6g}", fontsize="small")
    for ax in axes[values.size:]:
        ax.set_visible(False)
    figure.suptitle(f"{ds.attrs.get('rocksweep_job_name', 'atlas')}: {_scalar_note(ds, (x, y, by))}",
                    fontsize="small")
    _legend(figure, sorted(present))
    return _save(figure, out)


OUTCOME_COLOURS: dict[str, str] = {
    "not_computed": "#dddddd",
    "rest": "#f2f2f2",
    "periodic": "#2166ac",
    "quasi_periodic": "#4dac26",
    "chaotic": "#d7301f",
    "undecided": "#f1a340",
    "overturned (lay flat)": "#000000",
    "overturned (lost contact while falling)": "#525252",
    "overturned (over the pivot)": "#969696",
    "invalid (lifted off while rocking)": "#7b3294",
    "invalid (|A_v| psi >= 1)": "#c2a5cf",
    "invalid (over the pivot, then lifted off)": "#542788",
    "failed": "#e7298a",
    "unknown": "#ffff33",
}


def outcome_map(ds: Any, x: str, y: str, out: str | Path, title: str | None = None) -> Path:
    """A regime map of the 2-D atlas ``ds`` with overturned and invalid cells split by how they
    ended (``rocksweep.falls.outcome_names``) and the uplift threshold; writes the figure."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from rocksweep.falls import outcome_names

    dims = list(ds["regime"].dims)
    names = outcome_names(ds)
    if dims.index(x) == 0:
        names = names.T                                         # rows along y
    keys = list(OUTCOME_COLOURS)
    index = np.vectorize(lambda name: keys.index(name) if name in keys else keys.index("unknown"))(names)
    figure = _figure(8.6, 5.0)
    ax = figure.subplots()
    ax.pcolormesh(ds[x].values, ds[y].values, index, cmap=ListedColormap(list(OUTCOME_COLOURS.values())),
                  vmin=-0.5, vmax=len(keys) - 0.5, shading="nearest")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    _draw_uplift(ax, ds, x, y)
    present = [k for k in keys if (names == k).any()]
    handles = [Patch(facecolor=OUTCOME_COLOURS[k], edgecolor="#777777", label=k) for k in present]
    handles += ax.get_legend_handles_labels()[0]
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)
    ax.set_title(title or f"{ds.attrs.get('rocksweep_job_name', 'atlas')}: {_scalar_note(ds, (x, y))}; "
                          "how the cells ended", fontsize="small")
    return _save(figure, out)


def spectrum_figure(ds: Any, out: str | Path, along: str = "A_h", title: str | None = None) -> Path:
    """The overturning spectrum of a 2-axis atlas: the smallest ``along`` at which the block falls
    (and from which every cell falls), and the smallest at which it passes over the pivot, against
    the other axis; with the uplift threshold. Writes the figure."""
    from rocksweep.falls import overturning_spectrum, uplift_threshold

    falls = overturning_spectrum(ds, along, "fall")
    over = overturning_spectrum(ds, along, "over_pivot")
    other = falls["onset"].dims[0]
    x = falls[other].values
    figure = _figure(7.5, 4.6)
    ax = figure.subplots()
    ax.plot(x, falls["onset"].values, color="#000000", lw=1.4, label=f"smallest {along} that falls")
    ax.plot(x, falls["all_above"].values, color="#000000", lw=0.9, ls=":",
            label=f"every cell falls above this {along}")
    ax.plot(x, over["onset"].values, color="#d7301f", lw=1.1, ls="-.",
            label=f"smallest {along} over the pivot (|Theta| > 1)")
    if along == "A_h" and _uplift_applies(ds):
        psi = _psi(ds)
        if other == "A_v":
            ax.plot(x, uplift_threshold(x, psi), color="#777777", lw=0.8, ls="--", label="uplift threshold")
        else:
            A_v = float(ds["A_v"]) if "A_v" in ds.coords and ds["A_v"].ndim == 0 else 0.0
            ax.axhline(float(uplift_threshold(A_v, psi)), color="#777777", lw=0.8, ls="--", label="uplift threshold")
    ax.set_xlabel(_label(ds, other))
    ax.set_ylabel(_label(ds, along))
    top = float(ds[along].values[-1])
    ax.set_ylim(0.0, top * 1.02)
    ax.legend(fontsize="small", frameon=False, loc="best")
    ax.set_title(title or f"{ds.attrs.get('rocksweep_job_name', 'atlas')}: overturning spectrum; "
                          f"{_scalar_note(ds, (along, other))} (NaN: no fall up to {along} = {top:g})",
                 fontsize="small")
    return _save(figure, out)


def bifurcation_diagram(ds: Any, param: str, out: str | Path, variable: str = STROBE_VARIABLE,
                        title: str | None = None) -> Path:
    """Strobe values of ``variable`` against the axis ``param``, coloured by regime; writes a PNG."""
    if variable not in ds:
        raise ValueError(f"the atlas keeps no `{variable}`: run its job with `output.strobe_points` > 0")
    data = ds[variable].transpose(param, ...).values
    regime = ds["regime"].transpose(param).values
    x = ds[param].values
    figure = _figure(8.0, 5.0)
    ax, strip = figure.subplots(2, 1, sharex=True, height_ratios=[12, 1])
    for code in np.unique(regime):
        cells = regime == code
        xs = np.repeat(x[cells], data.shape[1])
        ys = data[cells].ravel()
        finite = np.isfinite(ys)
        if finite.any():
            ax.plot(xs[finite], ys[finite], ".", markersize=1.5, markeredgewidth=0, linestyle="none", color=REGIME_COLOURS[REGIME_NAMES[int(code)]],
                    alpha=0.8, rasterized=True)
    ax.set_ylabel("Theta at strobe times" if variable == STROBE_VARIABLE else variable)
    ax.set_title(title or f"{ds.attrs.get('rocksweep_job_name', 'bifurcation')}: {_scalar_note(ds, (param,))}",
                 fontsize="small")
    cmap, norm = _regime_cmap()
    strip.pcolormesh(x, [0.0, 1.0], np.vstack([regime, regime]), cmap=cmap, norm=norm, shading="nearest")
    strip.set_yticks([])
    strip.set_xlabel(_label(ds, param))
    _legend(figure, np.unique(regime))
    return _save(figure, out)


def regime_strip(ds: Any, param: str, out: str | Path) -> Path:
    """The regimes along the only axis of a 1-D atlas that kept no strobe points; writes a PNG."""
    regime = ds["regime"].values
    x = ds[param].values
    figure = _figure(8.0, 1.8)
    ax = figure.subplots()
    cmap, norm = _regime_cmap()
    ax.pcolormesh(x, [0.0, 1.0], np.vstack([regime, regime]), cmap=cmap, norm=norm, shading="nearest")
    ax.set_yticks([])
    ax.set_xlabel(_label(ds, param))
    _legend(figure, np.unique(regime))
    return _save(figure, out)


PLOT_KINDS = ("regimes", "outcomes", "spectrum")


def plot_atlas(path: str | Path, out: str | Path | None = None, x: str | None = None, y: str | None = None,
               by: str | None = None, kind: str = "regimes") -> Path:
    """Draw the atlas at ``path``: a bifurcation diagram (1 axis), a regime map (2 axes), or one map
    per value of ``by`` (3 axes; the third by default). ``kind="outcomes"`` splits overturned and
    invalid cells by how they ended (2 axes); ``kind="spectrum"`` draws the overturning spectrum
    (2 axes, one of them A_h, or ``y``). ``out`` defaults to the atlas path with .png."""
    from rocksweep.atlas import open_atlas

    if kind not in PLOT_KINDS:
        raise ValueError(f"`kind` must be one of {PLOT_KINDS} (got {kind!r})")
    out = Path(out) if out is not None else Path(path).with_suffix(".png")
    ds = open_atlas(path)
    try:
        axes = [d for d in ds["regime"].dims]
        for name in (x, y, by):
            if name is not None and name not in axes:
                raise ValueError(f"`{name}` is not an axis of {path}; its axes: {', '.join(axes)}")
        if kind != "regimes" and len(axes) != 2:
            raise ValueError(f"`{kind}` needs an atlas of two axes; {path} has {', '.join(axes)}")
        if kind == "spectrum":
            along = y or ("A_h" if "A_h" in axes else None)
            if along is None:
                raise ValueError(f"an overturning spectrum runs along an amplitude: give --y (axes of {path}: "
                                 f"{', '.join(axes)})")
            return spectrum_figure(ds, out, along=along)
        if kind == "outcomes":
            rest = [a for a in axes if a not in (x, y)]
            x = x or rest.pop(0)
            y = y or rest.pop(0)
            return outcome_map(ds, x, y, out)
        if len(axes) == 1:
            if STROBE_VARIABLE in ds:
                return bifurcation_diagram(ds, axes[0], out)
            return regime_strip(ds, axes[0], out)
        rest = [a for a in axes if a not in (x, y, by)]
        x = x or rest.pop(0)
        y = y or rest.pop(0)
        if len(axes) == 2:
            return regime_map(ds, x, y, out)
        by = by or rest.pop(0)
        if rest:
            raise ValueError(f"{path} has {len(axes)} axes ({', '.join(axes)}); plot draws at most three")
        return regime_maps(ds, x, y, by, out)
    finally:
        ds.close()


def _save(figure: Any, out: str | Path) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    return out


__all__ = ["OUTCOME_COLOURS", "PLOT_KINDS", "REGIME_COLOURS", "bifurcation_diagram", "outcome_map", "plot_atlas",
           "regime_map", "regime_maps", "regime_strip", "spectrum_figure"]
