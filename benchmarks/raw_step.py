"""The raw Taylor step beside heyoka.py's, and what each kernel spends around its steps.

    python benchmarks/raw_step.py [--base REV] [--rtol 1e-10] [--rounds 7] [--repeats 4000] [--out DIR]

On one smooth segment of each cell (from the first impact after tau = 600 to the next: the block
rocks on one pivot, no event inside), timed interleaved in one process, each round timing every
item once, the fastest round kept (CPU seconds, ``time.process_time``):

- **ours**: the kernel's raw step, ``taylor.series`` and ``taylor.to_polynomial`` at the order and
  step the kernel uses (order 13 at ``--rtol`` 1e-10, atol rtol/100; the last step cut at the
  segment's end), over the segment ``--repeats`` times in one numba loop; once per variant of
  ``VARIANTS`` (copies of ``rocksweep/kernel/taylor.py`` with one change each, compiled afresh),
  and with ``--base`` revision REV's taylor.py as written and as ``BASE_VARIANTS`` changes it
  beside them. The first variant is the one the kernel compiles.
- **heyoka**: the same equation in ``heyoka.taylor_adaptive`` without events (tol = rtol, the same
  Jorba-Zou order and step: it takes the same steps), (a) its ``step()`` called from Python over
  the segment, and (b) its raw step inside C++: ``propagate_until`` the segment's end minus
  ``propagate_until`` the end of the first step, divided by the steps between (the Python call,
  the state's reset and the propagate's setup cancel).
- **a plain loop of the same multiply-adds**: the step's Cauchy-product sums (``taylor_operations``'
  count) on contiguous 1-D arrays with no recurrence between orders and no sin/cos: what the
  multiply-adds cost alone.
- **the kernels**: ours (``cell_run`` as ``kernel_ablation.py`` runs it, tau = 800, strobes over the
  last quarter) and heyoka's propagate with events (``_heyoka_route``, the same strobes), each split
  into steps x raw step and everything else.

Prints ns per step, ns per multiply-add and the splits; writes ``raw_step.json``.
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import rocksweep  # noqa: E402,F401  (first: it points numba's cache at the kernel's folder)
from numba import njit  # noqa: E402

from kernel_throughput import taylor_operations  # noqa: E402
from rocksweep.cell import cell_run, parameter_vector  # noqa: E402
from rocksweep.kernel import taylor  # noqa: E402
from work_precision import HEYOKA_MISSING, _heyoka_route, machine  # noqa: E402

PSI = math.atan(0.25)
OMEGA = 15.708
RTOL, ATOL = 1e-10, 1e-12
HEYOKA_TOL = 1e-10
SEGMENT_AFTER = 600.0
# name -> (A_h, A_v, e, theta0, dtheta0, t_end): kernel_ablation's rocking cells
CELLS = {
    "(1,1) orbit (3, 0)": (3.0, 0.0, 0.912, 0.0, 0.1, 800.0),
    "headline (3, 2.3)": (3.0, 2.3, 0.912, 0.0, 0.1, 800.0),
}
FORCING = """            s_h = math.sin(angle_h)
            c_h = math.cos(angle_h)
