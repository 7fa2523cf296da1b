"""The strobe-sequence indicators on sequences whose type is known (rocksweep.analysis.indicators).

The 0-1 test's thresholds of ClassifySettings were calibrated on the logistic map at r = 4, the
standard map and circle rotations (the first tests of its section, kept as the calibration's
record); they are validated on sequences they were not tuned on: the Henon attractor, closed-form
two-frequency tori, the banded logistic map, and rocking cells from other parts of the plane than
the period-8 and converging cells of the calibration. 500 points, as the default window gives at
Omega = 15.708.
"""
import math

import numpy as np
import pytest

from rocksweep.settings import ClassifySettings
from rocksweep.analysis.indicators import (band_period, birkhoff_digits, converging_period, detect_period, minimal_period,
                                  repeat_distances, theta_psd, zero_one_bands, zero_one_test)

N = 500
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
SETTINGS = ClassifySettings()


def logistic(x0, size=N, r=4.0, skip=100):
    out = np.empty(size)
    x = x0
    for i in range(size + skip):
        x = r * x * (1.0 - x)
        if i >= skip:
            out[i - skip] = x
    return out


def standard_map(x0, p0, K, size=N, skip=100):
    """Chirikov's map; (sin x, sin p) so that the observable is smooth on the torus."""
    out = np.empty((size, 2))
    x, p = x0, p0
    for i in range(size + skip):
        p = p + K * math.sin(x)
        x = x + p
        if i >= skip:
            out[i - skip] = (math.sin(x), math.sin(p))
    return out


def rotation(omega, radius=1.0, phase=0.1, size=N):
    """Points of the circle rotation by omega (turns per step), on a circle of ``radius``."""
    angle = 2.0 * math.pi * (phase + omega * np.arange(size))
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle)])


def period_n(n, size=N, seed=1):
    base = np.random.default_rng(seed).normal(size=(n, 2))
    return base[np.arange(size) % n]


# --- period detection -----------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 3, 8, 17, 64])
def test_period_n_map_gives_its_smallest_period(n):
    period, distance = detect_period(period_n(n), max_period=64, tol=1e-8)
    assert period == n
    assert distance == 0.0


def test_period_found_through_noise_below_the_tolerance_only():
    noisy = period_n(5) + 1e-10 * np.random.default_rng(2).normal(size=(N, 2))
    assert detect_period(noisy, 64, 1e-8)[0] == 5
    assert detect_period(noisy, 64, 1e-12)[0] == 0


def test_irrational_rotation_near_a_rational_is_not_periodic():
    # omega = 1/3 + 1e-5: every third point comes back within a chord 2 sin(pi 3e-5) = 1.9e-4
    points = rotation(1.0 / 3.0 + 1e-5)
    distances = repeat_distances(points, 64)
    assert distances[2] == pytest.approx(2.0 * math.sin(math.pi * 3e-5), rel=1e-2)
    assert detect_period(points, 64, SETTINGS.period_tol)[0] == 0
    # ... which a careless tolerance would call period 3: the tolerance is what decides
    assert detect_period(points, 64, 1e-3)[0] == 3


def test_irrational_rotation_is_not_a_converging_period():
    # residuals below converging_tol everywhere, but they do not shrink
    points = rotation(1.0 / 3.0 + 1e-5)
    assert converging_period(points, 64, SETTINGS.converging_tol, SETTINGS.converging_ratio)[0] == 0


def test_island_chain_of_the_standard_map_is_not_periodic():
    # K = 1: an orbit on a torus around the elliptic period-1 point (x, p) = (pi, 0)
    points = standard_map(math.pi + 0.3, 0.0, 1.0)
    period, distance = detect_period(points, 64, SETTINGS.period_tol)
    assert period == 0
    assert distance > 1e-3


