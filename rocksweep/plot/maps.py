"""Figures of an atlas: regime maps and bifurcation diagrams.

matplotlib is imported only inside the drawing functions, and figures are drawn on the Agg
canvas without pyplot, so that neither importing rocksweep nor plotting touches a display.

- ``regime_map``: the regime of every cell over two axes (one panel).
- ``regime_maps``: one such panel per value of a third axis.
- ``bifurcation_diagram``: the kept strobe Theta values against one axis, coloured by the cell's
  regime, with gaps where the block overturned (no strobe points are left there), and a strip
  under it with each cell's regime.
- ``outcome_map``: a regime map with overturned and invalid cells split by how they ended
  (``rocksweep.analysis.falls``: lay flat, lost contact while falling, lifted off while rocking, ...).
- ``spectrum_figure``: the overturning spectrum, the smallest A_h that overturns the block
  against the other axis (Omega or A_v), under both criteria, with the uplift threshold.
- ``plot_atlas``: picks one of these from the atlas's dimensions.

An atlas of a job with ``[robustness]`` has ``n_attractors`` per cell: a map marks the cells where
the extra starts reached more than one attractor (multistable, ``n_attractors > 1``) with a cross.

A map can be coloured by the regime (the default) or by a value stored per cell (``color_by``):
the period of the periodic cells, the largest Lyapunov exponent, or the friction coefficient the
cell needs not to slide; cells where the value is undefined (no period, an exponent of -inf at
rest, NaN after a fall) keep their regime's colour underneath. Axis labels say what each axis is
(``A_h = a_h/(psi g)``), from ``rocksweep.vocabulary``. The format follows the file's extension
(.png, .pdf, .svg); ``dpi`` sets a PNG's resolution.

Where A_h is an axis of a map, the uplift threshold (1 - psi A_v) tan(psi)/psi is drawn as a
dashed line (vertical forcing in phase, at the same frequency, or none).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from rocksweep.regimes import REGIME_NAMES, regime_words
from rocksweep.vocabulary import PARAMETERS, axis_label

from rocksweep.plot.colours import N_ATTRACTORS_COLOURS, OUTCOME_COLOURS, PERIOD_COLOURS, REGIME_COLOURS

COLOR_BY = ("regime", "period", "lyapunov", "mu_required", "n_attractors")
MU_SCALE_MAX = 1.0        # top of the mu_required colour scale (larger values saturate)
STROBE_VARIABLE = "strobe_theta"


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=150, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _regime_cmap() -> tuple[Any, Any]:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    codes = sorted(REGIME_NAMES)
    cmap = ListedColormap([REGIME_COLOURS[REGIME_NAMES[c]] for c in codes])
    norm = BoundaryNorm(np.arange(min(codes) - 0.5, max(codes) + 1.5), cmap.N)
    return cmap, norm


def _label(ds: Any, name: str) -> str:
    """What the axis is, with its definition: A_h = a_h/(psi g), Omega = omega_h/p, psi (rad) ..."""
    units = ds[name].attrs.get("units", PARAMETERS[name].units if name in PARAMETERS else "")
    return axis_label(name, units)


def _legend(figure: Any, codes_present: Sequence[int], ax: Any = None, extra: Sequence[Any] = ()) -> None:
    from matplotlib.patches import Patch

    handles = list(extra) + [Patch(facecolor=REGIME_COLOURS[REGIME_NAMES[c]], edgecolor="#777777",
                                   label=regime_words(REGIME_NAMES[c]))
                             for c in sorted(set(int(c) for c in codes_present))]
    axes = [ax] if ax is not None else figure.axes[:1]
    lines = [h for a in axes for h in a.get_legend_handles_labels()[0]]
    figure.legend(handles=handles + lines[:1], loc="outside right upper", fontsize="small", frameon=False)


def _draw_map(ax: Any, ds: Any, x: str, y: str, color_by: str = "regime", scale: Any = None) -> np.ndarray:
    """Draw the regimes, and over them the ``color_by`` values where they are defined; returns the
    regime codes still showing (for the legend)."""
    regime = ds["regime"].transpose(y, x).values
    cmap, norm = _regime_cmap()
    ax.pcolormesh(ds[x].values, ds[y].values, regime, cmap=cmap, norm=norm, shading="nearest")
    covered = np.zeros(regime.shape, dtype=bool)
    if color_by != "regime":
        values, covered = _overlay_values(ds, x, y, color_by)
        vcmap, vnorm = scale
        ax.pcolormesh(ds[x].values, ds[y].values, np.ma.masked_array(values, ~covered), cmap=vcmap, norm=vnorm,
                      shading="nearest")
    ax.set_xlabel(_label(ds, x))
    ax.set_ylabel(_label(ds, y))
    _draw_uplift(ax, ds, x, y)
    if color_by != "n_attractors":   # the colours say it already
        _draw_multistable(ax, ds, x, y)
    ax.set_xlim(*_extent(ds[x].values))   # the grid, not the uplift line's whole length
    ax.set_ylim(*_extent(ds[y].values))
    return np.unique(regime[~covered])


MULTISTABLE_MARK = dict(marker="x", color="#000000", linestyle="none", markersize=3.5, markeredgewidth=0.8)


def _multistable(ds: Any, x: str, y: str) -> np.ndarray | None:
    """Cells with more than one attractor among the robustness runs (rows along y), or None when
    the atlas has no ``n_attractors``."""
    if "n_attractors" not in ds:
        return None
    values = ds["n_attractors"].transpose(y, x).values.astype(np.float64)
    return np.isfinite(values) & (values > 1)


def _draw_multistable(ax: Any, ds: Any, x: str, y: str) -> None:
    mask = _multistable(ds, x, y)
    if mask is None or not mask.any():
        return
    xs, ys = np.meshgrid(ds[x].values, ds[y].values)
    ax.plot(xs[mask], ys[mask], **MULTISTABLE_MARK)


def _multistable_key(ds: Any, x: str, y: str) -> list[Any]:
    """The legend entry of the multistability mark, when a panel has one."""
    from matplotlib.lines import Line2D

    mask = _multistable(ds, x, y)
    if mask is None or not mask.any():
        return []
    return [Line2D([], [], label="multistable: n_attractors > 1", **MULTISTABLE_MARK)]


def _extent(values: np.ndarray) -> tuple[float, float]:
    """The span of a grid axis drawn with shading="nearest": half a cell beyond each end."""
    if values.size < 2:
        return float(values[0]) - 0.5, float(values[0]) + 0.5
    return float(values[0] - (values[1] - values[0]) / 2), float(values[-1] + (values[-1] - values[-2]) / 2)


def _overlay_values(ds: Any, x: str, y: str, color_by: str) -> tuple[np.ndarray, np.ndarray]:
    """The values drawn over the regimes (rows along y) and where they are defined."""
    from rocksweep.regimes import REGIMES

    if color_by not in COLOR_BY:
        raise ValueError(f"`color_by` must be one of {', '.join(COLOR_BY)} (got {color_by!r})")
    if color_by not in ds:
        raise ValueError(f"the atlas has no `{color_by}` to colour by")
    values = ds[color_by].transpose(y, x).values.astype(np.float64)
    if color_by == "period":
        regime = ds["regime"].transpose(y, x).values
        keys = list(PERIOD_COLOURS)
        index = np.full(values.shape, keys.index("longer period"), dtype=np.float64)
        for key in keys[:-1]:
            index[values == int(key[1:])] = keys.index(key)
        return index, (regime == REGIMES["periodic"]) & (values > 0)
    if color_by == "n_attractors":
        return np.clip(values, 0, len(N_ATTRACTORS_COLOURS) - 1), np.isfinite(values) & (values >= 0)
    return values, np.isfinite(values)


def _value_scale(ds: Any, color_by: str) -> Any:
    """(cmap, norm) of the ``color_by`` values over the whole atlas (one scale for every panel)."""
    from matplotlib.colors import ListedColormap, Normalize, TwoSlopeNorm

    if color_by == "regime":
        return None
    if color_by == "period":
        return ListedColormap(list(PERIOD_COLOURS.values())), Normalize(-0.5, len(PERIOD_COLOURS) - 0.5)
    if color_by == "n_attractors":
        return (ListedColormap(list(N_ATTRACTORS_COLOURS.values())),
                Normalize(-0.5, len(N_ATTRACTORS_COLOURS) - 0.5))
    values = np.asarray(ds[color_by].values, dtype=np.float64)
    finite = values[np.isfinite(values)]
    low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    if color_by == "lyapunov":
        import matplotlib

        if low < 0.0 < high:
            return matplotlib.colormaps["RdBu_r"], TwoSlopeNorm(0.0, low, high)
        return matplotlib.colormaps["RdBu_r"], Normalize(min(low, -abs(high)), max(high, abs(low)))
    import matplotlib

    # friction coefficients of real contacts lie below about 1: beyond it the colour saturates,
    # so that one cell near lift-off (|F|/N without bound) does not flatten the rest of the map
    return matplotlib.colormaps["viridis"], Normalize(0.0, min(high, MU_SCALE_MAX) if high > 0.0 else 1.0)


def _value_key(figure: Any, axes: Any, color_by: str, scale: Any, ds: Any) -> list[Any]:
    """A colour bar for a continuous value; legend patches for the periods present."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.patches import Patch

    from rocksweep.vocabulary import axis_label

    if color_by == "period":
        periods = np.asarray(ds["period"].values)
        present = [k for k in PERIOD_COLOURS if k != "longer period" and (periods == int(k[1:])).any()]
        longer = (periods > 0) & ~np.isin(periods, [int(k[1:]) for k in PERIOD_COLOURS if k != "longer period"])
        if longer.any():
            present.append("longer period")
        return [Patch(facecolor=PERIOD_COLOURS[k], edgecolor="#777777",
                      label=f"periodic, {k}" if k != "longer period" else "periodic, longer period") for k in present]
    if color_by == "n_attractors":
        values = np.asarray(ds["n_attractors"].values, dtype=np.float64)
        values = np.clip(values[np.isfinite(values) & (values >= 0)], 0, len(N_ATTRACTORS_COLOURS) - 1)
        words = {"0": "no attractor (rest, falls)", "1": "1 attractor"}
        return [Patch(facecolor=colour, edgecolor="#777777", label=words.get(key, f"{key} attractors"))
                for k, (key, colour) in enumerate(N_ATTRACTORS_COLOURS.items()) if (values == k).any()]
    cmap, norm = scale
    values = np.asarray(ds[color_by].values, dtype=np.float64)
    beyond = bool((values[np.isfinite(values)] > norm.vmax).any())
    bar = figure.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axes, location="bottom", shrink=0.6,
                          aspect=40, pad=0.02, extend="max" if beyond else "neither")
    bar.set_label(axis_label(color_by))
    if color_by == "lyapunov":
        # ticks on both sides of zero, and what each side means
        low, high = float(norm.vmin), float(norm.vmax)
        ticks = sorted({low, low / 2.0, 0.0, high / 2.0, high})   # inside the norm: a tick beyond it is NaN
        bar.set_ticks(ticks, labels=[f"{t:+.2g}" if t else "0" for t in ticks])
        bar.set_label(axis_label(color_by) + "\nbelow 0: an attracting orbit;  above 0: chaos")
    return []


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
    from rocksweep.analysis.falls import uplift_threshold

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
    A_h = ds["A_h"].values
    threshold = np.asarray(xs if x == "A_h" else ys, dtype=float)
    if not np.any((threshold >= A_h.min()) & (threshold <= A_h.max())):
        return   # the threshold lies off the grid: no line, and no legend entry for one
    ax.plot(xs, ys, color="#000000", lw=0.8, ls="--", label=r"uplift threshold $(1 - \psi A_v)\,\tan\psi/\psi$")


