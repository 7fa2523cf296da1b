"""What each part of the Taylor kernel's loop costs: the kernel with one part cut out, timed beside
the kernel as it is, interleaved in one process.

    python benchmarks/kernel_ablation.py [--rounds 12] [--out DIR]

Each variant is the kernel loop's three files (``rocksweep/kernel/loop.py``, ``records.py``,
``paper.py``) with one block of source replaced (the replacements are the ``VARIANTS`` table below,
each naming the file that holds its block; each must match exactly once, or, marked ``EVERY``, at
least twice, so a kernel edit that moves the block makes this script fail rather than time
something else). One variant cuts nothing: the loop's functions compiled with numba's reference
counting, to show what leaving it out (``_nrt=False``) buys. The variants are compiled from a
temporary folder as modules of their own (numba cache off; ``kernel_copy``, which
``step_count.py`` uses too), then every round times each of them once per cell (CPU seconds,
``time.process_time``); the fastest round is kept. A cut variant no
longer computes what it cut (the normal-force extremes, say): only its time is of interest, and
its answers are not checked.

Printed and written (``kernel_ablation.json``): per cell and variant, CPU time, ns per step, and
the share of the kernel's time the cut part accounts for (for the reference-counting variant, its
time against the kernel's).
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep.cell import cell_run, parameter_vector  # noqa: E402

PSI = math.atan(0.25)
OMEGA = 15.708
SCAN = """    if not contact.step_needs_scan(m.normal_start, m.friction_start, s.normal_end, s.friction_end, span,"""
SERIES_SCREEN = "        if contact.series_clears_step(force_poly, s.x_stop, force_extremes):\n"
LOW_SCREEN = "        if (not contact.ends_near_extremes(m.normal_start, m.friction_start, s.normal_end, s.friction_end,\n"
NEAR_CHECK = "(not contact.ends_near_extremes("
LOW_ORDERS = "np.zeros((2, contact.LOW_ORDERS + 1))"
CURVATURE = "    if taylor_step:\n        # the bounds only decide"
SERIES_SCAN = "        x_lost = contact.scan_step(force_poly, m.tau, h, s.x_stop, side, par,"
PEAK = """        if s.peak_inside:
            x_peak"""
NO_REFCOUNT = "@njit(cache=False, _nrt=False)"
EVERY = "every"  # a replacement made wherever its block stands (at least twice), not exactly once
# a cut: (file of rocksweep/kernel/, old block, new block[, EVERY])
VARIANTS = {
    "kernel": [],
    "no contact scan (screen and scan cut)": [("loop.py", SCAN,
                                               SCAN.replace("if not contact", "if True or not contact"))],
    # not cuts: every step the curvature screen keeps has its series built (no low-order screen), and
    # every step the series screen would clear sampled (no series screen); the low-order screen to
    # orders 3 and 5 (the kernel's: contact.LOW_ORDERS)
    "without the low-order screen": [("loop.py", LOW_SCREEN, LOW_SCREEN.replace("if (not", "if False and (not"))],
    # the low-order screen on every step the curvature screen keeps, not only where no end is at an extreme
    # ("not 0 *": the condition's other operand left alone; at c6dd236 this read "(True or not", which
    # by precedence returned on every step the curvature screen keeps: BENCHMARKS.md, "The low-order screen")
    "the low-order screen without its ends check": [("loop.py", NEAR_CHECK, "(not 0 * contact.ends_near_extremes(")],
    "without the series screen": [("loop.py", SERIES_SCREEN,
                                   SERIES_SCREEN.replace("if contact", "if False and contact"))],
    "the low-order screen to order 3": [("loop.py", LOW_ORDERS, LOW_ORDERS.replace("contact.LOW_ORDERS", "3"))],
    "the low-order screen to order 5": [("loop.py", LOW_ORDERS, LOW_ORDERS.replace("contact.LOW_ORDERS", "5"))],
    # not a cut: a Taylor step's curvature screen from ``contact.force_curvature_bounds`` (DOP853's, with
    # |sin phi cos phi| <= 1/2), not from the run's coefficients with the angle bounded on the step
    "the curvature screen with the global angle bounds": [("loop.py", CURVATURE, CURVATURE.replace("if taylor_step", "if False"))],
    # the scan of a built force series cut (the series and its screens left): what sampling and refining cost
    "no scan of the force series": [("loop.py", SERIES_SCAN, SERIES_SCAN.replace("x_lost = contact", "x_lost = -1.0 if True else contact"))],
    "no peak search (max |Theta| inside a step)": [("loop.py", PEAK, PEAK.replace("if s.peak_inside", "if False"))],
    # not a cut: the loop's functions compiled with numba's reference counting, its default
    "with reference counting (numba's default)": [("loop.py", NO_REFCOUNT, "@njit(cache=False)", EVERY),
                                                  ("records.py", NO_REFCOUNT, "@njit(cache=False)"),
                                                  ("paper.py", NO_REFCOUNT, "@njit(cache=False)", EVERY)],
}
# Not timed: the kernel with counts in n_rhs (which the Taylor method otherwise uses only for the
# brief excursions' polynomials, left uncounted here): the Taylor steps the curvature screen keeps,
UNCOUNTED = ("loop.py", "    r.n_rhs += 2\n", "")
KEPT = [("loop.py", LOW_SCREEN, "        r.n_rhs += 1\n" + LOW_SCREEN), UNCOUNTED]
# ... those of them the low-order screen does not clear, which build the force series,
SCANNED = "        taylor.force_series(series_rows, side, par, run.order, h, force_poly)\n"
COUNTING = [("loop.py", SCANNED, "        r.n_rhs += 1\n" + SCANNED), UNCOUNTED]
# ... and those of them the series screen does not clear either, which are sampled
SAMPLED = [("loop.py", SERIES_SCREEN, SERIES_SCREEN + "            r.n_rhs -= 1\n")] + COUNTING
COUNTS = {"kept": KEPT, "counting": COUNTING, "sampled": SAMPLED}
KERNEL = ROOT / "rocksweep" / "kernel"
# the files of rocksweep/kernel/ a copy of the loop is made of, each importing the others' copies
LOOP_FILES = ("records", "paper", "loop")
# name -> (A_h, A_v, e, theta0, dtheta0, t_end)
CELLS = {
    "(1,1) orbit (3, 0)": (3.0, 0.0, 0.912, 0.0, 0.1, 800.0),
    "headline (3, 2.3)": (3.0, 2.3, 0.912, 0.0, 0.1, 800.0),
    "free rocking, Theta0 = 0.5": (0.0, 0.0, 1.0, 0.5, 0.0, 105.5),
}


def _redirect_imports(text: str, copies: dict[str, str]) -> str:
    """The source with its imports of the kernel modules in ``copies`` pointed at their copies."""
    for stem, copy in copies.items():
        text = text.replace(f"from rocksweep.kernel.{stem} import", f"from {copy} import")

    def split(match: re.Match) -> str:
        names = [name.strip() for name in match.group(1).split(",")]
        kept = [name for name in names if name not in copies]
        lines = [f"from rocksweep.kernel import {', '.join(kept)}"] if kept else []
        return "\n".join(lines + [f"import {copies[name]} as {name}" for name in names if name in copies])

    return re.sub(r"^from rocksweep\.kernel import ([\w, ]+)$", split, text, flags=re.MULTILINE)


def kernel_copy(folder: Path, name: str, cuts: list[tuple], others: dict[str, str] | None = None):
    """Import a copy of the kernel loop with ``cuts`` made, compiled afresh (numba cache off).

    The loop's files (LOOP_FILES of rocksweep/kernel/) are written into ``folder`` as modules of their
    own, ``{name}_records``, ``{name}_paper`` and ``{name}`` (the loop), importing one another's
    copies; ``others`` maps further kernel modules to copies the caller wrote there (``step_count``'s
    taylor.py). A cut is (file, old, new) made exactly once in that file, or (file, old, new, EVERY)
    wherever it stands, at least twice; a block that is not there stops the script. Returns the
    loop's module."""
    copies = {stem: f"{name}_{stem}" for stem in LOOP_FILES if stem != "loop"} | {"loop": name} | (others or {})
    unknown = {cut[0] for cut in cuts} - {f"{stem}.py" for stem in LOOP_FILES}
    if unknown:
        raise SystemExit(f"{name}: a cut names {sorted(unknown)}, not one of the loop's files {LOOP_FILES}")
    for stem in LOOP_FILES:
        text = (KERNEL / f"{stem}.py").read_text().replace("cache=True", "cache=False")
        for file, old, new, *where in cuts:
            if file != f"{stem}.py":
                continue
            if (text.count(old) < 2) if where == [EVERY] else (text.count(old) != 1):
                raise SystemExit(f"{name}: its block is not in {file} "
                                 f"{'twice or more' if where else 'exactly once'}: {old[:60]!r}")
            text = text.replace(old, new)
        (folder / f"{copies[stem]}.py").write_text(_redirect_imports(text, copies))
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def build(folder: Path) -> dict:
    return {name: kernel_copy(folder, f"kernel_variant_{i}", cuts)
            for i, (name, cuts) in enumerate(list(VARIANTS.items()) + list(COUNTS.items()))}


def run(module, cell) -> np.void:
    A_h, A_v, e, theta0, dtheta0, t_end = cell
    par = parameter_vector(A_h, A_v, e, OMEGA, OMEGA, 0.0, 0.0, PSI)
    strobes = np.arange(0.75 * t_end, t_end, 2 * math.pi / OMEGA)
    _, record = cell_run(par, method="taylor", rtol=1e-10, atol=1e-12).from_state(
        0.0, (theta0, dtheta0), t_end, strobes=strobes, lyapunov_from=0.75 * t_end, kernel_function=module.simulate_cell)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        modules = build(Path(tmp))
        rows = []
        for cell_name, cell in CELLS.items():
            if "counting" in modules:
                keeper, counter, sampler = (modules.pop(name) for name in COUNTS)
            kept = int(run(keeper, cell)["n_rhs"])
            scans = int(run(counter, cell)["n_rhs"])
            sampled = int(run(sampler, cell)["n_rhs"])
            for module in modules.values():
                run(module, cell)  # compile
            best = {name: math.inf for name in modules}
            for _ in range(args.rounds):
                for name, module in modules.items():
                    start = time.process_time()
                    run(module, cell)
                    best[name] = min(best[name], time.process_time() - start)
            steps = int(run(modules["kernel"], cell)["n_steps"])
            print(f"{cell_name}: {steps} steps, {kept} of them kept by the curvature screen, {kept - scans} of "
                  f"those cleared by the low-order screen, {scans} with the force series built, {sampled} of those "
                  f"sampled (not cleared by the series' bounds)", flush=True)
            for name, seconds in best.items():
                share = 1.0 - seconds / best["kernel"]
                rows.append(dict(cell=cell_name, variant=name, seconds=seconds, steps=steps, kept_steps=kept,
                                 cleared_by_low_orders=kept - scans, scanned_steps=scans,
                                 sampled_steps=sampled,
                                 ns_per_step=seconds / steps * 1e9, share_of_kernel=share))
                note = ("" if name == "kernel" else f"  (the cut part: {share * 100:.0f} % of the kernel's time)"
                        if share >= 0.0 else f"  ({seconds / best['kernel']:.2f}x the kernel's time)")
                print(f"  {name:52} {seconds * 1e3:8.2f} ms  {seconds / steps * 1e9:6.0f} ns/step" + note)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "kernel_ablation.json").write_text(json.dumps(dict(rounds=args.rounds, rows=rows), indent=1))
    print(f"wrote {args.out / 'kernel_ablation.json'}")


if __name__ == "__main__":
    main()
