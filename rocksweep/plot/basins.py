"""The figure of a basins file (``rocksweep basins``): which attractor each start reached, and the
attractors themselves.

Left, the (Theta0, Theta0') plane; right, the attractors' strobe points in the (Theta, Theta')
plane: a cycle as its n points, a chaotic cloud as a sample. Colours are those of every other
rocksweep figure (``rocksweep.plot.colours``): a cycle in its period's colour (a P8 is the same
colour here as in a period map), a chaotic or quasi-periodic attractor in its regime's, and the
outcomes (falls, lift-offs, rest) in theirs. Two attractors of one colour (two P1 cycles, mirror
images of each other) are told apart by hatching on the left and by the marker on the right. The
legend gives each one's period, mode, exponent and basin fraction. Drawn on the Agg canvas
without pyplot, as every rocksweep figure.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.plot.colours import REGIME_COLOURS, period_colour
from rocksweep.plot.maps import _figure, _save, _scalar_note
from rocksweep.regimes import REGIME_NAMES, regime_words
from rocksweep.vocabulary import axis_label

# the second, third, ... attractor of one colour: hatched on the map, another marker among the points
HATCHES = ("", "////", "\\\\\\\\", "xxxx", "....", "++++")
CYCLE_MARKERS = ("o", "s", "D", "^", "v", "P")



def _fraction(fraction: float) -> str:
    """A basin fraction to three decimals, or to two significant digits when it is smaller (a basin
    of one start in 2304 is not 0.000)."""
    return f"{fraction:.3f}" if fraction >= 0.01 or fraction == 0.0 else f"{fraction:.2g}"

def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        return b"".join(value.ravel().tolist()).decode("utf-8", errors="replace").rstrip("\0")
    return str(value)


def attractor_label(regime: str, period: int, mode: str, lyapunov: float, fraction: float, index: int) -> str:
    """"A0: P8 (2, 8), lambda -0.018, basin 0.41" (chaotic: "A2: chaotic, lambda +0.45, basin 0.30")."""
    what = f"P{period} {mode}".strip() if regime == "periodic" else regime_words(regime)
    exponent = f", $\\lambda$ {lyapunov:+.3g}" if math.isfinite(lyapunov) else ""
    return f"A{index}: {what}{exponent}, basin {_fraction(fraction)}"


def basins_figure(ds: Any, title: str | None = None) -> Any:
    """The figure of the basins dataset ``ds`` (``rocksweep.atlas.basins.open_basins``)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    x, y = "theta0", "dtheta0"
    ids = ds["attractor_id"].transpose(y, x).values.astype(int)
    n = int(ds.sizes["attractor"])
    outcome_ids = [int(v) for v in ds["outcome_id"].values] if "outcome_id" in ds else []
    keys = list(range(n)) + outcome_ids
    regimes = [REGIME_NAMES[int(ds["attractor_regime"].values[i])] for i in range(n)]
    periods = [int(ds["attractor_period"].values[i]) for i in range(n)]
    colours = [period_colour(periods[i]) if regimes[i] == "periodic" else REGIME_COLOURS[regimes[i]] for i in range(n)]
    # the k-th attractor of a colour gets the k-th hatch and marker
    rank = [colours[:i].count(colours[i]) for i in range(n)]
    colours += [REGIME_COLOURS[REGIME_NAMES[-i]] for i in outcome_ids]
    index = np.vectorize(keys.index)(ids) if keys else np.zeros_like(ids)
    figure = _figure(12.5, 5.2)
    left, right = figure.subplots(1, 2, width_ratios=[1, 1])
    xs, ys = ds[x].values, ds[y].values
    left.pcolormesh(xs, ys, index, cmap=ListedColormap(colours or ["#cccccc"]),
                    vmin=-0.5, vmax=max(len(keys), 1) - 0.5, shading="nearest")
    for i in range(n):
        if rank[i]:
            mask = (index == i).astype(float)
            left.contourf(xs, ys, mask, levels=[0.5, 1.5], colors="none", hatches=[HATCHES[rank[i] % len(HATCHES)]])
    left.set_xlabel(axis_label(x))
    left.set_ylabel(axis_label(y))
    left.set_title("what each start reached", fontsize="small")
    handles = []
    for i in reversed(range(n)):   # the largest basins drawn last, on top
        regime, period = regimes[i], periods[i]
        mode = _text(ds["attractor_mode"].values[i])
        label = attractor_label(regime, period, mode, float(ds["attractor_lyapunov"].values[i]),
                                float(ds["attractor_basin_fraction"].values[i]), i)
        hatch = HATCHES[rank[i] % len(HATCHES)] or None
        handles.insert(0, Patch(facecolor=colours[i], edgecolor="#777777", hatch=hatch, label=label))
        theta = ds["attractor_points_theta"].values[i]
        dtheta = ds["attractor_points_dtheta"].values[i]
        finite = np.isfinite(theta) & np.isfinite(dtheta)
        cycle = regime == "periodic"
        marker = CYCLE_MARKERS[rank[i] % len(CYCLE_MARKERS)] if cycle else "."
        right.plot(theta[finite], dtheta[finite], marker, color=colours[i], linestyle="none",
                   markersize=5 if cycle else 2, markeredgecolor="#000000" if cycle else "none",
                   markeredgewidth=0.4, zorder=3 if cycle else 2)
    for j, outcome in enumerate(outcome_ids):
        fraction = float(ds["outcome_fraction"].values[j])
        handles.append(Patch(facecolor=colours[n + j], edgecolor="#777777",
                             label=f"{regime_words(REGIME_NAMES[-outcome])} (an outcome), {_fraction(fraction)}"))
    right.set_xlabel(r"$\Theta$ at the strobe times $\tau_k = (2\pi k - \Phi_h)/\Omega$")
    right.set_ylabel(r"$\Theta' = d\Theta/d\tau$ at the strobe times")
    right.set_title("the attractors: cycles (markers with an edge), chaotic clouds (dots)", fontsize="small")
    figure.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)
    figure.suptitle(title or f"basins of attraction: {_scalar_note(ds, (x, y))}; {ds.sizes[x]} x {ds.sizes[y]} "
                             "starts $(\\Theta_0, \\Theta'_0)$", fontsize="small")
    return figure


def plot_basins(path: str | Path, out: str | Path | None = None, dpi: float = 150.0) -> Path:
    """Draw the basins file at ``path`` into ``out`` (default: ``path`` with .png)."""
    from rocksweep.atlas.basins import open_basins

    out = Path(out) if out is not None else Path(path).with_suffix(".png")
    ds = open_basins(path)
    try:
        return _save(basins_figure(ds), out, dpi)
    finally:
        ds.close()


__all__ = ["attractor_label", "basins_figure", "plot_basins"]