# the symbols of the parameters in a title (mathtext), in the reader's terms
SYMBOLS = {"e": "$e$", "Omega": r"$\Omega$", "Omega_v": r"$\Omega_v$", "A_h": "$A_h$", "A_v": "$A_v$",
           "Phi_h": r"$\Phi_h$", "Phi_v": r"$\Phi_v$", "psi": r"$\psi$", "theta0": r"$\Theta_0$",
           "dtheta0": r"$\Theta'_0$"}


def _slenderness(psi: float) -> str:
    """psi, and the block's B/H when it is a simple fraction (1/4 for the paper's block)."""
    import math
    from fractions import Fraction

    ratio = math.tan(psi)
    nearest = Fraction(ratio).limit_denominator(20)
    aspect = f" ($B/H$ = {nearest})" if abs(float(nearest) - ratio) < 1e-9 * ratio else f" ($B/H$ = {ratio:.4g})"
    return f"{SYMBOLS['psi']} = {psi:.4g}{aspect}"


def _settings(ds: Any) -> dict[str, Any]:
    """The classifier settings of the job behind ``ds``: an atlas's canonical job, or the job
    text a basins file keeps (with the defaults for what it leaves out)."""
    import json
    import tomllib

    from rocksweep.settings import ClassifySettings

    try:
        if "rocksweep_job_canonical" in ds.attrs:
            return dict(json.loads(ds.attrs["rocksweep_job_canonical"]).get("settings", {}))
        if "rocksweep_job_text" in ds.attrs:
            given = tomllib.loads(str(ds.attrs["rocksweep_job_text"])).get("settings", {})
            defaults = ClassifySettings()
            return {"transient": given.get("transient", defaults.transient), "window": given.get("window", defaults.window)}
    except (TypeError, ValueError):
        pass
    return {}


