#!/usr/bin/env python
"""How much of the chaos an atlas reports is a transient, and what the check that finds it costs.

    python scripts/transient_chaos.py [--until 10000] [--every 3] [--quick]
    python scripts/transient_chaos.py --atlas out/repro/atlas_ah_av_e0912.nc [--until 10000]

Two sets of cells, e = 0.912, Omega_h = Omega_v = 15.708, from rest, B/H = 1/4, labelled as an
atlas labels them (transient 600, window 200, early stop and window extension on) and, where that
label is chaotic, again over the window 200 tau long that ends at ``--until``
(``rocksweep.analysis.transient_chaos``):

1. the cells REPRODUCTION.md names around the paper's Fig. 18: (A_h, A_v) = (3, 2.3), (3, 2.4),
   (3, 2.7), (2, 3), and Fig. 19's (4, 2.8);
2. the e = 0.912 atlas's chaotic tongue (jobs/atlas_ah_av_e0912.toml: chaos within A_h 2.55-7.8,
   A_v 1.86-3), sampled on every ``--every``-th point of the atlas's own grid in each direction.

With ``--atlas``, every cell an atlas labelled chaotic is run to ``--until`` instead (its fixed
parameters and initial state from the atlas; the atlas's own ``cpu_seconds`` are the protocol's
cost). It prints each chaotic cell's two labels, the fraction of chaotic labels that do not persist and
the CPU time of the atlas's protocol against that of the check (``confirm_chaos_until``), both
measured here. ``--quick`` samples every 6th point and runs to tau 3000, to see that it works.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from rocksweep.analysis.transient_chaos import persistence, summarise

NAMED = [(3.0, 2.3), (3.0, 2.4), (3.0, 2.7), (2.0, 3.0), (4.0, 2.8)]
# jobs/atlas_ah_av_e0912.toml: A_h 0.05-10 by 0.05, A_v 0-3 by 0.02; its chaos lies in this box
GRID_A_H = np.round(np.arange(1, 201) * 0.05, 10)
GRID_A_V = np.round(np.arange(0, 151) * 0.02, 10)
TONGUE_A_H, TONGUE_A_V = (2.55, 7.8), (1.86, 3.0)
FIXED = dict(e=0.912, Omega=15.708)


def tongue_sample(every: int) -> list[dict[str, float]]:
    a_h = [a for a in GRID_A_H if TONGUE_A_H[0] <= a <= TONGUE_A_H[1]][::every]
    a_v = [a for a in GRID_A_V if TONGUE_A_V[0] <= a <= TONGUE_A_V[1]][::every]
    return [dict(A_h=float(h), A_v=float(v), **FIXED) for h in a_h for v in a_v]


def _words(label) -> str:
    if label is None:
        return "-"
    return f"P{label.period} {label.mode}".strip() if label.regime == "periodic" else label.regime


def report(title: str, checks) -> None:
    print(f"\n{title}")
    for check in checks:
        if check.label.regime != "chaotic":
            continue
        late = check.late
        print(f"  A_h = {check.cell['A_h']:g}, A_v = {check.cell['A_v']:g}: chaotic over 600-800 "
              f"(exponent {check.label.lyapunov:.3g}); over {check.until - 200:g}-{check.until:g}: {_words(late)}"
              + (f" (exponent {late.lyapunov:.3g})" if late is not None else ""))
    s = summarise(checks)
    later = ", ".join(f"{k} {v}" for k, v in sorted(s.later.items(), key=lambda kv: -kv[1]))
    print(f"  {s.cells} cells, {s.chaotic} chaotic over the atlas's window; over the window ending at tau "
          f"{checks[0].until:g}: {later}")
    print(f"  transient (decided as something else later): {s.transient} of {s.chaotic} = "
          f"{s.transient_fraction:.3f}; undecided later: {s.undecided_later}")
    print(f"  CPU: atlas protocol {s.cpu_seconds:.1f} s, check of the chaotic cells {s.check_cpu_seconds:.1f} s "
          f"(x {s.cost_ratio:.2f} in all)")


def atlas_chaos(path: str, until: float) -> None:
    """Every chaotic cell of the atlas at ``path`` over the window that ends at ``until``."""
    import time

    from rocksweep.analysis.classify import classify_cell, late_settings
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.regimes import REGIMES

    ds = open_atlas(path)
    try:
        settings = _atlas_settings(ds)
        chaotic = ds["regime"].values == REGIMES["chaotic"]
        axes = list(ds["regime"].dims)
        fixed = {name: float(ds[name]) for name in ("e", "Omega", "Omega_v", "A_h", "A_v", "Phi_h", "Phi_v", "psi",
                                                      "theta0", "dtheta0")
                 if name in ds.variables and ds[name].ndim == 0}
        run = _atlas_run(ds)   # the job's method and tolerances, as its cells were run
        cells = [{**fixed, **run, **{axis: float(ds[axis].values[i]) for axis, i in zip(axes, index)}}
                 for index in zip(*np.nonzero(chaotic))]
        protocol_cpu = float(np.nansum(ds["cpu_seconds"].values))
        n_cells = int(ds["regime"].size)
    finally:
        ds.close()
    later: dict[str, int] = {}
    started = time.process_time()
    for cell in cells:
        late = classify_cell(late_settings(settings, until, cell.get("Omega", 15.708)), **cell)
        key = f"P{late.period}" if late.regime == "periodic" else late.regime
        later[key] = later.get(key, 0) + 1
    check_cpu = time.process_time() - started
    transient = sum(v for k, v in later.items() if k not in ("chaotic", "undecided"))
    print(f"\n{path}: {n_cells} cells, {len(cells)} chaotic over the atlas's window; over the window ending at tau "
          f"{until:g}: " + ", ".join(f"{k} {v}" for k, v in sorted(later.items(), key=lambda kv: -kv[1])))
    print(f"  transient (decided as something else later): {transient} of {len(cells)} = "
          f"{transient / max(1, len(cells)):.3f}; undecided later: {later.get('undecided', 0)}")
    print(f"  CPU: the atlas's cells {protocol_cpu:.1f} s (its cpu_seconds), the check of its chaotic cells "
          f"{check_cpu:.1f} s (x {(protocol_cpu + check_cpu) / protocol_cpu:.2f} in all)")


def _atlas_run(ds) -> dict:
    import json

    return dict(json.loads(ds.attrs["rocksweep_job_canonical"]).get("run", {}))


def _atlas_settings(ds):
    import json

    from rocksweep.settings import ClassifySettings

    settings = json.loads(ds.attrs["rocksweep_job_canonical"])["settings"]
    return ClassifySettings(**settings)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--until", type=float, default=10_000.0, help="end of the late window, tau (default: 10000)")
    parser.add_argument("--every", type=int, default=3, help="sample every n-th atlas grid point (default: 3)")
    parser.add_argument("--quick", action="store_true", help="every 6th point, to tau 3000")
    parser.add_argument("--atlas", default=None, help="every chaotic cell of this atlas instead of the sample")
    args = parser.parse_args(argv)
    if args.atlas:
        atlas_chaos(args.atlas, args.until)
        return 0
    until, every = (3000.0, 6) if args.quick else (args.until, args.every)
    report("cells named around Fig. 18 (and Fig. 19's)",
           persistence([dict(A_h=h, A_v=v, **FIXED) for h, v in NAMED], until=until))
    sample = tongue_sample(every)
    print(f"\nthe chaotic tongue: A_h {TONGUE_A_H[0]}-{TONGUE_A_H[1]}, A_v {TONGUE_A_V[0]}-{TONGUE_A_V[1]}, one "
          f"atlas grid point in {every} along each axis: {len(sample)} cells", flush=True)
    report("chaotic cells of the tongue sample", persistence(sample, until=until))
    return 0


if __name__ == "__main__":
    sys.exit(main())
