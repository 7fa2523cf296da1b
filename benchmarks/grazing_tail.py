"""Where the grazing case's work-precision error comes from (issue #19's 1e-13 target).

    python benchmarks/grazing_tail.py [--rtol 1e-12 1e-13 1e-14 1e-15] [--floors 1e-9 1e-11]

The grazing cell of ``_cases.CASES`` (A_h = 1.03, from rest) against ``work_precision.py``'s
reference (heyoka in long double, tol 1e-18). For each rtol (atol = rtol/100, the sweep's rule) the
Taylor method's error is split as ``work_precision.measure`` makes it, into the state at the
horizon, the impact times and the total time at rest, and the time at rest, chattering sequence by
chattering sequence, into

    impact    the error of the last impact the run lists before it rests (its time), and
    tail      the error of the analytic sum that follows it: the kernel's accumulation time
              (``impact.chatter_rest_time``, Theta''(0) frozen, and the kernel's own, following
              its rate) evaluated at the *reference's* impact of the
              same index, against the reference's rest start: the tail's own error, free of the run's.

The reference's own floor in the time at rest: it too sums its tail analytically, once the
post-impact speed is below its VELOCITY_FLOOR (1e-9); ``--floors`` reruns it with lower floors
(the impacts then listed one by one to there) and prints how far its rest starts move; the runs'
errors are also given against the reference with the lowest floor, and heyoka's in double (tol
1e-15, the same velocity floor and frozen tail as the reference) against both.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _heyoka_route  # noqa: E402
import _scipy_route  # noqa: E402
import work_precision as wp  # noqa: E402
from _cases import CASES, PAPER_PSI  # noqa: E402

from rocksweep.cell import parameter_vector  # noqa: E402
from rocksweep.kernel import impact  # noqa: E402

CASE = next(c for c in CASES if c.name == "grazing")


def reference_run(horizon: float, velocity_floor: float = _heyoka_route.VELOCITY_FLOOR) -> _heyoka_route.Run:
    """heyoka in long double at tol 1e-18, with its chattering tail summed below ``velocity_floor``."""
    saved = _heyoka_route.VELOCITY_FLOOR
    _heyoka_route.VELOCITY_FLOOR = velocity_floor
    try:
        cell = _heyoka_route.Cell(psi=PAPER_PSI, **CASE.params)
        return _heyoka_route.long_double_reference(cell, CASE.theta0, CASE.dtheta0, horizon)
    finally:
        _heyoka_route.VELOCITY_FLOOR = saved


def as_outcome(run: _heyoka_route.Run) -> wp.Outcome:
    at_rest = sum(float(end) - float(start) for start, end in run.rest_times)
    return wp.Outcome(float(run.theta), float(run.dtheta), run.impact_times.astype(float),
                      run.impact_velocities.astype(float), 0, at_rest, run.failed)


def kernel_par() -> np.ndarray:
    p = CASE.params
    return parameter_vector(p["A_h"], p["A_v"], p["e"], p["Omega"], p["Omega"], 0.0, 0.0, PAPER_PSI)


def rest_start(par: np.ndarray, t: float, v: float, e: float, drifting: bool) -> float:
    """The accumulation time after an impact at t with pre-impact Theta' = v: Theta''(0) frozen
    (``impact.accumulation_time``) or drifting at its rate (``impact.drifting_accumulation_time``)."""
    new_side = math.copysign(1.0, v)  # landing from side s (Theta' of sign -s): the new pivot is -s
    speed = e * abs(v)
    a_new, rate_new = impact.micro_terms(t, 0.0, new_side, par)[:2]
    a_old, rate_old = impact.micro_terms(t, 0.0, -new_side, par)[:2]
    if drifting:
        return impact.drifting_accumulation_time(t, speed, e, a_new, a_old, rate_new, rate_old)
    return impact.accumulation_time(t, speed, e, a_new, a_old)


def tail_errors(par: np.ndarray, t: float, v: float, rests: list[tuple[float, float]], e: float) -> tuple[float, float]:
    """(frozen, drifting) accumulation time after the impact (t, v), less the rest start that follows it."""
    start = min(float(a) for a, _ in rests if float(a) > t)
    return rest_start(par, t, v, e, False) - start, rest_start(par, t, v, e, True) - start


def split(ref_run: _heyoka_route.Run, truth: _heyoka_route.Run, horizon: float, rtol: float,
          par: np.ndarray) -> dict:
    """The run at ``rtol`` against the reference, its time at rest split sequence by sequence."""
    cell = _scipy_route.Cell(psi=PAPER_PSI, **CASE.params)
    ref = as_outcome(ref_run)
    atol = rtol * 1e-2
    run = wp.kernel_outcome(CASE, horizon, "taylor", rtol, atol)
    m = wp.measure(cell, ref, run)
    m_true = wp.measure(cell, as_outcome(truth), run)
    e = CASE.params["e"]
    ref_t = ref_run.impact_times.astype(float)
    ref_v = ref_run.impact_velocities.astype(float)
    true_t = truth.impact_times.astype(float)
    true_v = truth.impact_velocities.astype(float)
    rows = []
    for start, end in ref_run.rest_times:
        start, end = float(start), float(end)
        before = np.flatnonzero(run.impact_times < start + 1e-6)
        if before.size == 0:  # the rest at the start, before any impact
            continue
        k = before[-1]
        t_k, v_k = float(run.impact_times[k]), float(run.impact_velocities[k])
        j = int(np.argmin(np.abs(ref_t - t_k)))  # the reference's impact of the same index
        i = int(np.argmin(np.abs(true_t - t_k)))
        ours = rest_start(par, t_k, v_k, e, True)  # the kernel follows the rate at every tolerance
        frozen, drifting = tail_errors(par, ref_t[j], ref_v[j], ref_run.rest_times, e)
        true_frozen, true_drifting = tail_errors(par, true_t[i], true_v[i], truth.rest_times, e)
        new_side = math.copysign(1.0, v_k)
        pulls = [impact.micro_terms(t_k, 0.0, side, par)[:2] for side in (new_side, -new_side)]
        rows.append(dict(start=start, rest_error=ours - start, impact_error=t_k - ref_t[j], frozen=frozen, pulls=pulls,
                         drifting=drifting, true_frozen=true_frozen, true_drifting=true_drifting,
                         speed=e * abs(v_k), listed_after=int(np.sum((ref_t > t_k) & (ref_t < start)))))
    return dict(rtol=rtol, measure=m, measure_true=m_true, sequences=rows, rest_run=run.time_at_rest, n_impacts=run.impact_times.size)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--rtol", type=float, nargs="*", default=[1e-12, 1e-13, 1e-14, 1e-15])
    parser.add_argument("--floors", type=float, nargs="*", default=[1e-10, 1e-11])
    args = parser.parse_args(argv)
    horizon = CASE.horizon
    par = kernel_par()
    ref_run = reference_run(horizon)
    print(f"grazing: horizon {horizon:.4g}; reference heyoka long double tol {_heyoka_route.LONG_DOUBLE_TOL:g}, "
          f"velocity floor {_heyoka_route.VELOCITY_FLOOR:g}: {ref_run.impact_times.size} impacts, rests "
          + ", ".join(f"[{float(a):.6f}, {float(b):.6f}]" for a, b in ref_run.rest_times))
    truth = ref_run
    for floor in args.floors:
        truth = reference_run(horizon, floor)
        moves = [float(a2) - float(a1) for (a1, _), (a2, _) in zip(ref_run.rest_times, truth.rest_times)]
        print(f"  the reference's own floor: with velocity floor {floor:g}, {truth.impact_times.size} impacts, "
              "rest starts move by " + ", ".join(f"{x:+.2e}" for x in moves)
              + f"; time at rest by {as_outcome(truth).time_at_rest - as_outcome(ref_run).time_at_rest:+.2e}")
    print(f"  (the tails' errors 'true' below are against the last of these, floor {args.floors[-1]:g})"
          if args.floors else "")
    cell = _scipy_route.Cell(psi=PAPER_PSI, **CASE.params)
    double = wp.heyoka_outcome(CASE, horizon, wp.HEYOKA_TIGHTEST_TOL)
    for name, against in (("the reference", as_outcome(ref_run)), ("the reference with the lowest floor", as_outcome(truth))):
        m = wp.measure(cell, against, double)
        print(f"  heyoka in double, tol {wp.HEYOKA_TIGHTEST_TOL:g}, against {name}: error {m['error']:.2e} (state "
              f"{m['state_error']:.1e}, impact times {m['impact_time_error']:.1e}, time at rest {m['rest_time_error']:.1e})")
    for rtol in args.rtol:
        out = split(ref_run, truth, horizon, rtol, par)
        m = out["measure"]
        mt = out["measure_true"]
        print(f"\nrtol {rtol:g} (atol {rtol * 1e-2:g}): error {m['error']:.2e} = max(state {m['state_error']:.2e}, "
              f"impact times {m['impact_time_error']:.2e}, time at rest {m['rest_time_error']:.2e}); impacts counted "
              f"{m['impacts_found']}/{m['impacts_ref']}, listed {out['n_impacts']}; against the reference with the lowest "
              f"floor {mt['error']:.2e} (time at rest {mt['rest_time_error']:.2e})")
        for row in out["sequences"]:
            print(f"  rest from {row['start']:.6f}: Theta''(0) and its rate per tau at the impact summed from, "
                  + ", ".join(f"{side} side {a:+.3f}, {rate:+.2f} ({rate / a:+.1f} times itself)"
                              for side, (a, rate) in zip(("new", "old"), row["pulls"])))
            print(f"  rest from {row['start']:.6f}: its start off by {row['rest_error']:+.2e}; last impact listed "
                  f"{row['impact_error']:+.2e} off, summed from speed {row['speed']:.2e} ({row['listed_after']} "
                  f"impacts the reference lists after it); the tail's own error, frozen {row['frozen']:+.2e} "
                  f"(true {row['true_frozen']:+.2e}), drifting {row['drifting']:+.2e} (true {row['true_drifting']:+.2e})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