def test_contracting_sequence_converges_onto_its_period():
    # a period-4 orbit approached with multiplier -0.99 per period: residuals shrink by 1e-4
    k = np.arange(N)
    transient = 1e-5 * (-0.99) ** (k // 4)
    points = period_n(4) + transient[:, None]
    assert detect_period(points, 64, SETTINGS.period_tol)[0] == 0
    n, residual = converging_period(points, 64, SETTINGS.converging_tol, SETTINGS.converging_ratio)
    assert n == 4
    assert 1e-6 < residual <= 2e-5


def spiral(period, turn, contraction, size=500, amplitude=1e-3):
    """A period-``period`` orbit approached along a spiral turning ``turn`` (rad) per sample."""
    k = np.arange(size)
    orbit = np.column_stack([0.3 * np.cos(2.0 * np.pi * k / period), 0.2 * np.sin(2.0 * np.pi * k / period)])
    offset = amplitude * contraction ** k
    return orbit + np.column_stack([offset * np.cos(turn * k), offset * np.sin(turn * k)])


@pytest.mark.parametrize("period", [1, 2])
def test_minimal_period_of_a_spiral_that_passes_at_a_multiple_first(period):
    # turning by a third of a revolution per period, the sequence comes back closest after three periods
    points = spiral(period, 2.0 * np.pi / (3.0 * period) * 1.01, 0.985 ** (1.0 / period))
    found, _ = converging_period(points, 64, SETTINGS.converging_tol, SETTINGS.converging_ratio)
    assert found == 3 * period
    assert minimal_period(points, found, SETTINGS.period_tol, SETTINGS.converging_tol,
                          SETTINGS.converging_ratio) == period


def test_minimal_period_keeps_an_orbit_whose_divisors_do_not_repeat():
    points = spiral(6, 0.4, 0.97)
    assert minimal_period(points, 6, SETTINGS.period_tol, SETTINGS.converging_tol, SETTINGS.converging_ratio) == 6
    assert minimal_period(points, 12, SETTINGS.period_tol, SETTINGS.converging_tol, SETTINGS.converging_ratio) == 6
    with pytest.raises(ValueError, match="`n`"):
        minimal_period(points, 0, 1e-8, 1e-3, 0.5)


def test_non_finite_strobes_have_no_period():
    points = period_n(2)
    points[7, 0] = np.nan
    assert detect_period(points, 64, 1e-8) == (0, pytest.approx(math.nan, nan_ok=True))
    assert converging_period(points, 64, 1e-3, 0.5)[0] == 0


def test_period_arguments_are_checked():
    with pytest.raises(ValueError, match="max_period"):
        repeat_distances(period_n(2), 0)
    with pytest.raises(ValueError, match="tol"):
        detect_period(period_n(2), 4, -1.0)
    with pytest.raises(ValueError, match="ratio"):
        converging_period(period_n(2), 4, 1e-3, 1.5)


# --- the 0-1 test ------------------------------------------------------------------------------------

def test_zero_one_chaotic_sequences_exceed_the_chaos_threshold():
    rng = np.random.default_rng(7)
    for _ in range(10):
        assert zero_one_test(logistic(rng.uniform(0.01, 0.99))) >= 0.99
        sea = standard_map(rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi), 6.0)
        assert zero_one_test(sea[:, 0]) >= 0.99


def test_zero_one_regular_sequences_stay_below_the_regular_threshold():
    rng = np.random.default_rng(8)
    values = []
    for _ in range(10):
        omega = rng.uniform(0.02, 0.48)
        angle = 2.0 * math.pi * (rng.random() + omega * np.arange(N))
        values.append(zero_one_test(np.cos(angle) + 0.3 * np.cos(2.0 * angle)))
        torus = standard_map(rng.uniform(0, 2 * math.pi), rng.uniform(0, 2 * math.pi), 0.3)
        values.append(zero_one_test(torus[:, 0]))
    values.append(zero_one_test(rotation(GOLDEN)[:, 0]))
    values.append(zero_one_test(rotation(math.sqrt(2.0) - 1.0)[:, 0]))
    assert max(values) <= SETTINGS.zero_one_regular


def test_zero_one_constant_sequence_is_zero():
    assert zero_one_test(np.full(N, 0.3)) == 0.0


def test_zero_one_does_not_hang_on_the_draw_of_c():
    # K is a median over 100 random c: another draw moves it by far less than the gap between the
    # thresholds, on a chaotic and on a regular sequence
    chaotic, regular = logistic(0.2), rotation(GOLDEN)[:, 0]
    for seed in (1, 2, 3):
        assert zero_one_test(chaotic, seed=seed) == pytest.approx(zero_one_test(chaotic), abs=0.02)
        assert zero_one_test(regular, seed=seed) == pytest.approx(zero_one_test(regular), abs=0.05)


# --- the thresholds on sequences they were not tuned on ----------------------------------------------

