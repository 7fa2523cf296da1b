#!/usr/bin/env python
"""What the undecided cells of the e = 0.912 A_h x A_v atlas are, and how many the classifier now decides.

    python scripts/undecided_strip.py evidence            # the strip at A_h 4.3: bands, exponent, K, spectrum
    python scripts/undecided_strip.py recount ATLAS.nc    # the atlas's undecided cells rerun with today's rules

``evidence`` looks at the cell A_h = 4.4, A_v = 0.9 (e = 0.912, Omega = 15.708, from rest) over
growing windows: the exponent (kernel and long-range error of ``rocksweep.analysis.lyapunov_error``), the 0-1
test on the strobe Theta^2 and on every n-th point, the strobe cloud (extent of each of the n bands
against the whole), the spectrum of Theta(tau) (lines at multiples of Omega/n over a broadband floor,
against a periodic neighbour's), and the labels down the A_v column through the strip.

``recount`` takes the coordinates of the atlas's ``undecided`` cells (the atlas is only read), runs
each again with ``classify_cell`` under the job's settings and the classifier's current defaults
(banded chaos, window extension up to ``max_window``) and prints before -> after. Both print markdown
and write JSON under benchmarks/results/.
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep import classify_cell, simulate  # noqa: E402
from rocksweep.analysis.indicators import (band_period, repeat_distances, theta_psd, zero_one_bands,  # noqa: E402
                                  zero_one_test)
from rocksweep.analysis.lyapunov_error import trajectory_exponent  # noqa: E402

OMEGA = 15.708
CELL = dict(A_h=4.4, A_v=0.9, e=0.912)
NEIGHBOUR = dict(A_h=4.4, A_v=0.6, e=0.912)   # periodic (the P6 fringe below the strip)
TRANSIENT = 600.0
WINDOWS = (200.0, 800.0, 3200.0, 12800.0)
COLUMN_A_V = tuple(np.round(np.arange(0.5, 1.31, 0.04), 2))
JOB = ROOT / "jobs" / "atlas_ah_av_e0912.toml"
RESULTS = ROOT / "benchmarks" / "results"


def strobes(cell: dict[str, float], window: float) -> np.ndarray:
    r = simulate(t_end=TRANSIENT + window, strobe_from=TRANSIENT, **cell)
    return np.column_stack([r.strobe_theta, r.strobe_dtheta / OMEGA])


def line_floor(cell: dict[str, float], n: int, window: float = 3200.0) -> tuple[float, float]:
    """Spectrum of Theta(tau) over the window, 20 samples per forcing period: (largest line at a
    multiple of Omega/n, median floor half-way between the lines), both as densities per rad/tau."""
    period = 2.0 * math.pi / OMEGA
    t = TRANSIENT + np.arange(0.0, window, period / 20.0)
    r = simulate(t_end=TRANSIENT + window, t_eval=t, **cell)
    omega, psd = theta_psd(r.t_eval, r.theta, nperseg=8192)
    base = OMEGA / n
    harmonic = omega / base
    near_line = np.abs(harmonic - np.round(harmonic)) < 0.05
    between = np.abs(harmonic - np.round(harmonic) - 0.5) < 0.05
    useful = (omega > 0.2 * base) & (omega < 4.0 * OMEGA)
    return float(psd[near_line & useful].max()), float(np.median(psd[between & useful]))


def evidence() -> dict[str, Any]:
    out: dict[str, Any] = dict(cell=CELL, windows=[])
    print(f"## The cell A_h = {CELL['A_h']}, A_v = {CELL['A_v']}, e = {CELL['e']} (from rest)\n")
    print("| window (tau) | strobes | kernel exponent | long-range error | band lag n | D(n) / extent | "
          "K (all points) | K (every n-th, median over phases) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for window in WINDOWS:
        points = strobes(CELL, window)
        r = simulate(t_end=TRANSIENT + window, lyapunov=True, lyapunov_from=TRANSIENT, **CELL)
        long_range = trajectory_exponent(TRANSIENT, TRANSIENT + window, **CELL)
        n, ratio = band_period(points, 64)
        K = zero_one_test(points[:, 0] ** 2)
        K_bands = zero_one_bands(points[:, 0] ** 2, n) if n > 1 else math.nan
        row = dict(window=window, strobes=len(points), lyapunov=r.lyapunov, stderr=r.lyapunov_stderr,
                   long_range_lyapunov=long_range.lyapunov, long_range_stderr=long_range.stderr, bands=n,
                   band_ratio=ratio, K=K, K_bands=K_bands)
        out["windows"].append(row)
        print(f"| {TRANSIENT:g}-{TRANSIENT + window:g} | {len(points)} | {r.lyapunov:+.3f} ± {r.lyapunov_stderr:.3f} | "
              f"{long_range.lyapunov:+.3f} ± {long_range.stderr:.3f} | {n} | {ratio:.3f} | {K:.3f} | "
              f"{K_bands:.3f} |")

    # exponent in consecutive windows: not a transient
    print("\nThe exponent over consecutive stretches of one run (a long transient would end in a periodic orbit):\n")
    edges = (600.0, 3200.0, 6400.0, 12800.0, 25600.0)
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        r = simulate(t_end=b, lyapunov=True, lyapunov_from=a, strobe_from=a, **CELL)
        pts = np.column_stack([r.strobe_theta, r.strobe_dtheta / OMEGA])
        n, ratio = band_period(pts, 64)
        pieces.append(dict(t_from=a, t_to=b, lyapunov=r.lyapunov, stderr=r.lyapunov_stderr, bands=n,
                           K_bands=zero_one_bands(pts[:, 0] ** 2, n) if n > 1 else math.nan))
        print(f"- tau {a:g}-{b:g}: exponent {r.lyapunov:+.3f} ± {r.lyapunov_stderr:.3f}, band lag {n}, "
              f"K on every {n}th point {pieces[-1]['K_bands']:.3f}")
    out["stretches"] = pieces

    # the strobe cloud: n bands, each a small fraction of the attractor
    points = strobes(CELL, 3200.0)
    n, _ = band_period(points, 64)
    extent = float(np.ptp(points[:, 0]))
    widths = [float(np.ptp(points[j::n, 0])) for j in range(n)]
    centres = np.sort([float(np.mean(points[j::n, 0])) for j in range(n)])
    gaps = np.diff(centres)
    periodic_part = float(np.var([np.mean(points[j::n, 0]) for j in range(n)]) / np.var(points[:, 0]))
    out["cloud"] = dict(bands=n, extent=extent, band_widths=widths, smallest_gap=float(gaps.min()),
                        periodic_variance_fraction=periodic_part)
    print(f"\nStrobe cloud over 600-3800 ({len(points)} points): {n} bands; Theta extent of the attractor "
          f"{extent:.4f}, of each band {min(widths):.4f}-{max(widths):.4f} (median {np.median(widths):.4f}); "
          f"band centres at least {gaps.min():.4f} apart; the motion inside the bands carries "
          f"{100 * (1 - periodic_part):.2g} % of the variance of the strobe Theta, the periodic visit of the "
          "bands the rest.")

    line, floor = line_floor(CELL, n)
    line_p, floor_p = line_floor(NEIGHBOUR, 6)
    period_p = classify_cell(**NEIGHBOUR)
    out["spectrum"] = dict(line=line, floor=floor, neighbour=NEIGHBOUR, neighbour_label=period_p.regime,
                           neighbour_period=period_p.period, neighbour_line=line_p, neighbour_floor=floor_p)
    print(f"\nSpectrum of Theta(tau) over 600-3800 (Welch, 20 samples per forcing period): largest line at a "
          f"multiple of Omega/{n} {line:.2e}, floor half-way between lines {floor:.2e} (line/floor "
          f"{line / floor:.1e}); the neighbour A_v = {NEIGHBOUR['A_v']} ({period_p.regime} P{period_p.period}): "
          f"{line_p:.2e} and {floor_p:.2e} (line/floor {line_p / floor_p:.1e}), lines on a floor at the leakage "
          "of the window.")

    print(f"\nThe column A_h = {CELL['A_h']} through the strip (today's classifier, from rest):\n")
    print("| A_v | label | period / bands | exponent | K | K every n-th | window |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    column = []
    for A_v in COLUMN_A_V:
        c = classify_cell(A_h=CELL["A_h"], A_v=float(A_v), e=CELL["e"])
        column.append(dict(A_v=float(A_v), regime=c.regime, period=c.period, bands=c.bands, lyapunov=c.lyapunov,
                           K=c.zero_one_K, K_bands=c.zero_one_K_bands, window=c.window))
        what = f"P{c.period}" if c.period else (f"{c.bands} bands" if c.bands else "")
        print(f"| {A_v:g} | {c.regime} | {what} | {c.lyapunov:+.3f} | {c.zero_one_K:.2f} | {c.zero_one_K_bands:.2f} | "
              f"{c.window:g} |")
    out["column"] = column
    return out


def diagnose(kwargs: dict[str, Any], window: float, settings: Any) -> dict[str, Any]:
    """How an undecided cell's last window (it starts at transient + window - w0) fails to repeat."""
    start = settings.transient + window - settings.window
    r = simulate(t_end=start + window, strobe_from=start, **kwargs)
    points = np.column_stack([r.strobe_theta, r.strobe_dtheta / kwargs.get("Omega", OMEGA)])
    distances = repeat_distances(points, 256)
    lag = int(np.nanargmin(distances)) + 1
    residual = np.max(np.abs(points[lag:] - points[:-lag]), axis=1)
    quarter = residual.size // 4
    cycles = len(points)
    in_window = r.impact_times >= start
    return dict(best_lag=lag, best_distance=float(distances[lag - 1]), first_quarter=float(residual[:quarter].max()),
                last_quarter=float(residual[-quarter:].max()), rests_per_cycle=r.n_rest / (r.t_end * OMEGA / (2 * math.pi)),
                impacts_per_cycle=float(np.count_nonzero(in_window)) / cycles)