def _scalar_note(ds: Any, skip: Sequence[str]) -> str:
    """The cell's fixed parameters in mathtext, the block (psi and B/H), the initial state ("from
    rest") and the window the labels come from ("labels over tau = 600-800"). ``skip``: the axes
    of the figure, whose values it does not repeat."""
    fixed = {name: float(ds[name]) for name in SYMBOLS
             if name in ds.variables and name not in skip and ds[name].ndim == 0}
    parts = []
    for name in ("e", "Omega", "Omega_v", "A_h", "A_v", "Phi_h", "Phi_v"):
        if name not in fixed or (name in ("Phi_h", "Phi_v") and fixed[name] == 0.0):
            continue   # phases 0: in phase, the default
        if name == "Omega_v" and fixed.get("Omega") == fixed[name]:
            continue
        parts.append(f"{SYMBOLS[name]} = {fixed[name]:.6g}")
    if "psi" in fixed:
        parts.append(_slenderness(fixed["psi"]))
    start = [name for name in ("theta0", "dtheta0") if name not in skip]
    if all(fixed.get(name, 0.0) == 0.0 for name in start) and len(start) == 2:
        parts.append("from rest")
    else:
        parts.extend(f"{SYMBOLS[name]} = {fixed[name]:.6g}" for name in start if name in fixed)
    settings = _settings(ds)
    text = ", ".join(parts)
    if "transient" in settings and "window" in settings:
        transient, window = float(settings["transient"]), float(settings["window"])
        text += f"\nlabels over $\\tau$ = {transient:g}-{transient + window:g}" + _extended_note(ds, settings)
    return text