def henon(x0, y0, size=N, skip=1000, a=1.4, b=0.3):
    out = np.empty(size)
    x, y = x0, y0
    for i in range(size + skip):
        x, y = 1.0 - a * x * x + y, b * x
        if i >= skip:
            out[i - skip] = x
    return out


def test_henon_attractor_is_chaotic_by_the_threshold():
    rng = np.random.default_rng(9)
    for _ in range(10):
        assert zero_one_test(henon(*rng.uniform(-0.1, 0.1, 2))) >= SETTINGS.zero_one_chaotic


def test_two_frequency_tori_are_regular_by_the_threshold():
    # closed form: phi_k = cos(2 pi w1 k + a) + 0.5 cos(2 pi w2 k + b), w1, w2 drawn (incommensurate
    # with probability 1): a 2-torus, which no calibration sequence was (those were single circles)
    rng = np.random.default_rng(11)
    k = np.arange(N)
    for _ in range(20):
        w1, w2 = rng.uniform(0.02, 0.48, 2)
        a, b = rng.uniform(0.0, 2.0 * math.pi, 2)
        phi = np.cos(2.0 * math.pi * w1 * k + a) + 0.5 * np.cos(2.0 * math.pi * w2 * k + b)
        assert zero_one_test(phi) <= SETTINGS.zero_one_regular


@pytest.mark.parametrize("r, bands", [(3.58, 4), (3.59, 2)])
def test_banded_logistic_map_reads_regular_whole_and_chaotic_band_by_band(r, bands):
    # beyond the period-doubling cascade the attractor is 2^k bands visited in turn: the 0-1 test on
    # the whole sequence sees the visit (the failure the band rule exists for), on every n-th point
    # the chaos
    sequence = logistic(0.3, size=N, r=r, skip=1000)
    assert zero_one_test(sequence) < SETTINGS.zero_one_chaotic
    n, ratio = band_period(sequence, 64)
    assert n == bands and ratio < 0.5
    assert zero_one_bands(sequence, n) >= SETTINGS.zero_one_chaotic


def test_band_rule_does_not_turn_a_rotation_chaotic():
    # a rotation near 1/12 returns after 12 steps like 12 bands; every 12th point is a slow rotation
    phi = rotation(1.0 / 12.0 + 1e-4, size=6000)[:, 0]
    n, _ = band_period(phi, 64)
    assert n == 12
    assert zero_one_bands(phi, n) <= SETTINGS.zero_one_regular
    assert math.isnan(zero_one_bands(phi[:1000], n))  # 83 points a phase: too few to say


def test_broad_chaos_has_no_band_lag():
    assert band_period(logistic(0.3), 64)[0] == 0
    assert band_period(henon(0.05, 0.05), 64)[0] == 0


# Rocking cells outside the calibration (the period-8 cell A_h = 3, A_v = 2.3 and the converging
# cells), over the default window with the full protocol: undamped rocking from a tilt of 0.3 under
# a weak horizontal forcing (A_h = 0.2, below uplift) keeps to a torus (the amplitude-dependent
# free-rocking frequency against the forcing's; the same label at rtol 1e-10 and 1e-12, with either
# method: Fig. 2's lone quasi-periodic cell at A_h = 1.9 from rest is not, it is in a sticky chaotic
# sea and its label follows the rounding), A_h = 4, A_v = 2.9 the chaotic tongue of the e = 0.912 atlas, A_h = 8.5 its
# (1, 5) band, A_h = 4.4, A_v = 0.9 the undecided strip (12 bands: regular whole, chaotic by band).
FULL = ClassifySettings(early_stop=False, max_window=0.0)


@pytest.mark.slow
@pytest.mark.parametrize("cell, expected", [
    (dict(A_h=0.2, A_v=0.0, e=1.0, theta0=0.3), "quasi_periodic"),
    (dict(A_h=4.0, A_v=2.9, e=0.912), "chaotic"),
    (dict(A_h=8.5, A_v=0.0, e=0.912), "periodic"),
])
def test_thresholds_on_rocking_cells_they_were_not_tuned_on(cell, expected):
    from rocksweep import classify_cell

    result = classify_cell(FULL, Omega=15.708, **cell)
    assert result.regime == expected
    if expected == "quasi_periodic":
        assert result.zero_one_K <= SETTINGS.zero_one_regular
        assert abs(result.lyapunov) <= SETTINGS.lyapunov_zero_max
    elif expected == "chaotic":
        assert result.zero_one_K >= SETTINGS.zero_one_chaotic
        assert result.lyapunov > SETTINGS.lyapunov_sigmas * result.lyapunov_stderr
    else:
        assert result.period == 5 and result.repeat_distance <= SETTINGS.period_tol


