"""Command line: ``rocksweep cell`` (one cell) and the sweep commands (``run``, ``plot``,
``bifurcation``, ``status``, in ``cli_sweep``).

A thin layer: it parses, calls the library, prints. Flags are spelled as the names they set, in
the one vocabulary (``--A_h``, ``--t_end``, ``--strobe_points``: the names of ``simulate``'s
keywords, job keys and atlas variables); the older hyphenated spelling (``--t-end``) still works,
with a warning. Errors come back in the same words: a bad ``--transient`` is reported as
``--transient``, not as the keyword it becomes.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Sequence

import numpy as np

from rocksweep.status import EARLY_STOP_STATUSES
from rocksweep.vocabulary import (DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, DEFAULT_T_END,
                                  DEFAULT_TRANSIENT_FRACTION, METHODS, OVERTURN_CRITERIA, PARAMETERS,
                                  REQUIRED, flag, parameter_help)

DESCRIPTION = ("Regime atlases of a free-standing rigid block rocking under two-dimensional harmonic "
               "excitation. Quantities are nondimensional: Theta = theta/psi, tau = p t, Omega = omega/p, "
               "base accelerations A psi g (docs/model.md).")
EXIT_USAGE = 2


def version_text() -> str:
    """``rocksweep --version``: the installed version, from the package metadata."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"rocksweep {version('rocksweep')}"
    except PackageNotFoundError:
        return "rocksweep (not installed)"


def _add_cell_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "cell", help="simulate one cell and label it as the atlas would (or --json, --plot)",
        description="Simulate one cell of the rocking block and label its regime as an atlas cell with "
                    "transient --transient and window [--transient, --t_end] would be labelled. "
                    "Angles are Theta = theta/psi, times tau = p t, frequencies Omega = omega/p.")
    for name, parameter in PARAMETERS.items():
        p.add_argument(f"--{name}", type=float, default=None, metavar="X",
                       required=parameter.default == REQUIRED, help=parameter_help(name))
    p.add_argument("--t_end", type=float, default=DEFAULT_T_END, metavar="TAU",
                   help=f"end of the run, tau (default: {DEFAULT_T_END:g}, the paper's)")
    p.add_argument("--transient", type=float, default=None, metavar="TAU",
                   help="the window of strobes, exponent and regime starts here, tau (default: "
                        f"{DEFAULT_TRANSIENT_FRACTION:g} of --t_end, the paper's 600 of 800)")
    p.add_argument("--no_lyapunov", action="store_true",
                   help="skip the largest Lyapunov exponent (default: computed, as in an atlas; "
                        "without it an irregular cell is labelled by the 0-1 test alone)")
    p.add_argument("--confirm_chaos_until", type=float, default=0.0, metavar="TAU",
                   help="run a cell labelled chaotic again to this tau and label it over the window that ends "
                        "there, so that chaos that is a transient is not called chaotic (default: 0, off; "
                        "e.g. 10000)")
    p.add_argument("--lyapunov", action="store_true", help=argparse.SUPPRESS)  # the exponent is on by default
    p.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD,
                   help=f"integration method (default: {DEFAULT_METHOD}): "
                        + "; ".join(f"{k}: {v}" for k, v in METHODS.items()))
    p.add_argument("--overturn_criterion", choices=tuple(OVERTURN_CRITERIA), default="fall",
                   help="what counts as overturning (default: fall): "
                        + "; ".join(f"{k}: {v}" for k, v in OVERTURN_CRITERIA.items()))
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL,
                   help="relative tolerance: dop853's error per step, and taylor's order and step size "
                        f"(default: {DEFAULT_RTOL:g}; method paper ignores it)")
    p.add_argument("--atol", type=float, default=DEFAULT_ATOL,
                   help=f"absolute tolerance of dop853, Theta units (default: {DEFAULT_ATOL:g}; taylor and "
                        "paper ignore it)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="time-history samples over [0, --t_end] (default: 20 per forcing period with "
                        "--plot or --json, none otherwise)")
    p.add_argument("--json", action="store_true", help="print the whole result, regime included, as one JSON object (default: a summary)")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="draw time history, power spectral density and Poincare map into FILE "
                        "(.png, .pdf or .svg; default: no figure)")
    p.add_argument("--dpi", type=float, default=150.0, help="resolution of a --plot PNG (default: 150)")
    p.set_defaults(handler=_run_cell)


