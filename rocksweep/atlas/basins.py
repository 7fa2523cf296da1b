"""The basins file (``rocksweep basins``) on disk: the one module that writes and recognises it.

What it holds (``rocksweep.sweep.basins`` groups the starts and says it in words): ``attractor_id``
per start on the job's (theta0, dtheta0) grid (>= 0 an entry of the attractor table, < 0 minus the
regime code of an outcome: overturned, invalid, rest, undecided, failed), the attractor table
(``attractor_regime``, ``_period``, ``_mode``, ``_lyapunov``, ``_basin_fraction``, ``_count``,
``_points_theta`` / ``_dtheta``) and the outcome table (``outcome_regime``, ``_count``,
``_fraction``), the cell's fixed parameters as scalars, and in the global attributes the job, the
atlas it was read from and the printed table. It is written whole into a temporary file and
renamed into place (``rocksweep.atlas.writer.write_then_replace``), so that it is never half
written.
"""
from __future__ import annotations

import datetime
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.jobspec import JobSpec
from rocksweep.regimes import REGIME_NAMES, REGIMES
from rocksweep.vocabulary import PARAMETERS

BASINS_FORMAT = 1
MODE_LENGTH = 16          # bytes of a mode "(m, n)"


def _regime_flags(long_name: str) -> dict[str, Any]:
    codes = sorted(REGIME_NAMES)
    return {"units": "1", "long_name": long_name, "flag_values": np.array(codes, dtype="i1"),
            "flag_meanings": " ".join(REGIME_NAMES[c] for c in codes)}


def write_basins_file(result: Any, path: str | Path, job: JobSpec, atlas: str | Path, comment: str,
                      cloud_sample: int) -> Path:
    """Write the grouped starts ``result`` (``rocksweep.analysis.attractors.Attractors``) of the
    basins job ``job``, read from the atlas ``atlas``, as the basins file at ``path``; ``comment``
    says how the attractors were told apart, ``cloud_sample`` how many points of a cloud are kept."""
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
                                                      f"{cloud_sample} points of the cloud (NaN: none)")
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
                "comment": comment,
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
    """True for a file ``write_basins_file`` wrote (``rocksweep plot`` draws it as a basin map)."""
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


__all__ = ["BASINS_FORMAT", "is_basins_file", "open_basins", "write_basins_file"]
