"""The exponent's long-range error (rocksweep.analysis.lyapunov_error): on series whose answer is known, on a
cell whose exponent is exact, and on the paper's Fig. 3 and Fig. 4 cells, where its 2 sigma must
cover the exponents of three tolerances and three initial conditions."""
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from rocksweep import simulate
from rocksweep.analysis.lyapunov_error import (MIN_BLOCKS, batch_stderr, blocking_curve, honest_exponent, long_range_stderr,
                                      stretching_series, trajectory_exponent)

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "exponent_coverage.py"


def coverage_script():
    spec = importlib.util.spec_from_file_location("exponent_coverage", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_white_noise_levels_off_at_the_textbook_error():
    rng = np.random.default_rng(1)
    growth = rng.normal(0.3, 1.0, 4096)      # piece length 1: rate = growth
    stderr, slope, top, sizes, errors = long_range_stderr(growth, 1.0)
    # blocks of 1, 2, ..., 256 pieces: the largest still leaves MIN_BLOCKS = 16 blocks of the 4096
    assert list(sizes) == [2.0 ** k for k in range(9)] and growth.size // sizes[-1] == MIN_BLOCKS
    assert stderr == pytest.approx(1.0 / math.sqrt(growth.size), rel=0.35)
    assert abs(slope) < 0.25


def test_correlated_series_is_not_underestimated():
    # AR(1) with phi = 0.9 and unit innovations: the error of the mean is 1 / ((1 - phi) sqrt(N)),
    # 4.4 times the naive std / sqrt(N). The top levels' slope is noisy (16-128 blocks), and carried
    # to the whole window it errs on the high side: up to about 1.7 times here.
    rng = np.random.default_rng(2)
    phi, size = 0.9, 2 ** 15
    x = np.zeros(size)
    noise = rng.normal(size=size)
    for i in range(1, size):
        x[i] = phi * x[i - 1] + noise[i]
    expected = 1.0 / ((1.0 - phi) * math.sqrt(size))
    stderr = long_range_stderr(x, 1.0)[0]
    assert 0.8 * expected <= stderr <= 2.0 * expected
    assert stderr > 3.0 * np.std(x) / math.sqrt(size)


def sticky(rng, size, alpha=1.2):
    """Rates switching between 0 (stuck to an island) and 1 (the sea) after Pareto(alpha) dwell
    times: the correlations of a sticky chaotic orbit, with mean rate 1/2 by symmetry."""
    out = np.empty(size)
    i, state = 0, rng.integers(2)
    while i < size:
        dwell = int(math.ceil(rng.pareto(alpha) + 1.0))
        out[i:i + dwell] = state
        i += dwell
        state = 1 - state
    return out


def test_sticky_series_is_covered_where_the_batch_error_is_not():
    rng = np.random.default_rng(3)
    covered = covered_batch = 0
    trials = 200
    for _ in range(trials):
        growth = sticky(rng, 4096)
        mean = growth.mean()
        covered += abs(mean - 0.5) <= 2.0 * long_range_stderr(growth, 1.0)[0]
        covered_batch += abs(mean - 0.5) <= 2.0 * batch_stderr(growth, 1.0)
    assert covered >= 0.9 * trials
    assert covered_batch <= 0.85 * trials


def test_blocking_needs_enough_pieces():
    sizes, errors = blocking_curve(np.ones(MIN_BLOCKS - 1), 1.0)
    assert sizes.size == 0
    assert math.isnan(long_range_stderr(np.ones(5), 1.0)[0])


def test_pieces_add_up_to_the_kernels_exponent_on_a_periodic_orbit():
    # the (1, 1) orbit at A_h = 4, A_v = 0.3: -0.4605 per tau, the sum rule's 2 ln(e) / T
    cell = dict(A_h=4.0, A_v=0.3, e=0.912)
    growth, state, _ = stretching_series(600.0, 1400.0, **cell)
    kernel = simulate(t_end=1400.0, lyapunov=True, lyapunov_from=600.0, **cell)
    assert state == "rocking"
    assert growth.sum() / 800.0 == pytest.approx(kernel.lyapunov, abs=2e-3)
    assert growth.sum() / 800.0 == pytest.approx(2.0 * math.log(0.912) * 15.708 / (2.0 * math.pi), abs=2e-3)


def test_a_run_that_leaves_the_model_has_no_exponent():
    fell = trajectory_exponent(100.0, 800.0, A_h=6.0, A_v=0.0, e=1.0)   # falls at tau 133
    assert fell.state == "overturned" and math.isnan(fell.lyapunov) and fell.t_stopped < 800.0
    with pytest.raises(ValueError, match="replicas"):
        honest_exponent(600.0, 800.0, replicas=0, A_h=3.0)
    with pytest.raises(ValueError, match="t_from"):
        stretching_series(800.0, 600.0, A_h=3.0)


@pytest.mark.slow
def test_two_sigma_covers_three_tolerances_and_three_initial_conditions_on_figs_3_and_4():
    # the window shortened to 2500-10000 (REPRODUCTION.md has 2500-60000, same statement)
    script = coverage_script()
    for name, cell in script.CELLS.items():
        result = script.measure(cell, *script.QUICK_WINDOW, kernel=False)
        assert result["n_rocked"] == 9, name
        assert result["covered_estimate"] == result["n_rocked"], (name, result["estimate"])
        # ... where each run's own 10-batch error does not: the test tells the two apart
        assert result["covered_batch"] < result["n_rocked"], name
