"""The run's time left (``rocksweep.sweep.progress.Progress``) replayed on recorded per-cell costs.

    python benchmarks/eta_replay.py [--atlas ATLAS.nc ...] [--out benchmarks/results/eta_replay.json]

A replay hands the cells of a cost field out as the engine does (C order, chunks sized by
``rocksweep.sweep.sizing.ChunkSizer``, two chunks in flight per worker, each worker computing one
chunk after the other for its cells' recorded CPU seconds) on a fake clock, feeds every finished
chunk to a ``Progress`` as the master does, and records after each chunk the ETA shown, its range
and the true time left (known once the replay is over). Fields: ``cpu_seconds`` of recorded atlases
(``--atlas``; by default the cost field recorded from ``jobs/atlas_ah_av_e0912.toml``, kept in
``benchmarks/results/eta_costs_e0912.npz``) and a synthetic 350 000-cell field (``wedge_field``:
rest and overturned cells that cost ~0.3 ms, early-stopped periodic cells ~2 ms, a wedge of chaotic
cells ~50 ms), and a 1-D line of 350 000 cells with two dense bands of dear cells. Each is replayed with the estimator before this change (``OldProgress``, the ETA of
commit c966318 copied here) and with the one of ``rocksweep.sweep.progress``.

Printed and written per field and estimator: the largest rise of the ETA within a minute (the
largest ETA(t2)/ETA(t1) over t1 < t2 <= t1 + 60 s), the largest rise over the whole run, the ETA's
median relative error over the last quarter of the run ("final error"; its largest too), the largest error of the
predicted end (elapsed + ETA against the true end, from 10 % of the cells on), and how often the
true time left lies in the range shown. The last 5 % of the run (at most two minutes), where every
ETA falls to 0 and ratios mean nothing, is left out.
"""
from __future__ import annotations

import argparse
import heapq
import io
import json
import math
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from rocksweep.sweep.progress import Progress  # noqa: E402
from rocksweep.sweep.sizing import ChunkSizer  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results"
RECORDED = RESULTS / "eta_costs_e0912.npz"
PAPER_CELL_SECONDS = 0.031    # sizing.SECONDS_PER_PAPER_CELL at the paper's settings (every field here)
IN_FLIGHT = 2                 # engine.IN_FLIGHT_PER_WORKER


