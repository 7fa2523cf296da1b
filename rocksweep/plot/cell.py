"""The figure of one cell: the whole run, its last forcing cycles, the power spectral density and
the Poincare map, with the regime the atlas would give the cell in the title.

The whole run of a paper-length cell holds about 2000 forcing cycles: drawn in one panel it is a
solid band that shows the envelope and nothing else, so it has its own strip and the motion is read
in the last cycles. A cell that overturned or left the model has no steady window: its figure says
where the motion ended and why, instead of drawing empty axes.

matplotlib is imported only here, and figures are drawn on the Agg canvas without pyplot, so that
nothing needs a display. The output format follows the file's extension (.png, .pdf, .svg).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.cell import Response
from rocksweep.analysis.indicators import theta_psd
from rocksweep.plot.files import write_figure

LAST_CYCLES = 8           # forcing cycles in the close-up of the time history, at least
LAST_IMPACTS = 6          # ... and enough to hold this many impacts (three rocking cycles) ...
MAX_CYCLES = 64           # ... up to this many forcing cycles
CONVERGED_FRACTION = 1e-3   # strobe points within this fraction of the motion's range: drawn in its frame
VECTOR_FORMATS = (".pdf", ".svg", ".eps")
MAX_STROBE_LINES = 16      # the close-up marks the strobe phases when it spans at most this many cycles
CLOSE_UP_MARK = 0.02       # the whole run points at the close-up's span when it is narrower than this fraction
POINCARE_MARGIN = 0.12     # a Poincare map fitted to its points keeps this fraction of their range free around them
PSD_RANGE = 1e-10         # the spectrum is drawn down to this fraction of its peak: below, numerical floor


def _figure(width: float, height: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def cell_title(response: Response, classification: Any = None) -> str:
    """Parameters, then the regime (period and mode if periodic) and the exponent."""
    from rocksweep.plot.maps import _slenderness

    p = response.parameters
    head = (f"$A_h$ = {p['A_h']:g}, $A_v$ = {p['A_v']:g}, $e$ = {p['e']:.4g}, $\\Omega$ = {p['Omega']:g}")
    if p["Omega_v"] != p["Omega"]:
        head += f", $\\Omega_v$ = {p['Omega_v']:g}"
    for phase, symbol in (("Phi_h", "\\Phi_h"), ("Phi_v", "\\Phi_v")):
        if p.get(phase):
            head += f", ${symbol}$ = {p[phase]:g}"
    head += f", {_slenderness(p['psi'])}"
    if p["theta0"] or p["dtheta0"]:
        head += f", $\\Theta_0$ = {p['theta0']:g}, $\\Theta'_0$ = {p['dtheta0']:g}"
    else:
        head += ", from rest"
    if classification is None:
        label = response.state
    else:
        label = classification.regime.replace("_", "-")
        if classification.regime == "periodic":
            label += f", period {classification.period}"
            if classification.mode:
                label += f", mode {classification.mode}"
    # the label's exponent (the atlas's: exact Floquet for an early-stopped periodic cell)
    lam, err = ((classification.lyapunov, classification.lyapunov_stderr) if classification is not None
                else (response.lyapunov, response.lyapunov_stderr))
    if math.isfinite(lam) and err == 0.0:   # an orbit's Floquet exponent, from its multipliers
        label += f";  $\\lambda$ = {lam:.3g} per $\\tau$ (Floquet)"
    elif math.isfinite(lam):
        label += f";  $\\lambda$ = {lam:.3g} $\\pm$ {err:.2g} per $\\tau$"
    ending = _ending(response)
    if ending is not None:   # no window to speak of: when and how the motion ended
        label += ";  " + ending.replace("tau", r"$\tau$")
    elif classification is not None:
        settings = classification.settings
        length = classification.window if math.isfinite(classification.window) else settings.window
        start = classification.window_start if math.isfinite(classification.window_start) else \
            settings.transient + length - settings.window
        label += f";  labelled over $\\tau$ = {start:g}-{start + length:g}"
    return f"{head}\n{label}"


def _ending(response: Response) -> str | None:
    """Why the motion ended before t_end, in words, or None if it did not."""
    if response.state == "overturned":
        return f"overturned at tau = {response.t_overturn:.4g}"
    if response.state == "invalid":
        if response.t_final == 0.0:
            return "left the model at once: A_v psi >= 1 (the base falls faster than gravity)"
        return f"left the model at tau = {response.t_final:.4g}: the normal force reached 0 (lift-off)"
    return None


def phase_frame(x: np.ndarray, y: np.ndarray, theta: np.ndarray, dtheta: np.ndarray
                ) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """Axis limits for a Poincare map whose points coincide to a tiny fraction of the motion (a
    periodic orbit: 500 strobes on n points): the range of the window's (Theta, Theta') with a
    margin. None when the points spread (let matplotlib fit them) or the motion is unknown."""
    theta, dtheta = theta[np.isfinite(theta)], dtheta[np.isfinite(dtheta)]
    if theta.size < 2 or dtheta.size < 2:
        return None
    limits = []
    for points, motion in ((x, theta), (y, dtheta)):
        span = float(np.ptp(motion))
        if span == 0.0 or np.ptp(points) > CONVERGED_FRACTION * span:
            return None
        margin = 0.08 * span
        limits.append((float(min(motion.min(), points.min())) - margin, float(max(motion.max(), points.max())) + margin))
    return limits[0], limits[1]


def close_up_cycles(impact_times: np.ndarray, t_stop: float, T: float, period: int = 0) -> int:
    """Forcing cycles in the close-up: at least LAST_CYCLES and two periods of a periodic orbit, and
    enough for the last LAST_IMPACTS impacts, so that a block rocking slower than it is forced
    shows whole rocking cycles; at most MAX_CYCLES."""
    cycles = max(LAST_CYCLES, 2 * period)
    before = impact_times[impact_times <= t_stop]
    if before.size >= LAST_IMPACTS:
        cycles = max(cycles, int(math.ceil((t_stop - before[-LAST_IMPACTS]) / T)) + 1)
    return int(min(MAX_CYCLES, cycles))


def cycle_envelope(t: np.ndarray, theta: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The smallest and largest Theta in each block [k T, (k + 1) T) that holds samples, and the
    blocks' middle times: the envelope of a run too long to draw as a line."""
    cycle = np.floor(t / T).astype(np.int64)
    starts = np.flatnonzero(np.r_[True, cycle[1:] != cycle[:-1]])
    low = np.minimum.reduceat(theta, starts)
    high = np.maximum.reduceat(theta, starts)
    return low, high, (cycle[starts] + 0.5) * T


