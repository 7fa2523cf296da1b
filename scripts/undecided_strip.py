#!/usr/bin/env python
"""What the undecided cells of the e = 0.912 A_h x A_v atlas are, and how many the classifier now decides.

    python scripts/undecided_strip.py evidence            # the strip at A_h 4.3: bands, exponent, K, spectrum
    python scripts/undecided_strip.py recount ATLAS.nc    # the atlas's undecided cells rerun with today's rules
    python scripts/undecided_strip.py strip ATLAS.nc      # the strip's cells as the atlas labelled them
    python scripts/undecided_strip.py strip ATLAS.nc --A_h 0 10 --A_v 1.5 3   # any other box of it

``evidence`` looks at the cell A_h = 4.4, A_v = 0.9 (e = 0.912, Omega = 15.708, from rest) over
growing windows: the exponent (kernel and long-range error of ``rocksweep.analysis.lyapunov_error``), the 0-1
test on the strobe Theta^2 and on every n-th point, the strobe cloud (extent of each of the n bands
against the whole), the spectrum of Theta(tau) (lines at multiples of Omega/n over a broadband floor,
against a periodic neighbour's), and the labels down the A_v column through the strip.

``recount`` takes the coordinates of the atlas's ``undecided`` cells (the atlas is only read), runs
each again with ``classify_cell`` under the job's settings and the classifier's current defaults
(banded chaos, window extension up to ``max_window``) and prints before -> after. Both print markdown
and write JSON under benchmarks/results/. The measurements are ``rocksweep.analysis.diagnosis``.

``strip`` only reads the atlas: the cells of the box around the strip (``STRIP_A_H`` x ``STRIP_A_V``, or
the box given by ``--A_h`` and ``--A_v``)
by regime, the chaotic ones by their number of bands, and the ranges of their exponent, of K on the
whole strobe sequence and of K on every n-th point.
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep import classify_cell  # noqa: E402
from rocksweep.analysis.diagnosis import (band_structure, recount_summary, spectrum_lines,  # noqa: E402
                                          stretch_evidence, strobe_points, undecided_diagnosis, window_evidence)
from rocksweep.analysis.indicators import band_period  # noqa: E402

OMEGA = 15.708
CELL = dict(A_h=4.4, A_v=0.9, e=0.912)
NEIGHBOUR = dict(A_h=4.4, A_v=0.6, e=0.912)   # periodic (the P6 fringe below the strip)
TRANSIENT = 600.0
WINDOWS = (200.0, 800.0, 3200.0, 12800.0)
COLUMN_A_V = tuple(np.round(np.arange(0.5, 1.31, 0.04), 2))
JOB = ROOT / "jobs" / "atlas_ah_av_e0912.toml"
STRIP_A_H, STRIP_A_V = (4.2, 4.5), (0.6, 1.3)   # a box around the strip, below the chaotic tongue
RESULTS = ROOT / "benchmarks" / "results"


TOO_SHORT = ("(-) the window is too short for the figure: the long-range error needs enough pieces of the "
             "stretch for its blocking curve, and K on every n-th point 100 points in each of the n phases.")


def _value(x: float, spec: str = ".3f") -> str:
    """``x`` formatted, or "-" (explained by TOO_SHORT under the table) where it is NaN."""
    return format(x, spec) if np.isfinite(x) else "-"


def _estimate(value: float, stderr: float) -> str:
    return f"{_value(value, '+.3f')} ± {_value(stderr)}" if np.isfinite(stderr) else f"{_value(value, '+.3f')} (-)"


def evidence() -> dict[str, Any]:
    out: dict[str, Any] = dict(cell=CELL, windows=[])
    print(f"## The cell A_h = {CELL['A_h']}, A_v = {CELL['A_v']}, e = {CELL['e']} (from rest)\n")
    print("| window (tau) | strobes | kernel exponent | long-range error | band lag n | D(n) / extent | "
          "K (all points) | K (every n-th, median over phases) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for window in WINDOWS:
        row = window_evidence(CELL, TRANSIENT, window)
        out["windows"].append(row)
        print(f"| {TRANSIENT:g}-{TRANSIENT + window:g} | {row['strobes']} | {_estimate(row['lyapunov'], row['stderr'])} | "
              f"{_estimate(row['long_range_lyapunov'], row['long_range_stderr'])} | {row['bands']} | "
              f"{row['band_ratio']:.3f} | {row['K']:.3f} | {_value(row['K_bands'])} |")
    if any(not np.isfinite(row[key]) for row in out["windows"] for key in ("long_range_stderr", "K_bands")):
        print(f"\n{TOO_SHORT}")

    # exponent in consecutive windows: not a transient
    print("\nThe exponent over consecutive stretches of one run (a long transient would end in a periodic orbit):\n")
    edges = (600.0, 3200.0, 6400.0, 12800.0, 25600.0)
    pieces = []
    for a, b in zip(edges[:-1], edges[1:]):
        piece = stretch_evidence(CELL, a, b)
        pieces.append(piece)
        n = piece["bands"]
        print(f"- tau {a:g}-{b:g}: exponent {_estimate(piece['lyapunov'], piece['stderr'])}, band lag {n}, "
              f"K on every {n}th point {_value(piece['K_bands'])}")
    out["stretches"] = pieces

    # the strobe cloud: n bands, each a small fraction of the attractor
    points = strobe_points(CELL, TRANSIENT, TRANSIENT + 3200.0)
    n, _ = band_period(points, 64)
    cloud = band_structure(points[:, 0], n)
    widths = cloud["band_widths"]
    out["cloud"] = cloud
    print(f"\nStrobe cloud over 600-3800 ({len(points)} points): {n} bands; Theta extent of the attractor "
          f"{cloud['extent']:.4f}, of each band {min(widths):.4f}-{max(widths):.4f} (median {np.median(widths):.4f}); "
          f"band centres at least {cloud['smallest_gap']:.4f} apart; the motion inside the bands carries "
          f"{100 * (1 - cloud['periodic_variance_fraction']):.2g} % of the variance of the strobe Theta, the periodic "
          "visit of the bands the rest.")

    line, floor = spectrum_lines(CELL, n, TRANSIENT, 3200.0)
    line_p, floor_p = spectrum_lines(NEIGHBOUR, 6, TRANSIENT, 3200.0)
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
        print(f"| {A_v:g} | {c.regime} | {what} | {c.lyapunov:+.3f} | {_value(c.zero_one_K, '.2f')} | "
              f"{_value(c.zero_one_K_bands, '.2f')} | {_value(c.window, 'g')} |")
    print("\n(-) not computed on the way to that label (NaN in the classification).")
    out["column"] = column
    return out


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
    for line in recount_summary(rows):
        print(f"| {line['regime']} | {line['cells']} | {line['banded']} | "
              + ", ".join(f"{w}: {k}" for w, k in line["windows"].items()) + " |")
    still = [row for row in rows if row["regime"] == "undecided"]
    if still:
        print("\nStill undecided, each over its last window (the strobe sequence's closest return at a lag up to "
              "256, its largest residual at that lag over the window's first and last quarters, rests and "
              "impacts per forcing cycle):\n")
        for row in still:
            row.update(undecided_diagnosis(job.cell_kwargs(tuple(int(np.argmin(np.abs(values - row[name])))
                                                                 for name, values in zip(names, coords))),
                                           row["window"], settings))
            print(f"- ({', '.join(f'{row[n]:g}' for n in names)}): exponent {row['lyapunov']:g}, K = "
                  f"{row['K']:.3f}; closest return at lag {row['best_lag']}: {row['best_distance']:.1e} "
                  f"(first quarter {row['first_quarter']:.1e}, last {row['last_quarter']:.1e}); "
                  f"{row['rests_per_cycle']:.2f} rests and {row['impacts_per_cycle']:.0f} impacts per cycle")
    out = dict(atlas=str(atlas), job=str(JOB), cells=int(regime.size), before=dict(before),
               undecided_before=len(rows), after=dict(after), seconds=seconds, rows=rows)
    return out


def strip(atlas: Path, box_A_h: tuple[float, float] = STRIP_A_H,
          box_A_v: tuple[float, float] = STRIP_A_V) -> dict[str, Any]:
    import xarray as xr

    from rocksweep.regimes import REGIME_NAMES

    with xr.open_dataset(atlas) as ds:
        cells = ds.sel(A_h=slice(*box_A_h), A_v=slice(*box_A_v)).load()
    names = np.array([REGIME_NAMES[int(code)] for code in cells.regime.values.ravel()])
    by_regime = collections.Counter(names.tolist())
    print(f"{atlas.name}: the box A_h {box_A_h[0]:g}-{box_A_h[1]:g}, A_v {box_A_v[0]:g}-{box_A_v[1]:g} "
          f"({names.size} cells): " + ", ".join(f"{k} {v}" for k, v in by_regime.most_common()))
    chaotic = names == "chaotic"
    out: dict[str, Any] = dict(atlas=str(atlas), box=dict(A_h=box_A_h, A_v=box_A_v), by_regime=dict(by_regime))
    if chaotic.any():
        h, v = np.meshgrid(cells.A_h.values, cells.A_v.values, indexing="ij")
        pick = {name: cells[name].transpose("A_h", "A_v").values.ravel()[chaotic]
                for name in ("bands", "lyapunov", "zero_one_K", "zero_one_K_bands")}
        bands = collections.Counter(int(b) for b in pick["bands"])
        out.update(chaotic=int(chaotic.sum()), bands=dict(bands),
                   A_h=(float(h.ravel()[chaotic].min()), float(h.ravel()[chaotic].max())),
                   A_v=(float(v.ravel()[chaotic].min()), float(v.ravel()[chaotic].max())),
                   **{name: (float(np.nanmin(pick[name])), float(np.nanmax(pick[name])))
                      for name in ("lyapunov", "zero_one_K", "zero_one_K_bands")})
        print(f"chaotic: {out['chaotic']} cells within A_h {out['A_h'][0]:g}-{out['A_h'][1]:g}, A_v "
              f"{out['A_v'][0]:g}-{out['A_v'][1]:g}; by bands: "
              + ", ".join(f"{n} bands {k}" if n else f"whole sequence {k}" for n, k in sorted(bands.items()))
              + f"; exponent {out['lyapunov'][0]:+.3f} to {out['lyapunov'][1]:+.3f}, K on the whole "
              f"{out['zero_one_K'][0]:.2f} to {out['zero_one_K'][1]:.2f}, on every n-th point "
              f"{out['zero_one_K_bands'][0]:.2f} to {out['zero_one_K_bands'][1]:.2f}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=lambda **kw: argparse.ArgumentParser(allow_abbrev=False, **kw))
    sub.add_parser("evidence", help="the strip's cell over growing windows")
    p = sub.add_parser("recount", help="rerun the undecided cells of an atlas")
    p.add_argument("atlas", type=Path)
    p = sub.add_parser("strip", help="the strip's cells as the atlas labelled them (reads the atlas only)")
    p.add_argument("atlas", type=Path)
    p.add_argument("--A_h", type=float, nargs=2, default=STRIP_A_H, metavar=("LOW", "HIGH"),
                   help=f"the box's A_h range (default: the strip's, {STRIP_A_H[0]:g} {STRIP_A_H[1]:g})")
    p.add_argument("--A_v", type=float, nargs=2, default=STRIP_A_V, metavar=("LOW", "HIGH"),
                   help=f"the box's A_v range (default: the strip's, {STRIP_A_V[0]:g} {STRIP_A_V[1]:g})")
    args = parser.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.command == "evidence":
        result, name = evidence(), "undecided_strip_evidence.json"
    elif args.command == "strip":
        result = strip(args.atlas, tuple(args.A_h), tuple(args.A_v))
        default_box = tuple(args.A_h) == STRIP_A_H and tuple(args.A_v) == STRIP_A_V
        name = "undecided_strip_atlas.json" if default_box else "undecided_strip_atlas_box.json"
    else:
        result, name = recount(args.atlas), "undecided_recount.json"
    (RESULTS / name).write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"\nwrote {RESULTS / name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
