"""Command line: ``rocksweep cell`` (one cell) and the sweep commands (``run``, ``plot``, ``bifurcation``).

A thin layer: it parses, calls the library, prints. ``rocksweep`` with no arguments runs the
embedded default job (``jobs/small.toml``), so that a fresh install has one command that works.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

import numpy as np


CELL_FLOATS = ("A_h", "A_v", "Omega", "Omega_v", "Phi_h", "Phi_v", "psi", "theta0", "dtheta0")


def _add_cell_parser(subparsers) -> None:
    p = subparsers.add_parser("cell", help="simulate one cell and summarise it (or --json, --plot)",
                              description="Simulate one cell of the rocking block. Angles are Theta = "
                                          "theta/psi, times tau = p t, frequencies Omega = omega/p.")
    p.add_argument("--A_h", type=float, default=3.0, help="horizontal amplitude, units of psi g (default 3)")
    p.add_argument("--A_v", type=float, default=0.0, help="vertical amplitude, units of psi g (default 0)")
    p.add_argument("--e", type=float, default=None, help="restitution (default: Housner's for psi)")
    p.add_argument("--Omega", type=float, default=15.708, help="horizontal frequency omega/p")
    p.add_argument("--Omega_v", type=float, default=None, help="vertical frequency (default: Omega)")
    p.add_argument("--Phi_h", type=float, default=0.0)
    p.add_argument("--Phi_v", type=float, default=0.0)
    p.add_argument("--psi", type=float, default=None, help="slenderness atan(B/H), rad (default atan(1/4))")
    p.add_argument("--theta0", type=float, default=0.0, help="initial Theta")
    p.add_argument("--dtheta0", type=float, default=0.0, help="initial dTheta/dtau")
    p.add_argument("--t-end", dest="t_end", type=float, default=800.0)
    p.add_argument("--transient", type=float, default=None,
                   help="strobes and exponent window start here (default: 3/4 of t-end, the paper's 600 of 800)")
    p.add_argument("--lyapunov", action="store_true", help="compute the largest Lyapunov exponent")
    p.add_argument("--method", choices=("dop853", "paper"), default="dop853")
    p.add_argument("--rtol", type=float, default=1e-10)
    p.add_argument("--atol", type=float, default=1e-12)
    p.add_argument("--samples", type=int, default=None,
                   help="time-history samples over [0, t-end] (default: 20 per forcing period with --plot/--json)")
    p.add_argument("--json", action="store_true", help="print the whole result as one JSON object")
    p.add_argument("--plot", metavar="PNG", default=None,
                   help="draw time history, power spectral density and Poincare map")
    p.set_defaults(handler=_run_cell)


def _run_cell(args: argparse.Namespace) -> int:
    transient = 0.75 * args.t_end if args.transient is None else args.transient
    samples = args.samples
    if samples is None:
        samples = int(20 * args.t_end * args.Omega / (2 * math.pi)) + 1 if (args.plot or args.json) else 0
    t_eval = np.linspace(0.0, args.t_end, samples) if samples > 0 else None
    from rocksweep.cell import simulate  # the kernel (numba) only where a cell is simulated

    kwargs = {name: getattr(args, name) for name in CELL_FLOATS if getattr(args, name) is not None}
    r = simulate(e=args.e, t_end=args.t_end, t_eval=t_eval, strobe_from=transient, lyapunov=args.lyapunov,
                 lyapunov_from=transient, rtol=args.rtol, atol=args.atol, method=args.method, **kwargs)
    if args.plot:
        from rocksweep.plot import plot_cell

        plot_cell(r, args.plot, transient=transient)
    if args.json:
        json.dump(r.to_dict(), sys.stdout)
        sys.stdout.write("\n")
    else:
        print(summary(r, transient))
        if args.plot:
            print(f"figure: {args.plot}")
    return 0


def summary(r, transient: float) -> str:
    """A readable account of one response."""
    p = r.parameters
    window = r.impact_times[r.impact_times >= transient]
    lines = [
        f"cell  A_h={p['A_h']:g} A_v={p['A_v']:g} e={p['e']:.4g} Omega={p['Omega']:g} Omega_v={p['Omega_v']:g}"
        f" psi={p['psi']:.5g} theta0={p['theta0']:g} dtheta0={p['dtheta0']:g}  [{p['method']}]",
        f"state {r.state}  ({r.status}, tau = {r.t_final:g})",
        f"impacts {r.n_impacts} in all, {window.size} after tau = {transient:g};  max |Theta| = {r.max_abs_theta:.6g}",
    ]
    if not math.isnan(r.t_unstable):
        lines.append(f"first |Theta| > 1 at tau = {r.t_unstable:.6g}")
    if not math.isnan(r.t_overturn):
        lines.append(f"overturned at tau = {r.t_overturn:.6g}")
    lines.append(f"min N/(m g) = {r.min_normal_force:.4g},  friction needed mu = {r.mu_required:.4g}")
    if r.n_rest:
        lines.append(f"came to rest {r.n_rest} times, {r.time_at_rest:g} tau at rest")
    if not math.isnan(r.lyapunov):
        lines.append(f"largest Lyapunov exponent {r.lyapunov:.4g} +- {r.lyapunov_stderr:.2g} per tau"
                     f" ({r.lyapunov_per_period:.4g} per forcing period), window {r.lyapunov_from:g}-{r.t_end:g}")
    finite = r.strobe_theta[np.isfinite(r.strobe_theta)] if r.strobe_theta.size else r.strobe_theta
    if finite.size:
        lines.append(f"strobe Theta after tau = {transient:g}: {finite.size} points in [{finite.min():.6g}, {finite.max():.6g}]")
    lines.append(f"cost: {r.n_steps} steps, {r.n_rhs} right-hand-side evaluations")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rocksweep", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command")
    _add_cell_parser(subparsers)
    try:
        from rocksweep import cli_sweep
    except ImportError:  # the sweep commands are optional until their module exists
        cli_sweep = None
    if cli_sweep is not None:
        cli_sweep.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        if "run" in parser._subparsers._group_actions[0].choices:  # noqa: SLF001 - argparse has no public accessor
            return main(["run", default_job_path()])
        parser.print_help()
        return 0
    try:
        return int(args.handler(args) or 0)
    except ValueError as error:
        print(f"rocksweep: error: {error}", file=sys.stderr)
        return 2


def default_job_path() -> str:
    """The embedded default job: jobs/small.toml beside the package (a source checkout)."""
    from pathlib import Path

    return str(Path(__file__).resolve().parent.parent / "jobs" / "small.toml")