def _no_data(ax: Any, text: str, width: int = 36) -> None:
    import textwrap

    ax.text(0.5, 0.5, textwrap.fill(text, width), ha="center", va="center", transform=ax.transAxes,
            fontsize="small", color="#444444")
    ax.set_xticks([])
    ax.set_yticks([])


def plot_cell(response: Response, path: str | Path, transient: float, classification: Any = None,
              dpi: float = 150.0) -> Path:
    """Draw the cell figure into ``path`` (format from its extension). ``transient`` starts the
    window of the spectrum and the Poincare map; ``classification`` (``rocksweep.analysis.classify``'s
    result for the same settings) puts the regime in the title."""
    path = Path(path)
    r = response
    p = r.parameters
    T = 2.0 * math.pi / p["Omega"]
    ending = _ending(r)
    t, theta = r.t_eval, r.theta
    finite = np.isfinite(theta)
    if ending and not np.isfinite(r.strobe_theta).any():
        return _ended_early(r, path, transient, classification, ending, dpi)
    figure = _figure(12.0, 7.4)
    grid = figure.add_gridspec(2, 3, height_ratios=[0.85, 1.5])
    whole = figure.add_subplot(grid[0, :])
    close, spectrum, poincare = (figure.add_subplot(grid[1, k]) for k in range(3))

    # (a) the whole run, rasterised (thousands of cycles), with the close-up's span shaded
    t_stop = r.t_final if ending else r.t_end
    period = getattr(classification, "period", 0) or 0
    cycles = close_up_cycles(r.impact_times, t_stop, T, period)
    t_close = max(0.0, t_stop - cycles * T)
    if t.size and finite.any():
        # thousands of cycles are a solid band as a line: the envelope per forcing cycle, and the
        # strobe points, which show the settling onto an orbit (n lines for period n) or its absence
        # blocks of whole forcing cycles, at least a period of the orbit and 1/200 of the run: the
        # envelope of a rocking cycle longer than a forcing cycle would oscillate otherwise
        block = T * max(1, period, int(math.ceil(r.t_end / (200.0 * T))))
        low, high, middle = cycle_envelope(t[finite], theta[finite], block)
        whole.fill_between(middle, low, high, color="#bbbbbb", lw=0, label="range of $\\Theta$",
                           rasterized=True)
        strobes = np.isfinite(r.strobe_theta)
        if strobes.any():
            whole.plot(r.strobe_times[strobes], r.strobe_theta[strobes], ".", ms=1.2, color="k", rasterized=True,
                       label="$\\Theta$ at the strobe times")
        whole.axvspan(t_close, t_stop, color="tab:blue", alpha=0.15, lw=0, label="panel (b)")
        if (t_stop - t_close) < CLOSE_UP_MARK * r.t_end:   # a few cycles of a long run: too thin to see
            whole.annotate("(b)", (0.5 * (t_close + t_stop), 1.0), xycoords=("data", "axes fraction"),
                           xytext=(0, 9), textcoords="offset points", ha="center", va="bottom",
                           fontsize="small", color="tab:blue",
                           arrowprops=dict(arrowstyle="-|>", color="tab:blue", lw=0.8, shrinkA=0, shrinkB=0))
        whole.axvline(transient, color="tab:red", lw=0.8, ls="--", label=f"window from $\\tau$ = {transient:g}")
    else:
        _no_data(whole, "no time history sampled (use --samples, or --plot samples 20 per cycle)")
    if ending:   # in the legend, not over the trace
        whole.axvline(r.t_final, color="#7b3294", lw=1.0, label=ending.replace("tau =", "$\\tau$ ="))
    if math.isfinite(r.t_unstable) and r.state != "overturned":
        whole.axvline(r.t_unstable, color="#999999", lw=0.6, ls=":")
    if whole.get_legend_handles_labels()[0]:
        whole.legend(loc="upper left", fontsize="small", frameon=True, framealpha=0.9, ncols=2)
    whole.set_xlim(0.0, r.t_end)
    whole.set_xlabel(r"$\tau = p t$")
    whole.set_ylabel(r"$\Theta = \theta / \psi$")
    whole.set_title("(a) the whole run", fontsize="medium", loc="left")

    # (b) the last cycles, where the motion can be read
    near = finite & (t >= t_close) & (t <= t_stop)
    if near.sum() >= 2:
        close.plot(t[near], theta[near], lw=0.9, color="k")
        if cycles <= MAX_STROBE_LINES:   # more would merge into a grey block
            for k in range(int(math.ceil(t_close / T)), int(t_stop / T) + 1):  # strobe phases
                close.axvline((2.0 * math.pi * k - p["Phi_h"]) / p["Omega"], color="#cccccc", lw=0.5, zorder=0)
    else:
        _no_data(close, "no samples in the last cycles")
    close.set_xlabel(r"$\tau$")
    close.set_ylabel(r"$\Theta$")
    close.set_title(f"(b) last {cycles} forcing cycles" + (" before the end" if ending else ""),
                    fontsize="medium", loc="left")

    # (c) spectrum over the window, normalised by the variance so that cells compare
    window = finite & (t >= transient)
    drawn = False
    if window.sum() >= 16 and np.ptp(theta[window]) > 0.0:
        omega, psd = theta_psd(t, theta, t_from=transient)
        area = float(np.trapezoid(psd, omega))
        if area > 0.0:
            positive = psd > 0
            density = psd[positive] / area
            spectrum.semilogy(omega[positive], density, lw=0.8, color="k")
            # below this the density is the window's leakage and rounding, not the motion
            spectrum.set_ylim(bottom=float(density.max()) * PSD_RANGE, top=float(density.max()) * 3.0)
            spectrum.axvline(p["Omega"], color="tab:red", lw=0.7, ls=":", label=r"$\Omega$")
            if p["Omega_v"] != p["Omega"]:
                spectrum.axvline(p["Omega_v"], color="tab:orange", lw=0.7, ls=":", label=r"$\Omega_v$")
            spectrum.legend(loc="upper right", fontsize="small", frameon=False)
            spectrum.set_xlim(0.0, min(float(omega[-1]), 4.0 * max(p["Omega"], p["Omega_v"])))
            drawn = True
    if not drawn:
        if ending:
            why = ending
        elif window.sum() >= 16:
            why = "$\\Theta$ is constant in the window (at rest)"
        else:
            why = "too few samples in the window"
        _no_data(spectrum, f"no spectrum: {why}")
    spectrum.set_xlabel(r"$\omega / p$ (rad per unit $\tau$)")
    spectrum.set_ylabel(r"$S_\Theta(\omega)\,/\,\sigma_\Theta^2$")
    spectrum.set_title(f"(c) PSD of $\\Theta$, $\\tau \\geq {transient:g}$, unit area, "
                       f"{-int(round(math.log10(PSD_RANGE)))} decades", fontsize="medium", loc="left")

    # (d) Poincare map at the horizontal excitation's phase
    points = np.isfinite(r.strobe_theta)
    if points.any():
        poincare.plot(r.strobe_theta[points], r.strobe_dtheta[points], ".", ms=2.5, color="k")
    else:
        _no_data(poincare, f"no strobe point after $\\tau$ = {transient:g}" + (f": {ending}" if ending else ""))
    poincare.set_xlabel(r"$\Theta$")
    poincare.set_ylabel(r"$\Theta' = d\Theta / d\tau$")
    # a periodic orbit's strobes fall on `period` points
    on = f", {period} distinct" if period else ""
    poincare.set_title(f"(d) Poincaré map: {int(points.sum())} strobe points{on}", fontsize="medium", loc="left")
    poincare.text(0.01, 0.01, "one point per forcing cycle, at $\\Omega\\tau + \\Phi_h = 2\\pi k$",
                  transform=poincare.transAxes, fontsize="x-small", color="#444444", va="bottom")
    if points.any():
        from matplotlib.ticker import MaxNLocator

        poincare.xaxis.set_major_locator(MaxNLocator(5))
        poincare.ticklabel_format(useOffset=False)
        frame = phase_frame(r.strobe_theta[points], r.strobe_dtheta[points], theta[window],
                            r.dtheta[window] if r.dtheta.size == theta.size else np.empty(0))
        if frame is not None:   # a converged orbit: its points in the frame of the motion, not a zoom on 1e-12
            poincare.set_xlim(*frame[0])
            poincare.set_ylim(*frame[1])
        else:   # fitted to the points, with room so that none sits on a corner or under the note
            poincare.margins(POINCARE_MARGIN)

    figure.suptitle(cell_title(r, classification), fontsize="medium")
    return write_figure(figure, path, dpi)


