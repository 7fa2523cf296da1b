"""Statistics of a basins plane: how interleaved the basins are, and from which starts the block falls.

A basins plane (``rocksweep basins``) gives, for every start (Theta0, Theta0') of a grid, the id of
what the run reached: ``>= 0`` an attractor, ``< 0`` an outcome whose regime code is ``-id``
(``rocksweep.regimes``; ``-REGIMES["overturned"]`` is a fall). Theta0 is the initial tilt over psi,
Theta0' its rate per unit tau. Plain numpy on the id array: no atlas, no simulation.

- ``neighbour_disagreement``: of the pairs of neighbouring starts along one axis that both reached
  an attractor, the fraction that reached different ones (0: one basin; near 1: every neighbour in
  another basin, a riddled or finely interleaved plane).
- ``fall_shares``: how many starts fell, and the fraction of the falls with Theta0' below
  ``-split`` and above ``split`` (the falls of a rocking block come from the fast starts).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rocksweep.regimes import REGIMES

FALL_ID = -REGIMES["overturned"]


def neighbour_disagreement(attractor_id: np.ndarray, axis: int) -> float:
    """Fraction (1) of the neighbouring pairs along ``axis`` of the id grid, both on an attractor
    (id >= 0), whose ids differ; NaN when no such pair exists."""
    ids = np.asarray(attractor_id)
    if not -ids.ndim <= axis < ids.ndim:
        raise ValueError(f"`axis` must index the {ids.ndim}-D id array (got {axis!r})")
    moved = np.moveaxis(ids, axis, 0)
    later, earlier = moved[1:], moved[:-1]
    both = (later >= 0) & (earlier >= 0)
    if not both.any():
        return math.nan
    return float((later[both] != earlier[both]).mean())


def interleaving(attractor_id: np.ndarray) -> tuple[float, ...]:
    """``neighbour_disagreement`` along every axis of the id grid, in axis order."""
    ids = np.asarray(attractor_id)
    return tuple(neighbour_disagreement(ids, axis) for axis in range(ids.ndim))


@dataclass(frozen=True)
class FallShares:
    """The falls of a basins plane. ``below`` and ``above``: fractions (1) of the falls whose start
    had Theta0' < -split and > split (0 when nothing fell); ``split`` in units of dTheta/dtau."""

    falls: int
    starts: int
    below: float
    above: float
    split: float


def fall_shares(attractor_id: np.ndarray, dtheta0: np.ndarray, split: float = 0.3) -> FallShares:
    """The falls (id ``-REGIMES["overturned"]``) of the id grid and where they start.

    ``dtheta0``: the initial rate Theta0' of every start, or anything that broadcasts to the id
    grid's shape (the 1-D Theta0' axis when it is the last axis of the grid).
    """
    ids = np.asarray(attractor_id)
    if not (math.isfinite(split) and split >= 0.0):
        raise ValueError(f"`split` must be a finite number >= 0 (got {split!r})")
    try:
        rate = np.broadcast_to(np.asarray(dtheta0, dtype=float), ids.shape)
    except ValueError:
        raise ValueError(f"`dtheta0` of shape {np.shape(dtheta0)} does not broadcast to the id grid's "
                         f"shape {ids.shape}") from None
    fell = ids == FALL_ID
    count = int(fell.sum())
    denominator = max(1, count)   # no fall: both shares 0
    return FallShares(falls=count, starts=int(ids.size), below=float((fell & (rate < -split)).sum()) / denominator,
                      above=float((fell & (rate > split)).sum()) / denominator, split=float(split))