def _extended_note(ds: Any, settings: dict[str, Any]) -> str:
    """", N cells over later windows (to tau = T)" when some cells of ``ds`` were labelled over an
    extended window (their ``window`` field longer than the job's), else ""."""
    from rocksweep.settings import ClassifySettings

    if "window" not in ds.data_vars:
        return ""
    windows = np.asarray(ds["window"].values, dtype=float)
    longer = np.isfinite(windows) & (windows > float(settings["window"]) * (1 + 1e-12))
    if not longer.any():
        return ""
    try:
        ends = {w: t + w for t, w in ClassifySettings(**{k: v for k, v in settings.items()
                                                          if k in ("transient", "window", "max_window")}).extended_windows()}
    except (TypeError, ValueError):
        ends = {}
    latest = ends.get(float(windows[longer].max()))
    reach = f" (to $\\tau$ = {latest:g})" if latest is not None else ""
    count = int(longer.sum())
    return f", {count} cell{'s' if count != 1 else ''} over later windows{reach}"


def _coloured_by(color_by: str) -> str:
    return "" if color_by == "regime" else f"\ncoloured by {color_by} where it is defined, elsewhere by regime"


def regime_map(ds: Any, x: str, y: str, out: str | Path, title: str | None = None, color_by: str = "regime",
               dpi: float = 150.0) -> Path:
    """One regime map of the 2-D atlas ``ds`` (x and y are two of its axes), coloured by
    ``color_by`` (COLOR_BY); writes the figure."""
    figure = _figure(7.5, 5.0 if color_by in ("regime", "period", "n_attractors") else 5.6)
    ax = figure.subplots()
    scale = _value_scale(ds, color_by)
    present = _draw_map(ax, ds, x, y, color_by, scale)
    ax.set_title(title or f"{_scalar_note(ds, (x, y))}{_coloured_by(color_by)}", fontsize="small")
    extra = _value_key(figure, ax, color_by, scale, ds) if color_by != "regime" else []
    _legend(figure, present, extra=extra + (_multistable_key(ds, x, y) if color_by != "n_attractors" else []))
    return _save(figure, out, dpi)


