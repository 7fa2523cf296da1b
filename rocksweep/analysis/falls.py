"""How the cells of an atlas ended: falls by kind, lift-off, and the overturning spectrum.

An atlas's ``regime`` says *that* a cell overturned or left the model; its ``status_code``
(``rocksweep.status``) says how: lay flat (|theta| reached the overturn angle), lost contact while
falling (past the pivot and moving away, docs/model.md §5), or over the pivot (the job asked for the
first |Theta| > 1 as the criterion); lift-off while rocking, or ``|A_v| psi >= 1``. This module
reads both into names a map can show, and draws from an atlas the curve earthquake engineers
draw for rocking blocks: the smallest amplitude that overturns the block, against frequency or
against the other amplitude.

Both overturning criteria come from one atlas: under the default criterion a cell also records
``t_unstable``, the first |Theta| > 1, and a run under ``overturn_criterion = "over_pivot"`` would
have stopped there, overturned, on the very same trajectory.

numpy and xarray only: the MPI master and the plotting layer import it without numba.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from rocksweep.regimes import REGIME_NAMES, REGIMES
from rocksweep.status import (STATUS_FELL, STATUS_LIFTOFF, STATUS_LIFTOFF_PRECHECK, STATUS_OVER_PIVOT,
                              STATUS_OVERTURNED)
from rocksweep.vocabulary import OVERTURN_CRITERIA

OUTCOMES: dict[str, str] = {
    "overturned (lay flat)": "|theta| reached the overturn angle: the block lies on its side",
    "overturned (lost contact while falling)": "N = 0 past the pivot, moving away from the upright: a fall",
    "overturned (over the pivot)": "the first |Theta| > 1 ended the cell (overturn_criterion = over_pivot)",
    "invalid (lifted off while rocking)": "N = 0 while rocking: the no-lift-off model ends, nothing is claimed",
    "invalid (|A_v| psi >= 1)": "the base falls faster than gravity at some phase: no contact can hold",
}
_BY_STATUS = {
    STATUS_OVERTURNED: "overturned (lay flat)",
    STATUS_FELL: "overturned (lost contact while falling)",
    STATUS_OVER_PIVOT: "overturned (over the pivot)",
    STATUS_LIFTOFF: "invalid (lifted off while rocking)",
    STATUS_LIFTOFF_PRECHECK: "invalid (|A_v| psi >= 1)",
}
CRITERIA = tuple(OVERTURN_CRITERIA)   # the vocabulary's, in its order


def outcome_names(ds: Any) -> np.ndarray:
    """Per cell (in the order of ``ds.regime.dims``): the regime name, with ``overturned`` and
    ``invalid`` told apart by the kernel's status code (``OUTCOMES``). Atlases written before the
    status code was stored read ``invalid`` cells that had passed |Theta| > 1 as
    ``invalid (over the pivot, then lifted off)``."""
    codes = np.asarray(ds["regime"].values).astype(np.intp)
    lookup = np.array([REGIME_NAMES.get(c, "unknown") for c in range(max(REGIME_NAMES) + 1)], dtype=object)
    names = lookup[codes]
    ended = (codes == REGIMES["overturned"]) | (codes == REGIMES["invalid"])
    if "status_code" in ds:
        raw = np.asarray(ds["status_code"].values, dtype=float)      # NaN where not computed yet
        status = np.where(np.isfinite(raw), raw, -1).astype(np.intp)
        for code, name in _BY_STATUS.items():
            names[ended & (status == code)] = name
    elif "t_unstable" in ds:
        went_over = np.isfinite(np.asarray(ds["t_unstable"].values))
        names[(codes == REGIMES["invalid"]) & went_over] = "invalid (over the pivot, then lifted off)"
    return names


def overturned(ds: Any, criterion: str = "fall") -> np.ndarray:
    """Boolean per cell: overturned under ``criterion`` ("fall": the atlas's own label; "over_pivot":
    the block passed |Theta| > 1 before any contact loss ended the run)."""
    if criterion not in CRITERIA:
        raise ValueError(f"`criterion` must be one of {CRITERIA} (got {criterion!r})")
    codes = np.asarray(ds["regime"].values)
    if criterion == "fall":
        return codes == REGIMES["overturned"]
    return np.isfinite(np.asarray(ds["t_unstable"].values)) | (codes == REGIMES["overturned"])


def overturning_spectrum(ds: Any, along: str = "A_h", criterion: str = "fall") -> Any:
    """The overturning boundary of a 2-axis atlas: for each value of its other axis, the smallest
    value of ``along`` at which the block overturns (``onset``) and the value from which every cell
    up to the end of the axis overturns (``all_above``), NaN where there is none. Cells not yet
    computed count as not overturned. Returns an ``xarray.Dataset`` over the other axis.

    Falls need not be monotone in the amplitude (a fall is often an escape from a chaotic
    transient): the band between ``onset`` and ``all_above`` is where both outcomes occur.
    """
    import xarray as xr

    dims = list(ds["regime"].dims)
    if along not in dims:
        raise ValueError(f"`along` must be an axis of the atlas; its axes: {', '.join(dims)} (got {along!r})")
    if len(dims) != 2:
        raise ValueError(f"an overturning spectrum needs an atlas of two axes (this one has {', '.join(dims)})")
    other = dims[1 - dims.index(along)]
    falls = overturned(ds, criterion)
    if dims.index(along) == 0:
        falls = falls.T                                  # rows: the other axis, columns: ``along``
    values = np.asarray(ds[along].values, dtype=float)
    onset = np.full(falls.shape[0], np.nan)
    all_above = np.full(falls.shape[0], np.nan)
    for i, row in enumerate(falls):
        hits = np.nonzero(row)[0]
        if hits.size:
            onset[i] = values[hits[0]]
        if row.size and row[-1]:
            misses = np.nonzero(~row)[0]
            all_above[i] = values[misses[-1] + 1] if misses.size else values[0]
    long_name = {"fall": "the block falls (lies flat or loses contact while falling)",
                 "over_pivot": "the centre of mass passes over the pivot (|Theta| > 1)"}[criterion]
    return xr.Dataset(
        {"onset": ((other,), onset, {"long_name": f"smallest {along} at which {long_name}", "units": "1"}),
         "all_above": ((other,), all_above,
                       {"long_name": f"{along} from which every cell up to the axis end overturns", "units": "1"})},
        coords={other: ds[other].values}, attrs={"criterion": criterion, "along": along})


def uplift_threshold(A_v: Any, psi: float) -> Any:
    """A_h at which a block at rest starts rocking, with in-phase vertical forcing of the same
    frequency: about (1 - psi A_v) tan(psi) / psi (docs/model.md §4)."""
    return (1.0 - psi * np.asarray(A_v, dtype=float)) * np.tan(psi) / psi


__all__ = ["CRITERIA", "OUTCOMES", "outcome_names", "overturned", "overturning_spectrum", "uplift_threshold"]
