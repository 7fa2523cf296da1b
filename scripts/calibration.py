#!/usr/bin/env python
"""Recompute the numbers behind the classifier's and the attractor rules' thresholds (docs/calibration.md).

    python scripts/calibration.py [--quick]

Each section prints the figures one threshold rests on: the cells or sequences, what was measured
on them, and the threshold beside them. Everything goes through package functions
(``classify_cell``, ``simulate``, ``rocksweep.analysis.indicators``, ``rocksweep.analysis.attractors``);
the figures are also written to benchmarks/results/calibration.json (``--quick``, fewer seeds, cells
and starts, a check that the script runs and not the doc's record, and ``--only``: to
calibration_partial.json).

Units as everywhere in rocksweep (docs/model.md): Theta = theta/psi, tau = p t, strobe distances
in the max norm of (Theta, Theta'/Omega), exponents per unit tau; B/H = 1/4, Omega = 15.708,
e = 0.912 unless a cell says otherwise, every run from rest unless a start is given.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep import ClassifySettings, attractors, classify_cell, simulate  # noqa: E402
from rocksweep.analysis import attractors as attractor_rules  # noqa: E402
from rocksweep.analysis import periodic  # noqa: E402
from rocksweep.analysis.attractors import cloud_overlap, cycle_distance  # noqa: E402
from rocksweep.analysis.indicators import BAND_FRACTION, band_period, zero_one_test  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
OMEGA = 15.708
DEFAULTS = ClassifySettings()
# the paper's protocol over the default window, no early stop and no window extension: the
# thresholds act on exactly this window's values
FULL = ClassifySettings(early_stop=False, max_window=0.0)
N = 500   # strobe points of the default window at Omega = 15.708


def cell_name(cell: dict[str, float]) -> str:
    return "(" + ", ".join(f"{k} = {v:g}" for k, v in cell.items()) + ")"


def strobe_points(c: Any) -> np.ndarray:
    return np.column_stack([c.strobe_theta, c.strobe_dtheta / OMEGA])


# --- sequences of known type ---------------------------------------------------------------------

def logistic(x: float, r: float = 4.0, size: int = N, skip: int = 100) -> np.ndarray:
    out = np.empty(size + skip)
    for i in range(out.size):
        x = r * x * (1.0 - x)
        out[i] = x
    return out[skip:]


def standard_map(x: float, p: float, kick: float, size: int = N, skip: int = 100) -> np.ndarray:
    """Chirikov's map, observed through sin x (smooth on the torus)."""
    out = np.empty(size + skip)
    for i in range(out.size):
        p += kick * math.sin(x)
        x += p
        out[i] = math.sin(x)
    return out[skip:]


def zero_one_sequences(quick: bool) -> dict[str, Any]:
    print("## The 0-1 test on sequences of known type (500 points)\n")
    rng = np.random.default_rng(7)
    draws = 4 if quick else 10
    chaotic = {"logistic map r = 4": [zero_one_test(logistic(rng.uniform(0.01, 0.99))) for _ in range(draws)],
               "standard map K = 6 (chaotic sea)": [zero_one_test(standard_map(*rng.uniform(0, 2 * math.pi, 2), 6.0))
                                                    for _ in range(draws)]}
    k = np.arange(N)
    rotations, tori = [], []
    for _ in range(draws):
        turn = 2.0 * math.pi * (rng.random() + rng.uniform(0.02, 0.48) * k)
        rotations.append(zero_one_test(np.cos(turn) + 0.3 * np.cos(2.0 * turn)))
        tori.append(zero_one_test(standard_map(*rng.uniform(0, 2 * math.pi, 2), 0.3)))
    for omega in ((math.sqrt(5.0) - 1.0) / 2.0, math.sqrt(2.0) - 1.0):
        rotations.append(zero_one_test(np.cos(2.0 * math.pi * (0.1 + omega * k))))
    regular = {"circle rotations": rotations, "standard map K = 0.3 (KAM tori)": tori}
    for name, values in chaotic.items():
        print(f"- {name}, {len(values)} starts: K {min(values):.3f}-{max(values):.3f}")
    for name, values in regular.items():
        print(f"- {name}, {len(values)} sequences: K {min(values):.3f}-{max(values):.3f}")
    print(f"thresholds: zero_one_chaotic = {DEFAULTS.zero_one_chaotic}, zero_one_regular = "
          f"{DEFAULTS.zero_one_regular}\n")
    return dict(chaotic={k: v for k, v in chaotic.items()}, regular={k: v for k, v in regular.items()})


