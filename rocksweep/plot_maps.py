"""Figures of an atlas: regime maps and bifurcation diagrams.

matplotlib is imported only inside the drawing functions, and figures are drawn on the Agg
canvas without pyplot, so that neither importing rocksweep nor plotting touches a display.

- ``regime_map``: the regime of every cell over two axes (one panel).
- ``regime_maps``: one such panel per value of a third axis.
- ``bifurcation_diagram``: the kept strobe Theta values against one axis, coloured by the cell's
  regime, with gaps where the block overturned (no strobe points are left there), and a strip
  under it with each cell's regime.
- ``plot_atlas``: picks one of these from the atlas's dimensions.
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


def _legend(figure: Any, codes_present: Sequence[int]) -> None:
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=REGIME_COLOURS[REGIME_NAMES[c]], edgecolor="#777777", label=REGIME_NAMES[c])
               for c in sorted(set(int(c) for c in codes_present))]
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)


def _draw_map(ax: Any, ds: Any, x: str, y: str) -> np.ndarray:
    regime = ds["regime"].transpose(y, x).values
    cmap, norm = _regime_cmap()
    ax.pcolormesh(ds[x].values, ds[y].values, regime, cmap=cmap, norm=norm, shading="nearest")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    return np.unique(regime)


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


def plot_atlas(path: str | Path, out: str | Path | None = None, x: str | None = None, y: str | None = None,
               by: str | None = None) -> Path:
    """Draw the atlas at ``path``: a bifurcation diagram (1 axis), a regime map (2 axes), or one map
    per value of ``by`` (3 axes; the third by default). ``out`` defaults to the atlas path with .png."""
    from rocksweep.atlas import open_atlas

    out = Path(out) if out is not None else Path(path).with_suffix(".png")
    ds = open_atlas(path)
    try:
        axes = [d for d in ds["regime"].dims]
        for name in (x, y, by):
            if name is not None and name not in axes:
                raise ValueError(f"`{name}` is not an axis of {path}; its axes: {', '.join(axes)}")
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


__all__ = ["REGIME_COLOURS", "bifurcation_diagram", "plot_atlas", "regime_map", "regime_maps",
           "regime_strip"]