def regime_maps(ds: Any, x: str, y: str, by: str, out: str | Path, columns: int = 3, color_by: str = "regime",
                dpi: float = 150.0) -> Path:
    """One regime map over (x, y) per value of the axis ``by``; writes the figure."""
    values = ds[by].values
    rows = int(np.ceil(values.size / columns))
    ncols = min(columns, values.size)
    figure = _figure(3.6 * ncols + 1.6, 3.0 * rows + 0.4 + (0.6 if color_by in ("lyapunov", "mu_required") else 0))
    axes = np.atleast_1d(figure.subplots(rows, ncols, squeeze=False)).ravel()
    scale = _value_scale(ds, color_by)
    present: set[int] = set()
    for ax, value in zip(axes, values):
        present.update(int(c) for c in _draw_map(ax, ds.sel({by: value}), x, y, color_by, scale))
        ax.set_title(f"{SYMBOLS.get(by, by)} = {value:.6g}", fontsize="small")
    for ax in axes[values.size:]:
        ax.set_visible(False)
    figure.suptitle(f"{_scalar_note(ds, (x, y, by))}{_coloured_by(color_by)}", fontsize="small")
    extra = _value_key(figure, list(axes[:values.size]), color_by, scale, ds) if color_by != "regime" else []
    _legend(figure, sorted(present), extra=extra + (_multistable_key(ds, x, y) if color_by != "n_attractors" else []))
    return _save(figure, out, dpi)


