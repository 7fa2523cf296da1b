"""The sweep's subcommands: ``run``, ``verify``, ``compact``, ``plot``, ``bifurcation``, ``status`` and ``basins``.

``register(subparsers)`` adds them to the ``rocksweep`` command; each sets ``handler`` to a function
that takes the parsed arguments and returns the exit status (0 done, 1 ``verify`` found damage,
2 a job or atlas that cannot be used, the message on stderr; 128 + N a run stopped by signal N,
130 for Ctrl-C, with every cell done kept).

    rocksweep run [JOB.toml] [--out PATH] [--restart] [--retry_failed] [--yes] [--compact]   (no JOB: the packaged small job)
    rocksweep verify ATLAS
    rocksweep compact ATLAS [--allow_unfinished]
    mpiexec -n N python -m mpi4py -m rocksweep run JOB.toml [--ranks_per_group 64]
    rocksweep plot ATLAS [--out FILE] [--x A_h] [--y A_v] [--by e] [--color_by period] [--dpi 300]
    rocksweep bifurcation --param A_v --start 0 --stop 3 --step 0.02 --A_h 3 --e 0.912 \\
        --out fig13.nc --plot fig13.png
    rocksweep status ATLAS
    rocksweep basins JOB.toml [--out ATLAS] [--basins FILE] [--plot FIG.png]   (a theta0 x dtheta0 job)
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from typing import Any

from rocksweep.jobspec import JobError
from rocksweep.vocabulary import DEFAULT_METHOD, METHODS, OVERTURN_CRITERIA, PARAMETERS, parameter_help

EXIT_DAMAGED = 1
EXIT_UNUSABLE = 2


def register(subparsers: Any) -> None:
    """Add ``run``, ``plot`` and ``bifurcation`` to an argparse subparsers object."""
    run = subparsers.add_parser(
        "run", help="compute a job's regime atlas (serially, or under mpiexec on many ranks)",
        description="Compute every cell of a job not yet in its atlas. Run it again to resume a partial "
                    "atlas; under `mpiexec -n N python -m mpi4py -m rocksweep run JOB.toml` rank 0 "
                    "writes and the other ranks compute.")
    run.add_argument("job", nargs="?", default=None, metavar="JOB.toml",
                     help="job file (default: the small job shipped with rocksweep, jobs/small.toml)")
    run.add_argument("--out", default=None, metavar="PATH",
                     help="atlas path; a relative path is taken from the directory of rank 0 "
                          "(default: the job's output.path)")
    _restart_flag(run, "start the atlas over instead of resuming it, discarding every computed cell")
    run.add_argument("--retry_failed", action="store_true",
                     help="compute the cells recorded as failed again (default: a resume skips them)")
    _yes_flag(run, "a job", "cells", "; or set sweep.max_cells")
    run.add_argument("--ranks_per_group", type=int, default=None, metavar="N",
                     help="under mpiexec, split the ranks into groups of N (one master and N - 1 workers each), "
                          "each writing its own part files of the atlas, read as one atlas through the file at "
                          "the path (default: $ROCKSWEEP_RANKS_PER_GROUP, else 64: one group up to 127 ranks)")
    run.add_argument("--compact", action="store_true",
                     help="when every cell is done, rewrite the atlas compressed in one file, as `rocksweep "
                          "compact` does (default: leave it as the run wrote it)")
    _quiet_flag(run)
    run.set_defaults(handler=run_command)

    compact = subparsers.add_parser(
        "compact", help="rewrite a finished atlas compressed (shuffle + zlib), in one file",
        description="Rewrite every cell variable of a finished atlas with HDF5's shuffle and zlib filters and "
                    "its checksums, in chunks of whole grid rows up to 1 MiB, every value as it was, as one "
                    "netCDF-4 file readable with plain xarray (an atlas in parts becomes one "
                    "file). During a run the atlas stays uncompressed, so that it survives kill -9; a later run "
                    "of the job rewrites a compacted atlas uncompressed first.")
    compact.add_argument("atlas", metavar="ATLAS", help="atlas file (.nc), or the index of an atlas in parts")
    compact.add_argument("--allow_unfinished", action="store_true",
                         help="compact an atlas with cells still to compute (default: refuse it)")
    compact.add_argument("--single_precision", action="store_true",
                         help="also round every float64 cell field to float32, for a copy to hand out or archive "
                              "(about half the bytes; 7 significant digits instead of the integration's 11-13; no "
                              "run resumes it) (default: keep every value as computed)")
    compact.set_defaults(handler=compact_command)

    verify = subparsers.add_parser(
        "verify", help="check every chunk of an atlas against its checksum and every regime code",
        description="Read every chunk of an atlas once and say which cells are damaged (bytes changed on "
                    "disk, or regime codes outside the flag table). Exit status 0: sound, 1: damaged. "
                    "Running the atlas's job again recomputes the damaged cells.")
    verify.add_argument("atlas", metavar="ATLAS", help="atlas file (.nc); for an atlas in parts, its index "
                                                      "(every part is checked) or one part")
    verify.set_defaults(handler=verify_command)

    plot = subparsers.add_parser(
        "plot", help="draw an atlas: regime map, maps per value of a third axis, or bifurcation diagram",
        description="A 1-axis atlas gives a bifurcation diagram (strobe points coloured by regime), a "
                    "2-axis atlas a regime map, a 3-axis atlas one map per value of the third axis; a basins "
                    "file (rocksweep basins) its basin map and attractors. Cells where a job's [robustness] "
                    "starts reached more than one attractor are marked with a cross.")
    plot.add_argument("atlas", metavar="ATLAS", help="atlas file (.nc), or a basins file")
    plot.add_argument("--out", default=None, metavar="FILE",
                      help="image path; .png, .pdf or .svg (default: ATLAS with .png)")
    plot.add_argument("--x", default=None, help="axis along x (default: the first)")
    plot.add_argument("--y", default=None, help="axis along y (default: the second)")
    plot.add_argument("--by", default=None, help="axis with one map per value (default: the third)")
    plot.add_argument("--kind", default="regimes", choices=("regimes", "outcomes", "spectrum"),
                      help="regimes (default); outcomes: overturned and invalid split by how the cells ended "
                           "(lay flat, lost contact while falling, lifted off while rocking); spectrum: the "
                           "smallest A_h (or --y) that overturns the block against the other axis")
    plot.add_argument("--color_by", default="regime", choices=("regime", "period", "lyapunov", "mu_required",
                                                                "n_attractors"),
                      help="what a regimes map's colour shows: the regime, the period of periodic cells, the largest "
                           "Lyapunov exponent, the friction coefficient needed not to slide, or the distinct attractors "
                           "among a [robustness] job's runs (n_attractors); cells without "
                           "that value keep their regime's colour (default: regime)")
    _dpi_flag(plot, "a PNG")
    plot.add_argument("--branch", nargs="+", default=None, metavar="BRANCH.nc",
                      help="draw these branches (rocksweep continue --out) over a one-axis atlas's bifurcation diagram "
                           "(default: none)")
    plot.set_defaults(handler=plot_command)  # readers never wait for a run: plotting a live atlas is safe

    bif = subparsers.add_parser(
        "bifurcation", help="one-parameter bifurcation diagram: a 1-axis job with strobe points kept",
        description="Sweep one parameter, keep the strobe Theta values after the transient, save them as "
                    "a netCDF atlas and draw them coloured by regime, with gaps where the block overturned.")
    bif.add_argument("--param", required=True, choices=list(PARAMETERS), help="the swept parameter (required)")
    bif.add_argument("--start", required=True, type=float, help="first value of --param (required)")
    bif.add_argument("--stop", required=True, type=float, help="last value of --param (required)")
    spacing = bif.add_mutually_exclusive_group(required=True)
    spacing.add_argument("--step", type=float, help="spacing of the swept values (this or --num required)")
    spacing.add_argument("--num", type=int, help="number of evenly spaced values, both ends included (this or --step required)")
    for name in PARAMETERS:
        bif.add_argument(f"--{name}", default=None, metavar="X",
                         help=parameter_help(name) + ("; or 'housner'" if name == "e" else ""))
    bif.add_argument("--B", type=float, default=None, help="block width, m (with --H; default: from --psi)")
    bif.add_argument("--H", type=float, default=None, help="block height, m (with --B; default: from --psi)")
    bif.add_argument("--transient", type=float, default=None, metavar="TAU",
                     help="start of the sampling window, tau (default: 600, the classifier's)")
    bif.add_argument("--window", type=float, default=None, metavar="TAU",
                     help="length of the sampling window, tau (default: 200, the classifier's)")
    bif.add_argument("--rtol", type=float, default=None, help="relative tolerance (default: simulate's 1e-10)")
    bif.add_argument("--atol", type=float, default=None, help="absolute tolerance (default: simulate's 1e-12)")
    bif.add_argument("--method", default=None, choices=tuple(METHODS), help=f"integration method (default: {DEFAULT_METHOD})")
    bif.add_argument("--overturn_criterion", default=None, choices=tuple(OVERTURN_CRITERIA),
                     help="what counts as overturning (default: fall): "
                          + "; ".join(f"{k}: {v}" for k, v in OVERTURN_CRITERIA.items()))
    bif.add_argument("--strobe_points", type=int, default=None,
                     help="strobe points kept per cell (default: every strobe of the window)")
    bif.add_argument("--no_lyapunov", action="store_true",
                     help="skip the exponent (faster, weaker labels; default: computed)")
    bif.add_argument("--out", required=True, metavar="PATH", help="atlas path, .nc (required)")
    _plot_flag(bif, "the diagram")
    _restart_flag(bif, "start over instead of resuming --out")
    _yes_flag(bif, "a sweep", "values")
    _quiet_flag(bif)
    bif.set_defaults(handler=bifurcation_command)

    status = subparsers.add_parser(
        "status", help="what an atlas holds: its job, cells done, regime fractions so far, ETA of a running run",
        description="Read an atlas (also while a run writes it) and report its job, the cells done and to "
                    "do, the fractions of each regime among the cells done, its runs and, while a run is "
                    "going, an estimate of the time left from the cost of the cells done.")
    status.add_argument("atlas", metavar="ATLAS", help="atlas file (.nc)")
    status.set_defaults(handler=status_command)

    basins = subparsers.add_parser(
        "basins", help="basins of attraction of one cell: a (theta0, dtheta0) job -> attractor per start, table, map",
        description="Run a job whose grid is exactly theta0 x dtheta0 (one cell, strobe points kept) through the "
                    "sweep engine (serially or under `mpiexec -n N python -m mpi4py -m rocksweep basins JOB.toml`; "
                    "run it again to resume), then group the starts into attractors by rocksweep.analysis.attractors' "
                    "rules and write the basins file: the attractor reached from each start and the table of "
                    "attractors (regime, period, mode, exponent, basin fraction, points) and outcomes (falls, "
                    "lift-offs, rest). Prints the table.")
    basins.add_argument("job", metavar="JOB.toml", help="basins job file: grid theta0 and dtheta0 (required)")
    basins.add_argument("--out", default=None, metavar="PATH",
                        help="atlas of the runs, resumable (default: the job's output.path)")
    basins.add_argument("--basins", default=None, metavar="FILE",
                        help="basins file, .nc (default: the atlas's name with _basins.nc)")
    _plot_flag(basins, "the basin map and the attractors")
    _dpi_flag(basins, "a --plot PNG")
    _restart_flag(basins, "start the atlas over instead of resuming it")
    _quiet_flag(basins)
    basins.set_defaults(handler=basins_command)


# --- the flags of every command that runs the sweep or draws its result: one definition each ------
# (the commands word what they restart, confirm or draw; the flag, its action and default are here)

def _restart_flag(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--restart", action="store_true", help=f"{what} (default: resume)")


def _yes_flag(parser: argparse.ArgumentParser, what: str, cells: str, also: str = "") -> None:
    from rocksweep.sweep.sizing import DEFAULT_MAX_CELLS, MAX_SKELETON_BYTES, byte_size

    limit = f"10^{round(math.log10(DEFAULT_MAX_CELLS))}" if math.log10(DEFAULT_MAX_CELLS).is_integer() \
        else f"{DEFAULT_MAX_CELLS}"
    size = byte_size(MAX_SKELETON_BYTES).replace(".0 ", " ")
    parser.add_argument("--yes", action="store_true",
                        help=f"confirm {what} above the size limit ({limit} {cells} or {size}{also}; default: refuse it)")


def _quiet_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quiet", action="store_true", help="no progress bar or log lines (default: shown)")


def _plot_flag(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--plot", default=None, metavar="FILE",
                        help=f"draw {what} into FILE, .png, .pdf or .svg (default: no figure)")


def _dpi_flag(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--dpi", type=float, default=150.0, help=f"resolution of {what} (default: 150)")


def _fail(command: str, err: Exception) -> int:
    from rocksweep.sweep.engine import launcher_rank

    if launcher_rank() == 0:  # under mpiexec every rank meets the same bad job: say it once
        print(f"rocksweep {command}: error: {err}", file=sys.stderr)
    return EXIT_UNUSABLE


def _prepare_kernel(quiet: bool) -> None:
    """Say that the kernel compiles when it is not cached yet; in a serial run compile it here, so
    that the compilation is not counted as the first cell's cost (nor in the progress ETA). Under
    MPI the master never loads numba: the workers compile on their first cells."""
    from rocksweep.kernel.cache import kernel_cache_dir, kernel_is_compiled
    from rocksweep.sweep.engine import launcher_rank, mpi_world

    if kernel_is_compiled():
        return
    serial = mpi_world() is None
    if not quiet and launcher_rank() == 0:
        who = "compiling the kernel" if serial else "the workers compile the kernel on their first cells"
        print(f"rocksweep: {who} (first run only, a minute or two; cached in {kernel_cache_dir()})",
              file=sys.stderr, flush=True)
    if serial:
        from rocksweep.cell import simulate

        simulate(A_h=0.0, t_end=1e-3, lyapunov=True)


def _sweep(command: str, job: Any, **kwargs: Any) -> Any:
    """``sweep.run`` with the errors a user can meet as one line each: the summary, or the exit
    status of the error."""
    from rocksweep.sweep import engine as sweep
    from rocksweep.atlas.writer import AtlasError, AtlasWriteError

    try:
        return sweep.run(job, **kwargs)
    except AtlasWriteError as err:
        code = _fail(command, err)
        if err.hdf5_open:  # HDF5 cannot close a file whose writes failed: leave as a kill would (sound)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
        return code
    except (JobError, AtlasError, ValueError) as err:  # AtlasBusy, AtlasMismatch, AtlasDamaged among them
        if command == "bifurcation" and isinstance(err, JobError):   # its job is made of flags
            err = JobError(_flag_terms(str(err), job.axes[0].name))
        return _fail(command, err)


def _sweep_reported(command: str, job: Any, args: argparse.Namespace, **kwargs: Any) -> tuple[Any, int | None]:
    """Compile (saying so), sweep the job and report it: (summary, None) when the command goes on
    with the atlas, (None, exit status) when it ends here (an error, a worker rank under mpiexec,
    or an interrupted run)."""
    _prepare_kernel(args.quiet)
    summary = _sweep(command, job, restart=args.restart, progress=not args.quiet, **kwargs)
    if isinstance(summary, int):
        return None, summary
    if summary is None:  # a worker rank under mpiexec
        return None, 0
    _report(summary)
    if summary.interrupted:
        return None, summary.exit_status
    return summary, None


def run_command(args: argparse.Namespace) -> int:
    from rocksweep.jobspec import load_job

    try:
        job = load_job(args.job)
    except JobError as err:
        return _fail("run", err)
    from rocksweep.cli.paths import announce_new_folder

    announce_new_folder("--out", args.out)
    summary, status = _sweep_reported("run", job, args, out=args.out, retry_failed=args.retry_failed, yes=args.yes,
                                      ranks_per_group=args.ranks_per_group)
    if summary is None:
        return status
    if args.compact and summary.cells_left == 0:
        from rocksweep.atlas.compact import compact
        from rocksweep.atlas.reader import AtlasError

        try:
            print(compact(summary.path).describe())
        except AtlasError as err:
            return _fail("run", err)
    return summary.exit_status


def _report(summary: Any) -> None:
    extra = ""
    if summary.cells_retried:
        extra += f", {summary.cells_retried} failed cell(s) retried"
    if summary.cells_repaired:
        extra += f", {summary.cells_repaired} damaged cell(s) recomputed"
    if summary.cells_computed == 0 and summary.cells_left == 0 and not summary.interrupted and not extra:
        print(f"{summary.path}: already complete, all {summary.cells_total} cells done; nothing to compute"
              + (f" ({summary.cells_failed_total} failed cell(s) in the atlas: --retry_failed computes them again)"
                 if summary.cells_failed_total else ""))
        return
    print(f"{summary.path}: {summary.cells_computed} cell(s) computed ({summary.cells_failed} failed{extra}), "
          f"{summary.cells_left} left, {summary.cells_per_second:.1f} cells/s on {summary.workers} worker(s)"
          + (f"; interrupted by {summary.interrupted}" if summary.interrupted else "")
          + (f"; {summary.cells_failed_total} failed cell(s) in the atlas (--retry_failed computes them again)"
             if summary.cells_failed_total else ""))


def verify_command(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rocksweep.atlas import check as atlas_check
    from rocksweep.atlas.reader import AtlasError, atlas_attrs, part_files
    from rocksweep.atlas.files import open_h5

    path = Path(args.atlas)
    damaged = False
    try:
        if not path.exists():
            raise AtlasError(f"{path}: no such atlas")
        atlas_attrs(path)
        parts = part_files(path)
        for one in parts or [path]:
            if not one.exists():
                print(f"{one}: not begun yet (its cells are not computed)")
                continue
            with open_h5(one) as h5:
                report = atlas_check.scan(h5, one)
                coordinates = atlas_check.coordinates(h5, report.axes)
            print(atlas_check.summary_line(report))
            for line in report.describe(coordinates):
                print(f"  {line}")
            damaged = damaged or bool(report.problems)
        if parts:
            print(f"{path}: index of {len(parts)} part(s): " + ("damage found" if damaged else "no damage found"))
    except (AtlasError, OSError) as err:
        return _fail("verify", err)
    return EXIT_DAMAGED if damaged else 0


def compact_command(args: argparse.Namespace) -> int:
    from rocksweep.atlas.compact import compact
    from rocksweep.atlas.reader import AtlasError

    try:
        print(compact(args.atlas, allow_unfinished=args.allow_unfinished,
                      single_precision=args.single_precision).describe())
    except AtlasError as err:
        return _fail("compact", err)
    return 0


def plot_command(args: argparse.Namespace) -> int:
    from rocksweep.atlas.writer import AtlasError
    from rocksweep.atlas.basins import is_basins_file
    from rocksweep.plot.maps import plot_atlas

    from rocksweep.cli.paths import figure_target

    if args.branch:
        from rocksweep.cli.continuation import plot_branches_over
        return plot_branches_over(args.atlas, args.branch, args.out, args.dpi)

    try:
        target = figure_target("--out", args.out)
        if is_basins_file(args.atlas):
            from rocksweep.plot.basins import plot_basins

            print(plot_basins(args.atlas, target, dpi=args.dpi))
            return 0
        out = plot_atlas(args.atlas, out=target, x=args.x, y=args.y, by=args.by, kind=args.kind,
                         color_by=args.color_by, dpi=args.dpi)
    except (AtlasError, ValueError) as err:   # a FigureError (the image, not the atlas) among them
        return _fail("plot", err)
    except OSError as err:  # a chunk that fails its checksum as it is read, or a file that went away
        cause = str(err).splitlines()[0] if str(err) else type(err).__name__
        return _fail("plot", AtlasError(f"{args.atlas}: cannot read it ({cause}); `rocksweep verify {args.atlas}` "
                                        "says which cells are damaged"))
    print(out)
    return 0


def bifurcation_job(args: argparse.Namespace) -> dict[str, Any]:
    """The one-axis job document of ``rocksweep bifurcation``'s arguments."""
    if (args.B is None) != (args.H is None):
        raise JobError("`--B` and `--H` go together (got only one)")
    if args.psi is not None and args.B is not None:
        raise JobError("give `--psi` or `--B` and `--H`, not both")
    parameters: dict[str, Any] = {}
    for name in PARAMETERS:
        value = getattr(args, name)
        if value is None or name == "psi":
            continue
        if name == args.param:
            raise JobError(f"`--{name}` is the swept `--param`: give it as --start/--stop (got --{name} {value})")
        if name == "e" and value == "housner":
            parameters[name] = value
            continue
        try:
            parameters[name] = float(value)
        except ValueError:
            raise JobError(f"`--{name}` must be a number (got {value!r})") from None
    document: dict[str, Any] = {"schema_version": 1, "name": f"bifurcation_{args.param}",
                                "description": f"bifurcation diagram over {args.param}"}
    if args.param != "psi":
        if args.psi is not None:
            document["block"] = {"psi": float(args.psi)}
        else:
            document["block"] = {"B": args.B if args.B is not None else 1.0,
                                 "H": args.H if args.H is not None else 4.0}
    document["parameters"] = parameters
    axis: dict[str, Any] = {"start": args.start, "stop": args.stop}
    if args.step is not None:
        axis["step"] = args.step
    else:
        axis["num"] = args.num
    document["grid"] = {args.param: axis}
    settings = {key: getattr(args, key) for key in ("transient", "window", "rtol", "atol", "method",
                                                     "overturn_criterion")
                if getattr(args, key) is not None}
    document["settings"] = settings
    strobe_points = args.strobe_points
    if strobe_points is None:
        strobe_points = _window_strobes(args, parameters, settings)
    document["output"] = {"path": args.out, "lyapunov": not args.no_lyapunov, "strobe_points": strobe_points}
    return document


