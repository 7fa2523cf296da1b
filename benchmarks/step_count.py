"""Why heyoka takes fewer Taylor steps than the kernel on the (1,1) orbit, and what a longer step costs.

    python benchmarks/step_count.py [--rounds 9] [--out DIR]

On the periodic case of ``_cases`` (A_h = 3, A_v = 0, e = 0.912: an impact every 0.2 tau) at tol
1e-10 both integrators use order 13 and Jorba & Zou's step rho exp(-2 - 0.7/(p-1)), with rho from
the last two orders and the numerator m = max(1, |state|). Printed and written
(``step_count.json``):

- the kernel: steps over tau 0-800 and per impact segment (a histogram, from a copy of the
  kernel loop (``rocksweep/kernel/loop.py`` and ``records.py``, whose STEP record keeps the rule's
  step) that logs every step, compiled from a temporary folder by ``kernel_ablation.kernel_copy``),
  the rule's step, how many steps a cap (h_max, t_end) shortened,
  and the fraction of the segment's last step used before the impact;
- heyoka, stepped by hand with ``_heyoka_route``'s integrator: the same histogram, the steps it
  took against the rule recomputed from its Taylor coefficients (``ta.tc``) with m = max(1,
  |state|) and with m also over the values of its event functions. heyoka's step rule takes its
  norm over the state *and the event functions* (taylor_determine_h in src/taylor_00.cpp is passed
  the events' decomposition); the overturn event ``s Theta - overturn_angle/psi`` is ~ -6.41
  there, so heyoka runs with m ~ 6.41, a step 6.41^(1/12) ~ 1.17 longer;
- heyoka with that event divided by overturn_angle/psi (the same root, |value| <= ~1): steps and
  error;
- the error of each (horizon tau = 100, 500 impacts, ``work_precision.measure`` against heyoka in
  long double at tol 1e-18) and the steps, for the kernel with copies of ``rocksweep/kernel/taylor.py``:
  as it is at several rtol; its step factor scaled by ``FACTORS``; and, at rtol 1e-10, orders
  above Jorba & Zou's (``ORDER_SHIFTS``) with the step that aims at the tolerance itself,
  (h/rho)^(p-1) = eps exp(-0.7) (Jorba & Zou's factor when p - 1 = -ln(eps)/2 exactly; with the
  order rounded up it is the longer step the rounding leaves room for);
- CPU time over tau 0-800, fastest of ``--rounds`` interleaved rounds, of the kernel at rtol 1e-10
  (order 13) and 1e-11 (order 14) and of the order variants (on a shared machine these move by
  several per cent from run to run: compare steps and errors first).
"""
from __future__ import annotations

import argparse
import collections
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import _heyoka_route as hr  # noqa: E402
import work_precision as wp  # noqa: E402
from _cases import CASES_BY_NAME, PAPER_PSI  # noqa: E402
from kernel_ablation import kernel_copy  # noqa: E402

from rocksweep.kernel import impact  # noqa: E402
from rocksweep.kernel import loop as kernel  # noqa: E402
from rocksweep.cell import cell_run, parameter_vector  # noqa: E402

