"""What a label costs next to the integration it labels: ``classify(response)`` against ``simulate``.

    python benchmarks/classify_cost.py

Paper-standard cells (tau = 800, window 600-800, exponent on), CPU medians over repeats after numba
is warm. Prints a table and writes benchmarks/results/classify_cost.json.
"""
from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import rocksweep
from rocksweep.analysis.classify import ClassifySettings, classify

CELLS = {
    "periodic (1,1): A_h=3, A_v=0": dict(A_h=3.0, A_v=0.0, e=0.912),
    "period 8: A_h=3, A_v=2.3": dict(A_h=3.0, A_v=2.3, e=0.912),
    "damped chaotic: A_h=4, A_v=2.8": dict(A_h=4.0, A_v=2.8, e=0.912),
    "undamped chaotic: A_h=3, e=1": dict(A_h=3.0, A_v=0.0, e=1.0),
    "rest: A_h=1": dict(A_h=1.0, A_v=0.0, e=0.912),
}
REPEATS = 7


def cpu_median(call) -> float:
    samples = []
    for _ in range(REPEATS):
        start = time.process_time()
        call()
        samples.append(time.process_time() - start)
    return statistics.median(samples)


def main() -> None:
    settings = ClassifySettings()
    rows = []
    for label, cell in CELLS.items():
        kw = dict(Omega=15.708, t_end=settings.t_end, strobe_from=settings.transient, lyapunov=True,
                  lyapunov_from=settings.transient, **cell)
        response = rocksweep.simulate(**kw)  # also warms numba
        integrate = cpu_median(lambda: rocksweep.simulate(**kw))
        decide = cpu_median(lambda: classify(response, settings))
        regime = classify(response, settings).regime
        rows.append(dict(cell=label, regime=regime, integrate_ms=1e3 * integrate, classify_ms=1e3 * decide,
                         ratio=decide / integrate))
        print(f"{label:34s} {regime:15s} integrate {1e3 * integrate:7.2f} ms   classify {1e3 * decide:6.2f} ms"
              f"   ({100 * decide / integrate:5.1f} %)")
    out = Path(__file__).resolve().parent / "results" / "classify_cost.json"
    out.write_text(json.dumps(rows, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