def outcome_map(ds: Any, x: str, y: str, out: str | Path, title: str | None = None) -> Path:
    """A regime map of the 2-D atlas ``ds`` with overturned and invalid cells split by how they
    ended (``rocksweep.analysis.falls.outcome_names``) and the uplift threshold; writes the figure."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from rocksweep.analysis.falls import outcome_names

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
    ax.set_xlim(*_extent(ds[x].values))   # the regime map's limits: the grid, not the uplift line's length
    ax.set_ylim(*_extent(ds[y].values))
    present = [k for k in keys if (names == k).any()]
    handles = [Patch(facecolor=OUTCOME_COLOURS[k], edgecolor="#777777", label=regime_words(k)) for k in present]
    handles += ax.get_legend_handles_labels()[0]
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)
    ax.set_title(title or f"how the cells ended: {_scalar_note(ds, (x, y))}", fontsize="small")
    return _save(figure, out)


def spectrum_figure(ds: Any, out: str | Path, along: str = "A_h", title: str | None = None) -> Path:
    """The overturning spectrum of a 2-axis atlas: the smallest ``along`` at which the block falls
    (and from which every cell falls), and the smallest at which it passes over the pivot, against
    the other axis; with the uplift threshold. Writes the figure."""
    from rocksweep.analysis.falls import overturning_spectrum, uplift_threshold

    falls = overturning_spectrum(ds, along, "fall")
    over = overturning_spectrum(ds, along, "over_pivot")
    other = falls["onset"].dims[0]
    x = falls[other].values
    figure = _figure(7.5, 4.6)
    ax = figure.subplots()
    onset, all_above, over_onset = falls["onset"].values, falls["all_above"].values, over["onset"].values
    grid = ds[along].values
    lowest, top = float(grid[0]), float(grid[-1])
    ax.set_xlabel(_label(ds, other))
    ax.set_ylabel(_label(ds, along))
    ax.set_ylim(0.0, top * 1.02)
    ax.set_xlim(float(x[0]), float(x[-1]))
    note = _scalar_note(ds, (along, other))
    if not np.isfinite(onset).any() and not np.isfinite(over_onset).any():
        # nothing to draw: say so instead of an empty axis with a legend
        ax.text(0.5, 0.5, f"no cell overturns or passes over the pivot\nup to {SYMBOLS.get(along, along)} = {top:g}",
                ha="center", va="center", transform=ax.transAxes, color="#444444")
        ax.set_title(title or f"overturning spectrum: {note}", fontsize="small")
        return _save(figure, out)
    ax.plot(x, onset, color="#000000", lw=1.4, label=f"smallest {SYMBOLS.get(along, along)} that falls")
    ax.plot(x, all_above, color="#000000", lw=0.9, ls=":",
            label=f"every cell falls above this {SYMBOLS.get(along, along)}")
    ax.plot(x, over_onset, color=REGIME_COLOURS["chaotic"], lw=1.1, ls="-.",
            label=f"smallest {SYMBOLS.get(along, along)} over the pivot ($|\\Theta| > 1$)")
    # an onset at the grid's first value may lie below it; none up to the top may lie beyond it
    for values, colour in ((onset, "#000000"), (over_onset, REGIME_COLOURS["chaotic"])):
        cut = np.isfinite(values) & (values <= lowest)
        if cut.any():
            ax.plot(x[cut], values[cut], "v", color=colour, ms=5, linestyle="none")
    beyond = ~np.isfinite(onset)
    if beyond.any():
        ax.plot(x[beyond], np.full(beyond.sum(), top), "^", color="#000000", ms=4, linestyle="none",
                label=f"no fall up to {SYMBOLS.get(along, along)} = {top:g} (beyond the grid)")
    if (np.isfinite(onset) & (onset <= lowest)).any() or (np.isfinite(over_onset) & (over_onset <= lowest)).any():
        ax.plot([], [], "v", color="#000000", ms=5, linestyle="none",
                label=f"at the grid's first {SYMBOLS.get(along, along)} = {lowest:g}: the onset may lie below")
    if along == "A_h" and _uplift_applies(ds):
        psi = _psi(ds)
        if other == "A_v":
            ax.plot(x, uplift_threshold(x, psi), color="#777777", lw=0.8, ls="--", label="uplift threshold")
        else:
            A_v = float(ds["A_v"]) if "A_v" in ds.coords and ds["A_v"].ndim == 0 else 0.0
            ax.axhline(float(uplift_threshold(A_v, psi)), color="#777777", lw=0.8, ls="--", label="uplift threshold")
    ax.legend(fontsize="small", frameon=False, loc="best")
    ax.set_title(title or f"overturning spectrum: {note}", fontsize="small")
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
    ax.set_ylabel(r"$\Theta = \theta/\psi$ at the strobe times $\tau_k = (2\pi k - \Phi_h)/\Omega$"
                  if variable == STROBE_VARIABLE else variable)
    ax.set_title(title or _scalar_note(ds, (param,)), fontsize="small")
    _outcome_strip(figure, strip, ds, param)
    return _save(figure, out)


def _outcome_strip(figure: Any, strip: Any, ds: Any, param: str) -> None:
    """The cells along ``param`` as a strip in their outcome colours (``outcome_map``'s: overturned
    and invalid cells split by how they ended, which the points above, all near-black or purple,
    do not tell), with its legend."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from rocksweep.analysis.falls import outcome_names

    names = outcome_names(ds.transpose(param, ...))
    keys = list(OUTCOME_COLOURS)
    index = np.array([keys.index(n) if n in keys else keys.index("unknown") for n in names])
    strip.pcolormesh(ds[param].values, [0.0, 1.0], np.vstack([index, index]),
                     cmap=ListedColormap(list(OUTCOME_COLOURS.values())), vmin=-0.5, vmax=len(keys) - 0.5,
                     shading="nearest")
    strip.set_yticks([])
    strip.set_xlabel(_label(ds, param))
    handles = [Patch(facecolor=OUTCOME_COLOURS[k], edgecolor="#777777", label=regime_words(k))
               for k in keys if (names == k).any()]
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)


