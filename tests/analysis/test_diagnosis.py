"""rocksweep.analysis.diagnosis on constructed sequences and spectra whose answer is known, and on
periodic cells whose period, band lag and impacts are known."""
import math

import numpy as np
import pytest

from rocksweep.analysis.diagnosis import (band_structure, closest_return, line_to_floor, recount_summary,
                                          undecided_diagnosis, window_evidence)
from rocksweep.settings import ClassifySettings

OMEGA = 15.708


def test_band_structure_of_four_bands_built_by_hand():
    rng = np.random.default_rng(3)
    centres = np.array([0.0, 0.3, 0.1, 0.6])                 # visited in this order
    noise = rng.uniform(-0.01, 0.01, 4000)
    theta = centres[np.arange(4000) % 4] + noise
    found = band_structure(theta, 4)
    assert found["bands"] == 4
    assert found["extent"] == pytest.approx(np.ptp(theta))
    assert found["band_widths"] == [pytest.approx(np.ptp(noise[j::4])) for j in range(4)]
    assert all(w < 0.02 for w in found["band_widths"])
    assert found["smallest_gap"] == pytest.approx(0.1, abs=1e-3)     # between the centres 0 and 0.1
    # the variance of the centres over that of the whole: the noise carries var(U(-a, a)) = a^2/3
    expected = np.var(centres) / (np.var(centres) + 0.01 ** 2 / 3)
    assert found["periodic_variance_fraction"] == pytest.approx(expected, rel=1e-2)


def test_band_structure_names_a_bad_band_count():
    with pytest.raises(ValueError, match=r"`n` must be an integer in \[2, 5\] for 10 points \(got 1\)"):
        band_structure(np.arange(10.0), 1)


def test_line_to_floor_of_a_constructed_spectrum():
    base = OMEGA / 4
    omega = np.linspace(0.0, 5.0 * OMEGA, 20001)
    psd = np.full_like(omega, 1e-9)
    harmonic = omega / base
    lines = np.abs(harmonic - np.round(harmonic)) < 0.01
    psd[lines] = 1.0 / np.maximum(np.round(harmonic[lines]), 1.0)   # lines falling as 1/k
    psd[omega < 0.1 * base] = 5.0                                   # the mean's bin: below the range
    line, floor = line_to_floor(omega, psd, base, highest=4.0 * OMEGA)
    assert line == pytest.approx(1.0)        # the first harmonic; the zero-frequency bin is not counted
    assert floor == pytest.approx(1e-9)
    with pytest.raises(ValueError, match="no line or no floor"):
        line_to_floor(omega, psd, base, highest=0.1 * base)


def test_closest_return_of_a_period_3_sequence_converging_geometrically():
    cycle = np.array([[0.1, -0.2], [0.4, 0.0], [-0.3, 0.25]])
    k = np.arange(400)
    rate = 0.98
    points = cycle[k % 3] + (rate ** k)[:, None] * np.array([1e-3, 0.0])
    found = closest_return(points, 64)
    assert found["best_lag"] == 3
    # residual at lag 3: 1e-3 r^k (1 - r^3), largest at k = 0 and, in the last quarter, at its start
    size = 400 - 3
    quarter = size // 4
    assert found["best_distance"] == pytest.approx(1e-3 * (1 - rate ** 3), rel=1e-9)
    assert found["first_quarter"] == pytest.approx(1e-3 * (1 - rate ** 3), rel=1e-9)
    assert found["last_quarter"] == pytest.approx(1e-3 * rate ** (size - quarter) * (1 - rate ** 3), rel=1e-6)
    with pytest.raises(ValueError, match="not finite"):
        closest_return(np.full((30, 2), np.nan), 5)


def test_recount_summary_tallies_labels_bands_and_windows():
    rows = [dict(regime="chaotic", bands=12, window=800.0), dict(regime="chaotic", bands=0, window=200.0),
            dict(regime="chaotic", bands=6, window=800.0), dict(regime="periodic", bands=0, window=math.nan),
            dict(regime="undecided", bands=0, window=3200.0)]
    summary = recount_summary(rows)
    assert [line["regime"] for line in summary] == ["chaotic", "periodic", "undecided"]
    chaotic = summary[0]
    assert (chaotic["cells"], chaotic["banded"], chaotic["windows"]) == (3, 2, {200: 1, 800: 2})
    assert summary[1]["windows"] == {"early stop": 1}
    assert sum(line["cells"] for line in summary) == len(rows)


def test_window_evidence_of_the_1_3_orbit_finds_its_three_points():
    # A_h = 5, e = 0.912 from rest: the (1, 3) orbit (docs/model.md §7), Floquet exponent -0.1535
    found = window_evidence(dict(A_h=5.0, A_v=0.0, e=0.912), 600.0, 200.0)
    assert found["strobes"] == 500
    assert found["bands"] == 3 and found["band_ratio"] < 1e-8
    assert found["lyapunov"] < 0.0 and abs(found["lyapunov"] + 0.1535) < 3.0 * found["stderr"] + 0.01


def test_undecided_diagnosis_of_the_1_3_orbit():
    # the (1, 3) orbit: period three forcing cycles with two impacts, never at rest; a converged
    # orbit repeats at every multiple of its period, at the integration's noise
    settings = ClassifySettings()
    found = undecided_diagnosis(dict(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA), settings.window, settings)
    assert found["best_lag"] % 3 == 0 and found["best_distance"] < settings.period_tol
    assert found["last_quarter"] < settings.period_tol
    assert found["impacts_per_cycle"] == pytest.approx(2.0 / 3.0, abs=0.01)
    assert found["rests_per_cycle"] == 0.0
