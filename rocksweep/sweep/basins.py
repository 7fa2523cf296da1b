"""Basins of attraction of one cell: a (Theta0, Theta0') plane through the sweep engine.

A basins job is an ordinary job whose grid is exactly the two initial-condition axes ``theta0``
and ``dtheta0`` (every other parameter fixed: one cell), and which keeps strobe points
(``output.strobe_points``, at least ``max_period`` of them; all of the window's for chaotic
clouds). ``rocksweep basins JOB.toml`` runs it through ``rocksweep.sweep.engine`` like any atlas, serially
or under MPI, resumable, then reads the atlas back and groups its points by the rules of
``rocksweep.analysis.attractors`` (``group_runs``: the same cycle within SAME_CYCLE_TOL in any phase, chaotic
clouds by overlap), from the cell's record and the kept strobe points alone, and writes:

- the atlas (``output.path`` or ``--out``): one run per start, as every atlas;
- the basins file (``--basins``, default ``ATLAS_basins.nc``): the attractor each start reached
  and the tables of attractors and outcomes, whose basin fractions and outcome fractions sum to 1.
  ``rocksweep.atlas.basins`` writes it (its format is described there), whole, never half written.

The basins file is derived: it is recomputed from the atlas at every ``rocksweep basins``, so a
resumed run rewrites it. ``is_basins_file`` and ``open_basins`` are the atlas module's, named here
too for the callers of this one.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.analysis.attractors import (CLOUD_FACTOR, CLOUD_SAMPLE, CLOUD_SIZES, SAME_CYCLE_TOL, Attractors, Run,
                                  group_runs)
from rocksweep.jobspec import JobError, JobSpec
from rocksweep.atlas.basins import is_basins_file, open_basins, write_basins_file
from rocksweep.regimes import REGIME_NAMES, REGIMES
from rocksweep.vocabulary import PAPER_OMEGA, RECORD_FIELDS

BASINS_AXES = ("theta0", "dtheta0")


def check_basins_job(job: JobSpec) -> None:
    """JobError unless ``job`` maps one cell's (theta0, dtheta0) plane and keeps enough strobe points."""
    if sorted(job.axis_names) != sorted(BASINS_AXES):
        raise JobError(f"{job.source}: `grid` of a basins job must be exactly the axes `theta0` and `dtheta0` "
                       f"(one cell, every other parameter fixed; got {', '.join(job.axis_names)})")
    if job.robustness is not None:
        raise JobError(f"{job.source}: `robustness` has no place in a basins job, whose grid is the starts "
                       f"(got {job.robustness.canonical()!r})")
    settings = job.classify_settings()
    window = window_strobes(job)
    # an undecided cell's window is extended, and periods up to max_period_extended sought there
    longest, name = ((settings.max_period_extended, "max_period_extended") if settings.max_window > settings.window
                     else (settings.max_period, "max_period"))
    if job.output.strobe_points < longest:
        raise JobError(f"{job.source}: `output.strobe_points` must be >= `settings.{name}` = {longest}, so that "
                       f"every cycle is kept whole; all of the window's (up to {window}) for chaotic clouds "
                       f"(got {job.output.strobe_points})")


def window_strobes(job: JobSpec) -> int:
    """Strobe times in the classifier's window, at most (one more when the window's ends fall between strobes)."""
    settings = job.classify_settings()
    omega = float(dict(job.fixed).get("Omega") or PAPER_OMEGA)
    return int(math.floor(settings.window * omega / (2.0 * math.pi))) + 1


def default_basins_path(atlas: str | Path) -> Path:
    atlas = Path(atlas)
    return atlas.with_name(f"{atlas.stem}_basins.nc")


def _cell(job: JobSpec) -> dict[str, Any]:
    """The cell's parameters (everything fixed but the starts), as ``rocksweep.analysis.attractors`` records them."""
    return {k: v for k, v in job.fixed if k not in BASINS_AXES and v is not None}


def basins_from_atlas(path: str | Path, job: JobSpec) -> Attractors:
    """The attractors of the basins atlas at ``path`` (made by ``job``), grouped by
    ``rocksweep.analysis.attractors.group_runs``. ``initial_conditions`` are the grid's (theta0, dtheta0)
    in the C order of the job's axes, and ``attractor_id`` the id each reached, in that order."""
    from rocksweep.atlas.reader import read_cells, read_status

    names = job.axis_names
    regime = read_cells(Path(path), ("regime",))["regime"].ravel()
    todo = int(np.count_nonzero(regime == REGIMES["not_computed"]))
    if todo:
        raise ValueError(f"{path}: {todo} start(s) not computed yet; run `rocksweep basins` on the job again "
                         "to finish them")
    cells = read_cells(Path(path), [name for name in RECORD_FIELDS if name != "regime"]
                       + ["strobe_theta", "strobe_dtheta"])
    fields = {name: values.ravel() for name, values in cells.items() if not name.startswith("strobe_")}
    theta = cells["strobe_theta"].reshape(regime.size, -1)
    dtheta = cells["strobe_dtheta"].reshape(regime.size, -1)
    status = list(read_status(Path(path)).ravel())
    runs = []
    for i in range(regime.size):
        record = {name: values[i] for name, values in fields.items()}
        record["regime"] = REGIME_NAMES[int(regime[i])]
        runs.append(Run.from_record(record, theta[i], dtheta[i], reason=status[i]))
    cell = _cell(job)
    found, outcomes, attractor_id = group_runs(runs, float(cell.get("Omega", PAPER_OMEGA)))
    grids = np.meshgrid(*(np.asarray(job.axis(n).values) for n in names), indexing="ij")
    by_name = dict(zip(names, (g.ravel() for g in grids)))
    starts = np.column_stack([by_name["theta0"], by_name["dtheta0"]])
    box = tuple((float(min(job.axis(n).values)), float(max(job.axis(n).values))) for n in BASINS_AXES)
    return Attractors(cell=cell, settings=job.classify_settings(), initial_conditions=starts,
                      attractor_id=attractor_id, regime=[r.regime for r in runs], attractors=found,
                      outcomes=outcomes, box=box, seed=None)


def grid_text(job: JobSpec) -> str:
    """The plane as words: "Theta0 in [-0.5, 0.5] (32 values) x Theta0' in [-1, 1] (32 values)"."""
    parts = []
    for name in job.axis_names:
        values = job.axis(name).values
        label = "Theta0" if name == "theta0" else "Theta0'"
        parts.append(f"{label} in [{min(values):g}, {max(values):g}] ({len(values)} values)")
    return " x ".join(parts)


# --- the basins file (written by rocksweep.atlas.basins) ---------------------------------------------

def write_basins(result: Attractors, path: str | Path, job: JobSpec, atlas: str | Path) -> Path:
    """Write ``result`` (``basins_from_atlas``) as the basins file at ``path``
    (``rocksweep.atlas.basins``), whole, through a temporary file renamed into place."""
    comment = (f"Starts on the grid {grid_text(job)}; attractors told apart by rocksweep.analysis.attractors' "
               f"rules: one cycle when the same period and the same strobe points within "
               f"max({SAME_CYCLE_TOL:g}, 10 x residual) in any phase; one cloud when the nearest-"
               f"neighbour cross distances are <= {CLOUD_FACTOR:g} x the clouds' own and their sizes "
               f"within a factor {CLOUD_SIZES:g}.")
    return write_basins_file(result, path, job, atlas, comment, CLOUD_SAMPLE)


__all__ = ["BASINS_AXES", "basins_from_atlas", "check_basins_job", "default_basins_path", "grid_text",
           "is_basins_file", "open_basins", "window_strobes", "write_basins"]
