"""The paired equal-error ratio of ``benchmarks/work_precision.py``: which rows it times, how it
interpolates and how it pairs them, on a fake clock that each run advances by a set cost (no
timing is measured or asserted)."""
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import work_precision  # noqa: E402


def row(method, value, error, seconds, ok=True):
    return dict(method=method, value=value, error=error, seconds=seconds, impacts_ok=ok)


OURS = [row("ours", 1e-6, 1e-6, 1.0), row("ours", 1e-8, 1e-8, 2.0), row("ours", 1e-10, 1e-10, 4.0),
        row("ours", 1e-12, 3e-9, 5.0),                 # slower and worse than 1e-10: off the front
        row("ours", 1e-13, 1e-13, 9.0, ok=False)]      # a missed impact: never credited
THEIRS = [row("theirs", 1e-6, 1e-7, 1.5), row("theirs", 1e-9, 1e-11, 6.0)]


@pytest.mark.parametrize("target", [1e-6, 3e-7, 1e-8, 2e-9, 1e-10, 5e-11, 1e-12])
def test_the_bracket_is_what_cost_at_interpolates(target):
    bracket = work_precision.front_bracket(OURS, target)
    expected, how = work_precision.cost_at([(r["error"], r["seconds"]) for r in OURS if r["impacts_ok"]], target)
    if bracket is None:
        assert how == "unreachable"
        return
    cost = work_precision.cost_between(bracket, [r["seconds"] for r in bracket], target)
    assert cost == pytest.approx(expected, rel=1e-12)
    assert len(bracket) == (1 if how == "at most" else 2)
    assert all(r["value"] != 1e-12 and r["impacts_ok"] for r in bracket)


TIES = [row("a", 1, 1e-6, 1.0), row("a", 2, 1e-8, 2.0), row("a", 3, 1e-9, 2.0),    # equal seconds: the better
        row("a", 4, 1e-9, 3.0), row("a", 5, 1e-9, 2.5),                            # equal errors: the cheapest
        row("a", 6, 1e-11, 5.0)]


@pytest.mark.parametrize("target", [1e-7, 1e-9, 5e-10, 1e-10])
def test_ties_in_seconds_or_error_are_broken_as_the_front_breaks_them(target):
    bracket = work_precision.front_bracket(TIES, target)
    front = work_precision.pareto([(r["error"], r["seconds"]) for r in TIES])
    assert front == [(1e-6, 1.0), (1e-9, 2.0), (1e-11, 5.0)]
    points = [(r["error"], r["seconds"]) for r in bracket]
    assert len(points) == 2 and points[0] in front and front[front.index(points[0]) + 1] == points[1]
    assert [r["value"] for r in bracket] == ([1, 3] if target >= 1e-9 else [3, 6])
    expected, _ = work_precision.cost_at([(r["error"], r["seconds"]) for r in TIES], target)
    assert work_precision.cost_between(bracket, [r["seconds"] for r in bracket], target) == pytest.approx(expected)


@pytest.mark.parametrize("target,expected", [
    (1e-6, (1.0, "at most")),                       # the cheapest row is already there
    (1e-7, (2.0 ** 0.5, "interpolated")),           # halfway in log error from 1e-6 (1 s) to 1e-8 (2 s)
    (1e-9, (2.0 * 2.0 ** 0.5, "interpolated")),     # from 1e-8 (2 s) to 1e-10 (4 s): the 3e-9 row is off the front
    (1e-10, (4.0, "interpolated")),
    (1e-12, (None, "unreachable")),                 # only the run with a missed impact got there
])
def test_cost_at_reads_the_front_by_hand(target, expected):
    seconds, how = work_precision.cost_at([(r["error"], r["seconds"]) for r in OURS if r["impacts_ok"]], target)
    assert how == expected[1]
    assert seconds == (None if expected[0] is None else pytest.approx(expected[0], rel=1e-12))


def test_a_front_that_starts_below_the_target_bounds_the_cost_by_its_cheapest_row():
    assert work_precision.front_bracket(THEIRS, 1e-6) == [THEIRS[0]]
    assert work_precision.front_bracket(THEIRS, 1e-12) is None


class FakeClock:
    """CPU seconds that advance only when a run is called, by the run's cost; the machine's speed
    (a factor on every cost) changes between calls as ``speeds`` says, cycling, or by call index
    (``slow``: call number -> factor). ``log`` keeps the name of each run called, in order."""

    def __init__(self, speeds, slow=None):
        self.now, self.calls, self.speeds, self.slow, self.log = 0.0, 0, speeds, slow or {}, []

    def __call__(self):
        return self.now

    def run(self, cost, name=""):
        def call():
            factor = self.slow.get(self.calls, self.speeds[self.calls % len(self.speeds)])
            self.now += cost * factor
            self.calls += 1
            self.log.append(name)
        return call


