"""rocksweep.analysis.attractors: coexisting attractors of one cell, their basin fractions and the identity rules.

The cells: A_h = 5 horizontal only, where the (1, 1) and (1, 3) orbits coexist (docs/model.md §7),
and (A_h, A_v) = (3, 2.3), the paper's Fig. 18, where period-8 and period-16 orbits and a chaotic
attractor coexist. The starts are seeded draws; how many of them land in each basin depends on
the draw and on the last bits of the integration near basin boundaries, so the tests check what
holds for any draw (every start accounted for, the fractions summing to 1, each orbit's mode and
its exponent in closed form) and that the orbits named coexist, not the counts."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import rocksweep
from rocksweep.analysis.attractors import (CLOUD_FACTOR, SAME_CYCLE_TOL, cloud_overlap, cycle_distance, same_cloud,
                                  same_cycle)
from rocksweep.regimes import REGIMES

OMEGA = 15.708
A_H_5 = dict(A_h=5.0, A_v=0.0, e=0.912, Omega=OMEGA)
FIG_18 = dict(A_h=3.0, A_v=2.3, e=0.912, Omega=OMEGA)
FIG_18_BOX = ((-0.01, 0.01), (-0.05, 0.05))   # 16 starts, seed 0: P16 x7, P8 x6, chaotic x3 (two clouds)
CHAOTIC = dict(A_h=4.0, A_v=2.8, e=0.912, Omega=OMEGA)


@pytest.fixture(scope="module")
def at_5():
    return rocksweep.attractors(n=25, seed=0, **A_H_5)   # the default box


@pytest.fixture(scope="module")
def fig_18():
    return rocksweep.attractors(n=16, seed=0, box=FIG_18_BOX, **FIG_18)


def _fractions_sum_to_one(result):
    total = sum(a.basin_fraction for a in result.attractors) + sum(o.fraction for o in result.outcomes)
    assert total == pytest.approx(1.0, abs=1e-12)
    assert sum(a.count for a in result.attractors) + sum(o.count for o in result.outcomes) == \
        len(result.initial_conditions)


def _ids_match_members(result):
    for a in result.attractors:
        assert np.array_equal(np.nonzero(result.attractor_id == a.id)[0], a.members)
    for o in result.outcomes:
        assert np.array_equal(np.nonzero(result.attractor_id == -REGIMES[o.regime])[0], o.members)


def test_the_1_1_and_1_3_orbits_coexist_at_A_h_5(at_5):
    p1, p3 = at_5.find("periodic", 1), at_5.find("periodic", 3)
    assert len(p1) == 1 and len(p3) == 1
    assert (p1[0].mode, p3[0].mode) == ("(1, 1)", "(1, 3)")
    assert p1[0].confirmed and p1[0].lyapunov == pytest.approx(-0.460578, abs=1e-5)   # nu ln e
    assert p1[0].lyapunov < p3[0].lyapunov < 0.0
    # whichever orbits the draw reaches: horizontal forcing, so symmetric (1, n) orbits with n odd,
    # two impacts per n cycles and complex multipliers, hence the exponent 2 ln e / (n T) exactly
    # (docs/model.md §6), each confirmed by Newton
    period = 2.0 * math.pi / OMEGA
    for a in at_5.attractors:
        assert a.regime == "periodic" and a.period % 2 == 1 and a.mode == f"(1, {a.period})", a.to_dict()
        assert a.confirmed and a.lyapunov == pytest.approx(2.0 * math.log(0.912) / (a.period * period), abs=1e-5)
    assert len({a.period for a in at_5.attractors}) == len(at_5.attractors)     # one attractor per orbit
    _fractions_sum_to_one(at_5)
    _ids_match_members(at_5)


def test_period_8_and_period_16_coexist_with_chaos_at_fig_18(fig_18):
    # (the chaos here is a long transient, REPRODUCTION.md "Coexisting attractors": its runs' windows
    # dwell on different arcs, and the cloud rule may split them; the periodic orbits are the answer)
    p8, p16, chaos = fig_18.find("periodic", 8), fig_18.find("periodic", 16), fig_18.find("chaotic")
    assert len(p8) == 1 and len(p16) == 1 and len(chaos) >= 1
    assert p8[0].mode == "(2, 8)"
    assert all(c.lyapunov > 0.3 and c.period == 0 for c in chaos)
    # every start that stayed up reached one of these: the two cycles or the chaos
    periodic = [a for a in fig_18.attractors if a.regime == "periodic"]
    assert {a.period for a in periodic} == {8, 16}
    assert all(a.confirmed and a.lyapunov < 0.0 for a in periodic)
    assert not fig_18.outcomes                     # starts within 0.01 of upright: none falls
    _fractions_sum_to_one(fig_18)
    _ids_match_members(fig_18)


def test_a_cycle_entered_at_different_phases_is_one_attractor(fig_18):
    """The runs that reached the period-8 orbit entered it at different phases (their window strobe
    sequences are the cycle rotated), and a period-16 cycle confirmed by Newton is the one the full
    protocol reads off its window: each is one attractor."""
    p8 = fig_18.find("periodic", 8)[0]
    sequences = []
    for i in p8.members:
        theta0, dtheta0 = fig_18.initial_conditions[i]
        c = rocksweep.classify_cell(theta0=theta0, dtheta0=dtheta0, **FIG_18)
        assert c.period == 8
        sequences.append(np.column_stack([c.strobe_theta[:8], c.strobe_dtheta[:8]]))
    rotated = [s for s in sequences[1:] if np.max(np.abs(s - sequences[0])) > 1e-2]
    assert rotated, "every run entered the cycle at the same phase: the test shows nothing"
    for s in rotated:
        assert same_cycle(s, sequences[0], OMEGA)
    # a cycle confirmed by Newton and the same cycle read off the full protocol's window are one
    # (a start whose orbit converges late is confirmed by Newton but not yet periodic in the window:
    # the first member whose window also reads period 16 is compared)
    p16 = fig_18.find("periodic", 16)[0]
    for member in p16.members:
        theta0, dtheta0 = fig_18.initial_conditions[member]
        window = rocksweep.classify_cell(rocksweep.ClassifySettings(early_stop=False), theta0=theta0,
                                         dtheta0=dtheta0, **FIG_18)
        if window.period == 16:
            break
    newton = rocksweep.classify_cell(theta0=theta0, dtheta0=dtheta0, **FIG_18)
    assert newton.orbit is not None and window.orbit is None and newton.period == window.period == 16
    assert same_cycle(newton.orbit.points, np.column_stack([window.strobe_theta[:16], window.strobe_dtheta[:16]]),
                      OMEGA)


def test_the_cycle_rule_takes_any_phase_and_nothing_farther_than_its_tolerance(fig_18):
    cycle = fig_18.find("periodic", 8)[0].points
    assert same_cycle(np.roll(cycle, 3, axis=0), cycle, OMEGA)
    assert same_cycle(cycle + 1e-9, cycle, OMEGA)                        # integration noise
    assert not same_cycle(cycle + np.array([10 * SAME_CYCLE_TOL, 0.0]), cycle, OMEGA)
    assert not same_cycle(cycle[:-1], cycle, OMEGA)                      # another period
    p16 = fig_18.find("periodic", 16)[0].points
    assert cycle_distance(cycle, p16, OMEGA) > 1e-2                     # distinct cycles are far apart


@pytest.fixture(scope="module")
def two_chaotic_runs():
    starts = [(0.0, 0.0), (0.05, -0.2)]
    clouds = []
    for theta0, dtheta0 in starts:
        c = rocksweep.classify_cell(theta0=theta0, dtheta0=dtheta0, **CHAOTIC)
        assert c.regime == "chaotic"
        clouds.append(np.column_stack([c.strobe_theta, c.strobe_dtheta]))
    return starts, clouds


def test_two_runs_of_one_chaotic_attractor_are_one(two_chaotic_runs):
    starts, (a, b) = two_chaotic_runs
    assert np.max(np.abs(a[:10] - b[:10])) > 0.1                         # different trajectories
    assert cloud_overlap(a, b, OMEGA) <= CLOUD_FACTOR
    result = rocksweep.attractors(initial_conditions=starts, **CHAOTIC)
    assert len(result.attractors) == 1 and result.attractors[0].count == 2
    assert result.attractors[0].regime == "chaotic" and result.attractors[0].basin_fraction == 1.0
    assert list(result.attractor_id) == [0, 0]


def test_the_cloud_rule_separates_a_cycle_a_shifted_cloud_and_another_cells_cloud(fig_18, two_chaotic_runs):
    _, (a, b) = two_chaotic_runs
    cycle = fig_18.find("periodic", 8)[0].points
    cloud = fig_18.find("chaotic")[0].points
    assert not same_cloud(cycle, cloud, OMEGA)
    assert not same_cloud(b + np.array([0.05, 0.0]), a, OMEGA)          # 0.8 of its spread in Theta
    assert not same_cloud(cloud, a, OMEGA)                              # the chaos of (3, 2.3) against (4, 2.8)
    assert same_cloud(a, b, OMEGA)


def test_falls_are_outcomes_with_their_own_fraction_and_a_negative_id():
    result = rocksweep.attractors(initial_conditions=[(1.2, 2.0), (0.0, 0.0), (0.5, -3.0)], **A_H_5)
    assert list(result.attractor_id) == [-REGIMES["overturned"], 0, -REGIMES["overturned"]]
    (fell,) = result.outcomes
    assert fell.regime == "overturned" and fell.count == 2 and fell.fraction == pytest.approx(2 / 3)
    assert result.attractors[0].period == 3            # from rest: the (1, 3) orbit
    _fractions_sum_to_one(result)
    assert result.fractions == {"A0": pytest.approx(1 / 3), "overturned": pytest.approx(2 / 3)}


def test_the_starts_are_seeded_and_inside_the_box():
    from rocksweep.starts import DEFAULT_BOX, initial_conditions_for

    first, box = initial_conditions_for(n=50, seed=7)
    again, _ = initial_conditions_for(n=50, seed=7)
    other, _ = initial_conditions_for(n=50, seed=8)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    assert box == DEFAULT_BOX
    (t_lo, t_hi), (d_lo, d_hi) = DEFAULT_BOX
    assert np.all((first[:, 0] >= t_lo) & (first[:, 0] <= t_hi) & (first[:, 1] >= d_lo) & (first[:, 1] <= d_hi))


def test_summary_and_json(fig_18):
    text = str(fig_18)
    assert f"{len(fig_18.attractors)} attractor(s)" in text and "(2, 8)" in text and "chaotic" in text
    assert text == fig_18.summary()
    out = json.loads(json.dumps(fig_18.to_dict()))
    assert len(out["attractor_id"]) == 16 and out["cell"]["A_v"] == 2.3 and out["seed"] == 0
    assert sorted(a["count"] for a in out["attractors"]) == sorted(a.count for a in fig_18.attractors)
    assert sum(a["count"] for a in out["attractors"]) == 16
    assert len(out["attractors"][1]["points"][0]) == 2


@pytest.mark.parametrize("kwargs, message", [
    (dict(n=0), "`n` must be an integer >= 1 (got 0)"),
    (dict(n=2.5), "`n` must be an integer >= 1 (got 2.5)"),
    (dict(box=(0.1, 0.5)), "`box` must be ((Theta0_min"),
    (dict(box=((0.1, -0.1), (-0.5, 0.5))), "min <= max"),
    (dict(initial_conditions=[(0.0, 0.0)], n=3), "either `initial_conditions` or `n`"),
    (dict(initial_conditions=[0.0, 0.1, 0.2]), "`initial_conditions` must be a sequence of (theta0, dtheta0) pairs"),
    (dict(initial_conditions=[(math.nan, 0.0)]), "`initial_conditions` must be finite"),
    (dict(theta0=0.1), "`theta0` is set by the initial conditions"),
    (dict(Omgea=15.0), "unknown cell parameter `Omgea`"),
    (dict(settings="fast"), "`settings` must be a rocksweep.ClassifySettings (got 'fast')"),
    (dict(e=1.5), "`e`"),
])
def test_errors_name_the_key_and_the_value(kwargs, message):
    with pytest.raises(ValueError) as raised:
        rocksweep.attractors(**{"A_h": 5.0, **kwargs})
    assert message in str(raised.value)


def test_rocksweep_attractors_is_the_function_and_loads_no_numba():
    code = ("import sys, rocksweep, rocksweep.analysis.attractors; "
            "print(callable(rocksweep.attractors), 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False"]


def test_a_cloud_over_a_longer_window_is_the_same_attractor_as_over_a_short_one():
    """The window extension gives an undecided chaotic run up to 16x the strobe points of a run
    decided over the plain window: the runs must still be grouped by what they visit, not set apart
    by how many points they have (each is compared by its last CLOUD_SAMPLE points)."""
    from rocksweep.analysis.attractors import CLOUD_SAMPLE, Run, group_runs

    x, y, points = 0.1, 0.1, []
    for _ in range(3000):  # the Henon attractor: one chaotic cloud
        x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
        points.append((x, y))
    points = np.array(points[500:])
    long_run = Run.from_record({"regime": "chaotic"}, points[:, 0], points[:, 1])
    short_run = Run.from_record({"regime": "chaotic"}, points[-CLOUD_SAMPLE:, 0], points[-CLOUD_SAMPLE:, 1])
    assert len(long_run.points) == CLOUD_SAMPLE
    found, _, ids = group_runs([short_run, long_run], Omega=1.0)
    assert len(found) == 1 and list(ids) == [0, 0]