CASE = CASES_BY_NAME["periodic"]
T_LONG = 800.0      # the throughput benchmark's run (4000 impacts)
T_ERROR = 100.0     # the work-precision horizon of this case (500 impacts)
RTOLS = (1e-9, 1e-10, 1e-11, 1e-12)
# the kernel's step factor exp(-2 - 0.7/(p-1)) times these; 6.41^(1/12) is heyoka's m on this case
OVERTURN_THETA = (math.pi / 2) / PAPER_PSI
FACTORS = (1.0, 1.01, 1.02, 1.05, OVERTURN_THETA ** (1.0 / 12.0))
LOG_COLUMNS = ("tau", "h_rule", "h_taken", "segment_start", "event", "x_stop", "micro")
FACTOR_LINE = "    R[ROW_INVERSE, 0] = math.exp(-2.0 - 0.7 / (order - 1.0))\n"
ORDER_LINE = "    p = int(math.ceil(1.0 - 0.5 * math.log(tol)))\n"
# orders above Jorba & Zou's at rtol AWARE_EPS, each with the step that aims at AWARE_EPS itself
ORDER_SHIFTS = (0, 1, 2, 3, 5)
AWARE_EPS = 1e-10
# the step log (cuts in kernel_ablation.kernel_copy's form: the file of rocksweep/kernel/, old, new):
# a kernel argument, the rule's step kept in the step's record, one row per step written after its events
LOGGING = [
    ("loop.py", "max_period, candidate_tol, candidate_after, force_seed, result):",
     "max_period, candidate_tol, candidate_after, force_seed, result, steplog):"),
    ("records.py", "    (\"maybe_unstable\", np.bool_),",
     "    (\"h_rule\", np.float64), (\"maybe_unstable\", np.bool_),"),
    ("records.py", "    s.v_max = 0.0\n", "    s.v_max = 0.0\n    s.h_rule = -1.0\n"),
    ("loop.py",
     "    h, last = _span(m, run, min(taylor.series(m.tau, y, m.side, par, run.n, run.order, series_rows), run.h_max,\n"
     "                                run.t_end - m.tau))\n",
     "    h_rule = taylor.series(m.tau, y, m.side, par, run.n, run.order, series_rows)\n"
     "    h, last = _span(m, run, min(h_rule, run.h_max, run.t_end - m.tau))\n"),
    ("loop.py", "    open_step(s, h, m.tau + h if not last else run.t_end, last, y_new)\n    s.have_poly = True\n",
     "    open_step(s, h, m.tau + h if not last else run.t_end, last, y_new)\n    s.have_poly = True\n"
     "    s.h_rule = h_rule\n"),
    ("loop.py", "        r.max_abs_theta = max(r.max_abs_theta, abs(s.theta_stop))\n",
     "        r.max_abs_theta = max(r.max_abs_theta, abs(s.theta_stop))\n"
     "        if r.n_steps <= steplog.shape[0]:\n"
     "            steplog[r.n_steps - 1, 0] = m.tau\n"
     "            steplog[r.n_steps - 1, 1] = s.h_rule\n"
     "            steplog[r.n_steps - 1, 2] = s.h\n"
     "            steplog[r.n_steps - 1, 3] = 1.0 if m.segment_start else 0.0\n"
     "            steplog[r.n_steps - 1, 4] = s.event\n"
     "            steplog[r.n_steps - 1, 5] = s.x_stop\n"
     "            steplog[r.n_steps - 1, 6] = 1.0 if s.micro else 0.0\n"),
]


def _replace_once(text: str, old: str, new: str, what: str) -> str:
    if text.count(old) != 1:
        raise SystemExit(f"{what}: the block is not there exactly once: {old[:70]!r}")
    return text.replace(old, new)


def variant_sources() -> dict[str, tuple[str, str | None]]:
    """name -> (the order line, the factor line) of each copy of taylor.py (None: as it is)."""
    out: dict[str, tuple[str, str | None]] = {}
    for factor in FACTORS:
        out[f"step factor x {factor:.4f}"] = (ORDER_LINE, None if factor == 1.0 else
                                               FACTOR_LINE.rstrip("\n") + f" * {factor!r}\n")
    for shift in ORDER_SHIFTS:
        # the step for the tolerance asked, not for the one the order's rounding implies:
        # (h/rho)^(p-1) = eps exp(-0.7), which is Jorba & Zou's exp(-2 - 0.7/(p-1)) when p - 1 = -ln(eps)/2
        out[f"order +{shift}, step for eps {AWARE_EPS:g}"] = (
            ORDER_LINE.rstrip("\n") + f" + {shift}\n",
            f"    R[ROW_INVERSE, 0] = math.exp((math.log({AWARE_EPS!r}) - 0.7) / (order - 1.0))\n")
    return out


def build(folder: Path) -> dict[str, object]:
    """One logging kernel per variant, each with its own copy of taylor.py (numba cache off)."""
    taylor_src = (ROOT / "rocksweep" / "kernel" / "taylor.py").read_text().replace("cache=True", "cache=False")
    modules = {}
    for i, (name, (order_line, factor_line)) in enumerate(variant_sources().items()):
        t_text = _replace_once(taylor_src, ORDER_LINE, order_line, "taylor.py order")
        if factor_line is not None:
            t_text = _replace_once(t_text, FACTOR_LINE, factor_line, "taylor.py factor")
        (folder / f"taylor_steps_{i}.py").write_text(t_text)
        modules[name] = kernel_copy(folder, f"kernel_steps_{i}", LOGGING, others={"taylor": f"taylor_steps_{i}"})
    return modules