def regime_strip(ds: Any, param: str, out: str | Path) -> Path:
    """The regimes along the only axis of a 1-D atlas that kept no strobe points; writes a PNG."""
    figure = _figure(8.0, 1.8)
    ax = figure.subplots()
    _outcome_strip(figure, ax, ds, param)
    return _save(figure, out)


PLOT_KINDS = ("regimes", "outcomes", "spectrum")


def plot_atlas(path: str | Path, out: str | Path | None = None, x: str | None = None, y: str | None = None,
               by: str | None = None, kind: str = "regimes", color_by: str = "regime", dpi: float = 150.0) -> Path:
    """Draw the atlas at ``path``: a bifurcation diagram (1 axis), a regime map (2 axes), or one map
    per value of ``by`` (3 axes; the third by default). ``kind="outcomes"`` splits overturned and
    invalid cells by how they ended (2 axes); ``kind="spectrum"`` draws the overturning spectrum
    (2 axes, one of them A_h, or ``y``). ``color_by`` (COLOR_BY) colours a regimes map by a stored
    value. ``out`` defaults to the atlas path with .png; its extension sets the format."""
    from rocksweep.atlas.reader import open_atlas

    if kind not in PLOT_KINDS:
        raise ValueError(f"`kind` must be one of {PLOT_KINDS} (got {kind!r})")
    if color_by not in COLOR_BY:
        raise ValueError(f"`color_by` must be one of {', '.join(COLOR_BY)} (got {color_by!r})")
    if color_by != "regime" and kind != "regimes":
        raise ValueError(f"`color_by` colours a regimes map; `kind` {kind!r} has its own colours")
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
            return _save(spectrum_figure(ds, None, along=along), out, dpi)
        if kind == "outcomes":
            rest = [a for a in axes if a not in (x, y)]
            x = x or rest.pop(0)
            y = y or rest.pop(0)
            return _save(outcome_map(ds, x, y, None), out, dpi)
        if len(axes) == 1:
            if color_by != "regime":
                raise ValueError("`color_by` colours a map of two or three axes; this atlas has one")
            if STROBE_VARIABLE in ds:
                return _save(bifurcation_diagram(ds, axes[0], None), out, dpi)
            return _save(regime_strip(ds, axes[0], None), out, dpi)
        rest = [a for a in axes if a not in (x, y, by)]
        x = x or rest.pop(0)
        y = y or rest.pop(0)
        if len(axes) == 2:
            return regime_map(ds, x, y, out, color_by=color_by, dpi=dpi)
        by = by or rest.pop(0)
        if rest:
            raise ValueError(f"{path} has {len(axes)} axes ({', '.join(axes)}); plot draws at most three")
        return regime_maps(ds, x, y, by, out, color_by=color_by, dpi=dpi)
    finally:
        ds.close()


def _save(figure: Any, out: str | Path | None, dpi: float = 150.0) -> Any:
    """Write ``figure`` to ``out`` (format from the extension) and return the path; with ``out``
    None return the figure itself, for a caller that saves it with its own settings."""
    if out is None:
        return figure
    from rocksweep.plot.files import write_figure

    return write_figure(figure, out, dpi)


__all__ = ["COLOR_BY", "OUTCOME_COLOURS", "PERIOD_COLOURS", "PLOT_KINDS", "REGIME_COLOURS", "bifurcation_diagram", "outcome_map", "plot_atlas",
           "regime_map", "regime_maps", "regime_strip", "spectrum_figure"]
