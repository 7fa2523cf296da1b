"""Work-precision benchmark: error against time for rocksweep and the routes a user could take instead.

    python benchmarks/work_precision.py [--quick] [--out DIR]

For each cell of ``_cases.CASES`` a reference is computed: the exact answer for free rocking;
otherwise heyoka.py's Taylor integrator in long double at tol 1e-18 (``_heyoka_route``) when heyoka
is installed, else scipy's DOP853 at the tightest tolerance it accepts, with located terminal
events and a restart at every impact (``_scipy_route``). With heyoka both are computed and their
disagreement, scipy's floor, is printed. Every contender is run at a range of settings:

    rocksweep  every adaptive method of ``rocksweep.vocabulary.METHODS`` (all but "paper"),
               rtol 1e-3 ... 1e-13 (atol = rtol/100), as "rocksweep <method>"
    rocksweep  method="paper"   Ralston RK2 at fixed steps 0.016 ... 0.004/64 (the paper's is 0.004)
    scipy      solve_ivp DOP853 and RK45 with terminal events and restarts, across rtol (atol = rtol/100)
    heyoka     heyoka.py's adaptive Taylor method (``_heyoka_route``), tol 1e-4 ... 1e-15, if installed

Error = the largest of max(|dTheta|, |dTheta'|) at the case's horizon, max |d tau| over the impact
times up to it, and |d tau| of the total time at rest. The impacts that count (faster than
``COUNTED_SPEED``, and outside a chattering tail that the run sums analytically by its own stated
rule) are compared in order; a run with a different count, or an impact of the wrong sign, has
missed or spurious impacts and is credited with no error level: a missed impact is an error, not
a saving. Times are CPU-time medians over repeats (``CLOCK``),
numba warmed.

Writes ``work_precision.csv``, ``work_precision.json`` and ``work_precision.png`` into ``--out``
(default ``benchmarks/results``) and prints the speed ratios at equal error, among them every
adaptive rocksweep method's against heyoka at 1e-8 ... 1e-13.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _scipy_route  # noqa: E402

try:  # optional: pip install -e '.[bench]'
    import _heyoka_route  # noqa: E402
except ImportError as missing:
    _heyoka_route = None
    HEYOKA_MISSING = f"{missing}"
else:
    HEYOKA_MISSING = ""
from _cases import CASES, FORCING_PERIOD, PAPER_PSI, Case, exact_free_rocking  # noqa: E402

import rocksweep  # noqa: E402
from rocksweep.kernel import loop as kernel  # noqa: E402
from rocksweep.kernel.impact import CHATTER_AMPLITUDE_PER_ATOL  # noqa: E402
from rocksweep.vocabulary import DEFAULT_METHOD, METHODS  # noqa: E402

# "paper" is the fixed-step scheme, swept over its step; every other method is adaptive, swept over
# rtol, so that a method added to the kernel appears here without edits.
FIXED_STEP_METHOD = "paper"
ADAPTIVE_METHODS = tuple(m for m in METHODS if m != FIXED_STEP_METHOD)

# Impacts slower than this (pre-impact |Theta'|) are the tail of a chattering sequence, within
# ~1e-6 tau of its accumulation point; they are neither counted nor timed.
COUNTED_SPEED = 1e-7
# An error level is only claimed where it is this far above the reference's own uncertainty.
FLOOR_MARGIN = 3.0
TARGETS = (1e-6, 1e-8, 1e-10, 1e-12, 1e-13)
# the levels at which every adaptive rocksweep method is compared with heyoka
HEYOKA_LEVELS = (1e-8, 1e-10, 1e-12, 1e-13)
# heyoka at its tightest double tolerance must find the reference's impact times this closely,
# else its rows are flagged (a route that disagrees is not a contender)
HEYOKA_AGREEMENT = 1e-10
HEYOKA_TIGHTEST_TOL = 1e-15
REFERENCE_VARIANT_TOL = 1e-16  # the long-double reference's floor: its distance to this looser run
# Timings are CPU seconds of this (single-threaded) process: on a machine shared with other jobs,
# wall time also counts the time the scheduler gave to them. Wall-clock medians are kept beside.
CLOCK = time.process_time
PAPER_STEP = kernel.PAPER_STEP  # 0.004, the step the paper's scheme runs at
# Step budget of a kernel run, per unit of horizon / step: generous for any run that does not
# stall, small enough that one that does (crawling at a cut step) ends in a fraction of a second.
STEP_BUDGET_FACTOR = 20

FULL = dict(
    kernel_rtol=[10.0 ** -k for k in range(3, 14)],
    taylor_extra_rtol=[1e-14, 1e-15],
    paper_steps=[PAPER_STEP * 2.0 ** k for k in range(2, -7, -1)],
    scipy_dop853_rtol=[10.0 ** -k for k in range(4, 14)],
    scipy_rk45_rtol=[10.0 ** -k for k in range(3, 11)],
    heyoka_tol=[10.0 ** -k for k in range(4, 16)],
    kernel_min_seconds=0.3, kernel_min_repeats=5, scipy_repeats=3, scipy_single_above=1.5,
)
QUICK = dict(
    kernel_rtol=[1e-4, 1e-7, 1e-10, 1e-13],
    paper_steps=[2.0 * PAPER_STEP, PAPER_STEP, 0.5 * PAPER_STEP],
    scipy_dop853_rtol=[1e-4, 1e-8],
    scipy_rk45_rtol=[1e-4],
    heyoka_tol=[1e-4, 1e-8, 1e-12, 1e-15],
    kernel_min_seconds=0.02, kernel_min_repeats=3, scipy_repeats=1, scipy_single_above=0.0,
)


@dataclass
class Outcome:
    """What a run produced, in the form the error measure needs."""

    theta: float
    dtheta: float
    impact_times: np.ndarray
    impact_velocities: np.ndarray
    n_rhs: int
    time_at_rest: float
    failed: str = ""
    # a chattering tail whose excursions are below this (in Theta) may be summed analytically
    # instead of listed impact by impact (rocksweep: CHATTER_AMPLITUDE_PER_ATOL x atol)
    summed_amplitude: float = 0.0
    n_steps: int = 0  # steps taken (heyoka's Taylor steps evaluate no right-hand side: n_rhs is 0)


@dataclass
class Reference:
    outcome: Outcome
    source: str
    floor: float  # estimate of the reference's own error in the same measure
    seconds: float
    checks: dict[str, float] = field(default_factory=dict)


def median_time(run: Callable[[], Any], min_repeats: int, min_seconds: float = 0.0,
                single_above: float = math.inf) -> tuple[float, Any, int, float, float]:
    """(median CPU seconds, last result, repeats, fastest CPU seconds, median wall seconds) of
    ``run()`` over at least ``min_repeats`` calls and ``min_seconds`` of CPU time. A first call
    slower than ``single_above`` seconds is not repeated.
    """
    times: list[float] = []
    walls: list[float] = []
    result = None
    while True:
        wall, start = time.perf_counter(), CLOCK()
        result = run()
        times.append(CLOCK() - start)
        walls.append(time.perf_counter() - wall)
        if len(times) == 1 and times[0] > single_above:
            break
        if len(times) >= min_repeats and sum(times) >= min_seconds:
            break
    return statistics.median(times), result, len(times), min(times), statistics.median(walls)


def excursion_amplitudes(cell: _scipy_route.Cell, times: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Amplitude in Theta of the excursion that follows each impact, (e v)^2 / (2 min |Theta''(0)|),
    while both sides pull the block back to the base; inf otherwise (no chattering there)."""
    out = np.full(times.size, math.inf)
    for k, (t, v) in enumerate(zip(times, velocities)):
        new_side = -math.copysign(1.0, v)  # Theta' < 0 at the impact: the block lands on the left corner
        a_new = new_side * cell.theta_ddot(t, 0.0, new_side)
        a_old = -new_side * cell.theta_ddot(t, 0.0, -new_side)
        if a_new < 0.0 and a_old < 0.0:
            out[k] = (cell.e * v) ** 2 / (2.0 * min(-a_new, -a_old))
    return out


