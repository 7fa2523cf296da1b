"""The run's ETA (rocksweep.sweep.progress) replayed on recorded per-cell costs, in the order the
engine hands cells out (benchmarks/eta_replay.py): how far it rises as costly regions come in, how
wrong it is over a run's last quarter, how often the true time left lies in the range shown. Each
bound is checked to fail on the estimate this one replaced (the mean cost of every cell done), so
that the tests can tell the two apart."""
import importlib.util
import io
import math
from pathlib import Path

import numpy as np
import pytest

from rocksweep.sweep.progress import Progress

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("eta_replay", ROOT / "benchmarks" / "eta_replay.py")
eta_replay = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(eta_replay)

# (field, workers, bounds): the largest rise within a minute, over the whole run, the median error
# over the last quarter, the least share of the time the truth is in the range shown
RECORDED = eta_replay.recorded_field(eta_replay.RECORDED)   # jobs/atlas_ah_av_e0912.toml's cpu_seconds
CASES = {
    "e0912": (RECORDED, 1, dict(rise_minute=1.5, rise_run=1.5, final=2.0, in_range=0.5)),
    "e0912 3x finer": (np.repeat(np.repeat(RECORDED, 3, axis=0), 3, axis=1), 2,
                       dict(rise_minute=1.5, rise_run=8.0, final=2.1, in_range=0.5)),
    "wedge": (eta_replay.wedge_field(), 2, dict(rise_minute=2.5, rise_run=4.0, final=math.inf, in_range=0.6)),
}


def _within(m, bounds):
    return {"rise_minute": m["largest_rise_within_a_minute"] <= bounds["rise_minute"],
            "rise_run": m["largest_rise_over_the_run"] <= bounds["rise_run"],
            "final": m["final_error"] <= bounds["final"],
            "in_range": m["truth_in_range"] >= bounds["in_range"]}


@pytest.mark.parametrize("name", CASES)
def test_eta_is_steady_and_its_range_honest_on_recorded_costs(name):
    field, workers, bounds = CASES[name]
    new = eta_replay.measure(eta_replay.replay(field, workers, eta_replay.new_estimator))
    assert all(_within(new, bounds).values()), (name, new)
    old = eta_replay.measure(eta_replay.replay(field, workers, eta_replay.old_estimator))
    # the estimate replaced fails at least one bound of each case, as it failed users
    assert not all(_within(old, bounds).values()), (name, old)


def test_the_old_estimate_kept_a_costly_first_region_to_the_end():
    # e = 0.912 from A_h = 0.05: the rows near the uplift threshold (A_h 0.35-1.05, 8 % of the
    # cells) cost half the atlas; the mean of every cell done carries them to the end
    field, workers, _ = CASES["e0912"]
    old = eta_replay.measure(eta_replay.replay(field, workers, eta_replay.old_estimator))
    new = eta_replay.measure(eta_replay.replay(field, workers, eta_replay.new_estimator))
    assert old["final_error"] > 2.0 > new["final_error"]


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_range_is_shown_while_it_is_wide():
    clock = _Clock()
    bar = Progress(10_000, 0, stream=io.StringIO(), enabled=False, clock=clock, shape=(100, 100),
                   prior_seconds_per_cell=0.03)
    for _ in range(10):   # cheap cells so far, and a prior ten times dearer: the far cells are uncertain
        clock.now += 0.3
        bar.update(100, np.full(100, 0.003))
    low, high = bar.eta_range()
    eta = bar.eta_seconds()
    assert low < eta <= high and high > Progress.RANGE_SHOWN * low
    assert f"ETA {eta_replay_duration(eta)} ({eta_replay_duration(low)} to {eta_replay_duration(high)})" in bar.line()


def test_no_range_once_the_cells_cost_alike():
    clock = _Clock()
    bar = Progress(10_000, 0, stream=io.StringIO(), enabled=False, clock=clock, shape=(100, 100))
    for _ in range(60):
        clock.now += 0.3
        bar.update(100, np.full(100, 0.003))
    low, high = bar.eta_range()
    assert low == pytest.approx(high) == pytest.approx(bar.eta_seconds())
    assert bar.line().endswith(f"ETA {eta_replay_duration(bar.eta_seconds())}")


def eta_replay_duration(seconds):
    from rocksweep.sweep.progress import duration_text

    return duration_text(seconds)


def test_a_rough_duration_says_under_a_second_rather_than_0_s():
    from rocksweep.sweep.sizing import hours

    assert [hours(s) for s in (0.2, 0.6, 30.0, 600.0, 9000.0)] == ["under 1 s", "1 s", "30 s", "10 min", "2.5 h"]
