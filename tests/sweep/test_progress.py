"""The run's ETA (rocksweep.sweep.progress) on a fake clock: steady while chunks of very different
cost come in."""
import io

import numpy as np

from rocksweep.sweep.progress import Progress

WORKERS, CHUNK = 4, 100
CHEAP, DEAR = 0.002, 0.2          # CPU seconds per cell: a periodic cell, a chaotic one over its window


def _run(costs_per_chunk):
    """Feed the chunks to a Progress as 4 busy workers would; (wall time, ETA, true time left) after each."""
    now = [0.0]
    bar = Progress(len(costs_per_chunk) * CHUNK, 0, stream=io.StringIO(), enabled=False, workers=WORKERS,
                   clock=lambda: now[0])
    walls = np.asarray(costs_per_chunk) * CHUNK / WORKERS
    left = np.cumsum(walls[::-1])[::-1]
    seen = []
    for k, cost in enumerate(costs_per_chunk):
        now[0] += walls[k]
        bar.update(CHUNK, np.full(CHUNK, cost))
        seen.append((now[0], bar.eta_seconds(), left[k + 1] if k + 1 < len(left) else 0.0))
    return seen


def test_eta_does_not_leap_when_a_chunk_of_dear_cells_comes_in():
    # 3500 chunks (350 000 cells) in grid order, a wedge of 40 chaotic chunks among cheap ones
    costs = [CHEAP] * 600 + [DEAR] * 40 + [CHEAP] * 1400 + [DEAR] * 40 + [CHEAP] * 1420
    # (the last two minutes aside, where any estimate falls to 0 and ratios mean nothing)
    seen = [(t, eta, truth) for t, eta, truth in _run(costs) if np.isfinite(eta) and truth > 120.0]
    # chaotic chunks are news (the ETA must rise: by 3.9 times at most within a minute here, as the
    # mean cost per cell learns of them); the recent cost taken for every cell left made it leap 38
    # times within a minute, and fall back as soon as the wedge was passed
    for t, eta, _ in seen:
        within = [e for s, e, _ in seen if t <= s < t + 60.0]
        assert max(within) <= 5.0 * min(within), (t, min(within), max(within))