def counted(cell: _scipy_route.Cell, outcome: Outcome, summed_amplitude: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, velocities) of the impacts that count: faster than COUNTED_SPEED, and outside a
    chattering tail that the run may sum analytically (excursions above 4 x its summed amplitude)."""
    keep = np.abs(outcome.impact_velocities) > COUNTED_SPEED
    if summed_amplitude > 0.0:
        keep &= excursion_amplitudes(cell, outcome.impact_times, outcome.impact_velocities) > 4.0 * summed_amplitude
    return outcome.impact_times[keep], outcome.impact_velocities[keep]


def measure(cell: _scipy_route.Cell, ref: Outcome, run: Outcome) -> dict[str, Any]:
    """Error of ``run`` against ``ref``: state at the horizon, impact times, time at rest, impacts.

    The impacts that count (``counted``, with the run's own summed amplitude applied to both lists)
    are compared in order; a different count, or a velocity of the wrong sign, is a missed or
    spurious impact. The run's total time at rest checks the chattering tails it summed.
    """
    t_ref, v_ref = counted(cell, ref, run.summed_amplitude)
    t_run, v_run = counted(cell, run, run.summed_amplitude)
    n = min(t_ref.size, t_run.size)
    impact_error = float(np.max(np.abs(t_ref[:n] - t_run[:n]))) if n else 0.0
    wrong_sign = int(np.sum(np.sign(v_ref[:n]) != np.sign(v_run[:n])))
    state_error = max(abs(run.theta - ref.theta), abs(run.dtheta - ref.dtheta))
    if run.failed or not math.isfinite(state_error):
        state_error = math.inf
    rest_error = float(abs(run.time_at_rest - ref.time_at_rest))
    return dict(state_error=float(state_error), impact_time_error=impact_error, rest_time_error=rest_error,
                error=max(state_error, impact_error, rest_error), impacts_ref=int(t_ref.size),
                impacts_found=int(t_run.size), impacts_missed=max(0, int(t_ref.size - t_run.size)) + wrong_sign,
                impacts_spurious=max(0, int(t_run.size - t_ref.size)))


def scipy_outcome(case: Case, horizon: float, method: str, rtol: float, atol: float, **kwargs: Any) -> Outcome:
    cell = _scipy_route.Cell(psi=PAPER_PSI, **case.params)
    run = _scipy_route.integrate(cell, case.theta0, case.dtheta0, horizon, method=method, rtol=rtol,
                                 atol=atol, **kwargs)
    at_rest = sum(end - start for start, end in run.rest_times)
    return Outcome(run.theta, run.dtheta, run.impact_times, run.impact_velocities, run.n_rhs, at_rest, run.failed)


def kernel_outcome(case: Case, horizon: float, method: str, rtol: float = 1e-10, atol: float = 1e-12,
                   paper_step: float = PAPER_STEP) -> Outcome:
    max_steps = int(STEP_BUDGET_FACTOR * horizon / min(paper_step, 1e-3)) + 100_000
    r = rocksweep.simulate(**case.simulate_kwargs(), t_end=horizon, t_eval=[horizon], method=method, rtol=rtol,
                           atol=atol, paper_step=paper_step, max_steps=max_steps)
    failed = "" if r.status_code == 0 else r.status
    return Outcome(float(r.theta[0]), float(r.dtheta[0]), r.impact_times, r.impact_velocities, r.n_rhs,
                   r.time_at_rest, failed, summed_amplitude=CHATTER_AMPLITUDE_PER_ATOL * atol, n_steps=r.n_steps)


def heyoka_outcome(case: Case, horizon: float, tol: float, fp_type: type = float) -> Outcome:
    """heyoka's Taylor integrator at ``tol``; its integrator is built (and JIT-compiled) once per
    tol and number type, before anything is timed (``_heyoka_route.route``)."""
    cell = _heyoka_route.Cell(psi=PAPER_PSI, **case.params)
    run = _heyoka_route.route(tol, False, fp_type).integrate(cell, case.theta0, case.dtheta0, horizon)
    at_rest = sum(end - start for start, end in run.rest_times)
    return Outcome(run.theta, run.dtheta, run.impact_times.astype(float), run.impact_velocities.astype(float), 0,
                   at_rest, run.failed, n_steps=run.n_steps)


def reference(case: Case, horizon: float, long_double: bool = True) -> Reference:
    """The exact answer for free rocking, else heyoka in long double (``long_double`` and heyoka
    installed), else scipy DOP853 at the tightest tolerance.

    The floor is an estimate of the reference's own error: for scipy the largest difference, in the
    error measure, between it and two variants of it (rtol 1e-13; a step cap of a fortieth of the
    forcing period); for heyoka in long double its difference from the same at tol 1e-16. With
    heyoka, ``checks`` also holds the scipy reference's distance from the long-double one (scipy's
    floor) and heyoka's in double at tol 1e-15 (the validation of the contender, flagged in
    ``heyoka_validation`` beyond ``HEYOKA_AGREEMENT``).
    """
    start = time.perf_counter()
    tight = scipy_outcome(case, horizon, "DOP853", _scipy_route.TIGHTEST_RTOL, _scipy_route.TIGHTEST_ATOL)
    seconds = time.perf_counter() - start
    if tight.failed:
        raise RuntimeError(f"reference for case `{case.name}` failed: {tight.failed}")
    cell = _scipy_route.Cell(psi=PAPER_PSI, **case.params)
    looser = scipy_outcome(case, horizon, "DOP853", 1e-13, 1e-15)
    capped = scipy_outcome(case, horizon, "DOP853", _scipy_route.TIGHTEST_RTOL, _scipy_route.TIGHTEST_ATOL,
                           max_step=FORCING_PERIOD / 40.0)
    scipy_checks = {"rtol=1e-13": measure(cell, tight, looser)["error"],
                    "max_step=T/40": measure(cell, tight, capped)["error"]}
    checks = dict(scipy_checks)
    ref, source, floor = tight, (f"scipy DOP853 rtol={_scipy_route.TIGHTEST_RTOL:.3g} "
                                 f"atol={_scipy_route.TIGHTEST_ATOL:g}"), max(scipy_checks.values())
    if long_double and _heyoka_route is not None:
        start = time.perf_counter()
        extended = heyoka_outcome(case, horizon, _heyoka_route.LONG_DOUBLE_TOL, np.longdouble)
        seconds = time.perf_counter() - start
        if extended.failed:
            raise RuntimeError(f"long-double reference for case `{case.name}` failed: {extended.failed}")
        variant = heyoka_outcome(case, horizon, REFERENCE_VARIANT_TOL, np.longdouble)
        double = heyoka_outcome(case, horizon, HEYOKA_TIGHTEST_TOL)
        checks = {f"long double tol={REFERENCE_VARIANT_TOL:g}": measure(cell, extended, variant)["error"],
                  "scipy reference vs long double": measure(cell, extended, tight)["error"],
                  **{f"scipy {k}": v for k, v in scipy_checks.items()},
                  f"heyoka double tol={HEYOKA_TIGHTEST_TOL:g} vs long double": measure(cell, extended, double)["error"],
                  f"heyoka double tol={HEYOKA_TIGHTEST_TOL:g} vs scipy reference": measure(cell, tight, double)["error"],
                  "heyoka double impact times vs scipy reference": _impact_time_distance(cell, tight, double)}
        ref, floor = extended, checks[f"long double tol={REFERENCE_VARIANT_TOL:g}"]
        source = f"heyoka long double tol={_heyoka_route.LONG_DOUBLE_TOL:g}"
    if case.kind == "exact":
        theta, dtheta, times, velocities = exact_free_rocking(case, horizon)
        exact = Outcome(theta, dtheta, np.array(times), np.array(velocities), 0, 0.0)
        checks["scipy reference vs exact"] = measure(cell, exact, tight)["error"]
        if ref is not tight:
            checks["long double vs exact"] = measure(cell, exact, ref)["error"]
        return Reference(exact, "exact (quadrature of the energy integral)", 0.0, seconds, checks)
    return Reference(ref, source, floor, seconds, checks)


def _impact_time_distance(cell: _scipy_route.Cell, ref: Outcome, run: Outcome) -> float:
    """max |d tau| over the impacts that count, inf if the two lists differ in length."""
    m = measure(cell, ref, run)
    return m["impact_time_error"] if m["impacts_missed"] == 0 and m["impacts_spurious"] == 0 else math.inf


def heyoka_validation(refs: dict[str, "Reference"]) -> dict[str, dict[str, Any]]:
    """Per case: heyoka (double, tol 1e-15) against the scipy reference's impact times; flagged
    beyond ``HEYOKA_AGREEMENT``."""
    out = {}
    for name, ref in refs.items():
        distance = ref.checks.get("heyoka double impact times vs scipy reference")
        if distance is not None:
            out[name] = dict(impact_time_distance=distance, flagged=not distance <= HEYOKA_AGREEMENT)
    return out


def contenders(settings: dict[str, Any]) -> list[tuple[str, str, float, Callable[[Case, float], Outcome], str]]:
    """(method, setting label, setting value, run(case, horizon), timing class) for every contender.

    heyoka's runs, fast as the kernel's, are timed as the kernel's are (``kernel`` class).
    """
    out = []
    for method in ADAPTIVE_METHODS:
        # the Taylor method's order keeps rising below rtol 1e-13 (DOP853's steps underflow there)
        extra = settings.get("taylor_extra_rtol", []) if method == "taylor" else []
        for rtol in list(settings["kernel_rtol"]) + extra:
            out.append((f"rocksweep {method}", f"rtol={rtol:.0e}", rtol,
                        lambda c, T, r=rtol, m=method: kernel_outcome(c, T, m, r, r * 1e-2), "kernel"))
    for step in settings["paper_steps"]:
        out.append((f"rocksweep {FIXED_STEP_METHOD}", f"step={step:.4g}", step,
                    lambda c, T, h=step: kernel_outcome(c, T, FIXED_STEP_METHOD, paper_step=h), "kernel"))
    for rtol in settings["scipy_dop853_rtol"]:
        out.append(("scipy DOP853", f"rtol={rtol:.0e}", rtol,
                    lambda c, T, r=rtol: scipy_outcome(c, T, "DOP853", r, r * 1e-2), "scipy"))
    for rtol in settings["scipy_rk45_rtol"]:
        out.append(("scipy RK45", f"rtol={rtol:.0e}", rtol,
                    lambda c, T, r=rtol: scipy_outcome(c, T, "RK45", r, r * 1e-2), "scipy"))
    if _heyoka_route is not None:
        for tol in settings["heyoka_tol"]:
            out.append(("heyoka", f"tol={tol:.0e}", tol, lambda c, T, t=tol: heyoka_outcome(c, T, t), "kernel"))
    return out


def pareto(points: list[tuple]) -> list[tuple]:
    """The points (error, seconds, ...) no other point beats in both, sorted by decreasing error
    (of points with the same seconds, the smallest error; anything after the two is carried)."""
    front: list[tuple] = []
    for point in sorted(points, key=lambda p: (p[1], p[0])):
        if not front or point[0] < front[-1][0]:
            front.append(point)
    return front


def cost_at(points: list[tuple[float, float]], target: float) -> tuple[float | None, str]:
    """Seconds to reach an error <= ``target``, interpolated on the log-log front.

    Returns (seconds, how): how is "interpolated", "at most" (the cheapest point is already below the
    target: its time bounds the cost from above) or "unreachable" (None: no setting gets there).
    """
    bracket = front_bracket([dict(error=e, seconds=s, impacts_ok=True) for e, s in points], target)
    if bracket is None:
        return None, "unreachable"
    return (cost_between(bracket, [r["seconds"] for r in bracket], target),
            "at most" if len(bracket) == 1 else "interpolated")


def front_bracket(rows: list[dict[str, Any]], target: float) -> list[dict[str, Any]] | None:
    """The rows the cost at ``target`` is read from, on the front (``pareto``) of the (error,
    seconds) of ``rows`` (each with "error", "seconds", "impacts_ok"; a run that missed or added an
    impact, or whose error is not finite and positive, is left out): the two it is interpolated
    between, the one whose time bounds it ("at most": the cheapest is already below the target),
    or None (unreachable)."""
    usable = [r for r in rows if r["impacts_ok"] and math.isfinite(r["error"]) and r["error"] > 0.0]
    front = [usable[i] for _, _, i in pareto([(r["error"], r["seconds"], i) for i, r in enumerate(usable)])]
    if not front or front[-1]["error"] > target:
        return None
    if front[0]["error"] <= target:
        return [front[0]]
    for r0, r1 in zip(front, front[1:]):
        if r0["error"] >= target >= r1["error"]:
            return [r0, r1]
    return None


def cost_between(bracket: list[dict[str, Any]], seconds: list[float], target: float) -> float:
    """The cost at ``target`` interpolated on the log-log line through the bracket's (error,
    seconds), with the bracket's times replaced by ``seconds`` (one per row; a one-row bracket: its time)."""
    if len(bracket) == 1:
        return seconds[0]
    e0, e1 = bracket[0]["error"], bracket[1]["error"]
    x = (math.log(target) - math.log(e0)) / (math.log(e1) - math.log(e0))
    return math.exp(math.log(seconds[0]) + x * (math.log(seconds[1]) - math.log(seconds[0])))