def runs_for(clock, rows, scale):
    return {(r["method"], r["value"]): clock.run(r["seconds"] * scale, r["method"]) for r in rows}


def test_a_round_s_ratio_is_the_two_costs_interpolated_at_the_target():
    clock = FakeClock([1.0])
    runs = {**runs_for(clock, OURS, 1.0), **runs_for(clock, THEIRS, 1.0)}
    target = 1e-9
    paired = work_precision.paired_equal_error(OURS, THEIRS, runs, target, rounds=4, clock=clock, min_seconds=0.0)
    # ours between 1e-8 (2 s) and 1e-10 (4 s) at 1e-9: the geometric mean 2 sqrt(2); theirs between
    # 1e-7 (1.5 s) and 1e-11 (6 s) at a quarter of the log distance: 1.5 * 4^(1/2)
    ours, theirs = 2.0 * math.sqrt(2.0), 1.5 * 4.0 ** 0.5
    assert paired["speedup"] == pytest.approx(theirs / ours, rel=1e-12)
    assert paired["rounds"] == 4
    assert paired["settings"] == [1e-8, 1e-10] and paired["heyoka_settings"] == [1e-6, 1e-9]


def test_a_machine_that_slows_down_for_a_while_does_not_move_the_median_of_the_rounds():
    # every fourth call runs at half speed: a round whose ours or theirs is hit has a ratio off by 2x
    # one way or the other; the median of the rounds is the true ratio, as long as most rounds are clean
    clean = FakeClock([1.0])
    runs = {**runs_for(clean, OURS, 1.0), **runs_for(clean, THEIRS, 2.0)}
    truth = work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-8, rounds=5, clock=clean, min_seconds=0.0)
    # at 1e-8 ours is its 1e-8 row (2 s, the end of the bracket from 1e-6); theirs, twice as costly
    # here, a quarter of the log distance from 1e-7 (3 s) to 1e-11 (12 s): 3 * 4^(1/4)
    assert truth["speedup"] == pytest.approx(3.0 * 4.0 ** 0.25 / 2.0, rel=1e-12)
    slow = FakeClock([1.0] * 15 + [2.0])
    runs = {**runs_for(slow, OURS, 1.0), **runs_for(slow, THEIRS, 2.0)}
    hit = work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-8, rounds=9, clock=slow, min_seconds=0.0)
    assert slow.calls == 9 * 4                               # two of the nine rounds had a slow call
    assert hit["speedup"] == pytest.approx(truth["speedup"], rel=1e-12)


def test_the_two_sides_take_turns_at_going_first():
    clock = FakeClock([1.0])
    runs = {**runs_for(clock, OURS, 1.0), **runs_for(clock, THEIRS, 1.0)}
    work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-9, rounds=4, clock=clock, min_seconds=0.0)
    ours, theirs = ["ours"] * 2, ["theirs"] * 2
    assert clock.log == ours + theirs + theirs + ours + ours + theirs + theirs + ours


def test_the_median_of_the_rounds_is_taken_not_the_first_or_the_largest():
    # four calls a round (ours' two rows, theirs' two; the order alternating): the first call of
    # round 0 (ours) and the third of round 2 (theirs) run at half speed, so that round 0's ratio is
    # too small and round 2's too large; the other three rounds are clean
    clean = FakeClock([1.0])
    runs = {**runs_for(clean, OURS, 1.0), **runs_for(clean, THEIRS, 1.0)}
    truth = work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-9, rounds=1, clock=clean, min_seconds=0.0)
    hit = FakeClock([1.0], slow={0: 2.0, 10: 2.0})
    runs = {**runs_for(hit, OURS, 1.0), **runs_for(hit, THEIRS, 1.0)}
    paired = work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-9, rounds=5, clock=hit, min_seconds=0.0)
    assert hit.log[0] == "ours" and hit.log[10] == "theirs"
    assert paired["speedup"] == pytest.approx(truth["speedup"], rel=1e-12)


