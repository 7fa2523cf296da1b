"""Indicators computed from a strobe (Poincare) sequence or a time history (docs/model.md §6-7).

Pure numpy/scipy functions of arrays; no simulation and no regime names (``rocksweep.analysis.classify``
combines them). Each one is tested on sequences of known type in ``tests/analysis/test_indicators.py``;
the measurements behind the classifier's thresholds on them are in docs/calibration.md.

- ``repeat_distances`` / ``detect_period``: does the sequence repeat after ``n`` samples, over
  the whole sequence and not just at a few points?
- ``zero_one_test``: the 0-1 test for chaos (Gottwald & Melbourne, Proc. R. Soc. A 460 (2004)
  603; the correlation method of SIAM J. Appl. Dyn. Syst. 8 (2009) 129): K near 1 for chaotic
  sequences, near 0 for quasi-periodic ones. On periodic data it carries no information.
- ``band_period`` / ``zero_one_bands``: a chaotic attractor in n bands that the orbit visits in
  turn (born from a period-doubling cascade) nearly repeats after n samples; the 0-1 test on the
  whole sequence then sees the periodic visit and says regular, and the test on every n-th sample
  (the n-th return map on one band) sees the chaos.
- ``birkhoff_digits``: convergence digits of weighted Birkhoff averages (Das, Saiki, Sander &
  Yorke, Nonlinearity 30 (2017) 4111): many digits for regular (periodic or quasi-periodic)
  sequences, about one or two for chaotic ones.
- ``theta_psd``: Welch power spectral density of Theta(tau) on a uniform grid.
"""
from __future__ import annotations

import math

import numpy as np

# c values of the 0-1 test: drawn in (pi/5, 4 pi/5), away from the resonances c = 0 and c = pi.
ZERO_ONE_C_RANGE = (math.pi / 5.0, 4.0 * math.pi / 5.0)
ZERO_ONE_N_C = 100
ZERO_ONE_SEED = 20040213
# Digits reported when two weighted averages agree to the last bit.
BIRKHOFF_MAX_DIGITS = 16.0


def _as_points(sequence: np.ndarray) -> np.ndarray:
    points = np.asarray(sequence, dtype=np.float64)
    if points.ndim == 1:
        points = points[:, None]
    if points.ndim != 2:
        raise ValueError(f"`sequence` must be 1-D or (N, d) (got shape {np.shape(sequence)})")
    return points


def repeat_distances(sequence: np.ndarray, max_period: int) -> np.ndarray:
    """D(n) = max over k of max|x[k + n] - x[k]| (max norm over coordinates), n = 1..max_period.

    The maximum runs over every pair in the sequence, so that a sequence that only nearly repeats
    at a few places (an island chain of a quasi-periodic orbit, a slow drift) does not pass.
    Periods that do not repeat at least twice in the sequence (3 n > N) get D = inf. A
    non-finite sample makes every D(n) NaN: the question has no answer.
    """
    points = _as_points(sequence)
    if int(max_period) < 1:
        raise ValueError(f"`max_period` must be >= 1 (got {max_period!r})")
    distances = np.full(int(max_period), np.inf)
    if not np.all(np.isfinite(points)):
        distances[:] = np.nan
        return distances
    size = points.shape[0]
    for n in range(1, int(max_period) + 1):
        if 3 * n > size:
            break
        distances[n - 1] = float(np.max(np.abs(points[n:] - points[:-n])))
    return distances


def period_within(distances: np.ndarray, tol: float) -> tuple[int, float]:
    """From ``repeat_distances``: the smallest n with D(n) <= tol (0 if none), and min_n D(n).

    The second value decides, for any other tolerance, whether some n <= max_period repeats.
    """
    if not tol >= 0.0:
        raise ValueError(f"`tol` must be >= 0 (got {tol!r})")
    distances = np.asarray(distances, dtype=np.float64)
    if np.isnan(distances).any():
        return 0, math.nan
    hits = np.flatnonzero(distances <= tol)
    period = int(hits[0]) + 1 if hits.size else 0
    return period, float(np.min(distances))


def detect_period(sequence: np.ndarray, max_period: int, tol: float) -> tuple[int, float]:
    """Smallest n <= max_period at which the sequence repeats within ``tol``, and min_n D(n)."""
    return period_within(repeat_distances(sequence, max_period), tol)


