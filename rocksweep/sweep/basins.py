"""Basins of attraction of one cell: a (Theta0, Theta0') plane through the sweep engine.

A basins job is an ordinary job whose grid is exactly the two initial-condition axes ``theta0``
and ``dtheta0`` (every other parameter fixed: one cell), and which keeps strobe points
(``output.strobe_points``, at least ``max_period`` of them; all of the window's for chaotic
clouds). ``rocksweep basins JOB.toml`` runs it through ``rocksweep.sweep.engine`` like any atlas, serially
or under MPI, resumable, then reads the atlas back and groups its points by the rules of
``rocksweep.analysis.attractors`` (``group_runs``: the same cycle within SAME_CYCLE_TOL in any phase, chaotic
clouds by overlap), from the cell's record and the kept strobe points alone, and writes:

- the atlas (``output.path`` or ``--out``): one run per start, as every atlas;
- the basins file (``--basins``, default ``ATLAS_basins.nc``, written whole into a temporary file
  and renamed into place, so that it is never half written): ``attractor_id`` per start (>= 0 an
  entry of the attractor table, < 0 minus the regime code of an outcome: overturned, invalid,
  rest, undecided, failed), the attractor table (``attractor_regime``, ``_period``, ``_mode``,
  ``_lyapunov``, ``_basin_fraction``, ``_count``, ``_points_theta`` / ``_dtheta``) and the outcome
  table (``outcome_regime``, ``_count``, ``_fraction``); basin fractions and outcome fractions sum
  to 1. The global attributes hold the job, the atlas it was read from and the printed table.

The basins file is derived: it is recomputed from the atlas at every ``rocksweep basins``, so a
resumed run rewrites it. This module and ``atlas*.py``
are the only ones that touch netCDF/HDF5.
"""
from __future__ import annotations

import datetime
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.analysis.attractors import (CLOUD_FACTOR, CLOUD_SAMPLE, CLOUD_SIZES, SAME_CYCLE_TOL, Attractors, Run,
                                  group_runs)
from rocksweep.jobspec import JobError, JobSpec
from rocksweep.regimes import REGIME_NAMES, REGIMES
from rocksweep.vocabulary import PAPER_OMEGA, PARAMETERS, RECORD_FIELDS

BASINS_AXES = ("theta0", "dtheta0")
BASINS_FORMAT = 1
MODE_LENGTH = 16          # bytes of a mode "(m, n)"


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


# --- the basins file -------------------------------------------------------------------------------

def _regime_flags(long_name: str) -> dict[str, Any]:
    codes = sorted(REGIME_NAMES)
    return {"units": "1", "long_name": long_name, "flag_values": np.array(codes, dtype="i1"),
            "flag_meanings": " ".join(REGIME_NAMES[c] for c in codes)}