def paired_equal_error(ours: list[dict[str, Any]], theirs: list[dict[str, Any]], runs: dict[tuple, Callable[[], Any]],
                       target: float, rounds: int, clock: Callable[[], float] = CLOCK,
                       min_seconds: float = 0.005) -> dict[str, Any] | None:
    """heyoka's cost / ours at equal error ``target``, taken round by round: in each round the rows
    that bracket the target on each front (``front_bracket``) are timed back to back, ours first in
    even rounds and theirs first in odd ones, each timing repeating its run until ``min_seconds``
    (as its median row time says); the round's ratio is their costs interpolated on the fixed
    errors of the run of record (``cost_between``). Returns the median over ``rounds`` of the
    rounds' ratios, the rounds, and the settings timed; None where either cannot reach the target.
    Rows measured minutes apart can see two speeds of this machine (``machine_speed.py``); a round
    rarely does. ``runs`` maps (method, setting value) to a call of that run."""
    mine, other = front_bracket(ours, target), front_bracket(theirs, target)
    if mine is None or other is None or rounds <= 0:
        return None
    repeats = {id(r): max(1, math.ceil(min_seconds / max(r["seconds"], 1e-9))) for r in mine + other}

    def timed(bracket: list[dict[str, Any]]) -> list[float]:
        out = []
        for r in bracket:
            run, n = runs[(r["method"], r["value"])], repeats[id(r)]
            start = clock()
            for _ in range(n):
                run()
            out.append((clock() - start) / n)
        return out

    ratios = []
    for i in range(rounds):
        if i % 2 == 0:
            t_mine = timed(mine)
            t_other = timed(other)
        else:
            t_other = timed(other)
            t_mine = timed(mine)
        ratios.append(cost_between(other, t_other, target) / cost_between(mine, t_mine, target))
    return dict(speedup=statistics.median(ratios), rounds=rounds,
                settings=[r["value"] for r in mine], heyoka_settings=[r["value"] for r in other])


