"""Values as plain JSON types: numpy arrays and scalars to lists and Python numbers, tuples to
lists, non-finite floats to None (JSON has no NaN). Used for ``--json`` output, a job's canonical
form and the attractor tables."""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` with every container and number turned into a plain JSON type (recursively)."""
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
