"""The starts of a cell's runs: initial conditions given, or drawn uniformly in a box of
(Theta0, Theta0') with a seed. Numba-free, so that the job parser draws a robustness table's starts
exactly as ``rocksweep.attractors`` does without importing the analysis."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

# The default box: |Theta0| <= 0.1, |Theta0'| <= 0.5. A start in it is a disturbed block near
# upright, not one on its way over: Theta0' = 0.5 from upright carries a quarter of the energy that
# takes the block over its pivot ((1 - cos psi)/psi^2 = 0.50 at B/H = 1/4), and a tilt of psi/10 is
# a tenth of the way there. The attractors seen at A_h = 5 and (3, 2.3) all have basins inside it.
DEFAULT_BOX = ((-0.1, 0.1), (-0.5, 0.5))
DEFAULT_N = 25


def check_box(box: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """((Theta0_min, Theta0_max), (dTheta0_min, dTheta0_max)) as floats, or ValueError naming the box."""
    try:
        (t_lo, t_hi), (d_lo, d_hi) = box
        values = tuple(float(v) for v in (t_lo, t_hi, d_lo, d_hi))
    except (TypeError, ValueError):
        raise ValueError(f"`box` must be ((Theta0_min, Theta0_max), (dTheta0_min, dTheta0_max)) (got {box!r})") from None
    t_lo, t_hi, d_lo, d_hi = values
    if not all(math.isfinite(v) for v in values) or t_lo > t_hi or d_lo > d_hi:
        raise ValueError(f"`box` must hold finite bounds with min <= max (got {box!r})")
    return (t_lo, t_hi), (d_lo, d_hi)


def initial_conditions_for(initial_conditions: Any = None, n: int | None = None, box: Any = None,
                           seed: int | None = None) -> tuple[np.ndarray, tuple | None]:
    """The (k, 2) starts (Theta0, Theta0'): the given ones, or ``n`` uniform in ``box`` with ``seed``."""
    if initial_conditions is not None:
        if n is not None or box is not None:
            raise ValueError("give either `initial_conditions` or `n` (and `box`), not both "
                             f"(got n={n!r}, box={box!r})")
        starts = np.asarray(initial_conditions, dtype=float)
        if starts.ndim != 2 or starts.shape[1] != 2 or starts.shape[0] < 1:
            raise ValueError("`initial_conditions` must be a sequence of (theta0, dtheta0) pairs, at least one "
                             f"(got shape {starts.shape})")
        if not np.all(np.isfinite(starts)):
            raise ValueError("`initial_conditions` must be finite")
        return starts, None
    n = DEFAULT_N if n is None else n
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"`n` must be an integer >= 1 (got {n!r})")
    (t_lo, t_hi), (d_lo, d_hi) = check_box(DEFAULT_BOX if box is None else box)
    rng = np.random.default_rng(0 if seed is None else seed)
    starts = np.column_stack([rng.uniform(t_lo, t_hi, int(n)), rng.uniform(d_lo, d_hi, int(n))])
    return starts, ((t_lo, t_hi), (d_lo, d_hi))