# --- period_tol: the repeat residual of converged orbits ----------------------------------------

PERIODIC_CELLS = (dict(A_h=3.0, A_v=0.0, e=0.912), dict(A_h=3.0, A_v=1.7, e=0.912), dict(A_h=5.0, A_v=0.0, e=0.912))


def period_tolerance(quick: bool) -> dict[str, Any]:
    print("## period_tol: the repeat residual of converged periodic orbits (full protocol, default window)\n")
    print("| cell | label | period | mode | residual rtol 1e-10 | residual rtol 1e-12 |")
    print("| --- | --- | --- | --- | --- | --- |")
    rows = []
    for cell in PERIODIC_CELLS:
        c = classify_cell(FULL, Omega=OMEGA, **cell)
        tight = classify_cell(FULL, Omega=OMEGA, rtol=1e-12, atol=1e-14, **cell)
        rows.append(dict(cell=cell, regime=c.regime, period=c.period, mode=c.mode, residual=c.repeat_distance,
                         residual_tight=tight.repeat_distance))
        print(f"| {cell_name(cell)} | {c.regime} | {c.period} | {c.mode} | {c.repeat_distance:.1e} | "
              f"{tight.repeat_distance:.1e} |")
    # the island chain at e = 1: start on the (1, 3) orbit of e = 0.99, then take e = 1
    near = simulate(A_h=5.0, A_v=0.0, e=0.99, Omega=OMEGA, t_end=2000.0, strobe_from=1990.0)
    island = classify_cell(FULL, A_h=5.0, A_v=0.0, e=1.0, Omega=OMEGA, theta0=float(near.strobe_theta[-1]),
                           dtheta0=float(near.strobe_dtheta[-1]))
    points = strobe_points(island)
    third = float(np.max(np.abs(points[3:] - points[:-3])))
    print(f"\nThe island chain around the elliptic (1, 3) orbit at A_h = 5, e = 1 (start: the (1, 3) orbit of "
          f"e = 0.99): {island.regime}; closest return over lags 1..{FULL.max_period} "
          f"{island.repeat_distance:.1e}, at lag 3 {third:.1e}")
    print(f"threshold: period_tol = {DEFAULTS.period_tol:g}\n")
    return dict(cells=rows, island_chain=dict(regime=island.regime, closest_return=island.repeat_distance,
                                              lag_3=third))


# --- converging_tol, converging_ratio: the slow period-8 cell ------------------------------------

def converging(quick: bool) -> dict[str, Any]:
    cell = dict(A_h=3.0, A_v=2.3, e=0.912)
    print(f"## converging_tol, converging_ratio: the slow period-8 cell {cell_name(cell)}\n")
    c = classify_cell(FULL, Omega=OMEGA, **cell)
    points = strobe_points(c)
    residual = np.max(np.abs(points[8:] - points[:-8]), axis=1)
    quarter = residual.size // 4
    first, last = float(residual[:quarter].max()), float(residual[-quarter:].max())
    newton = classify_cell(Omega=OMEGA, **cell)
    print(f"- full protocol: {c.regime}, period {c.period} ({c.reason}); window exponent {c.lyapunov:+.3f} ± "
          f"{c.lyapunov_stderr:.3f} per tau")
    print(f"- residual at lag 8, largest over the first quarter of the window {first:.1e}, over the last "
          f"{last:.1e} (ratio {last / first:.2f}); largest over the window {residual.max():.1e}")
    print(f"- with the early stop: {newton.regime} P{newton.period}, Floquet exponent {newton.lyapunov:+.4f} per tau")
    print(f"thresholds: converging_tol = {DEFAULTS.converging_tol:g}, converging_ratio = {DEFAULTS.converging_ratio:g}, "
          f"period_tol = {DEFAULTS.period_tol:g}\n")
    return dict(cell=cell, regime=c.regime, period=c.period, reason=c.reason, lyapunov=c.lyapunov,
                stderr=c.lyapunov_stderr, first_quarter=first, last_quarter=last, largest=float(residual.max()),
                floquet_exponent=newton.lyapunov)