"""
# variant -> replacements (old, new) in taylor.py, each exactly once
VARIANTS: dict[str, list[tuple[str, str]]] = {
    "as written (the reassociated order in FMAs, no flags)": [],
    # not a variant to keep: the horizontal forcing's sine and cosine not computed (nor, on the paper's
    # cells, the vertical's, which reuses them), so the time they take shows
    "no sin/cos of the horizontal forcing": [(FORCING, "            s_h = 0.6 + 1e-3 * tau0\n            c_h = 0.8\n")],
    # not a variant to keep either (other bits): s/psi times G S, a multiplication, where the
    # reassociated compile divides (s G S) / psi, so that the division's cost on the recurrence shows
    "a multiplication for the division by psi": [("-(hc + side * gs / psi)", "-(hc + (side / psi) * gs)")],
}
# the base revision's taylor.py (up to 046ab8b: a series compiled with fastmath=REASSOCIATE), as written
# and with its series compiled with other flags or sums
SERIES = "@njit(cache=True, fastmath=REASSOCIATE)\ndef series("
NO_FLAGS = (SERIES, "@njit(cache=True)\ndef series(")
BASE_VARIANTS: dict[str, list[tuple[str, str]]] = {
    "as written": [],
    "series without fastmath flags": [NO_FLAGS],
    "series with FMA contraction only": [(SERIES, "@njit(cache=True, fastmath={'contract'})\ndef series(")],
    # each sum of the series from its oldest terms to its newest, so that the newest coefficient
    # enters last and the chain of older terms runs ahead
    "series without flags, sums from the oldest terms to the newest": [
        NO_FLAGS,
        ("for j in range(1, k + 1):\n                ss +=", "for j in range(k, 0, -1):\n                ss +="),
        ("for j in range(k + 1):\n                hc +=", "for j in range(k, -1, -1):\n                hc +="),
        ("for j in range(k + 1):\n                gs +=", "for j in range(k, -1, -1):\n                gs +=")],
}


def taylor_source(revision: str | None) -> str:
    """taylor.py of ``revision`` (None: the working tree)."""
    if revision is None:
        return (ROOT / "rocksweep" / "kernel" / "taylor.py").read_text()
    return subprocess.run(["git", "-C", str(ROOT), "show", f"{revision}:rocksweep/kernel/taylor.py"],
                          capture_output=True, text=True, check=True).stdout


def _variants_of(revision: str | None, source: str) -> list[tuple[str, list[tuple[str, str]]]]:
    """The variants timed for ``revision``'s taylor.py: VARIANTS for the working tree; for a base,
    BASE_VARIANTS where its series carries the fastmath decorator they change (up to 046ab8b), else
    the base as written alone. A base's copy imports this tree's other kernel modules (its lane
    sums too, which round as every revision's since 046ab8b)."""
    if revision is None:
        return list(VARIANTS.items())
    if SERIES in source:
        return list(BASE_VARIANTS.items())
    return [("as written", [])]


def taylor_copy(folder: Path, name: str, source: str, replacements: list[tuple[str, str]]):
    """Import a copy of taylor.py's ``source`` with ``replacements`` made (each must match once), numba cache off."""
    text = source
    for old, new in replacements:
        if text.count(old) != 1:
            raise SystemExit(f"{name}: {old[:60]!r} is not in taylor.py exactly once")
        text = text.replace(old, new)
    text = text.replace("cache=True", "cache=False")
    (folder / f"{name}.py").write_text(text)
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def segment_loop(module):
    """A numba loop over the segment, ``count`` times, with ``module``'s series and polynomial."""
    series, to_polynomial, prepare, n_rows = module.series, module.to_polynomial, module.prepare, module.N_ROWS

    @njit(cache=False)
    def loop(par, tau0, theta0, dtheta0, side, tau1, order, count):
        R = np.zeros((n_rows, order + 2))
        prepare(R, order)
        poly = np.zeros((3, order + 1))
        y = np.zeros(2)
        y_new = np.zeros(2)
        steps = 0
        for _ in range(count):
            tau = tau0
            y[0] = theta0
            y[1] = dtheta0
            while tau < tau1:
                h = min(series(tau, y, side, par, 2, order, R), tau1 - tau)
                to_polynomial(R, 2, order, h, poly, y_new)
                y[0] = y_new[0]
                y[1] = y_new[1]
                tau += h
                steps += 1
        return steps, y[0], y[1]

    return loop


@njit(cache=False)
def plain_multiply_adds(a, b, c, order, products, rows, count):
    """The raw step's multiply-adds without its recurrences: per order k the 2k of sin and cos
    (k = 1..p), k + 1 per Cauchy product (k < p), and 2 per coefficient and row of the polynomial,
    each a sum of a[j] b[k - j] over contiguous arrays whose values do not depend on the sums."""
    total = 0.0
    for _ in range(count):
        for k in range(1, order + 1):
            ss = 0.0
            cc = 0.0
            for j in range(1, k + 1):
                ss += a[j] * b[k - j]
                cc += a[j] * c[k - j]
            total += ss - cc
        for _product in range(products):
            for k in range(order):
                acc = 0.0
                for j in range(k + 1):
                    acc += b[j] * c[k - j]
                total += acc
        for _row in range(rows):
            v = 0.0
            power = 1.0
            for k in range(order + 1):
                v += a[k] * power
                power *= c[k]
            total += v
        a[0] = 1e-300 * total  # fed back: no iteration can be hoisted
    return total


def smooth_segment(par, cell):
    """(tau0, Theta', side, tau1): the first impact after SEGMENT_AFTER and the next one, from the kernel's run."""
    A_h, A_v, e, theta0, dtheta0, t_end = cell
    arrays, _ = cell_run(par, method="taylor", rtol=RTOL, atol=ATOL).from_state(0.0, (theta0, dtheta0), t_end)
    times, velocities = arrays[2], arrays[3]
    i = int(np.searchsorted(times, SEGMENT_AFTER))
    v = float(velocities[i])  # pre-impact Theta': the block leaves on the pivot it moves towards
    return float(times[i]), e * v, math.copysign(1.0, v), float(times[i + 1])


def kernel_run(par, cell):
    A_h, A_v, e, theta0, dtheta0, t_end = cell
    strobes = np.arange(0.75 * t_end, t_end, 2 * math.pi / OMEGA)
    _, record = cell_run(par, method="taylor", rtol=RTOL, atol=ATOL).from_state(
        0.0, (theta0, dtheta0), t_end, strobes=strobes, lyapunov_from=0.75 * t_end)
    return record


class Heyoka:
    """heyoka's integrator of the pivot's equation without events, and the route with them."""

    def __init__(self):
        import heyoka as hy

        system, _, _ = _heyoka_route._equations(False)
        # without the overturn event the overturn angle, the last parameter, is not in the system
        self.ta = hy.taylor_adaptive(system, np.zeros(2), tol=HEYOKA_TOL, pars=np.zeros(_heyoka_route.N_PARS - 1),
                                     compact_mode=False)
        self.route = _heyoka_route.route(HEYOKA_TOL, False, float)

    def set_cell(self, cell, side):
        A_h, A_v, e, *_ = cell
        pars = self.ta.pars
        R = _heyoka_route
        pars[R.PAR_SIDE], pars[R.PAR_A_H], pars[R.PAR_OMEGA_H], pars[R.PAR_PHI_H] = side, A_h, OMEGA, 0.0
        pars[R.PAR_A_V], pars[R.PAR_OMEGA_V], pars[R.PAR_PHI_V], pars[R.PAR_PSI] = A_v, OMEGA, 0.0, PSI

    def step_loop(self, tau0, dtheta0, tau1, count):
        ta = self.ta
        steps = 0
        for _ in range(count):
            ta.time = tau0
            ta.state[0], ta.state[1] = 0.0, dtheta0
            while ta.time < tau1:
                ta.step(tau1 - ta.time)
                steps += 1
        return steps

    def propagate(self, tau0, dtheta0, tau1, count):
        ta = self.ta
        steps = 0
        for _ in range(count):
            ta.time = tau0
            ta.state[0], ta.state[1] = 0.0, dtheta0
            steps += ta.propagate_until(tau1)[3]
        return steps

    def first_step(self, tau0, dtheta0):
        ta = self.ta
        ta.time = tau0
        ta.state[0], ta.state[1] = 0.0, dtheta0
        ta.step()
        return float(ta.time) - tau0

    def kernel(self, cell):
        A_h, A_v, e, theta0, dtheta0, t_end = cell
        strobes = np.arange(0.75 * t_end, t_end, 2 * math.pi / OMEGA)
        hcell = _heyoka_route.Cell(A_h=A_h, A_v=A_v, e=e, Omega=OMEGA, psi=PSI)
        return self.route.integrate(hcell, theta0, dtheta0, t_end, t_eval=strobes)


def timed(function, *args):
    start = time.process_time()
    out = function(*args)
    return time.process_time() - start, out


def main() -> None:
    global RTOL, ATOL, HEYOKA_TOL
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--base", default=None, help="a git revision whose taylor.py is timed beside this one's")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--repeats", type=int, default=4000, help="passes over the segment per timing")
    parser.add_argument("--rtol", type=float, default=1e-10,
                        help="the kernel's rtol (atol rtol/100) and heyoka's tol: the order and the steps")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args()
    RTOL, ATOL, HEYOKA_TOL = args.rtol, args.rtol / 100.0, args.rtol
    info = machine()
    order = taylor.order_for(RTOL)
    heyoka = None
    if _heyoka_route is None:
        print(f"heyoka not installed ({HEYOKA_MISSING}): its rows are skipped (pip install -e '.[bench]')")
    else:
        heyoka = Heyoka()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        trees = [(None, "")] + ([(args.base, f"{args.base}: ")] if args.base else [])
        variants = [(label + name, taylor_source(revision), replacements)
                    for revision, label in trees
                    for name, replacements in _variants_of(revision, taylor_source(revision))]
        loops = {name: segment_loop(taylor_copy(Path(tmp), f"taylor_variant_{i}", source, replacements))
                 for i, (name, source, replacements) in enumerate(variants)}
        for cell_name, cell in CELLS.items():
            A_h, A_v, e, *_ = cell
            par = parameter_vector(A_h, A_v, e, OMEGA, OMEGA, 0.0, 0.0, PSI)
            tau0, dtheta0, side, tau1 = smooth_segment(par, cell)
            ops = taylor_operations(order, A_h != 0.0, A_v != 0.0, False)
            products = int(A_h != 0.0) + int(A_v != 0.0)
            a, b, c = (np.linspace(0.1, 0.9, order + 2) for _ in range(3))
            items = {name: (loop, (par, tau0, 0.0, dtheta0, side, tau1, order, args.repeats))
                     for name, loop in loops.items()}
            items["plain multiply-adds"] = (plain_multiply_adds, (a, b, c, order, products, 2, args.repeats))
            items["kernel"] = (kernel_run, (par, cell))
            if heyoka is not None:
                heyoka.set_cell(cell, side)
                h_first = heyoka.first_step(tau0, dtheta0)
                items["heyoka step() from Python"] = (heyoka.step_loop, (tau0, dtheta0, tau1, args.repeats // 4))
                items["heyoka propagate, segment"] = (heyoka.propagate, (tau0, dtheta0, tau1, args.repeats))
                items["heyoka propagate, first step"] = (heyoka.propagate,
                                                        (tau0, dtheta0, tau0 + 0.5 * h_first, args.repeats))
                items["heyoka kernel (propagate with events)"] = (heyoka.kernel, (cell,))
            outputs = {}
            for name, (function, fargs) in items.items():  # compile, and the counts
                if name in loops or name == "plain multiply-adds":
                    function(*fargs[:-1], 2)
                outputs[name] = function(*fargs)
            best = {name: math.inf for name in items}
            for _ in range(args.rounds):
                for name, (function, fargs) in items.items():
                    seconds, _ = timed(function, *fargs)
                    best[name] = min(best[name], seconds)
            segment_steps = outputs[next(iter(loops))][0] // args.repeats
            record = outputs["kernel"]
            row = dict(cell=cell_name, segment=dict(tau0=tau0, tau1=tau1, dtheta0=dtheta0, side=side),
                       order=order, segment_steps=segment_steps, operations=ops, seconds=best,
                       end_of_segment_theta=outputs[next(iter(loops))][1])
            print(f"{cell_name}: segment tau {tau0:.6f} -> {tau1:.6f} ({tau1 - tau0:.4f}), order {order}, "
                  f"{segment_steps} steps; Theta at its end {row['end_of_segment_theta']:.1e} (the next impact)")
            ns = {}
            for name in loops:  # each variant's own steps: one whose series differ may take others
                ns[name] = best[name] / outputs[name][0] * 1e9
                print(f"  ours, {name:45} {ns[name]:7.1f} ns/step  {ns[name] / ops['multiply_adds']:.3f} ns per "
                      f"multiply-add ({ops['multiply_adds']} and {ops['transcendental_calls']} sin/cos/pow)")
            ns["plain"] = best["plain multiply-adds"] / args.repeats * 1e9
            print(f"  plain loop of the same multiply-adds   {ns['plain']:7.1f} ns/step  "
                  f"{ns['plain'] / ops['multiply_adds']:.3f} ns per multiply-add")
            ours = next(iter(loops))
            kernel_s, steps = best["kernel"], int(record["n_steps"])
            split = dict(kernel_seconds=kernel_s, steps=steps, raw_step_ns=ns[ours],
                         steps_x_raw_seconds=steps * ns[ours] * 1e-9)
            split["everything_else_seconds"] = kernel_s - split["steps_x_raw_seconds"]
            row["ours"] = split
            print(f"  our kernel: {kernel_s * 1e3:.2f} ms, {steps} steps x {ns[ours]:.0f} ns = "
                  f"{split['steps_x_raw_seconds'] * 1e3:.2f} ms, everything else {split['everything_else_seconds'] * 1e3:.2f} ms "
                  f"(kernel / (steps x raw step) = {kernel_s / split['steps_x_raw_seconds']:.2f})")
            if heyoka is not None:
                seg_steps_h = outputs["heyoka propagate, segment"] // args.repeats
                first_steps = outputs["heyoka propagate, first step"] // args.repeats
                ns["heyoka step()"] = best["heyoka step() from Python"] / (args.repeats // 4 * seg_steps_h) * 1e9
                ns["heyoka raw"] = ((best["heyoka propagate, segment"] - best["heyoka propagate, first step"])
                                    / (args.repeats * (seg_steps_h - first_steps)) * 1e9)
                print(f"  heyoka: {seg_steps_h} steps on the segment; step() from Python {ns['heyoka step()']:.1f} "
                      f"ns/step; raw step in C++ {ns['heyoka raw']:.1f} ns/step "
                      f"({ns['heyoka raw'] / ops['multiply_adds']:.3f} ns per multiply-add of ours)")
                hrun = outputs["heyoka kernel (propagate with events)"]
                h_s, h_steps = best["heyoka kernel (propagate with events)"], int(hrun.n_steps)
                hsplit = dict(kernel_seconds=h_s, steps=h_steps, raw_step_ns=ns["heyoka raw"],
                              steps_x_raw_seconds=h_steps * ns["heyoka raw"] * 1e-9, segment_steps=seg_steps_h,
                              step_from_python_ns=ns["heyoka step()"])
                hsplit["everything_else_seconds"] = h_s - hsplit["steps_x_raw_seconds"]
                row["heyoka"] = hsplit
                print(f"  heyoka's kernel: {h_s * 1e3:.2f} ms, {h_steps} steps x {ns['heyoka raw']:.0f} ns = "
                      f"{hsplit['steps_x_raw_seconds'] * 1e3:.2f} ms, everything else "
                      f"{hsplit['everything_else_seconds'] * 1e3:.2f} ms (kernel / (steps x raw step) = "
                      f"{h_s / hsplit['steps_x_raw_seconds']:.2f})")
                print(f"  ratios ours / heyoka's: raw step {ns[ours] / ns['heyoka raw']:.2f}, everything else "
                      f"{split['everything_else_seconds'] / hsplit['everything_else_seconds']:.2f}, kernel "
                      f"{kernel_s / h_s:.2f}")
            row["ns_per_step"] = ns
            results.append(row)
    info["load_average_end"] = machine()["load_average"]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "raw_step.json").write_text(json.dumps(dict(machine=info, base=args.base, rtol=RTOL, rounds=args.rounds,
                                                            repeats=args.repeats, rows=results), indent=1))
    print(f"wrote {args.out / 'raw_step.json'} at commit {info['commit']}; load average "
          f"{info['load_average']} -> {info['load_average_end']}")


if __name__ == "__main__":
    main()
