"""Why a cell is undecided: the evidence that tells a banded chaotic attractor, a long period and an
unfinished transient apart, measured on one cell.

The classifier (``rocksweep.analysis.classify``) reports an ``undecided`` cell with the values its
decision rested on. These functions look further, as one would by hand:

- ``window_evidence``: over one window, the kernel's exponent and its long-range error
  (``rocksweep.analysis.lyapunov_error``), the band lag of the strobe points and the 0-1 test on
  the whole strobe Theta^2 and on every n-th point (``rocksweep.analysis.indicators``);
- ``band_structure``: the strobe cloud's n bands: each band's extent against the whole, the gaps
  between their centres, and how much of the variance the periodic visit of the bands carries;
- ``line_to_floor`` / ``spectrum_lines``: the spectrum of Theta(tau): the largest line at a
  multiple of Omega/n against the floor half-way between the lines (a periodic orbit's floor is
  the window's leakage, a chaotic one's is broadband);
- ``closest_return`` / ``undecided_diagnosis``: how the last window of an undecided cell fails to
  repeat: its closest return, whether the residual at that lag shrinks over the window, and its
  rests and impacts per forcing cycle;
- ``recount_summary``: a tally of cells re-decided (label, banded chaos, window decided over).

Strobe points are (Theta, Theta'/Omega) (Theta units, docs/model.md §6), times in tau, exponents per
unit tau, K of the 0-1 test and ratios nondimensional (1), spectral densities per rad/tau.
"""
from __future__ import annotations

import collections
import math
from typing import Any, Iterable, Mapping

import numpy as np

from rocksweep.analysis.indicators import band_period, repeat_distances, theta_psd, zero_one_bands, zero_one_test
from rocksweep.vocabulary import PAPER_OMEGA

MAX_BAND_LAG = 64        # lags searched for bands (the classifier's default max_period)
MAX_RETURN_LAG = 256     # lags searched for a closest return (the longest period an extended window seeks)


def _omega(cell: Mapping[str, Any]) -> float:
    return float(cell.get("Omega", PAPER_OMEGA))


def strobe_points(cell: Mapping[str, Any], t_from: float, t_to: float) -> np.ndarray:
    """The (k, 2) strobe points (Theta, Theta'/Omega) of ``cell`` (``rocksweep.simulate`` keyword
    arguments) over [t_from, t_to] (tau)."""
    from rocksweep.cell import simulate   # the kernel (numba) only where a cell is run

    r = simulate(t_end=t_to, strobe_from=t_from, **cell)
    return np.column_stack([r.strobe_theta, r.strobe_dtheta / _omega(cell)])


def window_evidence(cell: Mapping[str, Any], transient: float, window: float) -> dict[str, Any]:
    """The exponent, its long-range error, the band lag and the 0-1 test of ``cell`` over
    [transient, transient + window] (tau).

    Keys: window, strobes (count), lyapunov and stderr (the kernel's), long_range_lyapunov and
    long_range_stderr (``lyapunov_error.trajectory_exponent``), bands (the band lag n, 0 if none)
    and band_ratio (D(n) / extent), K (0-1 test on the strobe Theta^2) and K_bands (on every n-th
    point, the median over the n phases; NaN for n <= 1 or fewer than 100 points a band)."""
    from rocksweep.analysis.lyapunov_error import trajectory_exponent
    from rocksweep.cell import simulate

    points = strobe_points(cell, transient, transient + window)
    r = simulate(t_end=transient + window, lyapunov=True, lyapunov_from=transient, **cell)
    long_range = trajectory_exponent(transient, transient + window, **cell)
    n, ratio = band_period(points, MAX_BAND_LAG)
    K = zero_one_test(points[:, 0] ** 2)
    K_bands = zero_one_bands(points[:, 0] ** 2, n) if n > 1 else math.nan
    return dict(window=window, strobes=len(points), lyapunov=r.lyapunov, stderr=r.lyapunov_stderr,
                long_range_lyapunov=long_range.lyapunov, long_range_stderr=long_range.stderr, bands=n,
                band_ratio=ratio, K=K, K_bands=K_bands)


def stretch_evidence(cell: Mapping[str, Any], t_from: float, t_to: float) -> dict[str, Any]:
    """The kernel's exponent, the band lag and the 0-1 test on every n-th strobe Theta^2 over the
    stretch [t_from, t_to] of one run from the cell's start: consecutive stretches of a long
    transient would end in a periodic orbit, those of a chaotic attractor agree."""
    from rocksweep.cell import simulate

    r = simulate(t_end=t_to, lyapunov=True, lyapunov_from=t_from, strobe_from=t_from, **cell)
    points = np.column_stack([r.strobe_theta, r.strobe_dtheta / _omega(cell)])
    n, _ = band_period(points, MAX_BAND_LAG)
    return dict(t_from=t_from, t_to=t_to, lyapunov=r.lyapunov, stderr=r.lyapunov_stderr, bands=n,
                K_bands=zero_one_bands(points[:, 0] ** 2, n) if n > 1 else math.nan)


def band_structure(theta: np.ndarray, n: int) -> dict[str, Any]:
    """The n bands of a strobe sequence Theta_k, band j being the points k = j mod n.

    Keys: bands (n), extent (max - min of Theta over the whole sequence), band_widths (the same
    of each band, in band order), smallest_gap (between the sorted band centres, the bands' mean
    Theta) and periodic_variance_fraction (the variance of the band centres over that of the
    sequence: the share carried by the periodic visit of the bands; the motion inside the bands
    carries the rest). Theta units, fractions nondimensional."""
    theta = np.asarray(theta, dtype=float).ravel()
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 2 <= n <= theta.size // 2:
        raise ValueError(f"`n` must be an integer in [2, {theta.size // 2}] for {theta.size} points (got {n!r})")
    widths = [float(np.ptp(theta[j::n])) for j in range(n)]
    centres = [float(np.mean(theta[j::n])) for j in range(n)]
    gaps = np.diff(np.sort(centres))
    return dict(bands=int(n), extent=float(np.ptp(theta)), band_widths=widths, smallest_gap=float(gaps.min()),
                periodic_variance_fraction=float(np.var(centres) / np.var(theta)))