# --- the exponent and K on rocking cells ---------------------------------------------------------

QUASI_PERIODIC_CELLS = (
    dict(A_h=0.0, A_v=0.0, e=1.0, theta0=0.1), dict(A_h=0.0, A_v=0.0, e=1.0, theta0=0.3),
    dict(A_h=0.0, A_v=0.0, e=1.0, theta0=0.5), dict(A_h=0.0, A_v=0.0, e=1.0, theta0=0.7),
    dict(A_h=0.2, A_v=0.0, e=1.0, theta0=0.3), dict(A_h=0.2, A_v=0.0, e=1.0, theta0=0.5),
    # two incommensurate excitation frequencies, damped: a torus with a contracting direction
    dict(A_h=3.0, A_v=1.0, e=0.912, Omega_v=OMEGA * 1.6180339887),
)
CHAOTIC_CELLS = (
    dict(A_h=4.0, A_v=2.8, e=0.912), dict(A_h=4.0, A_v=2.9, e=0.912), dict(A_h=3.0, A_v=0.0, e=1.0),
)
# horizontal forcing at e = 1: area-preserving, chaotic seas with islands (sticky orbits)
UNDAMPED_A_H = tuple(np.round(np.arange(1.0, 4.45, 0.1), 2))


def rocking_cells(quick: bool) -> dict[str, Any]:
    print("## The exponent and the 0-1 test on rocking cells (full protocol, default window 600-800)\n")
    print("| cell | label | exponent (per tau) | K on Theta^2 | K on Theta |")
    print("| --- | --- | --- | --- | --- |")
    undamped = UNDAMPED_A_H[::3] if quick else UNDAMPED_A_H
    cells = list(QUASI_PERIODIC_CELLS) + list(CHAOTIC_CELLS) + [dict(A_h=float(a), A_v=0.0, e=1.0) for a in undamped
                                                                if float(a) != 3.0]
    rows = []
    for cell in cells:
        c = classify_cell(FULL, Omega=OMEGA, **cell)
        theta = np.asarray(c.strobe_theta)
        k_theta = zero_one_test(theta) if theta.size >= 100 else math.nan
        rows.append(dict(cell=cell, regime=c.regime, lyapunov=c.lyapunov, stderr=c.lyapunov_stderr,
                         K=c.zero_one_K, K_theta=k_theta))
        print(f"| {cell_name(cell)} | {c.regime} | {c.lyapunov:+.4f} ± {c.lyapunov_stderr:.4f} | "
              f"{c.zero_one_K:.3f} | {k_theta:.3f} |")
    quasi = [r for r in rows if r["regime"] == "quasi_periodic"]
    chaos = [r for r in rows if r["regime"] == "chaotic"]
    summary: dict[str, Any] = {}
    if quasi:
        single = [r for r in quasi if "Omega_v" not in r["cell"]]
        summary.update(quasi_max_abs_lyapunov=max(abs(r["lyapunov"]) for r in single),
                       quasi_max_K=max(r["K"] for r in quasi))
        free = [abs(r["lyapunov"]) for r in quasi if r["cell"]["A_h"] == 0.0]
        print(f"\nquasi-periodic cells ({len(quasi)}): K <= {summary['quasi_max_K']:.3f}; under one excitation "
              f"frequency ({len(single)}) |exponent| <= {summary['quasi_max_abs_lyapunov']:.4f} per tau (free rocking: "
              f"{min(free):.4f}-{max(free):.4f})")
    if chaos:
        summary.update(chaotic_min_K=min(r["K"] for r in chaos), chaotic_min_K_theta=min(r["K_theta"] for r in chaos),
                       chaotic_lyapunov=(min(r["lyapunov"] for r in chaos), max(r["lyapunov"] for r in chaos)))
        low = min(chaos, key=lambda r: r["K"])
        summary["chaotic_lowest_K_cell"] = low["cell"]
        print(f"chaotic cells ({len(chaos)}): K on Theta^2 >= {summary['chaotic_min_K']:.3f}, K on Theta down to "
              f"{summary['chaotic_min_K_theta']:.3f}; exponents {summary['chaotic_lyapunov'][0]:.3f}-"
              f"{summary['chaotic_lyapunov'][1]:.3f} per tau; lowest K at {cell_name(low['cell'])}")
    unclear = [r for r in rows if r["regime"] == "undecided"]
    if unclear:
        print(f"undecided cells ({len(unclear)}): " + "; ".join(
            f"{cell_name(r['cell'])} exponent {r['lyapunov']:+.3f} ± {r['stderr']:.3f}, K {r['K']:.2f}" for r in unclear))
    window = DEFAULTS.window
    linear = math.log(DEFAULTS.t_end / DEFAULTS.transient) / window
    print(f"linear growth of a tangent vector (|dx| ~ tau) read as an exponent over {DEFAULTS.transient:g}-"
          f"{DEFAULTS.t_end:g}: ln({DEFAULTS.t_end:g}/{DEFAULTS.transient:g})/{window:g} = {linear:.4f} per tau")
    print(f"thresholds: lyapunov_floor = {DEFAULTS.lyapunov_floor:g}, lyapunov_zero_max = {DEFAULTS.lyapunov_zero_max:g}, "
          f"lyapunov_sigmas = {DEFAULTS.lyapunov_sigmas:g}\n")
    return dict(cells=rows, linear_growth=linear, **summary)