def run_kernel(module, rtol: float, t_end: float, log_rows: int = 0):
    """(record, impact times, impact velocities, Theta(t_end), Theta'(t_end), step log) of the
    periodic case, atol = rtol/100 as in work_precision."""
    p = CASE.params
    par = parameter_vector(p["A_h"], p["A_v"], p["e"], p["Omega"], p["Omega"], 0.0, 0.0, PAPER_PSI)
    log = np.full((max(log_rows, 1), len(LOG_COLUMNS)), np.nan)
    run = cell_run(par, method="taylor", rtol=rtol, atol=rtol / 100.0)
    arrays, record = run.from_state(0.0, (CASE.theta0, CASE.dtheta0), t_end, t_eval=np.array([t_end]),
                                    lyapunov_from=0.75 * t_end, tangent0=np.array([1.0, 0.0]),
                                    kernel_function=module.simulate_cell, extra_arguments=(log,))
    theta, dtheta, times, velocities = arrays[0], arrays[1], arrays[2], arrays[3]
    return record, times, velocities, float(theta[0]), float(dtheta[0]), log[:int(record["n_steps"])]


def histogram(counts) -> dict[int, int]:
    return {int(k): int(v) for k, v in sorted(collections.Counter(list(counts)).items())}


def kernel_steps(module) -> dict:
    r, times, _, _, _, log = run_kernel(module, 1e-10, T_LONG, log_rows=100_000)
    starts = np.flatnonzero(log[:, 3] == 1.0)
    per_segment = np.diff(np.append(starts, log.shape[0]))
    impact = log[:, 4] == kernel.EVENT_IMPACT
    capped = log[:, 2] < log[:, 1] * (1.0 - 1e-12)
    out = dict(steps=int(r["n_steps"]), impacts=int(times.size), steps_per_segment=histogram(per_segment),
               rule_h_median=float(np.median(log[:, 1])),
               rule_h_median_segment_start=float(np.median(log[log[:, 3] == 1.0, 1])),
               steps_shortened_by_a_cap=int(capped.sum()), micro_steps=int(log[:, 6].sum()),
               last_step_fraction_used_median=float(np.median(log[impact, 5])),
               segment_length_median=float(np.median(np.diff(times))))
    print(f"kernel, rtol 1e-10 (order 13), tau 0-{T_LONG:g}: {out['steps']} steps, {out['impacts']} impacts; "
          f"steps per segment {out['steps_per_segment']}")
    print(f"  rule's step: median {out['rule_h_median']:.5f} ({out['rule_h_median_segment_start']:.5f} at a "
          f"segment's start); shortened by h_max or t_end: {out['steps_shortened_by_a_cap']} steps; micro: "
          f"{out['micro_steps']}; segment 0.2 tau = {out['segment_length_median'] / out['rule_h_median']:.3f} "
          f"rule steps; the last step is used to x = {out['last_step_fraction_used_median']:.3f} (median)")
    return out


def heyoka_cell() -> hr.Cell:
    return hr.Cell(psi=PAPER_PSI, **CASE.params)