def _ended_early(r: Response, path: Path, transient: float, classification: Any, ending: str,
                 dpi: float) -> Path:
    """The figure of a cell whose motion ended before its window: the run up to the end, and what
    the window's panels would need, in words."""
    figure = _figure(12.0, 4.6)
    ax, note = figure.subplots(1, 2, width_ratios=[2.2, 1.0])
    finite = np.isfinite(r.theta)
    if finite.sum() >= 2:
        ax.plot(r.t_eval[finite], r.theta[finite], lw=0.6, color="k")
        ax.axvline(r.t_final, color="#7b3294", lw=1.0)
        for level in (-1.0, 1.0):  # past |Theta| = 1 the centre of mass is beyond the pivot
            ax.axhline(level, color="#999999", lw=0.6, ls=":")
        ax.set_xlim(0.0, max(r.t_final, 1e-9) * 1.02)
        ax.set_xlabel(r"$\tau = p t$")
        ax.set_ylabel(r"$\Theta = \theta / \psi$")
    else:
        _no_data(ax, "no motion to draw: the cell ended at tau = 0", width=60)
    ax.set_title("(a) the run, up to its end", fontsize="medium", loc="left")
    regime = classification.regime if classification is not None else r.state
    facts = [f"regime: {regime}", ending, f"({r.status})", "", f"max |Theta| = {r.max_abs_theta:.4g}"]
    if math.isfinite(r.t_unstable):
        facts.append(f"first |Theta| > 1 at tau = {r.t_unstable:.4g}")
    facts.append(f"min N/(M g) = {r.min_normal_force:.4g}")
    facts += ["", f"No spectrum or Poincare map: they are taken over the window tau >= {transient:g}, "
              f"and the motion ended at tau = {r.t_final:.4g}."]
    note.axis("off")
    import textwrap

    note.text(0.0, 1.0, "\n".join(textwrap.fill(line, 44) for line in facts), va="top", ha="left",
              transform=note.transAxes, fontsize="small")
    figure.suptitle(cell_title(r, classification), fontsize="medium")
    return write_figure(figure, path, dpi)