# --- BAND_FRACTION -------------------------------------------------------------------------------

def bands(quick: bool) -> dict[str, Any]:
    print("## BAND_FRACTION: how close a banded chaotic sequence comes back after n samples\n")
    out: dict[str, Any] = {}
    for r in (3.58, 3.59):
        n, ratio = band_period(logistic(0.3, r=r, skip=1000), 64)
        out[f"logistic r = {r}"] = dict(bands=n, ratio=ratio)
        print(f"- logistic map r = {r}: band lag {n}, D(n)/extent {ratio:.3f}")
    n, ratio = band_period(logistic(0.3), 64)
    out["logistic r = 4"] = dict(bands=n, ratio=ratio)
    print(f"- logistic map r = 4 (one band): band lag {n}")
    strip = dict(A_h=4.4, A_v=0.9, e=0.912)
    r = simulate(Omega=OMEGA, t_end=DEFAULTS.transient + 800.0, strobe_from=DEFAULTS.transient, **strip)
    n, ratio = band_period(np.column_stack([r.strobe_theta, r.strobe_dtheta / OMEGA]), 64)
    out["strip"] = dict(cell=strip, bands=n, ratio=ratio)
    print(f"- the rocking strip {cell_name(strip)} over 600-1400: band lag {n}, D(n)/extent {ratio:.3f}")
    decided = classify_cell(Omega=OMEGA, **strip)
    out["strip_label"] = dict(regime=decided.regime, bands=decided.bands, window=decided.window, K=decided.zero_one_K,
                              K_bands=decided.zero_one_K_bands)
    print(f"- the same cell by classify_cell (window extension up to max_window = {DEFAULTS.max_window:g}): "
          f"{decided.regime}, {decided.bands} bands, decided over {decided.window:g} tau; K {decided.zero_one_K:.3f}, "
          f"K on every {decided.bands}th point {decided.zero_one_K_bands:.3f}")
    print(f"threshold: BAND_FRACTION = {BAND_FRACTION}\n")
    return out


# --- the attractor rules -------------------------------------------------------------------------