def recount(atlas: Path) -> dict[str, Any]:
    import xarray as xr

    from rocksweep.jobspec import load_job
    from rocksweep.regimes import REGIME_NAMES, REGIMES

    job = load_job(JOB)
    settings = job.classify_settings()
    with xr.open_dataset(atlas) as ds:
        regime = ds.regime.values
        names = [axis.name for axis in job.axes]
        coords = [ds[name].values for name in names]
        undecided = np.argwhere(regime == REGIMES["undecided"])
        before = collections.Counter(REGIME_NAMES[int(code)] for code in regime.ravel())
        stored = {name: ds[name].values for name in ("lyapunov", "zero_one_K")}
    for axis, values in zip(job.axes, coords):
        if not np.allclose(np.asarray(axis.values), values):
            raise SystemExit(f"{atlas}: its {axis.name} axis is not that of {JOB}")
    rows = []
    started = time.time()
    for index in undecided:
        kwargs = job.cell_kwargs(tuple(int(i) for i in index))
        c = classify_cell(settings, **kwargs)
        rows.append(dict(**{name: float(kwargs[name]) for name in names}, regime=c.regime, period=c.period,
                         bands=c.bands, window=c.window, lyapunov=c.lyapunov, K=c.zero_one_K,
                         K_bands=c.zero_one_K_bands, reason=c.reason,
                         stored_lyapunov=float(stored["lyapunov"][tuple(index)]),
                         stored_K=float(stored["zero_one_K"][tuple(index)])))
    seconds = time.time() - started
    after = collections.Counter(row["regime"] for row in rows)
    print(f"{len(rows)} undecided cells of {atlas.name} ({regime.size} cells; job {JOB.name}) rerun with "
          f"classify_cell, max_window = {settings.max_window:g}: {seconds:.0f} s\n")
    print("| now | cells | of which banded (chaotic in n bands) | decided over window (tau) |")
    print("| --- | --- | --- | --- |")
    for name, count in after.most_common():
        mine = [row for row in rows if row["regime"] == name]
        banded = sum(1 for row in mine if row["regime"] == "chaotic" and row["bands"] > 1)
        windows = collections.Counter(int(row["window"]) if math.isfinite(row["window"]) else "early stop"
                                      for row in mine)
        print(f"| {name} | {count} | {banded} | " + ", ".join(f"{w}: {k}" for w, k in sorted(windows.items(),
                                                                                         key=str)) + " |")
    still = [row for row in rows if row["regime"] == "undecided"]
    if still:
        print("\nStill undecided, each over its last window (the strobe sequence's closest return at a lag up to "
              "256, its largest residual at that lag over the window's first and last quarters, rests and "
              "impacts per forcing cycle):\n")
        for row in still:
            row.update(diagnose(job.cell_kwargs(tuple(int(np.argmin(np.abs(values - row[name])))
                                                      for name, values in zip(names, coords))),
                                row["window"], settings))
            print(f"- ({', '.join(f'{row[n]:g}' for n in names)}): exponent {row['lyapunov']:g}, K = "
                  f"{row['K']:.3f}; closest return at lag {row['best_lag']}: {row['best_distance']:.1e} "
                  f"(first quarter {row['first_quarter']:.1e}, last {row['last_quarter']:.1e}); "
                  f"{row['rests_per_cycle']:.2f} rests and {row['impacts_per_cycle']:.0f} impacts per cycle")
    out = dict(atlas=str(atlas), job=str(JOB), cells=int(regime.size), before=dict(before),
               undecided_before=len(rows), after=dict(after), seconds=seconds, rows=rows)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("evidence", help="the strip's cell over growing windows")
    p = sub.add_parser("recount", help="rerun the undecided cells of an atlas")
    p.add_argument("atlas", type=Path)
    args = parser.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.command == "evidence":
        result, name = evidence(), "undecided_strip_evidence.json"
    else:
        result, name = recount(args.atlas), "undecided_recount.json"
    (RESULTS / name).write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"\nwrote {RESULTS / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