def line_to_floor(omega: np.ndarray, psd: np.ndarray, base: float, highest: float, lowest: float = 0.2,
                  tolerance: float = 0.05) -> tuple[float, float]:
    """The largest line of a spectrum at a multiple of ``base`` and the floor between the lines.

    ``omega`` (rad per tau) and ``psd`` as from ``indicators.theta_psd``; ``base`` and ``highest``
    in rad per tau. Lines: frequencies within ``tolerance`` (in units of ``base``) of a multiple of
    ``base``; floor: the median density within ``tolerance`` of the half-way points. Only
    frequencies above ``lowest`` times ``base`` and below ``highest`` count (the lowest bins hold the
    window's mean). Returns (line, floor), densities per rad/tau."""
    omega, psd = np.asarray(omega, dtype=float), np.asarray(psd, dtype=float)
    if not (math.isfinite(base) and base > 0.0):
        raise ValueError(f"`base` must be a finite frequency > 0 (got {base!r})")
    harmonic = omega / base
    near_line = np.abs(harmonic - np.round(harmonic)) < tolerance
    between = np.abs(harmonic - np.round(harmonic) - 0.5) < tolerance
    useful = (omega > lowest * base) & (omega < highest)
    if not (near_line & useful).any() or not (between & useful).any():
        raise ValueError(f"the spectrum has no line or no floor between {lowest * base:g} and {highest:g} rad/tau "
                         f"(base {base:g})")
    return float(psd[near_line & useful].max()), float(np.median(psd[between & useful]))


def spectrum_lines(cell: Mapping[str, Any], n: int, transient: float, window: float,
                   samples_per_period: int = 20, nperseg: int = 8192) -> tuple[float, float]:
    """``line_to_floor`` of the spectrum of Theta(tau) of ``cell`` over [transient, transient +
    window], sampled ``samples_per_period`` times per forcing period, at the lines of Omega/n,
    frequencies from 0.2 Omega/n to 4 Omega (densities per rad/tau)."""
    from rocksweep.cell import simulate

    Omega = _omega(cell)
    period = 2.0 * math.pi / Omega
    t = transient + np.arange(0.0, window, period / samples_per_period)
    r = simulate(t_end=transient + window, t_eval=t, **cell)
    omega, psd = theta_psd(r.t_eval, r.theta, nperseg=nperseg)
    return line_to_floor(omega, psd, Omega / n, highest=4.0 * Omega)


def closest_return(points: np.ndarray, max_lag: int = MAX_RETURN_LAG) -> dict[str, Any]:
    """How a strobe sequence (k, d) fails to repeat: the lag 1..max_lag of its smallest repeat
    distance D(n) (``indicators.repeat_distances``, the largest |x_(k+n) - x_k| over the sequence),
    that distance, and the largest residual at that lag over the first and the last quarter of the
    sequence (a residual that shrinks is an orbit still converging; one that does not, a long
    period or no period). Theta units."""
    points = np.asarray(points, dtype=float)
    distances = repeat_distances(points, max_lag)
    if np.isnan(distances).all():
        raise ValueError(f"a strobe point is not finite ({len(points)} points): no closest return")
    lag = int(np.nanargmin(distances)) + 1
    residual = np.max(np.abs(points[lag:] - points[:-lag]).reshape(len(points) - lag, -1), axis=1)
    quarter = residual.size // 4
    return dict(best_lag=lag, best_distance=float(distances[lag - 1]), first_quarter=float(residual[:quarter].max()),
                last_quarter=float(residual[-quarter:].max()))


def undecided_diagnosis(cell: Mapping[str, Any], window: float, settings: Any) -> dict[str, Any]:
    """``closest_return`` of an undecided cell over the last window it was classified over (it
    starts at transient + window - settings.window, ``classify``'s window extension), and its
    rests per forcing cycle over the whole run and impacts per cycle inside that window.
    ``settings``: the ``ClassifySettings`` the cell was classified with; ``window`` its
    ``Classification.window`` (tau)."""
    from rocksweep.cell import simulate

    Omega = _omega(cell)
    start = settings.transient + window - settings.window
    r = simulate(t_end=start + window, strobe_from=start, **cell)
    points = np.column_stack([r.strobe_theta, r.strobe_dtheta / Omega])
    out = closest_return(points, MAX_RETURN_LAG)
    in_window = r.impact_times >= start
    out.update(rests_per_cycle=r.n_rest / (r.t_end * Omega / (2 * math.pi)),
               impacts_per_cycle=float(np.count_nonzero(in_window)) / len(points))
    return out


def recount_summary(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """A tally of re-classified cells, the most frequent label first: for each label its count,
    how many are chaotic in more than one band, and how many were decided over each window (tau;
    "early stop" for a cell whose window is not finite)."""
    rows = list(rows)
    counts = collections.Counter(row["regime"] for row in rows)
    out = []
    for name, count in counts.most_common():
        mine = [row for row in rows if row["regime"] == name]
        banded = sum(1 for row in mine if row["regime"] == "chaotic" and row["bands"] > 1)
        windows = collections.Counter(int(row["window"]) if math.isfinite(row["window"]) else "early stop"
                                      for row in mine)
        out.append(dict(regime=name, cells=count, banded=banded, windows=dict(sorted(windows.items(), key=str))))
    return out