def heyoka_steps(tol: float = 1e-10) -> dict:
    """heyoka stepped by hand (ta.step) over tau 0-800: per-step h, outcome and the rule recomputed."""
    route = hr.Route(tol)
    ta, cell = route.ta, heyoka_cell()
    route.impact.reset(cell)
    pars, state = ta.pars, route.impact.state
    pars[hr.PAR_A_H], pars[hr.PAR_OMEGA_H], pars[hr.PAR_PHI_H] = cell.A_h, cell.Omega, cell.Phi_h
    pars[hr.PAR_A_V], pars[hr.PAR_OMEGA_V], pars[hr.PAR_PHI_V] = cell.A_v, cell.omega_v, cell.Phi_v
    pars[hr.PAR_PSI], pars[hr.PAR_OVERTURN], pars[hr.PAR_SIDE] = cell.psi, OVERTURN_THETA, 1.0
    state[0], state[1] = CASE.theta0, CASE.dtheta0
    ta.time = 0.0
    ta.reset_cooldowns()
    p = ta.order
    factor = math.exp(-2.0 - 0.7 / (p - 1.0))
    rows = []
    while float(ta.time) < T_LONG:
        x0, side = np.array(state[:2], dtype=float), float(pars[hr.PAR_SIDE])
        outcome, h = ta.step(max_delta_t=T_LONG - float(ta.time))
        tc = ta.tc
        top, below = np.max(np.abs(tc[:, p])), np.max(np.abs(tc[:, p - 1]))

        def rule(m: float) -> float:
            m = max(1.0, m)
            return factor * min((m / top) ** (1.0 / p), (m / below) ** (1.0 / (p - 1)))

        with_events = max(np.max(np.abs(x0)), abs(side * x0[0] - OVERTURN_THETA))
        rows.append((h, rule(float(np.max(np.abs(x0)))), rule(with_events), int(outcome), with_events))
    H = np.array(rows)
    success = H[:, 3] == int(hy_success())
    ends = np.flatnonzero(~success)  # the steps cut at a terminal event (the impacts; the last one at t_end)
    per_segment = np.diff(np.concatenate(([-1], ends)))
    out = dict(order=p, steps=int(H.shape[0]), impacts=len(route.impact.times), plain_steps=int(success.sum()),
               steps_cut_at_an_event_or_t_end=int((~success).sum()), steps_per_segment=histogram(per_segment),
               rule_h_median_state_norm=float(np.median(H[:, 1])),
               rule_h_median_with_event_functions=float(np.median(H[:, 2])),
               taken_over_rule_with_events_plain_steps=[float(np.min(H[success, 0] / H[success, 2])),
                                                        float(np.max(H[success, 0] / H[success, 2]))],
               norm_with_event_functions_median=float(np.median(H[:, 4])))
    print(f"heyoka, tol {tol:g} (order {p}), stepped by hand: {out['steps']} steps, {out['impacts']} impacts "
          f"({out['plain_steps']} plain, {out['steps_cut_at_an_event_or_t_end']} cut at an impact or t_end); "
          f"steps per segment {out['steps_per_segment']}")
    low, high = out["taken_over_rule_with_events_plain_steps"]
    print(f"  its rule from ta.tc: median h {out['rule_h_median_state_norm']:.5f} with m = max(1, |state|), "
          f"{out['rule_h_median_with_event_functions']:.5f} with m also over the event functions "
          f"(median m {out['norm_with_event_functions_median']:.3f}, from |s Theta - {OVERTURN_THETA:.3f}|); "
          f"taken / the latter on the plain steps: {low:.6f}-{high:.6f}")
    return out


def hy_success() -> int:
    return int(hr.hy.taylor_outcome.success)


def heyoka_variants(ref: wp.Outcome, cell: object) -> list[dict]:
    rows = []
    equations = hr._equations

    def normalised(tangent: bool):
        system, impact, overturn = equations(tangent)
        return system, impact, overturn / hr.hy.par[hr.PAR_OVERTURN]

    try:
        for variant, eqs in (("as in _heyoka_route", equations), ("overturn event / (overturn angle/psi)", normalised)):
            hr._equations = eqs
            for tol in RTOLS:
                route = hr.Route(tol)
                runs = {t: route.integrate(heyoka_cell(), CASE.theta0, CASE.dtheta0, t) for t in (T_ERROR, T_LONG)}
                r = runs[T_ERROR]
                outcome = wp.Outcome(r.theta, r.dtheta, r.impact_times.astype(float),
                                     r.impact_velocities.astype(float), 0, 0.0, r.failed, n_steps=r.n_steps)
                m = wp.measure(cell, ref, outcome)
                rows.append(dict(variant=variant, tol=tol, order=route.order, steps_100=r.n_steps,
                                 steps_800=runs[T_LONG].n_steps, error=m["error"], missed=m["impacts_missed"],
                                 spurious=m["impacts_spurious"]))
                print(f"  heyoka [{variant}] tol {tol:g} (order {route.order}): steps {r.n_steps} (tau 100), "
                      f"{runs[T_LONG].n_steps} (tau 800); error {m['error']:.3e}"
                      + (f", {m['impacts_missed']} missed {m['impacts_spurious']} spurious"
                         if m["impacts_missed"] or m["impacts_spurious"] else ""))
    finally:
        hr._equations = equations
    return rows