def attractor_rules_numbers(quick: bool) -> dict[str, Any]:
    print("## SAME_CYCLE_TOL, CLOUD_FACTOR, CLOUD_SIZES: the attractor rules\n")
    out: dict[str, Any] = {}
    at_5 = attractors(n=10 if quick else 25, seed=0, A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA)
    fig_18 = attractors(n=8 if quick else 16, seed=0, box=((-0.01, 0.01), (-0.05, 0.05)),
                        A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA)
    for name, found in (("A_h = 5, A_v = 0", at_5), ("A_h = 3, A_v = 2.3", fig_18)):
        cycles = [a for a in found.attractors if a.regime == "periodic"]
        residuals = [a.repeat_distance for a in cycles]
        gaps = [(p.period, q.period, cycle_distance(p.points, q.points, OMEGA))
                for i, p in enumerate(cycles) for q in cycles[i + 1:]]
        listing = ", ".join(f"P{a.period} x{a.count} ({'Newton' if a.confirmed else 'window'} residual "
                            f"{a.repeat_distance:.0e})" for a in cycles)
        print(f"- {name}, {len(found.attractor_id)} starts: {listing}")
        if gaps:
            print("  Hausdorff distances between distinct cycles: "
                  + ", ".join(f"P{p}-P{q} {d:.3f}" for p, q, d in gaps))
        out[name] = dict(cycles=[(a.period, a.count, a.confirmed, a.repeat_distance) for a in cycles],
                         distances=gaps, largest_residual=max(residuals) if residuals else math.nan)
    # clouds of one chaotic attractor from different starts, at (4, 2.8)
    chaotic = dict(A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA)
    starts = [(0.0, 0.0), (0.05, -0.2), (-0.05, 0.2), (0.08, 0.4), (-0.08, -0.4), (0.02, 0.1)]
    clouds = []
    for theta0, dtheta0 in (starts[:3] if quick else starts):
        c = classify_cell(theta0=theta0, dtheta0=dtheta0, **chaotic)
        if c.regime == "chaotic":
            clouds.append(np.column_stack([c.strobe_theta, c.strobe_dtheta]))
    same = [cloud_overlap(a, b, OMEGA) for i, a in enumerate(clouds) for b in clouds[i + 1:]]
    shifted = cloud_overlap(clouds[1] + np.array([0.05, 0.0]), clouds[0], OMEGA)
    spread = float(np.std(clouds[0][:, 0]))
    other_cells = [a.points for a in fig_18.find("chaotic")]
    across = [cloud_overlap(p, clouds[0], OMEGA) for p in other_cells]
    print(f"- {len(clouds)} chaotic runs of (4, 2.8) from different starts, {len(same)} pairs: overlap ratio "
          f"{min(same):.2f}-{max(same):.2f}")
    print(f"- the same cloud shifted by 0.05 in Theta ({0.05 / spread:.1f} of its standard deviation {spread:.3f}): "
          f"{shifted:.2f}")
    if across:
        print(f"- the chaos of (3, 2.3) against that of (4, 2.8): {', '.join(f'{v:.2f}' for v in across)}")
    grouped = attractors(initial_conditions=starts[:3] if quick else starts, **chaotic)
    print(f"- the same starts grouped by ``attractors`` (pooled cloud): {len(grouped.attractors)} attractor(s), "
          + ", ".join(f"{a.regime} x{a.count}" for a in grouped.attractors))
    out["grouped_six"] = [(a.regime, a.count) for a in grouped.attractors]
    fig_18_clouds = [a.points for a in fig_18.find("chaotic")]
    chaos_18 = [(a.count, a.lyapunov) for a in fig_18.find("chaotic")]
    print(f"- A_h = 3, A_v = 2.3: {sum(c for c, _ in chaos_18)} chaotic runs in {len(chaos_18)} group(s)")
    print(f"thresholds: SAME_CYCLE_TOL = {attractor_rules.SAME_CYCLE_TOL:g}, CLOUD_FACTOR = "
          f"{attractor_rules.CLOUD_FACTOR:g}, CLOUD_SIZES = {attractor_rules.CLOUD_SIZES:g}\n")
    out.update(same_attractor=same, shifted=shifted, shift_in_spreads=0.05 / spread, across_cells=across,
               fig_18_chaotic_groups=len(fig_18_clouds))
    return out


