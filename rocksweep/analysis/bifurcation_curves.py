"""Two-parameter curves of a bifurcation: where a fold or a period doubling of one orbit lies in
``param``, at each value of a second parameter.

The bifurcation is located afresh at each value of the second parameter (not continued as a
curve of its own): the orbit is carried from one value to the next by continuation in the second
parameter at ``start``, then followed in ``param`` from ``start`` towards ``stop`` until the first
bifurcation of the kind asked for. Each point of the curve is thus located as precisely as on a
branch (``continuation``'s module doc). Drawn over a regime atlas of the same two parameters, the
curves are the stability boundaries of the orbit, beside the boundaries of where a start from rest
reaches it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from rocksweep.analysis.continuation import KINDS, SeedError, continuation
from rocksweep.analysis.branch import in_words


@dataclass
class BifurcationCurve:
    """The ``kind`` bifurcation of a period-``period`` orbit: ``values`` of ``param`` (NaN where
    none was found before ``stop``, with the branch's end in ``notes``) at each ``second_values``."""

    kind: str
    param: str
    second: str
    period: int
    second_values: np.ndarray
    values: np.ndarray
    precisions: np.ndarray
    notes: list[str]
    cell: dict[str, Any]

    def to_dataset(self):
        import xarray as xr

        return xr.Dataset(
            {self.param: ((self.second,), self.values, {"long_name": f"{self.param} at the {self.kind}", "units": "1"}),
             "precision": ((self.second,), self.precisions,
                           {"long_name": "width of the last bracket of its location", "units": "1"}),
             "note": ((self.second,), np.array(self.notes, dtype=str), {"long_name": "how the search ended", "units": "1"})},
            coords={self.second: ((self.second,), self.second_values, {"long_name": self.second, "units": "1"})},
            attrs=dict(kind=self.kind, param=self.param, second=self.second, period=self.period,
                       **{f"cell_{k}": v for k, v in self.cell.items() if isinstance(v, (int, float, str))}))


def bifurcation_curve(kind: str, param: str, start: float, stop: float, second: str, second_values: Sequence[float],
                      point: tuple[float, float], period: int, **cell: Any) -> BifurcationCurve:
    """The curve of the first ``kind`` bifurcation met going from ``start`` to ``stop`` in ``param``,
    at each of ``second_values`` of ``second``. ``point`` and ``period`` seed the orbit at
    (``second_values[0]``, ``start``); ``cell`` holds the other parameters (``continuation``'s)."""
    if kind not in KINDS:
        raise ValueError(f"`kind` must be one of {', '.join(KINDS)} (got {kind!r})")
    if second == param:
        raise ValueError(f"`second` must differ from `param` (got {second!r} for both)")
    second_values = np.asarray(second_values, dtype=float)
    if second_values.ndim != 1 or second_values.size < 1 or not np.all(np.isfinite(second_values)):
        raise ValueError(f"`second_values` must be finite numbers (got {second_values!r})")
    values, precisions, notes = [], [], []
    seed, at = tuple(point), float(second_values[0])
    for q in second_values:
        if q != at:
            carried = continuation(second, float(q), point=seed, period=period, **{**cell, param: start, second: at})
            if carried.end != "stop":
                values += [math.nan] * (len(second_values) - len(values))
                precisions += [math.nan] * (len(second_values) - len(precisions))
                notes += [f"the orbit at {param}={start:g} ends before {second}={q:g}: {carried.end_reason}"] * \
                    (len(second_values) - len(notes))
                break
            seed, at = (float(carried.theta[-1]), float(carried.dtheta[-1])), float(q)
        try:
            branch = continuation(param, stop, point=seed, period=period, **{**cell, param: start, second: float(q)})
        except SeedError as error:
            values.append(math.nan), precisions.append(math.nan), notes.append(str(error))
            continue
        found = [b for b in branch.bifurcations if b.kind == kind]
        if found:
            values.append(found[0].value), precisions.append(found[0].precision), notes.append("located")
        else:
            values.append(math.nan), precisions.append(math.nan)
            notes.append(f"no {in_words(kind)} before the branch's end ({in_words(branch.end)}): {branch.end_reason}")
    return BifurcationCurve(kind=kind, param=param, second=second, period=period, second_values=second_values,
                            values=np.array(values), precisions=np.array(precisions), notes=notes,
                            cell={**cell, f"{param}_start": start, f"{param}_stop": stop})


__all__ = ["BifurcationCurve", "bifurcation_curve"]
