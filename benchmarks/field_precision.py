"""How accurate is each float field of an atlas cell? The basis of its stored dtype (float32 or float64).

    python benchmarks/field_precision.py            # 10 x 8 cells of master_ceiling's disk grid
    python benchmarks/field_precision.py --quick    # 4 x 3 cells

Every cell is classified twice, as an atlas classifies it (``classify_cell``, early stop on,
transient 100, window 40, e = 0.912): at the defaults (rtol 1e-10, atol 1e-12) and at rtol 1e-13,
atol 1e-15. For each float field of ``rocksweep.vocabulary.RECORD_FIELDS`` it reports, over the
cells where both runs gave the same regime and a finite value, the median and the largest of
|default - tight| / max(|tight|, 1e-300): an estimate of the field's own error at the defaults
(the integration's; an estimate such as the exponent or K of the 0-1 test has, besides, its
statistical error, given by its own stderr or calibration, docs/calibration.md). float32 keeps a
relative 6e-8 (2^-24): a field whose own error is far above that loses nothing in float32.

Written to ``benchmarks/results/field_precision[_quick].json``.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
FLOAT32_RELATIVE = 2.0 ** -24


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    from rocksweep.analysis.classify import classify_cell
    from rocksweep.settings import ClassifySettings
    from rocksweep.vocabulary import RECORD_FIELDS

    n_ah, n_av = (4, 3) if args.quick else (10, 8)
    settings = ClassifySettings(transient=100.0, window=40.0)
    floats = [name for name, (dtype, _, _) in RECORD_FIELDS.items() if np.dtype(dtype).kind == "f"]
    diffs: dict[str, list[float]] = {name: [] for name in floats}
    regimes: dict[str, int] = {}
    same_regime = 0
    cells = [(a_h, a_v) for a_h in np.linspace(0.5, 6.0, n_ah) for a_v in np.linspace(0.0, 3.5, n_av)]
    for a_h, a_v in cells:
        kw = dict(A_h=float(a_h), A_v=float(a_v), e=0.912, Omega=15.708, psi=0.245)
        default = classify_cell(settings, **kw).as_record()
        tight = classify_cell(settings, rtol=1e-13, atol=1e-15, **kw).as_record()
        if default["regime"] != tight["regime"]:
            continue
        same_regime += 1
        regimes[str(int(default["regime"]))] = regimes.get(str(int(default["regime"])), 0) + 1
        for name in floats:
            a, b = float(default[name]), float(tight[name])
            if math.isfinite(a) and math.isfinite(b):
                diffs[name].append(abs(a - b) / max(abs(b), 1e-300))
    out = {"cells": len(cells), "same_regime": same_regime, "regimes": regimes, "float32_relative": FLOAT32_RELATIVE,
           "fields": {}}
    print(f"{len(cells)} cells, {same_regime} with the same regime at both tolerances; float32 keeps "
          f"{FLOAT32_RELATIVE:.1e} relative")
    for name in floats:
        d = np.array(diffs[name])
        row = {"cells": int(d.size), "median": float(np.median(d)) if d.size else math.nan,
               "max": float(d.max()) if d.size else math.nan,
               "share_below_float32": float(np.mean(d < FLOAT32_RELATIVE)) if d.size else math.nan}
        out["fields"][name] = row
        print(f"{name:18s} {row['cells']:4d} cells: relative difference median {row['median']:.1e}, "
              f"max {row['max']:.1e}; below float32's {100 * row['share_below_float32']:.0f} % of cells")
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"field_precision{'_quick' if args.quick else ''}.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"written: {path}")


if __name__ == "__main__":
    main()