# --- periodic.py: what the confirmed orbits show ---------------------------------------------------

CONFIRMED_CELLS = (dict(A_h=3.0, A_v=0.0, e=0.912), dict(A_h=3.0, A_v=1.7, e=0.912), dict(A_h=5.0, A_v=0.0, e=0.912),
                   dict(A_h=3.0, A_v=2.3, e=0.912), dict(A_h=8.5, A_v=0.0, e=0.912))


def confirmed_orbits(quick: bool) -> dict[str, Any]:
    print("## NEWTON_TOL, MULTIPLIER_MARGIN, the grazing margins: the orbits the early stop confirms\n")
    print("| cell | period | Newton steps | residual | largest multiplier modulus | exponent (per tau) | "
          "slowest impact (dTheta/dtau) | lowest turn without impact (Theta) | least N/(M g) |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for cell in CONFIRMED_CELLS:
        c = classify_cell(Omega=OMEGA, **cell)
        orbit = c.orbit
        if orbit is None:
            print(f"| {cell_name(cell)} | no confirmed orbit ({c.regime}, {c.reason}) | | | | | | | |")
            continue
        largest = float(np.max(np.abs(orbit.multipliers)))
        rows.append(dict(cell=cell, period=orbit.period, iterations=orbit.newton_iterations, residual=orbit.residual,
                         largest_modulus=largest, exponent=orbit.exponent, min_impact_speed=orbit.min_impact_speed,
                         min_turning_height=orbit.min_turning_height, min_normal_force=orbit.min_normal_force))
        print(f"| {cell_name(cell)} | {orbit.period} | {orbit.newton_iterations} | {orbit.residual:.1e} | "
              f"{largest:.4f} | {orbit.exponent:+.4f} | {orbit.min_impact_speed:.3g} | {orbit.min_turning_height:.3g} | "
              f"{orbit.min_normal_force:.3g} |")
    print(f"thresholds: NEWTON_TOL = {periodic.NEWTON_TOL:g}, MULTIPLIER_MARGIN = {periodic.MULTIPLIER_MARGIN:g} "
          f"(|mu| <= {1 - periodic.MULTIPLIER_MARGIN:g}), candidate_tol = {DEFAULTS.candidate_tol:g}, GRAZING_SPEED = "
          f"{periodic.GRAZING_SPEED:g}, GRAZING_HEIGHT = {periodic.GRAZING_HEIGHT:g}, NORMAL_MARGIN = "
          f"{periodic.NORMAL_MARGIN:g}\n")
    return dict(orbits=rows)


SECTIONS: dict[str, Callable[[bool], dict[str, Any]]] = dict(
    zero_one_sequences=zero_one_sequences, period_tol=period_tolerance, converging=converging,
    rocking_cells=rocking_cells, bands=bands, attractor_rules=attractor_rules_numbers,
    confirmed_orbits=confirmed_orbits)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="fewer seeds, cells and starts (a check, not for the doc)")
    parser.add_argument("--only", default=None, help=f"comma-separated sections ({', '.join(SECTIONS)})")
    parser.add_argument("--out", type=Path, default=None,
                        help="the JSON file (default: benchmarks/results/calibration.json for a full run, "
                             "calibration_partial.json beside it otherwise)")
    args = parser.parse_args(argv)
    names = list(SECTIONS) if args.only is None else args.only.split(",")
    unknown = [name for name in names if name not in SECTIONS]
    if unknown:
        parser.error(f"unknown section {unknown[0]!r} (known: {', '.join(SECTIONS)})")
    started = time.time()
    out: dict[str, Any] = dict(quick=args.quick)
    for name in names:
        out[name] = SECTIONS[name](args.quick)
    out["seconds"] = time.time() - started
    # only the full run of every section is the record; a partial or quick run goes beside it
    partial = args.quick or args.only is not None
    path = args.out or RESULTS / ("calibration_partial.json" if partial else "calibration.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=lambda v: float(v) if np.isscalar(v) else str(v)) + "\n")
    print(f"{out['seconds']:.0f} s; wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