def ratio(t_other: float | None, how_other: str, t_kernel: float | None, how_kernel: str) -> tuple[float | None, str]:
    """Speed-up t_other / t_kernel and what it is: "=" both interpolated, ">=" only the kernel's cost is
    an upper bound, "<=" only the other's is, "~" both are (then it compares cheapest settings only)."""
    if not t_other or not t_kernel:
        return None, ""
    kind = {(False, False): "=", (True, False): ">=", (False, True): "<=", (True, True): "~"}
    return t_other / t_kernel, kind[(how_kernel == "at most", how_other == "at most")]


def paper_order(paper_rows: list[dict[str, Any]]) -> float | None:
    """Observed order of the paper's scheme: least-squares slope of log error against log step."""
    pts = [(math.log(r["value"]), math.log(r["error"])) for r in paper_rows
           if r["impacts_ok"] and math.isfinite(r["error"]) and r["error"] > 0]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def summarise(rows: list[dict[str, Any]], refs: dict[str, Reference]) -> dict[str, Any]:
    """Speed ratios at equal error, per case: the default method vs scipy DOP853, RK45 and the paper's
    scheme; every adaptive rocksweep method vs heyoka (``vs_heyoka``, when heyoka ran).

    Levels: the paper's own error (its scheme at step 0.004) and ``TARGETS``. A level below
    ``FLOOR_MARGIN`` times the reference floor is reported but flagged as not measurable.
    """
    summary: dict[str, Any] = {}
    for name, ref in refs.items():
        mine = [r for r in rows if r["case"] == name]

        def curve(method: str) -> list[tuple[float, float]]:
            return [(r["error"], r["seconds"]) for r in mine if r["method"] == method and r["impacts_ok"]]

        paper_rows = [r for r in mine if r["method"] == "rocksweep paper"]
        own = next((r for r in paper_rows if math.isclose(r["value"], PAPER_STEP)), None)
        entry: dict[str, Any] = {"reference_floor": ref.floor, "paper_order": paper_order(paper_rows), "levels": []}
        levels: list[tuple[str, float]] = []
        if own is not None:
            entry["paper"] = {k: own[k] for k in ("error", "seconds", "impacts_found", "impacts_ref", "failed",
                                                  "impacts_ok")}
            if own["impacts_ok"] and math.isfinite(own["error"]):
                levels.append(("paper's own error", own["error"]))
        valid = [r for r in paper_rows if r["impacts_ok"] and math.isfinite(r["error"])]
        if valid:
            best = min(valid, key=lambda r: r["error"])
            entry["paper_best"] = {k: best[k] for k in ("value", "error", "seconds")}
            if own is None or not math.isclose(best["value"], PAPER_STEP):
                levels.append(("paper's best error", best["error"]))
        levels += [(f"{t:.0e}", t) for t in TARGETS]
        kernel = curve(f"rocksweep {DEFAULT_METHOD}")
        heyoka = curve("heyoka")
        for label, target in levels:
            level: dict[str, Any] = {"level": label, "error": target,
                                     "measurable": target > FLOOR_MARGIN * ref.floor}
            t_kernel, how_kernel = cost_at(kernel, target)
            level["rocksweep_seconds"], level["rocksweep_how"] = t_kernel, how_kernel
            for key, method in (("scipy_dop853", "scipy DOP853"), ("scipy_rk45", "scipy RK45"),
                                ("paper", "rocksweep paper")):
                t_other, how_other = cost_at(curve(method), target)
                level[f"{key}_seconds"], level[f"{key}_how"] = t_other, how_other
                level[f"speedup_vs_{key}"], level[f"speedup_vs_{key}_kind"] = ratio(t_other, how_other,
                                                                                   t_kernel, how_kernel)
            if heyoka:
                level["heyoka_seconds"], level["heyoka_how"] = cost_at(heyoka, target)
                level["vs_heyoka"] = {}
                for method in ADAPTIVE_METHODS:
                    t_mine, how_mine = cost_at(curve(f"rocksweep {method}"), target)
                    speedup, kind = ratio(level["heyoka_seconds"], level["heyoka_how"], t_mine, how_mine)
                    level["vs_heyoka"][f"rocksweep {method}"] = dict(
                        rocksweep_seconds=t_mine, rocksweep_how=how_mine, speedup=speedup, kind=kind)
            entry["levels"].append(level)
        default = [r for r in mine if r["method"] == f"rocksweep {DEFAULT_METHOD}" and math.isclose(r["value"], 1e-10)]
        if default:
            entry["default_tolerance"] = {k: default[0][k] for k in ("error", "seconds", "impacts_ok")}
        summary[name] = entry
    return summary


