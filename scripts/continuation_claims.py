"""The paper's bifurcation claims (Figs. 12-14, 16-17) decided by continuation: the numbers and
figures of REPRODUCTION.md's section "Continuation: the paper's bifurcations located".

    python scripts/continuation_claims.py [--figures docs/figures] [--fig12 A.nc] [--fig13 A.nc]
        [--fig14 A.nc] [--curves A.nc]

Each ``--figNN`` is that figure's atlas (``rocksweep run jobs/figNN.toml``), drawn beneath the
branches; ``--curves`` the A_h x A_v atlas of ``jobs/continuation_curves.toml`` beneath the
period-doubling curve. Without them the branches are drawn alone. Prints every located point.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FIG13 = dict(A_h=3.0, e=0.912)
FIG14 = dict(A_h=4.0, e=0.912)


def cascade(stop: float, levels: int, **cell):
    from rocksweep.analysis.continuation import continuation, switch_at_period_doubling

    chain = [continuation("A_v", stop, **cell)]
    while len(chain) < levels:
        doublings = [b for b in chain[-1].bifurcations if b.kind == "period_doubling"]
        if not doublings:
            break
        chain.append(switch_at_period_doubling(chain[-1], doublings[0], stop, max_points=400))
    return chain


def report_cascade(name: str, chain) -> None:
    values = [next(b.value for b in c.bifurcations if b.kind == "period_doubling")
              for c in chain if any(b.kind == "period_doubling" for b in c.bifurcations)]
    print(f"{name}: period doublings of the (1, 1) orbit and its daughters, in A_v:")
    for c, v in zip(chain, values):
        b = next(b for b in c.bifurcations if b.kind == "period_doubling")
        print(f"  period {c.period} -> {2 * c.period}: A_v = {v:.10f} (+- {b.precision:.1e})")
    gaps = np.diff(values)
    if gaps.size >= 2:
        ratios = gaps[:-1] / gaps[1:]
        print("  ratios of successive intervals: " + ", ".join(f"{r:.3f}" for r in ratios)
              + "  (Feigenbaum's delta = 4.669)")
        accumulation = values[-1] + gaps[-1] / (4.669 - 1.0)
        print(f"  accumulation point, extrapolated with delta = 4.669: A_v = {accumulation:.5f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--figures", type=Path, default=ROOT / "docs" / "figures")
    for name in ("fig12", "fig13", "fig14", "curves"):
        parser.add_argument(f"--{name}", default=None, metavar="ATLAS")
    args = parser.parse_args(argv)
    import rocksweep
    from rocksweep.analysis.bifurcation_curves import bifurcation_curve
    from rocksweep.analysis.classify import classify_cell
    from rocksweep.analysis.continuation import continuation, switch_at_period_doubling
    from rocksweep.plot.branches import plot_bifurcation_curves, plot_branches

    def atlas(path):
        return rocksweep.open_atlas(path) if path else None

    # Figs. 13 and 14: the routes to chaos in A_v
    for name, cell, stop, levels, path, figure in (("Fig. 13", FIG13, 2.24, 6, args.fig13, "continuation_fig13.png"),
                                                   ("Fig. 14", FIG14, 2.8, 4, args.fig14, "continuation_fig14.png")):
        chain = cascade(stop, levels, **cell)
        report_cascade(name, chain)
        if name == "Fig. 13":
            for A_v in (2.2372, 2.2378):
                rest = classify_cell(A_v=A_v, **cell)
                print(f"  from rest at A_v = {A_v}: {rest.regime}, period {rest.period} ({rest.reason[:60]})")
        whole = continuation("A_v", 3.0, **cell)
        print(f"  the period-1 branch to A_v = 3: {whole.summary().splitlines()[0]}")
        extra = []
        if name == "Fig. 13":
            # the period-8 orbit a run from rest reaches over A_v = 2.28-2.70 (the atlas's window)
            label = classify_cell(A_v=2.5, **cell)
            seed8 = dict(point=tuple(label.orbit.points[0]), period=label.period, A_v=2.5, max_points=2000, **cell)
            down, up = continuation("A_v", 0.0, **seed8), continuation("A_v", 3.0, **seed8)
            print(f"  the orbit reached from rest at A_v = 2.5: period {label.period}, mode {label.mode}")
            for b in (down, up):
                print(f"    {b.summary().splitlines()[0]} (+- {b.end_precision:.1e})")
                for x in b.bifurcations:
                    print(f"      {x}")
            extra = [down.to_dataset(), up.to_dataset()]
        print(f"  figure: {plot_branches([whole.to_dataset()] + [c.to_dataset() for c in chain[1:]] + extra, args.figures / figure, atlas=atlas(path), title=f'{name}: branches over the atlas from rest')}")

    # Fig. 12: the (1, 1) and (1, 3) orbits in A_h, horizontal forcing only
    one = continuation("A_h", 10.0, A_h=2.0, e=0.912, max_points=3000)
    one_down = continuation("A_h", 0.5, A_h=2.0, e=0.912, max_points=3000)
    label = classify_cell(A_h=5.0, e=0.912)
    seed = dict(point=tuple(label.orbit.points[0]), period=label.period, A_h=5.0, e=0.912, max_points=3000)
    three_up = continuation("A_h", 10.0, **seed)
    three_down = continuation("A_h", 0.5, **seed)
    print("Fig. 12 (A_v = 0, e = 0.912):")
    for b in (one_down, one, three_down, three_up):
        mods = np.abs(b.multipliers).max(axis=1)
        stable = b.value[b.stable]
        print(f"  {b.summary().splitlines()[0]}")
        print(f"    stable for {b.param} in [{stable.min():.6g}, {stable.max():.6g}]; max |mu| on the stable part "
              f"{mods[b.stable].max():.6g}")
        for x in b.bifurcations:
            print(f"    {x}")
    fig12 = [one_down, one, three_down, three_up]
    print(f"  figure: {plot_branches([b.to_dataset() for b in fig12], args.figures / 'continuation_fig12.png', atlas=atlas(args.fig12), title='Fig. 12: the (1, 1) and (1, 3) orbits over the atlas from rest')}")

    # Figs. 16-17: A_h = 4, the (1, 3) orbit carried from A_h = 5 (A_v = 0), then followed in A_v
    to4 = continuation("A_h", 4.0, **{**seed, "max_points": 400})
    three = continuation("A_v", 1.5, point=(to4.theta[-1], to4.dtheta[-1]), period=3, A_h=4.0, e=0.912)
    one4 = continuation("A_v", 1.5, **FIG14)
    print("Figs. 16-17 (A_h = 4, e = 0.912):")
    print(f"  {one4.summary()}")
    print(f"  {three.summary()}")
    doubled = None
    for x in three.bifurcations:
        if x.kind == "period_doubling":
            doubled = switch_at_period_doubling(three, x, 1.5)
            print(f"  {doubled.summary()}; its mode {doubled.mode[0]}")
            break
    for A_v in (0.3, 0.85):
        for b in (one4, three) + ((doubled,) if doubled is not None else ()):
            if b.value.min() <= A_v <= b.value.max():
                i = int(np.argmin(np.abs(b.value - A_v)))
                print(f"  A_v = {A_v}: period-{b.period} orbit {'stable' if b.stable[i] else 'unstable'} "
                      f"(max |mu| {np.abs(b.multipliers[i]).max():.4g})")
        rest = classify_cell(A_v=A_v, **FIG14)
        print(f"  A_v = {A_v}: from rest the cell settles on period {rest.period}, mode {rest.mode}")
    parts = [one4, three] + ([doubled] if doubled is not None else [])
    print(f"  figure: {plot_branches([b.to_dataset() for b in parts], args.figures / 'continuation_fig16_17.png', title=r'Figs. 16–17, $A_h = 4$: the (1, 1) orbit and the (1, 3) orbit doubling to (2, 6)')}")

    # the first period doubling of the (1, 1) orbit over the A_h x A_v plane
    start = continuation("A_v", 0.1, **FIG13, max_points=50)
    point = (float(start.theta[0]), float(start.dtheta[0]))
    values = [3.0] + [round(v, 2) for v in np.arange(3.2, 6.01, 0.2)] + [round(v, 2) for v in np.arange(2.8, 1.99, -0.2)]
    curve = bifurcation_curve("period_doubling", "A_v", 0.0, 3.0, "A_h", values, point=point, period=1, e=0.912)
    print("first period doubling of the (1, 1) orbit, A_v against A_h:")
    for q, v, note in sorted(zip(curve.second_values, curve.values, curve.notes)):
        print(f"  A_h = {q:.2f}: A_v = {v:.8f}" if np.isfinite(v) else f"  A_h = {q:.2f}: {note}")
    print(f"  figure: {plot_bifurcation_curves([curve.to_dataset()], args.figures / 'continuation_pd_curve.png', atlas=atlas(args.curves), title='first period doubling of the (1, 1) orbit over the atlas from rest')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