@pytest.mark.slow
def test_the_strip_is_banded_chaos_that_a_longer_window_decides():
    from rocksweep import classify_cell

    short = classify_cell(FULL, A_h=4.4, A_v=0.9, e=0.912, Omega=15.708)
    assert short.regime == "undecided"        # 41 points per band: too few for the band test
    assert short.zero_one_K <= SETTINGS.zero_one_regular and short.lyapunov > 0.05
    assert short.bands == 12
    extended = classify_cell(A_h=4.4, A_v=0.9, e=0.912, Omega=15.708)
    assert (extended.regime, extended.bands, extended.window) == ("chaotic", 12, 800.0)
    assert extended.zero_one_K <= SETTINGS.zero_one_regular
    assert extended.zero_one_K_bands >= SETTINGS.zero_one_chaotic


def test_zero_one_matches_the_direct_mean_square_displacement():
    # the FFT route against M_c(n) written out, for a few c
    phi = logistic(0.3)
    phi = phi - phi.mean()
    c = np.random.default_rng(3).uniform(math.pi / 5, 4 * math.pi / 5, 5)
    j = np.arange(1, N + 1)
    k_direct = []
    for value in c:
        p = np.cumsum(phi * np.cos(j * value))
        q = np.cumsum(phi * np.sin(j * value))
        lags = np.arange(1, N // 10 + 1)
        msd = [np.mean((p[n:] - p[:-n]) ** 2 + (q[n:] - q[:-n]) ** 2) for n in lags]
        k_direct.append(np.corrcoef(lags, msd)[0, 1])
    assert zero_one_test(phi, n_c=5, seed=3) == pytest.approx(float(np.median(k_direct)), abs=1e-12)


def test_zero_one_needs_enough_finite_samples():
    with pytest.raises(ValueError, match="at least 100"):
        zero_one_test(np.ones(50))
    sequence = logistic(0.4)
    sequence[3] = np.inf
    assert math.isnan(zero_one_test(sequence))


# --- weighted Birkhoff averages ----------------------------------------------------------------------

def test_birkhoff_digits_separate_rotation_from_chaos():
    assert birkhoff_digits(rotation(GOLDEN)) > 12.0
    assert birkhoff_digits(period_n(3)) > 12.0
    assert birkhoff_digits(logistic(0.3)) < 3.5
    assert birkhoff_digits(standard_map(0.5, 0.3, 6.0)) < 3.5


def test_birkhoff_digits_of_constant_and_short_sequences():
    assert math.isnan(birkhoff_digits(np.full(N, 2.0)))
    with pytest.raises(ValueError, match="at least 100"):
        birkhoff_digits(np.ones(60))


# --- power spectral density -------------------------------------------------------------------------

def test_psd_peaks_at_the_forcing_and_integrates_to_the_variance():
    Omega = 15.708
    t = np.arange(0.0, 200.0, 0.02)
    theta = 0.1 * np.sin(Omega * t) + 0.02 * np.sin(3.0 * Omega * t)
    omega, psd = theta_psd(t, theta)
    assert omega[np.argmax(psd)] == pytest.approx(Omega, rel=0.02)
    variance = np.sum(psd) * (omega[1] - omega[0])
    assert variance == pytest.approx(np.var(theta), rel=0.02)


def test_psd_resamples_non_uniform_times_and_drops_the_transient():
    Omega = 15.708
    rng = np.random.default_rng(4)
    t = np.sort(np.concatenate([np.arange(0.0, 200.0, 0.02), rng.uniform(0.0, 200.0, 300)]))
    theta = 0.1 * np.sin(Omega * t) + np.where(t < 50.0, 5.0, 0.0)
    omega, psd = theta_psd(t, theta, t_from=50.0)
    assert omega[np.argmax(psd)] == pytest.approx(Omega, rel=0.02)
    assert psd[0] < 1e-3 * psd.max()  # the step before t_from is gone
    with pytest.raises(ValueError, match="same length"):
        theta_psd(t, theta[:-1])
