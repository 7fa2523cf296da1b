"""``rocksweep status ATLAS``: what an atlas holds, readable while a run writes it.

Reads the atlas through ``rocksweep.atlas.reader`` (h5py only: no xarray, no kernel), without
file locking, as any reader may while the writer runs; an atlas in parts is read whole through
its index, and the parts are listed with their own progress. The time left is the cost of the
cells to do reckoned by region from the costs of the cells done, in the grid's order (the rule of
the run's own progress bar, ``sweep.progress.Progress``), spread over the run's workers.
"""
from __future__ import annotations

import datetime
import math
from pathlib import Path

import numpy as np

from rocksweep.atlas.reader import AtlasError, atlas_attrs, dimensions, part_files, read_cells, scalar, text
from rocksweep.regimes import REGIME_NAMES, REGIMES, regime_words
from rocksweep.sweep.progress import Progress, duration_text


def atlas_status(path: str | Path, now: datetime.datetime | None = None) -> str:
    """A few lines: job, cells done and to do, regime fractions so far, runs, and the time left
    when a run is going (or was killed: a run that never ended still says "running")."""
    path = Path(path)
    if not path.exists():
        raise AtlasError(f"{path}: no such atlas")
    attrs = atlas_attrs(path)
    cells = read_cells(path, ("regime", "cpu_seconds", "n_attractors", "label_agreement"))
    regime = cells["regime"].ravel()
    cpu = cells["cpu_seconds"].ravel() if "cpu_seconds" in cells else np.full(regime.size, np.nan)
    robust = ({name: cells[name].ravel() for name in ("n_attractors", "label_agreement")}
              if "n_attractors" in cells else None)
    dims = dimensions(path)
    parts = part_files(path)
    if parts:  # the runs' provenance is in the parts: the last one begun speaks for the run
        attrs = dict(attrs)
        begun = [atlas_attrs(p) for p in parts if p.exists()]
        if begun:
            last = max(begun, key=lambda a: text(a.get("rocksweep_start_time", "")))
            for key in ("rocksweep_runs", "rocksweep_ranks", "rocksweep_start_time", "rocksweep_end_time",
                        "rocksweep_command"):
                if key in last:
                    attrs[key] = last[key]
    total = int(regime.size)
    counts = np.bincount(regime.astype(np.intp), minlength=max(REGIME_NAMES) + 1)
    todo = int(counts[REGIMES["not_computed"]])
    done = total - todo
    name = text(attrs.get("rocksweep_job_name", "?"))
    source = text(attrs.get("rocksweep_job_source", "?"))
    axes = " x ".join(f"{axis} ({size})" for axis, size in dims)
    lines = [f"{path}: atlas of job `{name}` ({source}), axes {axes} = {total} cells",
             f"done {done} of {total} cells ({100.0 * done / total if total else 100.0:.1f} %), {todo} to do, "
             f"{int(counts[REGIMES['failed']])} failed"]
    if done:
        shares = sorted(((int(counts[c]) / done, REGIME_NAMES[c]) for c in REGIME_NAMES
                         if REGIME_NAMES[c] != "not_computed" and counts[c]), reverse=True)
        lines.append("regimes of the cells done: " + ", ".join(f"{regime_words(n)} {f:.3f}" for f, n in shares))
    if robust is not None and done:
        lines.append(_robustness_line(regime, robust["n_attractors"], robust["label_agreement"]))
    runs = int(scalar(attrs.get("rocksweep_runs", 0)))
    ranks = int(scalar(attrs.get("rocksweep_ranks", 1)))
    start = text(attrs.get("rocksweep_start_time", ""))
    end = text(attrs.get("rocksweep_end_time", ""))
    command = text(attrs.get("rocksweep_command", ""))
    if runs:
        lines.append(f"runs: {runs}; the last on {ranks} rank(s) from {start} to {end}: {command}")
    costs = cpu[np.isfinite(cpu)]
    if costs.size:
        lines.append(f"cost: {costs.mean():.3g} s of CPU per cell done (mean of {costs.size}), "
                     f"{costs.sum():.4g} s in all")
    if parts:
        begun = sum(1 for p in parts if p.exists())
        lines.append(f"in {len(parts)} part(s) in {parts[0].parent} ({begun} begun); `rocksweep status PART` "
                     "tells one part")
    if end == "running" and todo:
        workers = max(1, ranks - 1)
        now = now or datetime.datetime.now(datetime.timezone.utc)
        since = _since(start, now)
        lines.append(f"running since {start}{since} (or killed: a run that stops without ending leaves "
                     f"\"running\"); time left {_time_left(regime, cpu, total, [s for _, s in dims], workers)}")
    elif todo:
        lines.append(f"not running: `rocksweep run` with the same job resumes the {todo} cells to do")
    return "\n".join(lines)


def _time_left(regime: np.ndarray, cpu: np.ndarray, total: int, shape: list[int], workers: int) -> str:
    """The cells to do at the costs of the done cells by region, as the live bar reckons them
    (``Progress``: the next rows at the last region's cost, the farther cells at a blend of the
    whole run's and the last region's, the range at the cheapest and dearest region), over
    ``workers`` cores."""
    done = (regime != REGIMES["not_computed"]) & np.isfinite(cpu)
    if not done.any():
        return "unknown until cells are done"
    bar = Progress.replayed(cpu[done], total, shape=shape, workers=workers)
    bar.done = total - int(np.count_nonzero(regime == REGIMES["not_computed"]))
    estimate, low, high = (seconds / workers for seconds in bar.cpu_seconds_left())
    if not math.isfinite(estimate):
        return "unknown until cells are done"
    span = f" ({duration_text(low)} to {duration_text(high)})" if low > 0 and high > Progress.RANGE_SHOWN * low else ""
    return (f"about {duration_text(estimate)}{span} at the costs of the cells done by region, "
            f"on {workers} worker(s)")


def _robustness_line(regime: np.ndarray, n_attractors: np.ndarray, agreement: np.ndarray) -> str:
    """What a job's [robustness] starts found, over the cells done (failed cells have no values)."""
    done = (regime != REGIMES["not_computed"]) & (n_attractors >= 0)
    cells = int(np.count_nonzero(done))
    multistable = int(np.count_nonzero(done & (n_attractors > 1)))
    disagree = int(np.count_nonzero(done & (agreement < 1.0)))
    share = (lambda k: f"{100.0 * k / cells:.1f} %") if cells else (lambda k: "-")
    return (f"robustness: multistable (n_attractors > 1) in {multistable} of {cells} cells ({share(multistable)}); "
            f"an extra start got another label (label_agreement < 1) in {disagree} ({share(disagree)}); "
            f"mean label_agreement {float(agreement[done].mean()) if cells else float('nan'):.3f}")


def _since(start: str, now: datetime.datetime) -> str:
    try:
        began = datetime.datetime.fromisoformat(start)
    except ValueError:
        return ""
    return f" ({duration_text((now - began).total_seconds())} ago)"