def converging_period(sequence: np.ndarray, max_period: int, tol: float, ratio: float,
                      distances: np.ndarray | None = None) -> tuple[int, float]:
    """Smallest n <= max_period at which the sequence converges onto a period-n orbit (0 if none).

    For a sequence attracted by a period-n orbit the residuals r_k = max|x[k + n] - x[k]| fall
    geometrically (at the rate of the largest multiplier), so that one slowly contracting orbit
    need not pass a strict tolerance. Period n is accepted when every r_k <= ``tol`` and the
    largest r_k of the last quarter is at most ``ratio`` times the largest of the first quarter:
    the residual shrinks. Residuals that merely stay small (a quasi-periodic orbit near a
    periodic one) do not shrink and are refused. Returns (n, max_k r_k at that n) or (0, NaN).
    Meaningful for dissipative maps only: an area-preserving map has no attracting orbit.
    ``distances``, the ``repeat_distances`` of the sequence if already at hand, spares the
    residuals of every n with D(n) > tol, which cannot qualify.
    """
    points = _as_points(sequence)
    if not (tol >= 0.0 and 0.0 < ratio < 1.0):
        raise ValueError(f"need `tol` >= 0 and 0 < `ratio` < 1 (got {tol!r}, {ratio!r})")
    if not np.all(np.isfinite(points)):
        return 0, math.nan
    size = points.shape[0]
    for n in range(1, int(max_period) + 1):
        if 3 * n > size:
            break
        if distances is not None and not distances[n - 1] <= tol:
            continue
        residual = np.max(np.abs(points[n:] - points[:-n]), axis=1)
        largest = float(residual.max())
        if largest > tol:
            continue
        quarter = max(1, residual.size // 4)
        if residual[-quarter:].max() <= ratio * residual[:quarter].max():
            return n, largest
    return 0, math.nan


def minimal_period(sequence: np.ndarray, n: int, tol: float, converging_tol: float, ratio: float,
                   tail_fraction: float = 0.5) -> int:
    """The minimal period of the orbit a sequence found to repeat (or converge) at lag ``n`` ends on.

    A rule that looks at the whole window reports the first lag that passes over all of it. A
    sequence that converges onto a period-d orbit while spiralling about it with multipliers near
    the k-th roots of unity comes back closer after k d samples than after d during the approach,
    so that k d can pass first (a P1 orbit read as P3 at A_h = 4.75, A_v = 0.9, e = 0.912). The
    attractor is the tail's: a divisor d of n is the period when, over the last ``tail_fraction``
    of the sequence, the residuals at lag d either all lie within ``tol`` (the orbit has
    converged) or all lie within ``converging_tol`` and shrink (largest of the tail's last quarter
    <= ``ratio`` times the largest of its first quarter). The smallest such divisor is returned,
    ``n`` when none passes. A genuine period-n orbit is untouched: at a divisor its residuals are
    the distances between distinct points of the orbit, which neither vanish nor shrink.
    """
    points = _as_points(sequence)
    n = int(n)
    if n < 1:
        raise ValueError(f"`n` must be >= 1 (got {n!r})")
    if not 0.0 < tail_fraction <= 1.0:
        raise ValueError(f"`tail_fraction` must lie in (0, 1] (got {tail_fraction!r})")
    tail = points[int(math.floor((1.0 - tail_fraction) * points.shape[0])):]
    for d in range(1, n):
        if n % d or 3 * d > tail.shape[0] or not np.all(np.isfinite(tail)):
            continue
        residual = np.max(np.abs(tail[d:] - tail[:-d]), axis=1)
        largest = float(residual.max())
        if largest <= tol:
            return d
        quarter = max(1, residual.size // 4)
        if largest <= converging_tol and residual[-quarter:].max() <= ratio * residual[:quarter].max():
            return d
    return n


def zero_one_test(sequence: np.ndarray, n_c: int = ZERO_ONE_N_C, seed: int = ZERO_ONE_SEED) -> float:
    """K of the 0-1 test for chaos on a scalar sequence phi_1..phi_N (correlation method).

    For each c: translation variables p_c(n) = sum_{j<=n} phi_j cos(j c), q_c(n) likewise with
    sin; their mean-square displacement M_c(n) for n = 1..N/10, less its oscillating part
    (E phi)^2 (1 - cos n c)/(1 - cos c); K_c the correlation of that with n. K is the median of
    K_c over ``n_c`` values of c drawn (fixed ``seed``: the result is reproducible) from
    (pi/5, 4 pi/5). Bounded p, q (regular motion) give K near 0, diffusive ones (chaos) near 1.
    A constant sequence gives K = 0. At least 100 samples are needed.
    """
    phi = np.asarray(sequence, dtype=np.float64).ravel()
    if phi.size < 100:
        raise ValueError(f"the 0-1 test needs at least 100 samples (got {phi.size})")
    if not np.all(np.isfinite(phi)):
        return math.nan
    magnitude = float(np.max(np.abs(phi)))
    phi = phi - phi.mean()  # K is unchanged; the oscillating term then vanishes up to rounding
    if not float(np.max(np.abs(phi))) > 1e-12 * magnitude:
        return 0.0  # constant to rounding: what is left is rounding noise, which would read as chaos
    size = phi.size
    n_cut = size // 10
    rng = np.random.default_rng(seed)
    c = rng.uniform(*ZERO_ONE_C_RANGE, size=int(n_c))
    # exp(i j c) for j = 1..N by a running product (rounding ~ N eps, far below what K resolves)
    rotations = np.cumprod(np.broadcast_to(np.exp(1j * c)[:, None], (c.size, size)), axis=1)
    z = np.cumsum(phi * rotations, axis=1)  # p_c + i q_c
    # M_c(n) = mean_j |z[j + n] - z[j]|^2 for all n at once: the squared moduli by cumulative sums,
    # the cross term sum_j z[j + n] conj(z[j]) as an autocorrelation by FFT.
    lags = np.arange(1, n_cut + 1)
    power = np.abs(z) ** 2
    head = np.cumsum(power, axis=1)  # head[:, m - 1] = sum_{j < m} |z_j|^2
    total = head[:, -1:]
    counts = size - lags
    leading = total - head[:, lags - 1]      # sum over j >= n of |z_j|^2
    trailing = head[:, size - lags - 1]      # sum over j < N - n of |z_j|^2
    # lags up to n_cut only: a transform of N + n_cut points has no wrap-around there
    import scipy.fft  # scipy on first use: an MPI master that never classifies does not load it

    n_fft = scipy.fft.next_fast_len(size + n_cut + 1)
    spectrum = scipy.fft.fft(z, n_fft, axis=1)
    cross = scipy.fft.ifft(spectrum * np.conj(spectrum), axis=1)[:, lags].real
    displacement = (leading + trailing - 2.0 * cross) / counts
    # Centred, the oscillating term (E phi)^2 (1 - cos nc)/(1 - cos c) is zero.
    lag_dev = lags - lags.mean()
    disp_dev = displacement - displacement.mean(axis=1, keepdims=True)
    spread = np.sqrt(np.sum(disp_dev ** 2, axis=1))
    scale = np.max(np.abs(displacement), axis=1)
    k_c = np.zeros(c.size)
    # A displacement flat to rounding has no trend: K_c = 0.
    usable = spread > 1e-12 * np.maximum(scale, np.finfo(float).tiny)
    k_c[usable] = (disp_dev[usable] @ lag_dev) / (spread[usable] * math.sqrt(np.sum(lag_dev ** 2)))
    return float(np.median(k_c))


# A sequence is banded at lag n when it comes back within this fraction (1: nondimensional) of its
# extent after n samples; a chaotic sequence without bands returns anywhere, D(n) being its whole
# extent (the banded sequences it was set on: docs/calibration.md).
BAND_FRACTION = 0.5


def band_period(sequence: np.ndarray, max_period: int, fraction: float = BAND_FRACTION,
                distances: np.ndarray | None = None) -> tuple[int, float]:
    """The smallest n <= max_period at which the sequence comes back within ``fraction`` of its
    extent (max norm; the extent is the largest max - min over the coordinates), 0 if none, and
    D(n) / extent at that n (NaN if none).

    Of the multiples of that first lag, the smallest whose return is within twice the closest
    return over the multiples is taken (2n bands in n close pairs pass the fraction at n already).
    The n bands of a banded chaotic attractor, or the n points of a periodic orbit, or the n islands
    around a period-n resonance: the lag tells where the sequence nearly repeats, not why.
    ``distances``: its ``repeat_distances`` if already at hand.
    """
    points = _as_points(sequence)
    if not np.all(np.isfinite(points)) or points.shape[0] < 3:
        return 0, math.nan
    extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
    if not extent > 0.0:
        return 0, math.nan
    if distances is None:
        distances = repeat_distances(points, max_period)
    distances = np.asarray(distances[:int(max_period)], dtype=np.float64)
    hits = np.flatnonzero(distances <= fraction * extent)
    if hits.size == 0:
        return 0, math.nan
    # 2n bands in n close pairs come back within the fraction at n already: of the multiples of the
    # first lag, the smallest that comes back within twice the closest return is the band count
    first = int(hits[0]) + 1
    multiples = np.arange(first, distances.size + 1, first)
    closest = float(np.min(distances[multiples - 1]))
    n = int(multiples[np.flatnonzero(distances[multiples - 1] <= 2.0 * closest)[0]])
    return n, float(distances[n - 1]) / extent


def zero_one_bands(sequence: np.ndarray, n: int, min_samples: int = 100) -> float:
    """K of the 0-1 test on every n-th sample, the median over the n phases (each phase is one band
    of an n-band attractor, visited by the n-th return map). NaN if a phase has fewer than
    ``min_samples`` samples (the window is too short) or a sample is not finite."""
    phi = np.asarray(sequence, dtype=np.float64).ravel()
    if int(n) < 1:
        raise ValueError(f"`n` must be >= 1 (got {n!r})")
    n = int(n)
    if phi.size // n < min_samples or not np.all(np.isfinite(phi)):
        return math.nan
    return float(np.median([zero_one_test(phi[j::n]) for j in range(n)]))


def _bump_weights(size: int) -> np.ndarray:
    t = (np.arange(size) + 0.5) / size  # midpoints: never 0 or 1
    w = np.exp(-1.0 / (t * (1.0 - t)))
    return w / w.sum()


def birkhoff_digits(sequence: np.ndarray) -> float:
    """Convergence digits of the weighted Birkhoff average of each coordinate.

    The sequence (N, d) is split into two halves; each coordinate's average is weighted by the
    bump w(t) = exp(-1/(t (1 - t))), t = n/N in (0, 1). The digits are
    -log10(|WB(first half) - WB(second half)| / std), the worst over coordinates (a coordinate
    with zero spread is skipped). Regular sequences, whose averages converge faster than any
    power of N, give many digits; chaotic ones converge like N^(-1/2) and give about one or two.
    At most ``BIRKHOFF_MAX_DIGITS``; NaN for non-finite data or when no coordinate varies.
    """
    points = _as_points(sequence)
    half = points.shape[0] // 2
    if half < 50:
        raise ValueError(f"weighted Birkhoff averages need at least 100 samples (got {points.shape[0]})")
    if not np.all(np.isfinite(points)):
        return math.nan
    w = _bump_weights(half)
    digits = []
    for column in points.T:
        spread = float(np.std(column))
        if not spread > 0.0:
            continue
        difference = abs(float(w @ column[:half]) - float(w @ column[half:2 * half])) / spread
        digits.append(BIRKHOFF_MAX_DIGITS if difference == 0.0 else min(BIRKHOFF_MAX_DIGITS, -math.log10(difference)))
    return min(digits) if digits else math.nan


def theta_psd(t: np.ndarray, theta: np.ndarray, t_from: float = 0.0, nperseg: int | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Welch power spectral density of Theta(tau) for tau >= ``t_from``.

    ``t`` (tau) need not be uniform: the samples are resampled linearly onto a uniform grid with
    the median spacing (sample densely, e.g. 20 points per forcing period, for the resampling
    to be harmless). Returns (omega, psd): angular frequency in rad per unit tau, so that the
    forcing shows at omega = Omega, and the one-sided density of Theta^2 per (rad/tau),
    ``nperseg`` samples per Welch segment (None: a quarter of the samples, Hann window).
    """
    t = np.asarray(t, dtype=np.float64).ravel()
    theta = np.asarray(theta, dtype=np.float64).ravel()
    if t.shape != theta.shape:
        raise ValueError(f"`t` and `theta` must have the same length (got {t.size} and {theta.size})")
    keep = (t >= t_from) & np.isfinite(theta)
    t, theta = t[keep], theta[keep]
    if t.size < 16:
        raise ValueError(f"the PSD needs at least 16 finite samples after t_from={t_from} (got {t.size})")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("`t` must be strictly increasing")
    dt = float(np.median(np.diff(t)))
    grid = t[0] + dt * np.arange(int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    uniform = np.interp(grid, t, theta)
    segment = max(16, grid.size // 4) if nperseg is None else int(nperseg)
    from scipy.signal import welch

    frequency, density = welch(uniform, fs=1.0 / dt, nperseg=min(segment, grid.size))
    # welch's density is per cycle per tau; per rad per tau it is 2 pi smaller.
    return 2.0 * math.pi * frequency, density / (2.0 * math.pi)