def write_basins(result: Attractors, path: str | Path, job: JobSpec, atlas: str | Path) -> Path:
    """Write ``result`` (``basins_from_atlas``) as the basins file at ``path`` (module doc), whole,
    through a temporary file renamed into place."""
    import h5netcdf

    from rocksweep.atlas.writer import write_then_replace, encode_status, software_versions

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    names = job.axis_names
    shape = job.shape
    n_points = max([len(a.points) for a in result.attractors] + [1])

    def write() -> None:
        with h5netcdf.File(tmp, "w") as nc:
            nc.dimensions = {**{n: job.axis(n).size for n in names}, "attractor": len(result.attractors),
                             "outcome": len(result.outcomes), "point": n_points, "mode_length": MODE_LENGTH}
            for name in names:
                var = nc.create_variable(name, (name,), "f8")
                var[:] = np.asarray(job.axis(name).values)
                var.attrs.update(units=PARAMETERS[name].units, long_name=PARAMETERS[name].long_name)
            scalars = []
            for name, value in result.cell.items():
                if name in PARAMETERS and isinstance(value, (int, float)):
                    var = nc.create_variable(name, (), "f8")
                    var[()] = float(value)
                    var.attrs.update(units=PARAMETERS[name].units, long_name=PARAMETERS[name].long_name)
                    scalars.append(name)
            ids = nc.create_variable("attractor_id", names, "i2")
            ids[...] = result.attractor_id.reshape(shape).astype("i2")
            ids.attrs.update(units="1", long_name="what the start reached: >= 0 an attractor of the table, < 0 "
                                                  "minus the regime code of an outcome (rocksweep.regimes)",
                             coordinates=" ".join(scalars))
            a = result.attractors
            table = nc.create_variable("attractor", ("attractor",), "i4")
            table[:] = np.array([x.id for x in a], dtype="i4")
            table.attrs.update(units="1", long_name="attractor id, most visited first")
            columns = [
                ("attractor_regime", "i1", [REGIMES[x.regime] for x in a], _regime_flags("regime of the attractor")),
                ("attractor_period", "i2", [x.period for x in a],
                 {"units": "1", "long_name": "period in forcing cycles (0: not periodic)"}),
                ("attractor_lyapunov", "f8", [x.lyapunov for x in a],
                 {"units": "1", "long_name": "largest Lyapunov exponent per unit tau (Floquet's for a confirmed "
                                             "cycle, else the mean over its starts)"}),
                ("attractor_lyapunov_std", "f8", [x.lyapunov_std for x in a],
                 {"units": "1", "long_name": "spread of the exponent over its starts (0: Floquet's)"}),
                ("attractor_basin_fraction", "f8", [x.basin_fraction for x in a],
                 {"units": "1", "long_name": "fraction of the starts that reached the attractor"}),
                ("attractor_count", "i4", [x.count for x in a],
                 {"units": "1", "long_name": "starts that reached the attractor"}),
                ("attractor_confirmed", "i1", [int(x.confirmed) for x in a],
                 {"units": "1", "long_name": "the cycle was confirmed by Newton on the return map",
                  "flag_values": np.array([0, 1], dtype="i1"), "flag_meanings": "false true"}),
            ]
            for name, dtype, values, attrs in columns:
                var = nc.create_variable(name, ("attractor",), dtype)
                if a:
                    var[:] = np.array(values, dtype=dtype)
                var.attrs.update(attrs)
            mode = nc.create_variable("attractor_mode", ("attractor", "mode_length"), "S1")
            if a:
                mode[...] = encode_status([x.mode for x in a], MODE_LENGTH)
            mode.attrs.update(units="1", long_name="mode (m, n): 2m impacts per period of n forcing cycles",
                              _Encoding="utf-8")
            for name, column, what in (("attractor_points_theta", 0, "Theta"),
                                       ("attractor_points_dtheta", 1, "dTheta/dtau")):
                var = nc.create_variable(name, ("attractor", "point"), "f8", fillvalue=np.nan)
                block = np.full((len(a), n_points), np.nan)
                for i, x in enumerate(a):
                    block[i, :len(x.points)] = np.asarray(x.points)[:, column]
                if a:
                    var[...] = block
                var.attrs.update(units="1", long_name=f"{what} at the strobe times: the cycle, or a sample of up to "
                                                      f"{CLOUD_SAMPLE} points of the cloud (NaN: none)")
            o = result.outcomes
            for name, dtype, values, attrs in (
                    ("outcome_id", "i2", [x.id for x in o],
                     {"units": "1", "long_name": "the attractor_id of the outcome: minus its regime code"}),
                    ("outcome_regime", "i1", [REGIMES[x.regime] for x in o], _regime_flags("regime of the outcome")),
                    ("outcome_count", "i4", [x.count for x in o], {"units": "1", "long_name": "starts with this outcome"}),
                    ("outcome_fraction", "f8", [x.fraction for x in o],
                     {"units": "1", "long_name": "fraction of the starts with this outcome"})):
                var = nc.create_variable(name, ("outcome",), dtype)
                if o:
                    var[:] = np.array(values, dtype=dtype)
                var.attrs.update(attrs)
            now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
            nc.attrs.update({
                "Conventions": "CF-1.10",
                "title": f"rocksweep basins of attraction: {job.name}",
                "summary": result.summary(),
                "comment": (f"Starts on the grid {grid_text(job)}; attractors told apart by rocksweep.analysis.attractors' "
                            f"rules: one cycle when the same period and the same strobe points within "
                            f"max({SAME_CYCLE_TOL:g}, 10 x residual) in any phase; one cloud when the nearest-"
                            f"neighbour cross distances are <= {CLOUD_FACTOR:g} x the clouds' own and their sizes "
                            f"within a factor {CLOUD_SIZES:g}."),
                "rocksweep_basins_format": BASINS_FORMAT,
                "rocksweep_atlas": str(atlas),
                "rocksweep_job_name": job.name,
                "rocksweep_job_text": job.text,
                "rocksweep_job_fingerprint": job.fingerprint(),
                "rocksweep_cell": json.dumps({k: v for k, v in result.cell.items()}, sort_keys=True),
                "history": f"{now} basins of {atlas}",
                "source": software_versions(),
            })

    write_then_replace(path, tmp, write, "write the basins file")
    return path


def is_basins_file(path: str | Path) -> bool:
    """True for a file ``write_basins`` wrote (``rocksweep plot`` draws it as a basin map)."""
    from rocksweep.atlas.errors import AtlasError
    from rocksweep.atlas.files import open_h5

    try:
        with open_h5(Path(path)) as h5:
            return "rocksweep_basins_format" in h5.attrs
    except (OSError, AtlasError):
        return False


def open_basins(path: str | Path) -> Any:
    """The basins file at ``path`` as an ``xarray.Dataset``."""
    import xarray as xr

    if not is_basins_file(path):
        raise ValueError(f"{path}: not a rocksweep basins file (no `rocksweep_basins_format` attribute)")
    return xr.open_dataset(path, engine="h5netcdf", mask_and_scale=False)


__all__ = ["BASINS_AXES", "basins_from_atlas", "check_basins_job", "default_basins_path", "grid_text",
           "is_basins_file", "open_basins", "window_strobes", "write_basins"]