def _user_terms(message: str) -> str:
    """A library message with keyword names (`strobe_from`) turned into the flags the user typed."""
    return re.sub(r"`([A-Za-z_][A-Za-z0-9_]*)`", lambda m: f"`{flag(m.group(1))}`", message)


def _compile_notice() -> None:
    from rocksweep.kernel.cache import kernel_cache_dir, kernel_is_compiled

    if not kernel_is_compiled():
        print(f"rocksweep: compiling the kernel (first run only, a minute or two; cached in {kernel_cache_dir()})",
              file=sys.stderr, flush=True)


def _run_cell(args: argparse.Namespace) -> int:
    t_end = args.t_end
    if not (math.isfinite(t_end) and t_end > 0.0):
        raise ValueError(f"`--t_end` must be a number of tau > 0 (got {t_end!r})")
    transient = DEFAULT_TRANSIENT_FRACTION * t_end if args.transient is None else args.transient
    if not 0.0 <= transient < t_end:
        raise ValueError(f"`--transient` must lie in [0, --t_end = {t_end:g}) tau (got {transient!r})")
    samples = args.samples
    Omega = PARAMETERS["Omega"].default if args.Omega is None else args.Omega
    if samples is None:
        samples = int(20 * t_end * Omega / (2 * math.pi)) + 1 if (args.plot or args.json) else 0
    if samples < 0:
        raise ValueError(f"`--samples` must be >= 0 (got {samples})")
    t_eval = np.linspace(0.0, t_end, samples) if samples > 0 else None

    from rocksweep.analysis.classify import classify_cell
    from rocksweep.cli.paths import figure_target
    from rocksweep.settings import ClassifySettings

    figure = figure_target("--plot", args.plot)   # refused now, not after the run

    lyapunov = not args.no_lyapunov
    # the settings an atlas cell with this transient and window gets: the same label as the atlas
    settings = ClassifySettings(transient=transient, window=t_end - transient, lyapunov=lyapunov,
                                confirm_chaos_until=args.confirm_chaos_until)
    _compile_notice()
    from rocksweep.cell import simulate  # the kernel (numba) only where a cell is simulated

    kwargs = {name: getattr(args, name) for name in PARAMETERS if getattr(args, name) is not None}
    kwargs.update(rtol=args.rtol, atol=args.atol, method=args.method, overturn_criterion=args.overturn_criterion)
    # the label is the atlas's: rocksweep.classify_cell with the atlas's settings (its early stop
    # included); the response drawn and printed is the whole run, the full protocol's trajectory
    label = classify_cell(settings, **kwargs)
    r = simulate(t_end=settings.t_end, t_eval=t_eval, strobe_from=settings.transient, lyapunov=lyapunov,
                 lyapunov_from=settings.transient, **kwargs)
    if figure is not None:
        from rocksweep.plot.cell import plot_cell

        figure = plot_cell(r, figure, transient=transient, classification=label, dpi=args.dpi)
    if args.json:
        out = r.to_dict()
        out.update(classification_dict(label))
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(summary(r, transient, label))
        if figure is not None:
            print(f"figure: {figure}")
    return 0


def classification_dict(label) -> dict:
    """The regime, period and mode at the top level, and under ``classification`` the cell's atlas
    record (every RECORD_FIELDS value, the exponent the label rests on included), with the mode
    and the reason (JSON types; NaN as None)."""
    from rocksweep.plain import plain

    record = {name: plain(value) for name, value in label.as_record().items()}
    record.update(regime_name=label.regime, mode=label.mode, reason=label.reason, status=label.status)
    return {"regime": label.regime, "period": int(label.period), "impacts_per_period": int(label.impacts_per_period),
            "mode": label.mode, "zero_one_K": plain(float(label.zero_one_K)), "classification": record}


