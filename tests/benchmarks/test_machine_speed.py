"""benchmarks/machine_speed.py: its summary of a series of pairs (medians, the share of slow pairs,
the correlation), and the paired ratio of kernel_throughput.py, which must not compare two speeds
of the machine: a program timed at half speed in every pair against one at full speed gives 2,
whatever the machine does between pairs."""
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from machine_speed import summary  # noqa: E402


def test_the_summary_sees_slow_pairs_and_their_correlation():
    loop = [0.010, 0.010, 0.021, 0.020, 0.010, 0.011]
    kernel = [0.016, 0.017, 0.033, 0.031, 0.016, 0.016]
    s = summary(loop, kernel)
    assert s["loop_fastest_ms"] == pytest.approx(10.0) and s["loop_slowest_ms"] == pytest.approx(21.0)
    assert s["slow_pairs"] == pytest.approx(2 / 6)
    assert s["correlation"] > 0.95
    assert math.isnan(summary([0.01] * 3, [0.02, 0.03, 0.01])["correlation"])   # a constant loop: none


def test_a_paired_ratio_follows_the_programs_not_the_machine(monkeypatch):
    import kernel_throughput

    clock = {"now": 0.0}
    # the machine's slowness, pair by pair (both members of a pair alike); six pairs, three in each
    # order, so that a ratio left uninverted in the reversed pairs gives 1.25, not 2
    speed = iter([1.0, 1.0, 2.5, 2.5, 1.0, 1.0, 2.5, 2.5, 1.0, 1.0, 2.5, 2.5])

    def program(cost):
        def run():
            clock["now"] += cost * next(speed)
        return run

    monkeypatch.setattr(kernel_throughput, "CLOCK", lambda: clock["now"])
    ratio, pairs = kernel_throughput.paired_ratio(program(2.0), program(1.0), 6)
    assert pairs == 6 and ratio == pytest.approx(2.0)
