"""Kernel throughput: paper-standard cells per second per core, and the kernel's overhead.

    python benchmarks/kernel_throughput.py [--quick] [--out DIR]

Times are CPU seconds of this process (``work_precision.CLOCK``), medians over repeats.
A paper-standard cell runs to tau = 800 with strobes kept over 600-800 (the paper's window, 500
strobe points at Omega = 15.708) and, with the exponent on, the largest Lyapunov exponent over the
same window. Measured, one process, medians over repeats after numba is warm:

- seconds per cell and cells/s, for method "dop853" (default rtol 1e-10, atol 1e-12) and the
  paper's scheme (step 0.004), exponent on and off, on the cells of ``CELLS``;
- the raw cost of one right-hand side evaluation (``rocksweep.kernel.dynamics.rhs`` in a tight numba
  loop), of one DOP853 step (``rocksweep.kernel.dop853.step``) and of one dense output, and the kernel's
  overhead = cell time / (n_rhs x rhs cost), and = cell time / (n_steps x step cost + n_dense x
  dense cost), i.e. what the event-driven loop adds to the integrator's own arithmetic;
- which rtol gives which error, on the (1,1) orbit (well conditioned: it attracts), against an
  independent scipy reference (``_scipy_route``) on the strobe points of the window;
- on the paper's default cell (A_h=3, A_v=2.3), whose transient is long and sensitive, which
  settings reach the period-8 attractor inside the window;
- every method of ``rocksweep.vocabulary.METHODS``, so that a method added to the kernel is timed too;
- when heyoka.py is installed (``pip install -e '.[bench]'``), its Taylor integrator through
  ``_heyoka_route`` on the same cells, same strobe times and exponent window, exponent off and on,
  beside rocksweep in the same run (ratio = heyoka's CPU time / rocksweep's), with the share of
  heyoka's time spent in its Python impact callback (measured in a separate, profiled run) and
  heyoka's rows in the tolerance table; and the ratio to the Taylor kernel taken pair by pair
  (``paired_ratio``: the two run back to back as many times as a row repeats, the median of the ratios), which
  does not compare two speeds of the machine. Without heyoka these are skipped with a printed line.

Writes ``kernel_throughput.json`` and ``kernel_throughput.csv`` into ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _scipy_route  # noqa: E402
from _cases import CASES_BY_NAME, PAPER_OMEGA, PAPER_PSI  # noqa: E402
# heyoka is optional (pip install -e '.[bench]'): work_precision imports its route or says what is missing
from work_precision import CLOCK, HEYOKA_MISSING, _finite_json, _heyoka_route, machine  # noqa: E402

import rocksweep  # noqa: E402  (first: it points numba's cache at a folder keyed by the kernel's sources)
from numba import njit  # noqa: E402
from rocksweep.kernel import dop853, taylor  # noqa: E402
from rocksweep.kernel import loop as kernel  # noqa: E402
from rocksweep.vocabulary import METHODS  # noqa: E402

from rocksweep.kernel.dynamics import N_AUX, rhs  # noqa: E402

T_END = 800.0
WINDOW_FROM = 600.0
TAYLOR_ORDER = taylor.order_for(rocksweep.vocabulary.DEFAULT_RTOL)  # the Taylor step's order at the default rtol
PAPER_STEP = kernel.PAPER_STEP
DEFAULT_CELL = dict(A_h=3.0, A_v=2.3, e=0.912, Omega=PAPER_OMEGA, theta0=0.0, dtheta0=0.1)


def _case_cell(name: str) -> dict[str, Any]:
    case = CASES_BY_NAME[name]
    return dict(case.params, theta0=case.theta0, dtheta0=case.dtheta0)


CELLS: dict[str, dict[str, Any]] = {
    "paper_default (A_h=3, A_v=2.3)": DEFAULT_CELL,
    "periodic (A_h=3, A_v=0)": _case_cell("periodic"),
    "damped_chaotic (A_h=4, A_v=2.8)": _case_cell("damped_chaotic"),
    "undamped_chaotic (A_h=3, e=1)": _case_cell("undamped_chaotic"),
    "grazing (A_h=1.03, from rest)": _case_cell("grazing"),
}
QUICK_CELLS = ("paper_default (A_h=3, A_v=2.3)", "periodic (A_h=3, A_v=0)")
RTOLS = [10.0 ** -k for k in range(4, 14)]
QUICK_RTOLS = [1e-6, 1e-10]
# heyoka's tolerance in the cell timings: the kernel's default rtol (its strobe error on the (1,1)
# orbit, in the tolerance table, is what makes the two comparable)
HEYOKA_TOL = 1e-10
HEYOKA_TOLS = [10.0 ** -k for k in range(4, 16, 2)] + [1e-15]
QUICK_HEYOKA_TOLS = [1e-6, 1e-10]


# --- raw costs: tight numba loops over the kernel's own building blocks

@njit(cache=True)
def _rhs_loop(par, n, count, side):
    y = np.zeros(n)
    out = np.zeros((1, n + N_AUX))  # the kernel's stage rows also carry the trigonometry (N_AUX)
    y[0], y[1] = 0.05, 0.3
    if n == 4:
        y[2], y[3] = 0.7, 0.7
    tau = 0.0
    acc = 0.0
    for _ in range(count):
        rhs(tau, y, side, par, n, out, 0)
        # feed the result back, as Runge-Kutta stages are chained: no evaluation can be hoisted
        y[0] = 0.05 + 1e-9 * out[0, 1]
        tau += 1e-6
        acc += out[0, 1]
    return acc


@njit(cache=True)
def _step_loop(par, n, count, h, side):
    K = np.zeros((dop853.N_STAGES + 4, n + N_AUX))
    y0 = np.zeros(n)
    y0[0], y0[1] = 0.05, 0.3
    if n == 4:
        y0[2], y0[3] = 0.7, 0.7
    y = y0.copy()
    y_new = np.zeros(n)
    y_stage = np.zeros(n)
    rhs(0.0, y, side, par, n, K, 0)
    tau = 0.0
    acc = 0.0
    for _ in range(count):
        acc += dop853.step(tau, y, h, side, par, n, K, y_new, y_stage, 1e-10, 1e-12)
        for k in range(n):
            y[k] = y0[k] + 1e-9 * (y_new[k] - y0[k])  # chained, but stays where the cell lives
            K[0, k] = K[dop853.N_STAGES, k]
        tau += 1e-6
    return acc


@njit(cache=True)
def _dense_loop(par, n, count, h, side):
    K = np.zeros((dop853.N_STAGES + 4, n + N_AUX))
    y = np.zeros(n)
    y[0], y[1] = 0.05, 0.3
    if n == 4:
        y[2], y[3] = 0.7, 0.7
    y_new = np.zeros(n)
    y_stage = np.zeros(n)
    poly = np.zeros((n + 1, dop853.DEGREE + 1))  # one spare row: the kernel's workspace
    rhs(0.0, y, side, par, n, K, 0)
    dop853.step(0.0, y, h, side, par, n, K, y_new, y_stage, 1e-10, 1e-12)
    acc = 0.0
    tau = 0.0
    for _ in range(count):
        dop853.dense_polynomials(tau, y, y_new, h, side, par, n, K, y_stage, poly)
        acc += poly[0, 1]
        tau += 1e-9
    return acc


@njit(cache=True)
def _taylor_step_loop(par, n, count, order, side):
    """One Taylor step as the kernel takes it: the series about the state, then its polynomial."""
    R = np.zeros((taylor.N_ROWS, order + 2))
    taylor.prepare(R, order)
    y = np.zeros(n)
    y[0], y[1] = 0.05, 0.3
    if n == 4:
        y[2], y[3] = 0.7, 0.7
    poly = np.zeros((n + 1, order + 1))
    y_new = np.zeros(n)
    tau = 0.0
    acc = 0.0
    for _ in range(count):
        h = taylor.series(tau, y, side, par, n, order, R)
        taylor.to_polynomial(R, n, order, min(h, 0.1), poly, y_new)
        acc += y_new[0]
        tau += 1e-6
    return acc


def taylor_operations(order: int, has_h: bool, has_g: bool, tangent: bool) -> dict[str, int]:
    """Multiply-adds in the inner loops of one Taylor step (``taylor.series`` + ``to_polynomial``) and
    its transcendental calls, counted from the code: per order k, 2k for sin/cos (k = 1 ... p), k + 1
    per Cauchy product of the state (H.C with horizontal forcing, G.S with vertical) and of the
    tangent (H.S, G.C, q.dx) (k < p); one per coefficient and row for the polynomial and one for its
    end value. The few scalar operations per order outside those loops (scalings, the powers of h)
    are not counted."""
    p = order
    fma = sum(2 * k for k in range(1, p + 1))
    products = int(has_h) + int(has_g) + (int(has_h) + int(has_g) + 1 if tangent else 0)
    fma += products * sum(k + 1 for k in range(p))
    rows = 4 if tangent else 2
    fma += 2 * rows * (p + 1)  # the polynomial's coefficients and its end value
    calls = 2 + 2 * (int(has_h) + int(has_g)) + 2  # sin, cos of phi; of each forcing; two powers
    return dict(multiply_adds=fma, transcendental_calls=calls)


def parameter_vector(cell: dict[str, Any]) -> np.ndarray:
    from rocksweep.cell import parameter_vector

    return parameter_vector(cell["A_h"], cell["A_v"], cell["e"], cell["Omega"], cell["Omega"], 0.0, 0.0,
                            PAPER_PSI)


def per_call(loop: Callable[..., float], args: tuple, count: int, repeats: int) -> tuple[float, float]:
    """(median, fastest) CPU seconds per call of a tight loop over ``count`` calls."""
    loop(*args[:2], 10, *args[2:])  # compile or load, outside the timing
    samples = []
    for _ in range(repeats):
        start = CLOCK()
        loop(*args[:2], count, *args[2:])
        samples.append((CLOCK() - start) / count)
    return statistics.median(samples), min(samples)


def raw_costs(cell: dict[str, Any], count: int, repeats: int) -> dict[str, tuple[float, float]]:
    """(median, fastest) seconds of one rhs, one DOP853 step, one dense output and one Taylor step (at
    the order of the default rtol), n = 2 and 4."""
    par = parameter_vector(cell)
    out = {}
    for n in (2, 4):
        out[f"rhs_n{n}"] = per_call(_rhs_loop, (par, n, 1.0), count, repeats)
        out[f"step_n{n}"] = per_call(_step_loop, (par, n, 0.02, 1.0), count // 12, repeats)
        out[f"dense_n{n}"] = per_call(_dense_loop, (par, n, 0.02, 1.0), count // 4, repeats)
        out[f"taylor_step_n{n}"] = per_call(_taylor_step_loop, (par, n, TAYLOR_ORDER, 1.0), count // 12, repeats)
    return out


# --- cells

def run_cell(cell: dict[str, Any], method: str, lyapunov: bool, **kwargs: Any) -> rocksweep.Response:
    t_end = kwargs.pop("t_end", T_END)
    if method == "paper":
        # the paper's scheme can crawl at a cut step (it does on the grazing cell): bound it
        kwargs.setdefault("max_steps", int(2 * t_end / PAPER_STEP) + 100_000)
    return rocksweep.simulate(**cell, psi=PAPER_PSI, t_end=t_end,
                              strobe_from=kwargs.pop("strobe_from", WINDOW_FROM), lyapunov=lyapunov,
                              lyapunov_from=min(WINDOW_FROM, 0.75 * t_end) if lyapunov else None, method=method,
                              **kwargs)


def median_seconds(run: Callable[[], Any], min_repeats: int, min_seconds: float,
                   slow: float = 0.5) -> tuple[float, Any, int, float]:
    """(median CPU seconds, last result, repeats, fastest) over >= min_repeats calls and >= min_seconds.

    A cell slower than ``slow`` seconds is repeated 3 times only.
    """
    times: list[float] = []
    result = None
    while len(times) < min_repeats or sum(times) < min_seconds:
        start = CLOCK()
        result = run()
        times.append(CLOCK() - start)
        if times[0] > slow and len(times) >= 3:
            break
    return statistics.median(times), result, len(times), min(times)


def paired_ratio(theirs: Callable[[], Any], ours: Callable[[], Any], pairs: int) -> tuple[float, int]:
    """(median over ``pairs`` of theirs' CPU seconds / ours', the two timed back to back in each
    pair, the order alternating; the pairs). This machine's speed moves by up to 2.6x for seconds
    to minutes at a time, ours and a fixed loop alike (``machine_speed.py``): two medians taken
    minutes apart can compare two speeds of the machine, a pair rarely does."""
    ratios = []
    for i in range(pairs):
        first, second = (theirs, ours) if i % 2 == 0 else (ours, theirs)
        start = CLOCK()
        first()
        middle = CLOCK()
        second()
        end = CLOCK()
        t_first, t_second = middle - start, end - middle
        ratios.append(t_first / t_second if i % 2 == 0 else t_second / t_first)
    return statistics.median(ratios), pairs


def time_cells(names: list[str], min_repeats: int, min_seconds: float, count: int,
               cost_repeats: int) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Time every cell x method x exponent; the raw costs are measured just before each cell's runs.

    Overheads are given twice: ratio of medians (the quoted figure) and ratio of fastest runs (the
    least disturbed by other load on a shared machine).
    """
    rows = []
    all_costs = {}
    for name in names:
        cell = CELLS[name]
        costs = raw_costs(cell, count, cost_repeats)
        all_costs[name] = costs
        print(f"  raw costs (median/fastest) {name}: "
              + ", ".join(f"{k} {v[0] * 1e9:.1f}/{v[1] * 1e9:.1f} ns" for k, v in costs.items()), flush=True)
        kernel_seconds = {}
        for method in METHODS:
            for lyapunov in (False, True):
                seconds, r, repeats, best = median_seconds(lambda: run_cell(cell, method, lyapunov), min_repeats,
                                                           min_seconds)
                kernel_seconds[method, lyapunov] = (seconds, r)
                n = 4 if lyapunov else 2
                row = dict(cell=name, method=method, lyapunov=lyapunov, seconds=seconds, cells_per_second=1.0 / seconds,
                           best_seconds=best, repeats=repeats, status=r.status, n_rhs=r.n_rhs, n_steps=r.n_steps,
                           n_impacts=r.n_impacts, n_rest=r.n_rest, exponent=r.lyapunov if lyapunov else None)
                for i, tag in ((0, ""), (1, "_best")):
                    # (the Taylor method evaluates no right-hand side: its step is its unit of work)
                    row[f"overhead_vs_rhs{tag}"] = (seconds, best)[i] / (r.n_rhs * costs[f"rhs_n{n}"][i]) \
                        if r.n_rhs else None
                if method == "taylor":
                    for i, tag in ((0, ""), (1, "_best")):
                        row[f"overhead_vs_steps{tag}"] = (seconds, best)[i] / (r.n_steps * costs[f"taylor_step_n{n}"][i])
                if method == "dop853":
                    segments = 1 + r.n_impacts + r.n_rest
                    n_dense = max(0, round((r.n_rhs - dop853.N_STAGES * r.n_steps - segments) / 3))
                    row["n_dense"] = n_dense
                    for i, tag in ((0, ""), (1, "_best")):
                        ideal = r.n_steps * costs[f"step_n{n}"][i] + n_dense * costs[f"dense_n{n}"][i]
                        row[f"overhead_vs_steps{tag}"] = (seconds, best)[i] / ideal
                rows.append(row)
                print(f"  {name:32} {method:6} exponent {'on ' if lyapunov else 'off'} {seconds * 1e3:8.2f} ms "
                      f"{1.0 / seconds:6.1f} cells/s (fastest {best * 1e3:7.2f} ms)  rhs {r.n_rhs:8d} steps "
                      f"{r.n_steps:7d} impacts {r.n_impacts:6d}  overhead "
                      + (f"x{row['overhead_vs_rhs']:.2f} (fastest x{row['overhead_vs_rhs_best']:.2f}) vs rhs"
                         if r.n_rhs else "")
                      + (f", x{row['overhead_vs_steps']:.2f} (x{row['overhead_vs_steps_best']:.2f}) vs steps+dense"
                         if method == "dop853" else "")
                      + (f"x{row['overhead_vs_steps']:.2f} (fastest x{row['overhead_vs_steps_best']:.2f}) vs steps"
                         if method == "taylor" else "")
                      + ("" if r.status_code == 0 else f"  [{r.status}]"), flush=True)
        if _heyoka_route is not None:
            rows += time_heyoka(name, kernel_seconds, min_repeats, min_seconds)
    return rows, all_costs