def _window_strobes(args: argparse.Namespace, parameters: dict[str, Any], settings: dict[str, Any]) -> int:
    """Strobes in the window at the largest forcing frequency of the sweep (all of them are kept)."""
    from rocksweep.settings import ClassifySettings

    window = settings.get("window", ClassifySettings().window)
    omega = parameters.get("Omega", PARAMETERS["Omega"].default)
    if args.param == "Omega":
        omega = max(args.start, args.stop)
    return max(1, int(math.floor(window * float(omega) / (2.0 * math.pi))) + 1)


def _flag_terms(message: str, param: str) -> str:
    """A job error about the generated job, in the flags of ``rocksweep bifurcation``: `grid.A_v.step`
    is `--step`, `parameters.e` is `--e`, `settings.rtol` is `--rtol`, `output.strobe_points` is
    `--strobe_points`."""
    message = message.removeprefix("<rocksweep bifurcation>: ")
    message = re.sub(r"or the axis `grid\.([A-Za-z_]+)`", r"or sweep it with `--param \1`", message)
    # the size guard speaks of the job file: here the grid is --start/--stop/--step and --yes confirms
    message = re.sub(r"Check the grid's steps; to run it, confirm with --yes or set `sweep\.max_cells = \d+` in "
                     r"the job", "Check --step or --num; to run it, confirm with --yes", message)
    message = re.sub(rf"`grid\.{re.escape(param)}\.(start|stop|step|num)`", r"`--\1`", message)
    message = re.sub(rf"`grid\.{re.escape(param)}`", "`--start`/`--stop`", message)
    return re.sub(r"`(?:parameters|settings|output|block)\.([A-Za-z_]+)`", r"`--\1`", message)