def regime_text(label) -> str:
    """One line: the regime (in words), with period, mode and impacts when periodic."""
    from rocksweep.regimes import regime_words

    text = regime_words(label.regime)
    if label.regime == "periodic":
        text += f", period {label.period}"
        if label.mode:
            text += f", mode {label.mode}"
        text += f", {label.impacts_per_period} impacts per period"
    return text


def summary(r, transient: float, label=None) -> str:
    """A readable account of one response (and of its label, when given)."""
    p = r.parameters
    window = r.impact_times[r.impact_times >= transient]
    lines = [
        f"cell  A_h={p['A_h']:g} A_v={p['A_v']:g} e={p['e']:.4g} Omega={p['Omega']:g} Omega_v={p['Omega_v']:g}"
        f" psi={p['psi']:.5g} theta0={p['theta0']:g} dtheta0={p['dtheta0']:g}  [{p['method']}]",
    ]
    if label is not None:
        start, end = transient, r.t_end
        if math.isfinite(label.window_start):      # decided over a later window (classify, rule 7)
            start, end = label.window_start, label.window_start + label.window
        elif label.window > label.settings.window:   # decided over an extended window (classify, rule 6)
            start = label.settings.transient + label.window - label.settings.window
            end = start + label.window
        ended = _ended_at(r)
        if label.regime in ("overturned", "invalid") and ended < start:
            lines.append(f"regime {regime_text(label)}  (no window: the motion ended at tau {ended:.4g}, before "
                         f"tau {start:g}: {label.reason})")
        else:
            lines.append(f"regime {regime_text(label)}  (window tau {start:g}-{end:g}: {label.reason})")
        strobes = int(np.count_nonzero(np.isfinite(label.strobe_theta)))
        if label.regime in ("periodic", "quasi_periodic", "chaotic", "undecided") and strobes < 100 \
                and not label.status_code in EARLY_STOP_STATUSES:
            lines.append(f"warning: the window holds {strobes} strobe point(s); the label needs about 100 or more "
                         "(the default window 600-800 holds 500): lengthen --t_end")
        if math.isfinite(label.lyapunov) or label.lyapunov == -math.inf:
            spread = "(Floquet)" if label.lyapunov_stderr == 0.0 else f"+- {label.lyapunov_stderr:.2g}"
            lines.append(f"exponent of the label {label.lyapunov:.4g} per tau {spread}"
                         + (f"  ({label.status})" if label.status_code in EARLY_STOP_STATUSES else ""))
        if not math.isnan(label.zero_one_K):
            lines.append(f"0-1 test K of the label = {label.zero_one_K:.3g} on the strobe Theta^2")
        if label.bands > 1 and not math.isnan(label.zero_one_K_bands):
            lines.append(f"strobes in {label.bands} bands: K = {label.zero_one_K_bands:.3g} on every {label.bands}th point")
        later = math.isfinite(label.window_start) or label.window > label.settings.window
        if math.isfinite(label.window_start):
            lines.append(f"chaotic over the window {label.settings.transient:g}-{label.settings.t_end:g}, not later: the "
                         f"label, its exponent and K are from the window tau {start:g}-{end:g}")
        elif label.window > label.settings.window:
            lines.append(f"undecided over the window {label.settings.transient:g}-{label.settings.t_end:g}: the label, its "
                         f"exponent, K and bands are from the window tau {start:g}-{end:g}")
        if later:
            lines.append(f"the run below (and its figure) is the first, from the start to tau {r.t_end:g}:")
    lines.append(f"state at the end {r.state}  ({r.status}, tau = {r.t_final:g})")
    lines.append(f"impacts {r.n_impacts} in all, {window.size} after tau = {transient:g};  "
                 f"max |Theta| = {r.max_abs_theta:.6g}")
    if not math.isnan(r.t_unstable):
        lines.append(f"first |Theta| > 1 at tau = {r.t_unstable:.6g}")
    if not math.isnan(r.t_overturn):
        lines.append(f"overturned at tau = {r.t_overturn:.6g}")
    t_liftoff = getattr(r, "t_liftoff", math.nan)
    if not math.isnan(t_liftoff):
        lines.append(f"contact lost (normal force 0) at tau = {t_liftoff:.6g}")
    lines.append(f"min N/(M g) = {r.min_normal_force:.4g},  friction needed mu = {r.mu_required:.4g}")
    if r.n_rest:
        lines.append(f"came to rest {r.n_rest} times, {r.time_at_rest:g} tau at rest")
    if not math.isnan(r.lyapunov):
        lines.append(f"largest Lyapunov exponent of the whole run {r.lyapunov:.4g} +- {r.lyapunov_stderr:.2g} per tau"
                     f" ({r.lyapunov_per_period:.4g} per forcing period), window {r.lyapunov_from:g}-{r.t_end:g}")
    finite = r.strobe_theta[np.isfinite(r.strobe_theta)] if r.strobe_theta.size else r.strobe_theta
    if finite.size:
        lines.append(f"strobe Theta after tau = {transient:g}: {finite.size} points in [{finite.min():.6g}, {finite.max():.6g}]")
    lines.append(f"cost: {r.n_steps} steps, {r.n_rhs} right-hand-side evaluations")
    return "\n".join(lines)