def heyoka_event_cost(min_repeats: int, min_seconds: float) -> dict[str, Any]:
    """What a terminal event with a Python callback costs heyoka, apart from what the callback does.

    A harmonic oscillator x'' = -Omega^2 x (Omega = 15.708, tol ``HEYOKA_TOL``, tau 0-800: 4000
    zero crossings) three ways: no event; a terminal event never met (x + 2 = 0: its root search
    on every step); the terminal event x = 0 with a callback that does nothing but return True. The
    last two differ by the triggers: per trigger, the call into Python and the step cut at the event.
    """
    import heyoka as hy

    class DoNothing:
        def __deepcopy__(self, memo: dict) -> "DoNothing":
            return self

        def __call__(self, ta: Any, d_sgn: int) -> bool:
            return True

    x, v = hy.make_vars("x", "v")
    system = [(x, v), (v, -hy.par[0] ** 2 * x)]
    variants = {"no event": [], "event never met": [x + 2.0], "event x = 0, no-op callback": [x]}
    out: dict[str, Any] = {}
    for name, equations in variants.items():
        events = [hy.t_event(g, callback=DoNothing(), cooldown=_heyoka_route.IMPACT_COOLDOWN) for g in equations]
        ta = hy.taylor_adaptive(system, [1.0, 0.0], tol=HEYOKA_TOL, pars=[PAPER_OMEGA], t_events=events)

        def run() -> tuple:
            ta.time = 0.0
            ta.state[:] = (1.0, 0.0)
            if events:
                ta.reset_cooldowns()
            return ta.propagate_until(T_END)

        seconds, result, _, best = median_seconds(run, min_repeats, min_seconds)
        out[name] = dict(seconds=seconds, best_seconds=best, steps=int(result[3]))
    triggers = round(2 * T_END * PAPER_OMEGA / (2 * math.pi))
    extra = out["event x = 0, no-op callback"]
    base = out["event never met"]
    out["triggers"] = triggers
    out["seconds_per_trigger"] = (extra["seconds"] - base["seconds"]) / triggers
    out["best_seconds_per_trigger"] = (extra["best_seconds"] - base["best_seconds"]) / triggers
    print(f"  heyoka event cost (oscillator, {triggers} triggers in tau 0-{T_END:g}): "
          + ", ".join(f"{k} {v['seconds'] * 1e3:.2f} ms ({v['steps']} steps)" for k, v in out.items()
                      if isinstance(v, dict))
          + f"; a trigger with a no-op Python callback costs {out['seconds_per_trigger'] * 1e6:.2f} us "
          f"(fastest runs: {out['best_seconds_per_trigger'] * 1e6:.2f} us)", flush=True)
    return out


