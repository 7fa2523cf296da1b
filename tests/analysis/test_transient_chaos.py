"""Chaos that is a transient (rocksweep.analysis.transient_chaos, ClassifySettings.confirm_chaos_until):
beside the paper's Fig. 18 cell the chaos of the window 600-800 ends on a period-8 orbit before
tau 10^4; at Fig. 19's cell it does not. e = 0.912, Omega_h = Omega_v = 15.708, from rest."""
import math

import pytest

from rocksweep import ClassifySettings, classify_cell
from rocksweep.analysis.transient_chaos import persistence, summarise

TRANSIENT = dict(A_h=3.0, A_v=2.4, e=0.912, Omega=15.708)   # beside Fig. 18
LASTING = dict(A_h=4.0, A_v=2.8, e=0.912, Omega=15.708)     # Fig. 19


def test_persistence_finds_the_transient_and_the_lasting_chaos():
    transient, lasting = persistence([TRANSIENT, LASTING], until=10_000.0)
    assert transient.label.regime == "chaotic" and transient.transient
    assert (transient.late.regime, transient.late.period) == ("periodic", 8)
    assert lasting.label.regime == "chaotic" and lasting.late.regime == "chaotic" and not lasting.transient
    summary = summarise([transient, lasting])
    assert (summary.cells, summary.chaotic, summary.transient) == (2, 2, 1)
    assert summary.transient_fraction == 0.5
    assert summary.later == {"P8": 1, "chaotic": 1} and summary.undecided_later == 0
    assert summary.check_cpu_seconds > 0.0 and summary.cpu_seconds > 0.0   # both measured (scripts/transient_chaos.py)


def test_confirm_chaos_until_gives_the_later_label_and_says_why():
    settings = ClassifySettings(confirm_chaos_until=10_000.0)
    settled = classify_cell(settings, **TRANSIENT)
    assert (settled.regime, settled.period, settled.mode) == ("periodic", 8, "(2, 8)")
    assert "chaotic over tau 600-800 was a transient" in settled.reason and settled.window_start == 9800.0
    still = classify_cell(settings, **LASTING)
    assert still.regime == "chaotic" and "still chaotic over tau 9800-10000" in still.reason
    assert math.isnan(still.window_start)
    assert classify_cell(**TRANSIENT).regime == "chaotic"   # off by default


@pytest.mark.parametrize("until", [800.0, 500.0, -1.0, math.inf])
def test_confirm_chaos_until_must_lie_after_the_window(until):
    with pytest.raises(ValueError, match=r"`confirm_chaos_until` must be 0 \(off\) or a tau after transient"):
        ClassifySettings(confirm_chaos_until=until)