def _ended_at(r) -> float:
    """When the motion ended: contact lost, overturned, or the run's last time."""
    for t in (getattr(r, "t_liftoff", math.nan), r.t_overturn):
        if math.isfinite(t):
            return float(t)
    return float(r.t_final)


class Parser(argparse.ArgumentParser):
    """argparse without abbreviations: a prefix (`--t_en`) is an error, not a flag it happens to
    start (`--t_end`), so that a typo never sets another value. Every subcommand's parser is one of
    these (``add_subparsers`` makes its parsers of the parent's class)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    from rocksweep.cli import sweep as cli_sweep

    parser = Parser(prog="rocksweep", description=DESCRIPTION,
                                     epilog="`rocksweep COMMAND --help` gives each command's flags, units "
                                            "and defaults. README.md has the table of defaults.")
    parser.add_argument("--version", action="version", version=version_text())
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_cell_parser(subparsers)
    cli_sweep.register(subparsers)
    from rocksweep.cli import continuation as cli_continuation
    cli_continuation.register(subparsers)
    return parser


def normalise_flags(argv: Sequence[str], stream=None) -> list[str]:
    """The argument list with the old hyphenated spelling of a flag (``--t-end``) turned into the
    one spelling (``--t_end``), and a warning for each on ``stream`` (stderr)."""
    stream = sys.stderr if stream is None else stream
    out = []
    warned = set()
    for token in argv:
        if token == "--":
            out.extend(argv[len(out):])
            break
        if token.startswith("--") and len(token) > 2:
            name, sep, value = token[2:].partition("=")
            if "-" in name:
                new = name.replace("-", "_")
                if name not in warned:
                    print(f"rocksweep: warning: `--{name}` is now spelled `--{new}`; the old spelling "
                          "will be removed", file=stream)
                    warned.add(name)
                token = f"--{new}{sep}{value}"
        out.append(token)
    return out


EXIT_SIGPIPE = 128 + 13


def _closed_pipe() -> int:
    """The reader of stdout went away (`rocksweep status ATLAS | head -1`): stop quietly, as a
    command killed by SIGPIPE does. stdout is pointed at /dev/null so that the interpreter's own
    flush at exit does not fail on the closed pipe once more."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):   # stdout is not a file descriptor (a test's capture)
        pass
    finally:
        os.close(devnull)
    return EXIT_SIGPIPE


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    if not argv:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    args = parser.parse_args(normalise_flags(argv))
    if args.command is None:  # only global flags
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args.handler(args) or 0)
    except BrokenPipeError:
        return _closed_pipe()
    except ValueError as error:
        message = _user_terms(str(error)) if args.command == "cell" else str(error)
        print(f"rocksweep {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