def heyoka_cell(cell: dict[str, Any]) -> "_heyoka_route.Cell":
    return _heyoka_route.Cell(A_h=cell["A_h"], A_v=cell["A_v"], e=cell["e"], Omega=cell["Omega"], psi=PAPER_PSI)


def run_heyoka(cell: dict[str, Any], lyapunov: bool, strobe_times: np.ndarray, tol: float = HEYOKA_TOL,
               t_end: float = T_END, window_from: float = WINDOW_FROM, profile: bool = False):
    """A paper-standard cell through heyoka: the kernel's strobe times sampled on heyoka's dense
    output (``propagate_grid``), the exponent over the same window."""
    route = _heyoka_route.route(tol, lyapunov)
    return route.integrate(heyoka_cell(cell), cell["theta0"], cell["dtheta0"], t_end, t_eval=strobe_times,
                           lyapunov_from=window_from if lyapunov else None, profile=profile)


def time_heyoka(name: str, kernel_seconds: dict[tuple[str, bool], tuple[float, Any]], min_repeats: int,
                min_seconds: float) -> list[dict[str, Any]]:
    """heyoka on one cell, exponent off and on, timed as the kernel is, with the ratio to each
    rocksweep method of the same run and the share of its time inside the impact callback."""
    cell = CELLS[name]
    rows = []
    for lyapunov in (False, True):
        strobe_times = kernel_seconds["dop853", lyapunov][1].strobe_times
        run_heyoka(cell, lyapunov, strobe_times[:0], t_end=1.0, window_from=0.5)  # built before timing
        seconds, run, repeats, best = median_seconds(lambda: run_heyoka(cell, lyapunov, strobe_times),
                                                     min_repeats, min_seconds)
        profiled = run_heyoka(cell, lyapunov, strobe_times, profile=True)
        impacts = int(run.impact_times.size)
        row = dict(cell=name, method="heyoka", lyapunov=lyapunov, seconds=seconds, cells_per_second=1.0 / seconds,
                   best_seconds=best, repeats=repeats, status=run.failed or "finished", n_rhs=0,
                   n_steps=run.n_steps, n_impacts=impacts, n_rest=len(run.rest_times),
                   exponent=run.lyapunov if lyapunov else None, heyoka_tol=HEYOKA_TOL,
                   callback_seconds=profiled.callback_seconds,
                   callback_share=profiled.callback_seconds / seconds,
                   callback_seconds_per_impact=profiled.callback_seconds / max(impacts, 1),
                   seconds_per_impact=seconds / max(impacts, 1))
        kernel_run = kernel_seconds["dop853", lyapunov][1]
        row["strobe_distance_to_dop853"] = float(np.max(np.abs(run.samples[:, 0] - kernel_run.strobe_theta))) \
            if run.samples.shape[0] == kernel_run.strobe_theta.size else None
        for method in METHODS:
            row[f"heyoka_over_{method}"] = seconds / kernel_seconds[method, lyapunov][0]
        row["heyoka_over_taylor_paired"], row["pairs"] = paired_ratio(
            lambda: run_heyoka(cell, lyapunov, strobe_times), lambda: run_cell(cell, "taylor", lyapunov), min_repeats)
        rows.append(row)
        exponent = "" if not lyapunov else (f" exponent {run.lyapunov:+.4f} (kernel "
                                             f"{kernel_seconds['dop853', True][1].lyapunov:+.4f})")
        print(f"  {name:32} heyoka tol {HEYOKA_TOL:.0e} exponent {'on ' if lyapunov else 'off'} {seconds * 1e3:8.2f} ms "
              f"{1.0 / seconds:6.1f} cells/s (fastest {best * 1e3:7.2f} ms)  steps {run.n_steps:7d} impacts "
              f"{impacts:6d}; heyoka / " + ", ".join(f"{m} {row[f'heyoka_over_{m}']:.3f}" for m in METHODS)
              + f" (taylor paired {row['heyoka_over_taylor_paired']:.3f})"
              + f"; impact callback {100 * row['callback_share']:.1f} % of its time "
              f"({row['callback_seconds_per_impact'] * 1e6:.2f} us per impact, {row['seconds_per_impact'] * 1e6:.2f} "
              f"us of run time per impact){exponent}" + (f"  [{run.failed}]" if run.failed else ""), flush=True)
    return rows


