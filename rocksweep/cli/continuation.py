"""``rocksweep continue``: follow a periodic orbit in one parameter, write the branch to netCDF and
draw it.

    rocksweep continue --param A_v --stop 2.6 --A_h 3 --e 0.912 --out fig13.nc --plot fig13.png \\
        --period_doublings 2
    rocksweep continue --param A_h --stop 6 --A_h 2 --Omega 3 --point 0.045 1.1 --period 1
    rocksweep continue --param A_v --stop 2 --atlas fig13_atlas.nc --A_v 1.2 --A_h 3 --e 0.912

The seed is, in this order of precedence: ``--atlas`` (the periodic point the atlas stored for the
cell the parameter flags select), ``--point`` with ``--period``, or the orbit a run from
``--theta0``, ``--dtheta0`` (from rest by default) settles on. Exit status 0: the branch was
followed to ``--stop`` or to an end it names; 1: the point budget ran out first (the branch goes
on, the file says so); 2: a bad input or a seed with no orbit, in one line on stderr.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any

from rocksweep.analysis.orbit_map import PARAMETERS as ORBIT_PARAMETERS
from rocksweep.vocabulary import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, METHODS, PARAMETERS, REQUIRED, parameter_help

EXIT_INCOMPLETE = 1
CONTINUABLE = ORBIT_PARAMETERS   # the parameters an orbit can be followed in


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "continue", help="follow a periodic orbit in one parameter: its stability and bifurcations",
        description="Follow a period-n orbit as one parameter moves (pseudo-arclength continuation of the "
                    "strobe map), stable or not, and locate its folds, branch points, period doublings and the "
                    "ends where its impacts, contact or rest change (docs/continuation.md).")
    p.add_argument("--param", required=True, choices=CONTINUABLE, help="the parameter to follow the orbit in (required)")
    p.add_argument("--stop", required=True, type=float, help="the value of --param to follow it to (required)")
    for name, parameter in PARAMETERS.items():
        p.add_argument(f"--{name}", type=float, default=None, metavar="X",
                       required=parameter.default == REQUIRED and name != "A_h", help=parameter_help(name))
    p.add_argument("--point", type=float, nargs=2, default=None, metavar=("THETA", "DTHETA"),
                   help="seed: the periodic point (Theta, dTheta/dtau) at the strobe phase, with --period "
                        "(default: none, the orbit a run from --theta0, --dtheta0 settles on)")
    p.add_argument("--period", type=int, default=None, metavar="N", help="the seed's period in forcing cycles (default: the one the run settles on)")
    p.add_argument("--atlas", default=None, metavar="ATLAS",
                   help="seed: the periodic point the atlas stored for the cell the parameter flags select (default: none)")
    p.add_argument("--max_points", type=int, default=1000, help="point budget of each branch (default: 1000)")
    p.add_argument("--max_step", type=float, default=0.1,
                   help="largest arclength step in (Theta, dTheta/dtau / Omega, parameter) (default: 0.1)")
    p.add_argument("--period_doublings", type=int, default=0, metavar="K",
                   help="switch onto the period-2n branch at the first period doubling, K times (default: 0)")
    p.add_argument("--method", choices=tuple(METHODS), default=DEFAULT_METHOD, help=f"integration method (default: {DEFAULT_METHOD})")
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL, help=f"relative tolerance (default: {DEFAULT_RTOL:g})")
    p.add_argument("--atol", type=float, default=DEFAULT_ATOL, help=f"absolute tolerance (default: {DEFAULT_ATOL:g})")
    p.add_argument("--out", default=None, metavar="FILE.nc",
                   help="write the branch (and each switched branch, as FILE_period2.nc, ...) to netCDF (default: not written)")
    p.add_argument("--plot", default=None, metavar="FIG.png", help="draw the branches (stable solid, unstable dashed) (default: not drawn)")
    p.add_argument("--over", default=None, metavar="ATLAS",
                   help="with --plot: draw the branches over this one-axis atlas's bifurcation diagram (default: none)")
    p.set_defaults(handler=continue_command)


def _seed_keywords(args: argparse.Namespace) -> dict[str, Any]:
    cell = {name: getattr(args, name) for name in PARAMETERS if getattr(args, name) is not None}
    if args.atlas is not None:
        from rocksweep.analysis.continuation import seed_from_atlas
        from rocksweep.atlas.writer import open_atlas

        with open_atlas(args.atlas) as atlas:
            axes = list(atlas["regime"].dims)
            seed = seed_from_atlas(atlas, **{a: cell[a] for a in axes if a in cell})
        return {**{k: v for k, v in cell.items() if k not in axes}, **seed}
    if "A_h" not in cell:
        raise ValueError("`--A_h` is required (or give `--atlas`)")
    if args.point is not None:
        cell.update(point=tuple(args.point), period=args.period)
        cell.pop("theta0", None), cell.pop("dtheta0", None)
    elif args.period is not None:
        cell.update(period=args.period)
    return cell


def continue_command(args: argparse.Namespace) -> int:
    from rocksweep.analysis.continuation import continuation, switch_at_period_doubling

    keywords = _seed_keywords(args)
    print("rocksweep: following the orbit (the kernel compiles on first use)", file=sys.stderr)
    branch = continuation(args.param, args.stop, max_points=args.max_points, max_step=args.max_step,
                          rtol=args.rtol, atol=args.atol, method=args.method, **keywords)
    branches = [branch]
    print(branch.summary())
    for _ in range(max(0, args.period_doublings)):
        doublings = [b for b in branches[-1].bifurcations if b.kind == "period_doubling"]
        if not doublings:
            print(f"no period doubling on the period-{branches[-1].period} branch: nothing to switch onto")
            break
        branches.append(switch_at_period_doubling(branches[-1], doublings[0], args.stop, max_points=args.max_points,
                                                  max_step=args.max_step))
        print(branches[-1].summary())
    datasets = [b.to_dataset() for b in branches]
    if args.out:
        from pathlib import Path

        from rocksweep.atlas.branches import write_branch

        out = Path(args.out)
        for b, ds in zip(branches, datasets):
            path = out if b is branch else out.with_name(f"{out.stem}_period{b.period}{out.suffix}")
            print(f"branch: {write_branch(ds, path)}")
    if args.plot:
        from rocksweep.plot.branches import plot_branches

        if args.over:
            from rocksweep.atlas.writer import open_atlas

            with open_atlas(args.over) as atlas:
                print(f"figure: {plot_branches(datasets, args.plot, atlas=atlas)}")
        else:
            print(f"figure: {plot_branches(datasets, args.plot)}")
    return EXIT_INCOMPLETE if not all(b.complete for b in branches) else 0


def plot_branches_over(atlas_path: str, branch_paths: list[str], out: str | None, dpi: float) -> int:
    """``rocksweep plot ATLAS --branch B.nc ...``: the branches over the atlas's bifurcation diagram."""
    from pathlib import Path

    from rocksweep.atlas.branches import open_branch
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.plot.branches import plot_branches

    from rocksweep.atlas.errors import AtlasError

    out = out or str(Path(atlas_path).with_suffix(".png"))
    branches = []
    try:
        branches = [open_branch(path) for path in branch_paths]
        with open_atlas(atlas_path) as atlas:
            print(plot_branches(branches, out, atlas=atlas, dpi=dpi))
    except (AtlasError, ValueError) as err:
        print(f"rocksweep plot: error: {err}", file=sys.stderr)
        return 2
    finally:
        for ds in branches:
            ds.close()
    return 0