def cost_per_rhs(rows: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Median CPU seconds per right-hand-side evaluation, per case and method (over its settings):
    at similar evaluation counts, the ratio between two methods is their speed ratio."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        if r["n_rhs"] > 0 and not r["failed"]:
            out.setdefault(r["case"], {}).setdefault(r["method"], []).append(r["seconds"] / r["n_rhs"])
    return {case: {m: statistics.median(v) for m, v in per.items()} for case, per in out.items()}


def label_evidence() -> list[dict[str, Any]]:
    """The kernel's exponent and strobe period for each case's cell and for (A_h, A_v) = (3, 2.3)."""
    cells = [(c.name, c.simulate_kwargs()) for c in CASES if c.kind != "exact"]
    cells.append(("A_h=3, A_v=2.3 (not used: periodic)",
                  dict(A_h=3.0, A_v=2.3, e=0.912, Omega=15.708, psi=PAPER_PSI, dtheta0=0.1)))
    out = []
    for name, kwargs in cells:
        r = rocksweep.simulate(**kwargs, t_end=800.0, strobe_from=600.0, lyapunov=True, lyapunov_from=200.0)
        x = np.column_stack([r.strobe_theta, r.strobe_dtheta])
        period = next((n for n in range(1, 65) if np.max(np.abs(x[n:] - x[:-n])) < 1e-6), None)
        out.append(dict(cell=name, lyapunov=r.lyapunov, lyapunov_stderr=r.lyapunov_stderr, strobe_period=period,
                        state=r.state, n_rest=r.n_rest))
    return out


def horizon_scan() -> None:
    """The reference floor (see ``reference``) at several horizons: where the chaotic horizons come from."""
    for name, horizons in (("damped_chaotic", (4, 6, 8, 10, 12, 16)), ("undamped_chaotic", (10, 20, 30, 40, 60))):
        case = next(c for c in CASES if c.name == name)
        for horizon in horizons:
            ref = reference(case, float(horizon))
            print(f"{name:17} tau={horizon:3d}: impacts {ref.outcome.impact_times.size:3d}, reference floor "
                  f"{ref.floor:.1e} {ref.checks}")


def machine() -> dict[str, Any]:
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        pass
    import subprocess

    import numba
    import scipy
    try:
        root = Path(__file__).resolve().parent.parent
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=root, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "rocksweep"], capture_output=True, text=True,
                               cwd=root, timeout=10).stdout.strip()
        commit = commit + ("+modified rocksweep/" if dirty else "") if commit else "unknown"
    except (OSError, subprocess.SubprocessError):
        commit = "unknown"
    return dict(cpu=model or platform.processor(), cores=os.cpu_count(), python=platform.python_version(),
                numpy=np.__version__, scipy=scipy.__version__, numba=numba.__version__,
                rocksweep=rocksweep.__version__, commit=commit, numba_cache_dir=os.environ.get("NUMBA_CACHE_DIR"),
                load_average=list(os.getloadavg()))