def strobe_period(theta: np.ndarray, dtheta: np.ndarray, tol: float = 1e-6, longest: int = 64) -> int | None:
    x = np.column_stack([theta, dtheta])
    if not np.all(np.isfinite(x)):
        return None
    return next((n for n in range(1, min(longest, len(x) - 1) + 1) if np.max(np.abs(x[n:] - x[:-n])) < tol), None)


def tolerance_table(rtols: list[float], t_end: float, window_from: float,
                    heyoka_tols: list[float] = ()) -> dict[str, Any]:
    """Which rtol gives which error: strobe points of the (1,1) orbit against the scipy reference."""
    cell = CELLS["periodic (A_h=3, A_v=0)"]
    probe = run_cell(cell, "dop853", False, t_end=t_end, strobe_from=window_from)
    start = time.perf_counter()
    scipy_cell = _scipy_route.Cell(A_h=cell["A_h"], A_v=cell["A_v"], e=cell["e"], Omega=cell["Omega"], psi=PAPER_PSI)
    ref = _scipy_route.integrate(scipy_cell, cell["theta0"], cell["dtheta0"], t_end, t_eval=probe.strobe_times)
    ref_seconds = time.perf_counter() - start
    rows = []
    adaptive = [m for m in METHODS if m != "paper"]
    settings = [(m, rtol) for m in adaptive for rtol in rtols] + [("paper", PAPER_STEP)]
    for method, value in settings:
        kwargs = dict(rtol=value, atol=value * 1e-2) if method != "paper" else {}
        seconds, r, _, _ = median_seconds(lambda: run_cell(cell, method, False, t_end=t_end, strobe_from=window_from,
                                                        **kwargs), 3, 0.0)
        error = float(max(np.max(np.abs(r.strobe_theta - ref.samples[:, 0])),
                          np.max(np.abs(r.strobe_dtheta - ref.samples[:, 1]))))
        rows.append(dict(method=method, setting=value, strobe_error=error, seconds=seconds, impacts=r.n_impacts,
                         impacts_ref=int(ref.impact_times.size)))
        print(f"  {method:6} {'rtol' if method != 'paper' else 'step'}={value:<8.0e} strobe error {error:.2e}  "
              f"{seconds * 1e3:7.2f} ms  impacts {r.n_impacts}/{ref.impact_times.size}", flush=True)
    for tol in (heyoka_tols if _heyoka_route is not None else []):
        run_heyoka(cell, False, probe.strobe_times[:0], tol, t_end=1.0, window_from=0.5)  # built before timing
        seconds, run, _, _ = median_seconds(lambda: run_heyoka(cell, False, probe.strobe_times, tol, t_end=t_end,
                                                               window_from=window_from), 3, 0.0)
        error = float(max(np.max(np.abs(run.samples[:, 0] - ref.samples[:, 0])),
                          np.max(np.abs(run.samples[:, 1] - ref.samples[:, 1]))))
        rows.append(dict(method="heyoka", setting=tol, strobe_error=error, seconds=seconds,
                         impacts=int(run.impact_times.size), impacts_ref=int(ref.impact_times.size)))
        print(f"  heyoka tol={tol:<8.0e} strobe error {error:.2e}  {seconds * 1e3:7.2f} ms  impacts "
              f"{run.impact_times.size}/{ref.impact_times.size}", flush=True)
    return dict(cell="periodic (A_h=3, A_v=0)", t_end=t_end, window_from=window_from,
                reference=f"scipy DOP853 rtol={_scipy_route.TIGHTEST_RTOL:.3g}", reference_seconds=ref_seconds,
                error="max(|dTheta|, |dTheta'|) over the strobe points of the window", rows=rows)