def bifurcation_command(args: argparse.Namespace) -> int:
    from rocksweep.atlas.reader import open_atlas
    from rocksweep.jobspec import job_from_mapping
    from rocksweep.plot.maps import bifurcation_diagram

    from rocksweep.cli.paths import announce_new_folder, figure_target
    from rocksweep.plot.files import FigureError

    try:
        job = job_from_mapping(bifurcation_job(args), source="<rocksweep bifurcation>")
        figure = figure_target("--plot", args.plot)
    except JobError as err:
        return _fail("bifurcation", JobError(_flag_terms(str(err), args.param)))
    except FigureError as err:
        return _fail("bifurcation", err)
    announce_new_folder("--out", args.out)
    summary, status = _sweep_reported("bifurcation", job, args, yes=args.yes)
    if summary is None:
        return status
    if figure is not None:
        ds = open_atlas(summary.path)
        try:
            print(bifurcation_diagram(ds, args.param, figure))
        except FigureError as err:   # the atlas is complete: only its drawing is missing
            return _fail("bifurcation", FigureError(f"{err}; the atlas {summary.path} is complete: "
                                                    f"`rocksweep plot {summary.path} --out FILE` draws it"))
        finally:
            ds.close()
    return 0


def basins_command(args: argparse.Namespace) -> int:
    from rocksweep.atlas.writer import AtlasError
    from rocksweep.sweep.basins import basins_from_atlas, check_basins_job, default_basins_path, grid_text, write_basins
    from rocksweep.jobspec import load_job

    from rocksweep.cli.paths import announce_new_folder, figure_target
    from rocksweep.plot.files import FigureError

    try:
        job = load_job(args.job)
        check_basins_job(job)
        figure = figure_target("--plot", args.plot)
    except (JobError, FigureError) as err:
        return _fail("basins", err)
    announce_new_folder("--out", args.out)
    announce_new_folder("--basins", args.basins)
    summary, status = _sweep_reported("basins", job, args, out=args.out)
    if summary is None:
        return status
    try:
        result = basins_from_atlas(summary.path, job)
    except ValueError as err:
        return _fail("basins", err)
    try:
        path = write_basins(result, args.basins or default_basins_path(summary.path), job, summary.path)
    except AtlasError as err:  # the disk refused the file: the atlas of the runs is intact
        return _fail("basins", err)
    print(f"starts: {grid_text(job)} = {len(result.attractor_id)}")
    print(result.summary())
    print(f"basins: {path}")
    if figure is not None:
        from rocksweep.plot.basins import plot_basins

        try:
            print(f"figure: {plot_basins(path, figure, dpi=args.dpi)}")
        except FigureError as err:   # the basins file is written: only its drawing is missing
            return _fail("basins", FigureError(f"{err}; {path} is complete: `rocksweep plot {path} --out FILE` "
                                               "draws it"))
    return 0


def status_command(args: argparse.Namespace) -> int:
    from rocksweep.atlas.writer import AtlasError
    from rocksweep.cli.status import atlas_status

    try:
        print(atlas_status(args.atlas))
    except AtlasError as err:
        return _fail("status", err)
    return 0