def plot(rows: list[dict[str, Any]], refs: dict[str, Reference], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    styles = {"rocksweep dop853": ("C0", "o", "-"), "rocksweep paper": ("C3", "*", "-"),
              "scipy DOP853": ("C1", "s", "-"), "scipy RK45": ("C2", "^", "-"), "heyoka": ("C4", "D", "-")}
    # a method added to the kernel gets a colour of its own
    for k, method in enumerate(m for m in ADAPTIVE_METHODS if f"rocksweep {m}" not in styles):
        styles[f"rocksweep {method}"] = (f"C{5 + k % 5}", "v", "--")
    present = {r["method"] for r in rows}
    styles = {m: style for m, style in styles.items() if m in present}
    names = list(refs)
    ncols = 3
    nrows = math.ceil(len(names) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.4 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        mine = [r for r in rows if r["case"] == name]
        for method, (color, marker, line) in styles.items():
            # in the order of the sweep (loosest setting first), so that timing noise shows as noise
            pts = sorted(((r["value"], r["seconds"], r["error"], r["impacts_ok"]) for r in mine
                          if r["method"] == method and math.isfinite(r["error"]) and r["error"] > 0), reverse=True)
            ok = [(s, e) for _, s, e, good in pts if good]
            bad = [(s, e) for _, s, e, good in pts if not good]
            if ok:
                ax.plot(*zip(*ok), color=color, marker=marker, linestyle=line or "none", ms=5, label=method)
            if bad:
                ax.plot(*zip(*bad), color=color, marker=marker, linestyle="none", ms=7, mfc="none",
                        label=f"{method}: impacts missed")
        failed = [f"{r['method'].replace('rocksweep ', '')} {r['setting']}" for r in mine
                  if not math.isfinite(r["error"])]
        if failed:
            ax.text(0.02, 0.02, "not drawn (no result): " + "; ".join(failed), transform=ax.transAxes, fontsize=6,
                    va="bottom", wrap=True)
        if refs[name].floor > 0:
            ax.axhline(refs[name].floor, color="0.5", linestyle=":", lw=1, label="reference floor")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("CPU seconds (median)", fontsize=8)
        ax.set_ylabel("error", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="major", alpha=0.3)
    spare = list(axes.flat)[len(names):]
    for ax in spare:
        ax.axis("off")
    handles: dict[str, Any] = {}
    for ax in axes.flat:
        for h, l in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(l, h)
    if spare:
        spare[0].legend(list(handles.values()), list(handles.keys()), loc="center", fontsize=8, frameon=False)
        fig.tight_layout()
    else:
        fig.tight_layout(rect=(0, 0.12, 1, 1))
        fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=5, fontsize=8,
                   frameon=False)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def fmt(x: float | None, spec: str = ".3g") -> str:
    return "-" if x is None else format(x, spec)


def add_paired_ratios(summary: dict[str, Any], rows: list[dict[str, Any]], cases: list[Case], settings: dict[str, Any],
                      quick: bool, rounds: int, clock: Callable[[], float] = CLOCK) -> None:
    """The default method's paired ratio against heyoka (``paired_equal_error``) at every heyoka
    level both reach, written beside the unpaired one as ``vs_heyoka[method]["paired"]``."""
    heyoka_labels = {f"{x:.0e}" for x in HEYOKA_LEVELS}
    method = f"rocksweep {DEFAULT_METHOD}"
    started = time.perf_counter()
    for case in cases:
        horizon = case.quick_horizon if quick else case.horizon
        runs = {(m, value): (lambda run=run: run(case, horizon))
                for m, _, value, run, _ in contenders(settings) if m in (method, "heyoka")}
        ours = [r for r in rows if r["case"] == case.name and r["method"] == method]
        theirs = [r for r in rows if r["case"] == case.name and r["method"] == "heyoka"]
        for level in summary[case.name]["levels"]:
            # by label: a paper's-error level that happened to equal one of them is not one of them
            if "vs_heyoka" not in level or level["level"] not in heyoka_labels:
                continue
            paired = paired_equal_error(ours, theirs, runs, level["error"], rounds, clock=clock)
            if paired is not None:
                paired["kind"] = level["vs_heyoka"][method]["kind"]   # the same bracket: the same kind of bound
                level["vs_heyoka"][method]["paired"] = paired
    print(f"paired equal-error ratios: {rounds} rounds per level in {time.perf_counter() - started:.0f} s", flush=True)


def print_summary(summary: dict[str, Any]) -> None:
    def speed(lv: dict[str, Any], key: str) -> str:
        value = lv.get(f"speedup_vs_{key}")
        return "unreachable" if value is None else f"{lv[f'speedup_vs_{key}_kind']}{value:.3g}x"

    for name, entry in summary.items():
        order = entry["paper_order"]
        print(f"\n[{name}] reference floor {entry['reference_floor']:.1e}; paper scheme's observed order "
              f"{'-' if order is None else format(order, '.2f')}")
        if "paper" in entry:
            p = entry["paper"]
            print(f"  paper scheme at 0.004: error {p['error']:.2e} in {p['seconds'] * 1e3:.2f} ms, "
                  f"impacts {p['impacts_found']}/{p['impacts_ref']}" + (f" [{p['failed']}]" if p["failed"] else ""))
        if "paper_best" in entry:
            b = entry["paper_best"]
            print(f"  paper scheme's smallest error over steps {b['error']:.2e} at step {b['value']:.3g} "
                  f"({b['seconds'] * 1e3:.2f} ms)")
        if "default_tolerance" in entry:
            d = entry["default_tolerance"]
            print(f"  rocksweep default (rtol 1e-10, atol 1e-12): error {d['error']:.2e} in "
                  f"{d['seconds'] * 1e3:.3f} ms")
        for lv in entry["levels"]:
            flag = "" if lv["measurable"] else "  [below 3x the reference floor: not measurable]"
            print(f"  at {lv['level']:>18} ({lv['error']:.1e}): rocksweep {fmt(lv['rocksweep_seconds'], '.2e')} s "
                  f"({lv['rocksweep_how']}); speed-up vs scipy DOP853 {speed(lv, 'scipy_dop853')}, "
                  f"vs RK45 {speed(lv, 'scipy_rk45')}, vs paper {speed(lv, 'paper')}{flag}")
        heyoka_levels = [lv for lv in entry["levels"] if "vs_heyoka" in lv
                         and any(math.isclose(lv["error"], x) for x in HEYOKA_LEVELS)]
        if heyoka_levels:
            print("  vs heyoka (speed-up of rocksweep = heyoka's CPU time / rocksweep's at equal error; < 1: heyoka is faster)"
                  + (": FLAGGED, heyoka disagrees with the scipy reference on this case" if entry.get("heyoka_flagged")
                     else ":"))
        for lv in heyoka_levels:
            if lv["heyoka_how"] == "unreachable" and lv["error"] < 1e-12:
                continue  # 1e-13 only where reached
            parts = []
            for method, v in lv["vs_heyoka"].items():
                if v["speedup"] is not None:
                    paired = v.get("paired")
                    parts.append(f"{method} {v['kind']}{v['speedup']:.3g}x"
                                 + (f" (paired {paired['speedup']:.3g}x, {paired['rounds']} rounds)" if paired else ""))
                elif v["rocksweep_how"] == "unreachable":
                    parts.append(f"{method} unreachable")
                else:
                    parts.append(f"{method} - (heyoka unreachable)")
            flag = "" if lv["measurable"] else "  [below 3x the reference floor: not measurable]"
            print(f"    at {lv['level']:>6}: heyoka {fmt(lv['heyoka_seconds'], '.2e')} s ({lv['heyoka_how']}); "
                  + ", ".join(parts) + flag)


def print_heyoka_validation(validation: dict[str, dict[str, Any]], refs: dict[str, Reference]) -> None:
    print(f"\nheyoka validation (double, tol {HEYOKA_TIGHTEST_TOL:g}, impact times against the scipy reference; "
          f"agreement required {HEYOKA_AGREEMENT:g}):")
    for name, v in validation.items():
        scipy_floor = refs[name].checks.get("scipy reference vs long double")
        print(f"  {name:17} {v['impact_time_distance']:.1e}" + ("  FLAGGED: heyoka disagrees" if v["flagged"] else "  ok")
              + ("" if scipy_floor is None else f"; scipy reference vs long double (scipy's floor) {scipy_floor:.1e}"))


def print_cost_per_rhs(per_rhs: dict[str, dict[str, float]]) -> None:
    print("\nmedian CPU time per rhs evaluation (all costs of a run / its evaluations):")
    for case, per in per_rhs.items():
        print(f"  {case:17} " + ", ".join(f"{m} {v * 1e9:.0f} ns" for m, v in per.items()))
    print("  (heyoka evaluates no right-hand side: its cost per Taylor step is in the CSV, seconds / n_steps)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true", help="short horizons and few settings (smoke test)")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    parser.add_argument("--cases", nargs="*", default=None, help="case names (default: all)")
    parser.add_argument("--paired-rounds", type=int, default=None,
                        help="rounds of the paired equal-error ratios against heyoka (default 21, 3 with "
                             "--quick; 0: none)")
    parser.add_argument("--horizon-scan", action="store_true",
                        help="print the reference's own uncertainty against horizon for the chaotic cases, then exit")
    args = parser.parse_args(argv)
    if args.horizon_scan:
        horizon_scan()
        return 0
    settings = QUICK if args.quick else FULL
    cases = [c for c in CASES if args.cases is None or c.name in args.cases]
    unknown = set(args.cases or []) - {c.name for c in CASES}
    if unknown:
        parser.error(f"unknown case(s) {sorted(unknown)}; known: {[c.name for c in CASES]}")
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "work_precision_quick" if args.quick else "work_precision"

    info = machine()
    started = time.perf_counter()
    # Warm numba (compile or load the cache) for every method before anything is timed.
    warm = cases[0]
    for method in METHODS:
        kernel_outcome(warm, 1.0, method)
    if _heyoka_route is None:
        print(f"heyoka not installed ({HEYOKA_MISSING}): the heyoka contender is skipped and the reference is "
              "scipy's (pip install -e '.[bench]')", flush=True)
    else:
        info["heyoka"] = _heyoka_version()
        # build (and JIT-compile) every integrator before anything is timed, as numba is warmed
        build = time.perf_counter()
        for tol in settings["heyoka_tol"] + [HEYOKA_TIGHTEST_TOL]:
            heyoka_outcome(warm, 1.0, tol)
        for tol in (_heyoka_route.LONG_DOUBLE_TOL, REFERENCE_VARIANT_TOL):
            heyoka_outcome(warm, 1.0, tol, np.longdouble)
        print(f"heyoka {info['heyoka']}: {len(settings['heyoka_tol']) + 3} integrators built in "
              f"{time.perf_counter() - build:.1f} s (not timed)", flush=True)

    rows: list[dict[str, Any]] = []
    refs: dict[str, Reference] = {}
    for case in cases:
        horizon = case.quick_horizon if args.quick else case.horizon
        ref = reference(case, horizon)
        refs[case.name] = ref
        print(f"{case.name}: horizon tau={horizon:.4g}, reference {ref.source} ({ref.seconds:.2f} s), "
              f"floor {ref.floor:.1e} {ref.checks}", flush=True)
        for method, label, value, run, kind in contenders(settings):
            if kind == "kernel":
                seconds, outcome, repeats, fastest, wall = median_time(lambda: run(case, horizon),
                                                                       settings["kernel_min_repeats"],
                                                                       settings["kernel_min_seconds"])
            else:
                seconds, outcome, repeats, fastest, wall = median_time(lambda: run(case, horizon),
                                                                       settings["scipy_repeats"],
                                                                       single_above=settings["scipy_single_above"])
            m = measure(_scipy_route.Cell(psi=PAPER_PSI, **case.params), ref.outcome, outcome)
            row = dict(case=case.name, method=method, setting=label, value=value, horizon=horizon,
                       seconds=seconds, fastest_seconds=fastest, wall_seconds=wall, repeats=repeats,
                       n_rhs=outcome.n_rhs, n_steps=outcome.n_steps,
                       failed=outcome.failed, **m)
            row["impacts_ok"] = m["impacts_missed"] == 0 and m["impacts_spurious"] == 0 and not outcome.failed
            rows.append(row)
            print(f"  {method:17} {label:12} error {m['error']:.2e} (state {m['state_error']:.1e}, impacts "
                  f"{m['impact_time_error']:.1e}, rest {m['rest_time_error']:.1e}) {seconds * 1e3:9.3f} ms  "
                  f"{'steps' if method == 'heyoka' else 'rhs  '} {outcome.n_steps if method == 'heyoka' else outcome.n_rhs:9d}  "
                  f"impacts {m['impacts_found']}/{m['impacts_ref']}{'  ' + outcome.failed if outcome.failed else ''}",
                  flush=True)

    summary = summarise(rows, refs)
    paired_rounds = args.paired_rounds if args.paired_rounds is not None else (3 if args.quick else 21)
    if _heyoka_route is not None and paired_rounds > 0:
        add_paired_ratios(summary, rows, cases, settings, args.quick, paired_rounds)
    validation = heyoka_validation(refs)
    for name, check in validation.items():
        summary[name]["heyoka_flagged"] = check["flagged"]
    per_rhs = cost_per_rhs(rows)
    evidence = label_evidence()
    info["load_average_end"] = list(os.getloadavg())
    info["wall_seconds"] = time.perf_counter() - started

    fields = ["case", "method", "setting", "value", "horizon", "error", "state_error", "impact_time_error",
              "rest_time_error", "seconds", "fastest_seconds", "wall_seconds", "repeats", "n_rhs", "n_steps", "impacts_ref", "impacts_found",
              "impacts_missed", "impacts_spurious", "impacts_ok", "failed"]
    with open(args.out / f"{stem}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row[k] for k in fields})
    payload = dict(
        mode="quick" if args.quick else "full", machine=info,
        timing="seconds: median CPU time of the process over repeats (time.process_time), numba warm; "
               "fastest_seconds: the fastest repeat; wall_seconds: median wall-clock time",
        error_measure="max of |dTheta|, |dTheta'| at the horizon, |dtau| of the impacts (faster than "
                      f"{COUNTED_SPEED:g}, outside analytically summed chattering tails) and |dtau| of the "
                      "total time at rest",
        cases={c.name: dict(label=c.label, kind=c.kind, params=c.params, theta0=c.theta0, dtheta0=c.dtheta0,
                            horizon=c.quick_horizon if args.quick else c.horizon, why=c.why,
                            reference=refs[c.name].source, reference_floor=refs[c.name].floor,
                            reference_checks=refs[c.name].checks) for c in cases},
        label_evidence=evidence, rows=rows, summary=summary, cpu_seconds_per_rhs=per_rhs,
        heyoka=("not installed: " + HEYOKA_MISSING) if _heyoka_route is None else info["heyoka"],
        heyoka_validation=validation)
    with open(args.out / f"{stem}.json", "w") as f:
        json.dump(_finite_json(payload), f, indent=1, allow_nan=False)
    plot(rows, refs, args.out / f"{stem}.png")

    print("\nlabel evidence (kernel exponent per tau over 200-800, strobe period over 600-800):")
    for ev in evidence:
        print(f"  {ev['cell']:40} lyapunov {ev['lyapunov']:+.3f} +- {ev['lyapunov_stderr']:.3f}  "
              f"strobe period {ev['strobe_period']}  state {ev['state']}  rests {ev['n_rest']}")
    print_summary(summary)
    if validation:
        print_heyoka_validation(validation, refs)
    print_cost_per_rhs(per_rhs)
    print(f"\nwrote {args.out / stem}.{{csv,json,png}} in {info['wall_seconds']:.0f} s at commit "
          f"{info['commit']}; "
          f"load average {info['load_average']} -> {info['load_average_end']}")
    return 0


def _heyoka_version() -> str:
    from importlib.metadata import version

    return version("heyoka")


def _finite_json(value: Any) -> Any:
    """JSON has no inf/NaN: write them as null."""
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_json(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


if __name__ == "__main__":
    sys.exit(main())