class OldProgress(Progress):
    """The ETA before this change (commit c966318): the cells left at the mean cost of every chunk
    done (each worker's first left out), the last cells at the recent chunks' cost; no range."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        from collections import deque

        self._old_first: list[tuple[float, int]] = []
        self._old_recent: deque = deque(maxlen=max(16, 2 * self.workers))
        self._old_steady = [0.0, 0]
        self._old_cost = 0.0

    def update(self, cells: int, costs: Any = None) -> None:
        if costs is not None and cells:
            cost = float(np.nansum(costs))
            self._old_cost += cost
            if len(self._old_first) < self.workers:
                self._old_first.append((cost, cells))
            else:
                self._old_recent.append((cost, cells))
                self._old_steady[0] += cost
                self._old_steady[1] += cells
        self.done += cells
        self._old_chunks = getattr(self, "_old_chunks", 0) + 1

    def eta_seconds(self) -> float:
        elapsed = self.clock() - self.start
        remaining = self.total - self.done
        if remaining <= 0:
            return 0.0
        if self._old_chunks < 3 or elapsed <= 0.0:
            return math.nan
        chunks = self._old_recent or self._old_first
        recent_cost, recent_cells = sum(c for c, _ in chunks), sum(n for _, n in chunks)
        steady_cost, steady_cells = self._old_steady if self._old_steady[1] else (recent_cost, recent_cells)
        left = (remaining * recent_cost / recent_cells if remaining <= recent_cells
                else remaining * steady_cost / steady_cells)
        return left / (self._old_cost / elapsed)

    def eta_range(self) -> tuple[float, float]:
        eta = self.eta_seconds()
        return eta, eta


def replay(costs: np.ndarray, workers: int, make: Callable[..., Any]) -> dict[str, np.ndarray]:
    """Replay the grid-shaped ``costs`` (CPU seconds per cell) on ``workers`` workers through the
    Progress ``make(total, shape, workers, clock)`` returns; arrays per finished chunk."""
    shape = costs.shape
    flat = np.nan_to_num(np.asarray(costs, dtype=np.float64).ravel())
    n = flat.size
    now = [0.0]
    bar = make(n, shape, workers, lambda: now[0])
    in_flight = IN_FLIGHT if workers > 1 else 1
    sizer = ChunkSizer(workers, None, in_flight=in_flight)
    handed = 0
    waiting: list[tuple[int, int]] = []          # chunks handed out, not started yet
    busy_until = [0.0] * workers
    running: list[tuple[float, int, int, int]] = []
    order = 0

    def hand_out() -> None:
        nonlocal handed
        if handed < n:
            size = sizer.next_size(n - handed)
            waiting.append((handed, min(n, handed + size)))
            handed = min(n, handed + size)

    def start(t: float) -> None:
        nonlocal order
        for w in range(workers):
            if busy_until[w] <= t and waiting:
                a, b = waiting.pop(0)
                busy_until[w] = t + flat[a:b].sum()
                heapq.heappush(running, (busy_until[w], order, a, b))
                order += 1

    for _ in range(in_flight * workers):
        hand_out()
    start(0.0)
    rows = []
    while running:
        end, _, a, b = heapq.heappop(running)
        now[0] = end
        sizer.observe(b - a, float(flat[a:b].sum()))
        bar.update(b - a, flat[a:b])
        hand_out()
        start(end)
        low, high = bar.eta_range()
        rows.append((end, bar.eta_seconds(), low, high, bar.done / n))
    out = np.array(rows)
    t = out[:, 0]
    return {"t": t, "eta": out[:, 1], "low": out[:, 2], "high": out[:, 3], "done": out[:, 4], "truth": t[-1] - t}


def measure(trace: dict[str, np.ndarray], window: float = 60.0) -> dict[str, float]:
    t, eta, truth, done = trace["t"], trace["eta"], trace["truth"], trace["done"]
    end = float(t[-1])
    shown = np.isfinite(eta) & (truth > min(120.0, 0.05 * end))
    ts, es = t[shown], eta[shown]
    rise_minute = 1.0
    for i in range(ts.size):
        later = (ts > ts[i]) & (ts <= ts[i] + window)
        if later.any():
            rise_minute = max(rise_minute, float(es[later].max() / es[i]))
    rise_run = float(np.max(es / np.minimum.accumulate(es))) if es.size else math.nan
    final = shown & (t >= 0.75 * end)
    settled = shown & (done >= 0.10)
    inside = (trace["low"][shown] <= truth[shown] * (1 + 1e-9)) & (truth[shown] <= trace["high"][shown] * (1 + 1e-9))
    return {"wall_seconds": end, "chunks": int(t.size),
            "largest_rise_within_a_minute": rise_minute, "largest_rise_over_the_run": rise_run,
            "final_error": float(np.median(np.abs(eta[final] / truth[final] - 1.0))),
            "final_error_largest": float(np.max(np.abs(eta[final] / truth[final] - 1.0))),
            "end_error": float(np.max(np.abs(t[settled] + eta[settled] - end) / end)),
            "truth_in_range": float(np.mean(inside)) if inside.size else math.nan}


def wedge_field(rows: int = 700, cols: int = 500, seed: int = 1) -> np.ndarray:
    """A 350 000-cell A_h x A_v cost field (CPU seconds): rest below the uplift threshold and
    overturned above a boundary ~0.3 ms, early-stopped periodic cells ~2 ms, a chaotic wedge
    (3 < A_h < 6 above a rising A_v) ~50 ms; each cell times a lognormal factor (sigma 0.4)."""
    rng = np.random.default_rng(seed)
    A_h = np.linspace(10.0 / rows, 10.0, rows)[:, None]
    A_v = np.linspace(0.0, 3.0, cols)[None, :]
    cost = np.full((rows, cols), 2e-3)
    cost = np.where(A_h < 1.0 - 0.2 * A_v, 3e-4, cost)
    cost = np.where(A_h > 8.5 - 1.5 * A_v, 2e-4, cost)
    cost = np.where((A_h > 3.0) & (A_h < 6.0) & (A_v > 1.8 + 0.25 * (A_h - 3.0)), 5e-2, cost)
    return cost * rng.lognormal(0.0, 0.4, cost.shape)


def band_line() -> np.ndarray:
    """350 000 cells in one line (a 1-D job) at 2 ms, with two bands of 4000 cells at 200 ms
    (after 60 000 and 204 000 cells): the case tests/sweep/test_progress.py held before this ETA."""
    chunks = [0.002] * 600 + [0.2] * 40 + [0.002] * 1400 + [0.2] * 40 + [0.002] * 1420
    return np.repeat(np.asarray(chunks), 100)


def recorded_field(path: Path) -> np.ndarray:
    if path.suffix == ".npz":
        return np.load(path)["cpu_seconds"].astype(np.float64)
    import rocksweep

    with rocksweep.open_atlas(path) as ds:
        return np.asarray(ds["cpu_seconds"].values, dtype=np.float64)


def old_estimator(total: int, shape: tuple[int, ...], workers: int, clock: Callable[[], float]) -> Progress:
    return OldProgress(total, 0, stream=io.StringIO(), enabled=False, workers=workers, clock=clock)


def new_estimator(total: int, shape: tuple[int, ...], workers: int, clock: Callable[[], float]) -> Progress:
    return Progress(total, 0, stream=io.StringIO(), enabled=False, workers=workers, clock=clock, shape=shape,
                    prior_seconds_per_cell=PAPER_CELL_SECONDS)


def cases(atlases: list[Path]) -> dict[str, tuple[np.ndarray, int]]:
    out: dict[str, tuple[np.ndarray, int]] = {}
    for path in atlases:
        field = recorded_field(path)
        out[f"{path.stem}, 1 worker"] = (field, 1)
        fine = np.repeat(np.repeat(field, 3, axis=0), 3, axis=1)   # a 3x finer grid of the same plane
        out[f"{path.stem} 3x finer, 2 workers"] = (fine, 2)
    out["wedge 350k, 2 workers"] = (wedge_field(), 2)
    out["1-D bands 350k, 4 workers"] = (band_line(), 4)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--atlas", type=Path, nargs="*", default=[RECORDED],
                        help="atlases (or .npz of their cpu_seconds) to replay (default: the recorded e = 0.912 atlas)")
    parser.add_argument("--out", type=Path, default=RESULTS / "eta_replay.json")
    args = parser.parse_args(argv)
    results = {}
    for name, (field, workers) in cases(args.atlas).items():
        results[name] = {"cells": int(field.size), "workers": workers}
        for label, make in (("old", old_estimator), ("new", new_estimator)):
            m = measure(replay(field, workers, make))
            results[name][label] = m
            print(f"{name:40s} {label}: rise within a minute {m['largest_rise_within_a_minute']:6.2f}x, over the run "
                  f"{m['largest_rise_over_the_run']:7.2f}x; final error {m['final_error']:6.1%}, end error "
                  f"{m['end_error']:6.1%}; truth in range {m['truth_in_range']:5.1%}  ({m['wall_seconds']:.0f} s replayed)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