def kernel_variants(modules: dict, ref: wp.Outcome, cell: object) -> list[dict]:
    rows = []
    for name, module in modules.items():
        for rtol in (RTOLS if name.startswith("step factor") else (AWARE_EPS,)):
            r, times, velocities, theta, dtheta, _ = run_kernel(module, rtol, T_ERROR)
            outcome = wp.Outcome(theta, dtheta, times, velocities, 0, float(r["time_at_rest"]),
                                 summed_amplitude=impact.CHATTER_AMPLITUDE_PER_ATOL * rtol / 100.0)
            m = wp.measure(cell, ref, outcome)
            long, _, _, _, _, log = run_kernel(module, rtol, T_LONG, log_rows=100_000)
            starts = np.flatnonzero(log[:, 3] == 1.0)
            per_segment = histogram(np.diff(np.append(starts, log.shape[0])))
            rows.append(dict(variant=name, rtol=rtol, steps_100=int(r["n_steps"]), steps_800=int(long["n_steps"]),
                             error=m["error"], missed=m["impacts_missed"], spurious=m["impacts_spurious"],
                             steps_per_segment=per_segment, median_step=float(np.median(log[:, 2]))))
            print(f"  kernel [{name}] rtol {rtol:g}: steps {int(r['n_steps'])} (tau 100), "
                  f"{int(long['n_steps'])} (tau 800); error {m['error']:.3e}; median step {rows[-1]['median_step']:.4f}"
                  + (f", {m['impacts_missed']} missed {m['impacts_spurious']} spurious"
                     if m["impacts_missed"] or m["impacts_spurious"] else ""))
    return rows


def timings(modules: dict, rounds: int) -> dict[str, float]:
    """CPU seconds over tau 0-800, fastest of ``rounds`` interleaved rounds: the kernel at rtol
    1e-10 and 1e-11 and every order variant at AWARE_EPS."""
    base = modules[f"step factor x {1.0:.4f}"]
    settings = {"as it is, rtol 1e-10 (order 13)": (base, 1e-10), "as it is, rtol 1e-11 (order 14)": (base, 1e-11)}
    settings.update({f"{name}, rtol {AWARE_EPS:g}": (module, AWARE_EPS)
                     for name, module in modules.items() if name.startswith("order")})
    best = {name: math.inf for name in settings}
    for _ in range(rounds):
        for name, (module, rtol) in settings.items():
            start = time.process_time()
            run_kernel(module, rtol, T_LONG)
            best[name] = min(best[name], time.process_time() - start)
    for name, seconds in best.items():
        print(f"  kernel {name}, tau 0-{T_LONG:g}: {seconds * 1e3:.2f} ms (fastest of {rounds})")
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = parser.parse_args()
    cell = wp._scipy_route.Cell(psi=PAPER_PSI, **CASE.params)
    ref = wp.heyoka_outcome(CASE, T_ERROR, hr.LONG_DOUBLE_TOL, np.longdouble)
    floor = wp.measure(cell, ref, wp.heyoka_outcome(CASE, T_ERROR, wp.REFERENCE_VARIANT_TOL, np.longdouble))["error"]
    print(f"reference: heyoka long double tol {hr.LONG_DOUBLE_TOL:g}, tau 0-{T_ERROR:g}, {ref.impact_times.size} "
          f"impacts; its distance to tol {wp.REFERENCE_VARIANT_TOL:g}: {floor:.1e}")
    with tempfile.TemporaryDirectory() as tmp:
        modules = build(Path(tmp))
        kernel_log = kernel_steps(modules[f"step factor x {1.0:.4f}"])
        heyoka_log = heyoka_steps()
        print(f"errors at tau = {T_ERROR:g} (work_precision's measure) and steps:")
        heyoka_rows = heyoka_variants(ref, cell)
        variant_rows = kernel_variants(modules, ref, cell)
        best = timings(modules, args.rounds)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "step_count.json"
    path.write_text(json.dumps(dict(reference_floor=floor, kernel=kernel_log, heyoka=heyoka_log,
                                    heyoka_variants=heyoka_rows, kernel_variants=variant_rows,
                                    kernel_seconds=best, rounds=args.rounds), indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