def sensitivity_table(rtols: list[float]) -> dict[str, Any]:
    """The paper's default cell: impacts in [0, 800] and strobe period in the window, per setting."""
    cell = CELLS["paper_default (A_h=3, A_v=2.3)"]
    rows = []
    probe = None
    for method, value in [("dop853", rtol) for rtol in rtols] + [("paper", PAPER_STEP)]:
        kwargs = dict(rtol=value, atol=value * 1e-2) if method == "dop853" else {}
        r = run_cell(cell, method, False, **kwargs)
        probe = probe or r
        rows.append(dict(method=method, setting=value, impacts=r.n_impacts,
                         strobe_period=strobe_period(r.strobe_theta, r.strobe_dtheta)))
    scipy_cell = _scipy_route.Cell(A_h=cell["A_h"], A_v=cell["A_v"], e=cell["e"], Omega=cell["Omega"], psi=PAPER_PSI)
    ref = _scipy_route.integrate(scipy_cell, cell["theta0"], cell["dtheta0"], T_END, t_eval=probe.strobe_times)
    rows.append(dict(method="scipy DOP853 (reference)", setting=_scipy_route.TIGHTEST_RTOL,
                     impacts=int(ref.impact_times.size),
                     strobe_period=strobe_period(ref.samples[:, 0], ref.samples[:, 1])))
    if _heyoka_route is not None:
        for tol, fp_type in [(tol, float) for tol in (1e-8, 1e-10, 1e-12, 1e-15)] + [
                (_heyoka_route.LONG_DOUBLE_TOL, np.longdouble)]:
            run = _heyoka_route.route(tol, False, fp_type).integrate(heyoka_cell(cell), cell["theta0"],
                                                                     cell["dtheta0"], T_END, t_eval=probe.strobe_times)
            rows.append(dict(method="heyoka" + (" long double" if fp_type is np.longdouble else ""), setting=tol,
                             impacts=int(run.impact_times.size),
                             strobe_period=strobe_period(run.samples[:, 0], run.samples[:, 1])))
    for row in rows:
        print(f"  {row['method']:24} {row['setting']:<9.3g} impacts in [0, 800] {row['impacts']:5d}  "
              f"strobe period in 600-800: {row['strobe_period']}")
    return dict(cell="paper_default (A_h=3, A_v=2.3)", rows=rows,
                note="strobe period: smallest n <= 64 with |x_{k+n} - x_k| < 1e-6 over the window (None: none)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="two cells, few repeats, a short error table")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "kernel_throughput_quick" if args.quick else "kernel_throughput"
    info = machine()
    started = time.perf_counter()

    names = list(QUICK_CELLS if args.quick else CELLS)
    if _heyoka_route is None:
        print(f"heyoka not installed ({HEYOKA_MISSING}): its rows are skipped (pip install -e '.[bench]')")
    for method in METHODS:  # warm numba: every method, both dimensions
        for lyapunov in (False, True):
            run_cell(CELLS[names[0]], method, lyapunov, t_end=1.0, strobe_from=0.5)
    print(f"cells (tau = {T_END:g}, strobes from {WINDOW_FROM:g}, exponent over the same window):")
    # per cell, just before its runs: a zero amplitude costs no sine, and the load on a shared machine drifts
    if args.quick:
        rows, costs = time_cells(names, 3, 0.05, 500_000, 3)
    else:
        rows, costs = time_cells(names, 7, 0.5, 1_000_000, 5)
    # the raw Taylor step against its operation count, on the headline cell
    headline = CELLS[names[0]]
    operations = {}
    for n in (2, 4):
        ops = taylor_operations(TAYLOR_ORDER, headline["A_h"] != 0.0, headline["A_v"] != 0.0, n == 4)
        seconds = costs[names[0]][f"taylor_step_n{n}"][0]
        operations[f"n{n}"] = dict(ops, order=TAYLOR_ORDER, seconds=seconds,
                                   ns_per_multiply_add=seconds * 1e9 / ops["multiply_adds"])
        print(f"  Taylor step, order {TAYLOR_ORDER}, {'with' if n == 4 else 'without'} tangent: "
              f"{ops['multiply_adds']} multiply-adds + {ops['transcendental_calls']} sin/cos/pow calls in "
              f"{seconds * 1e9:.0f} ns = {seconds * 1e9 / ops['multiply_adds']:.2f} ns per multiply-add")
    event_cost = None
    if _heyoka_route is not None:
        event_cost = heyoka_event_cost(3, 0.05) if args.quick else heyoka_event_cost(7, 0.5)
        for r in rows:
            if r["method"] == "heyoka":
                # the call into Python, measured apart, added to the time inside the callback
                r["callback_share_with_call"] = (r["callback_seconds"] + r["n_impacts"]
                                                 * event_cost["seconds_per_trigger"]) / r["seconds"]
    print("which rtol gives which error:")
    if args.quick:
        tolerances = tolerance_table(QUICK_RTOLS, 100.0, 75.0, QUICK_HEYOKA_TOLS)
        sensitivity = None
    else:
        tolerances = tolerance_table(RTOLS, T_END, WINDOW_FROM, HEYOKA_TOLS)
        print("the paper's default cell, setting by setting:")
        sensitivity = sensitivity_table([1e-6, 1e-8, 1e-10, 1e-12, 1e-13])

    head = [r for r in rows if r["cell"] == names[0]]
    summary = {f"{r['method']} exponent {'on' if r['lyapunov'] else 'off'}":
               {k: r.get(k) for k in ("seconds", "cells_per_second", "best_seconds", "overhead_vs_rhs",
                                      "overhead_vs_rhs_best", "overhead_vs_steps", "overhead_vs_steps_best",
                                      "callback_share", *(f"heyoka_over_{m}" for m in METHODS))
                if k in r}
               for r in head}
    for method in {r["method"] for r in head}:
        for lyapunov in (False, True):
            mine = [r["cells_per_second"] for r in rows if r["method"] == method and r["lyapunov"] == lyapunov]
            summary[f"{method} exponent {'on' if lyapunov else 'off'}"]["median_cells_per_second_over_cells"] = \
                statistics.median(mine)
    info["load_average_end"] = machine()["load_average"]
    info["wall_seconds"] = time.perf_counter() - started
    payload = dict(mode="quick" if args.quick else "full", machine=info, t_end=T_END, window_from=WINDOW_FROM,
                   cells=CELLS, headline_cell=names[0], raw_costs_seconds=costs, taylor_step_operations=operations,
                   raw_costs_are="(median, fastest) per call", rows=rows, summary=summary,
                   tolerance_table=tolerances, sensitivity_table=sensitivity, heyoka_event_cost=event_cost,
                   heyoka=("not installed: " + HEYOKA_MISSING) if _heyoka_route is None else dict(
                       version=_heyoka_version(), tol=HEYOKA_TOL,
                       note="ratios heyoka_over_<method> = heyoka's CPU time / rocksweep's, same cell, same run; "
                            "callback_share: CPU time inside the Python impact callback (profiled run) / "
                            "heyoka's median time; the call into the callback is not inside it: "
                            "heyoka_event_cost.seconds_per_trigger measures that call (and the step cut) "
                            "with a no-op callback"))
    with open(args.out / f"{stem}.json", "w") as f:
        json.dump(_finite_json(payload), f, indent=1, allow_nan=False)
    fields = ["cell", "method", "lyapunov", "seconds", "cells_per_second", "best_seconds", "repeats", "n_rhs",
              "n_steps", "n_dense", "n_impacts", "n_rest", "exponent", "overhead_vs_rhs", "overhead_vs_rhs_best",
              "overhead_vs_steps", "overhead_vs_steps_best", "status", "callback_share",
              "callback_seconds_per_impact", "callback_share_with_call"] + [f"heyoka_over_{m}" for m in METHODS]
    with open(args.out / f"{stem}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k) for k in fields})

    print(f"\nheadline cell {names[0]}:")
    for key, s in summary.items():
        print(f"  {key:20} {s['seconds'] * 1e3:7.2f} ms (fastest {s['best_seconds'] * 1e3:.2f})  "
              f"{s['cells_per_second']:6.1f} cells/s/core  (median over the cells "
              f"{s['median_cells_per_second_over_cells']:.1f})"
              + (f"  overhead x{s['overhead_vs_rhs']:.2f} (fastest x{s['overhead_vs_rhs_best']:.2f}) vs n_rhs x rhs"
                 if s.get("overhead_vs_rhs") else "")
              + (f", x{s['overhead_vs_steps']:.2f} (x{s['overhead_vs_steps_best']:.2f}) vs steps + dense"
                 if s.get("overhead_vs_steps") else ""))
    for r in rows:
        if r["method"] == "heyoka":
            print(f"  heyoka / rocksweep, {r['cell']}, exponent {'on ' if r['lyapunov'] else 'off'}: "
                  + ", ".join(f"{m} {r[f'heyoka_over_{m}']:.3f}" for m in METHODS)
                  + f"  (impact callback {100 * r['callback_share']:.1f} % of heyoka's time inside it, "
                  f"{100 * r.get('callback_share_with_call', math.nan):.1f} % with the call into it)")
    print(f"wrote {args.out / stem}.{{json,csv}} in {info['wall_seconds']:.0f} s at commit {info['commit']}; "
          "load average "
          f"{info['load_average']} -> {info['load_average_end']}")
    return 0


def _heyoka_version() -> str:
    from importlib.metadata import version

    return version("heyoka")


if __name__ == "__main__":
    sys.exit(main())