def test_add_paired_ratios_times_each_case_s_own_runs_at_its_horizon(monkeypatch):
    clock = FakeClock([1.0])
    called = []

    def fake_contenders(settings):
        out = []
        for method, scale in (("rocksweep taylor", 1.0), ("heyoka", 3.0)):
            for value in (1e-8, 1e-10):
                def run(case, horizon, m=method, v=value, k=scale):
                    called.append((case.name, horizon, m, v))
                    clock.run(k * v ** -0.1)()
                out.append((method, f"tol={value:.0e}", value, run, "kernel"))
        return out

    monkeypatch.setattr(work_precision, "contenders", fake_contenders)

    class FakeCase:
        def __init__(self, name, horizon, quick_horizon):
            self.name, self.horizon, self.quick_horizon = name, horizon, quick_horizon

    cases = [FakeCase("one", 8.0, 4.0), FakeCase("two", 20.0, 10.0)]
    rows = [dict(case=c.name, method=m, value=v, error=v * (0.5 if m == "heyoka" else 0.1),
                 seconds=(3.0 if m == "heyoka" else 1.0) * v ** -0.1, impacts_ok=True)
            for c in cases for m in ("rocksweep taylor", "heyoka") for v in (1e-8, 1e-10)]
    level = {"level": "1e-10", "error": 1e-10, "vs_heyoka": {"rocksweep taylor": {"kind": "="}}}
    paper_level = {"level": "paper's own error", "error": 1e-10, "vs_heyoka": {"rocksweep taylor": {"kind": "="}}}
    summary = {c.name: {"levels": [dict(level, vs_heyoka={"rocksweep taylor": {"kind": "="}}),
                                   dict(paper_level, vs_heyoka={"rocksweep taylor": {"kind": "="}})]}
               for c in cases}
    work_precision.add_paired_ratios(summary, rows, cases, {}, False, 3, clock=clock)
    assert {(name, horizon) for name, horizon, _, _ in called} == {("one", 8.0), ("two", 20.0)}
    for c in cases:
        at_level, at_paper = summary[c.name]["levels"]
        paired = at_level["vs_heyoka"]["rocksweep taylor"]["paired"]
        assert paired["rounds"] == 3 and paired["kind"] == "="
        # ours at 1e-10: halfway (in log error) between its rows of errors 1e-9 and 1e-11, costs
        # 10^0.8 and 10; theirs (errors 5e-9, 5e-11, three times those costs) at ln(50)/ln(100) of the way
        ours = math.sqrt(10.0 ** 0.8 * 10.0)
        x = math.log(50.0) / math.log(100.0)
        theirs = 3.0 * 10.0 ** 0.8 * (10.0 / 10.0 ** 0.8) ** x
        assert paired["speedup"] == pytest.approx(theirs / ours, rel=1e-12)
        assert "paired" not in at_paper["vs_heyoka"]["rocksweep taylor"]     # not one of heyoka's levels
    quick = []
    monkeypatch.setattr(work_precision, "contenders", lambda settings: [
        (m, "", v, lambda case, horizon: (quick.append((case.name, horizon)), clock.run(1.0)()), "kernel")
        for m in ("rocksweep taylor", "heyoka") for v in (1e-8, 1e-10)])
    work_precision.add_paired_ratios(summary, rows, cases, {}, True, 1, clock=clock)
    assert set(quick) == {("one", 4.0), ("two", 10.0)}                    # --quick: the quick horizons


def test_each_timing_repeats_a_short_run_up_to_the_minimum_and_divides_by_its_repeats():
    clock = FakeClock([1.0])
    counts = {}

    def counting(key, cost):
        inner = clock.run(cost)

        def call():
            counts[key] = counts.get(key, 0) + 1
            inner()
        return call

    ours = [row("ours", 1e-8, 1e-8, 0.001)]
    theirs = [row("theirs", 1e-8, 1e-9, 0.004)]
    runs = {("ours", 1e-8): counting("ours", 0.001), ("theirs", 1e-8): counting("theirs", 0.004)}
    paired = work_precision.paired_equal_error(ours, theirs, runs, 1e-8, rounds=2, clock=clock, min_seconds=0.01)
    assert counts == {"ours": 2 * 10, "theirs": 2 * 3}      # ceil(0.01 / 0.001), ceil(0.01 / 0.004)
    assert paired["speedup"] == pytest.approx(4.0, rel=1e-12)


def test_nothing_is_timed_where_either_front_misses_the_target():
    clock = FakeClock([1.0])
    runs = {**runs_for(clock, OURS, 1.0), **runs_for(clock, THEIRS, 1.0)}
    assert work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-12, rounds=3, clock=clock) is None
    assert work_precision.paired_equal_error(OURS, THEIRS, runs, 1e-8, rounds=0, clock=clock) is None
    assert clock.calls == 0
