"""Continuation on the paper's block: brute force, round trips, refinement of located points, the
ends of branches, and the one-line refusals of bad seeds and inputs."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rocksweep.analysis.classify import classify_cell
from rocksweep.analysis.continuation import SeedError, continuation
from rocksweep.cell import simulate

# the paper's Fig. 13 cell: A_h = 3, e = 0.912, Omega = 15.708, the (1, 1) orbit followed in A_v
FIG13 = dict(A_h=3.0, e=0.912)


@pytest.fixture(scope="module")
def fig13_branch():
    return continuation("A_v", 2.0, **FIG13, max_points=400)


@pytest.fixture(scope="module")
def omega3_branch():
    """The (1, 1) orbit at Omega = 3 reached from rest at A_h = 1.5, followed up in A_h."""
    return continuation("A_h", 7.0, A_h=1.5, Omega=3.0, max_points=400)


def test_a_period_doubling_on_the_fig13_branch_is_where_neighbouring_cells_change_period(fig13_branch):
    kinds = [b.kind for b in fig13_branch.bifurcations]
    assert kinds == ["period_doubling"], fig13_branch.summary()
    pd = fig13_branch.bifurcations[0]
    assert pd.multipliers[0].real == pytest.approx(-1.0, abs=1e-7)
    assert fig13_branch.end == "stop" and fig13_branch.complete
    below = classify_cell(A_v=pd.value - 0.01, **FIG13)
    above = classify_cell(A_v=pd.value + 0.01, **FIG13)
    assert (below.regime, below.period) == ("periodic", 1)
    assert (above.regime, above.period) == ("periodic", 2)
    # the cell below converges to the branch's orbit
    i = int(np.argmin(np.abs(fig13_branch.value - (pd.value - 0.01))))
    again = continuation("A_v", pd.value - 0.01, point=(fig13_branch.theta[i], fig13_branch.dtheta[i]), period=1,
                         A_v=float(fig13_branch.value[i]), **FIG13)
    assert below.periodic_theta == pytest.approx(again.theta[-1], abs=1e-8)
    assert below.periodic_dtheta == pytest.approx(again.dtheta[-1], abs=1e-7)


def test_the_period_doubling_is_located_to_1e_8_by_refinement():
    """The same point from another start and at a hundred times tighter tolerances."""
    values = []
    for rtol, start in ((1e-10, 1.5), (1e-12, 1.5), (1e-10, 1.2)):
        seed = continuation("A_v", start, **FIG13, max_points=200)
        branch = continuation("A_v", 1.8, point=(seed.theta[-1], seed.dtheta[-1]), period=1, A_v=start, rtol=rtol,
                              atol=rtol * 1e-2, **FIG13)
        assert [b.kind for b in branch.bifurcations] == ["period_doubling"]
        values.append(branch.bifurcations[0].value)
    assert max(values) - min(values) < 1e-8, values


def test_a_stable_orbit_on_the_branch_attracts_a_perturbed_start(omega3_branch):
    """Brute force: beyond where a start from rest reaches it (A_h ~ 1.75), the orbit is still stable,
    and a run started 1e-3 off it converges to the branch's point."""
    assert omega3_branch.bifurcations[0].kind == "branch_point"
    for A_h in (2.5, 4.0, 5.5):
        i = int(np.argmin(np.abs(omega3_branch.value - A_h)))
        assert omega3_branch.stable[i]
        value, x = float(omega3_branch.value[i]), (omega3_branch.theta[i], omega3_branch.dtheta[i])
        run = simulate(A_h=value, Omega=3.0, theta0=x[0] + 1e-3, dtheta0=x[1], t_end=2 * math.pi / 3 * 300)
        assert run.strobe_theta[-1] == pytest.approx(x[0], abs=1e-9)
        assert run.strobe_dtheta[-1] == pytest.approx(x[1], abs=1e-8)


def test_past_the_branch_point_a_perturbed_start_leaves_the_orbit(omega3_branch):
    bp = omega3_branch.bifurcations[0]
    i = int(np.searchsorted(omega3_branch.value, bp.value + 0.3))
    assert not omega3_branch.stable[i]
    x = (omega3_branch.theta[i], omega3_branch.dtheta[i])
    run = simulate(A_h=float(omega3_branch.value[i]), Omega=3.0, theta0=x[0] + 1e-6, dtheta0=x[1], t_end=300.0)
    assert abs(run.strobe_theta[-1] - x[0]) > 1e-3


def test_continuing_back_from_the_end_returns_to_the_seed(omega3_branch):
    back = continuation("A_h", 1.5, point=(omega3_branch.theta[-1], omega3_branch.dtheta[-1]), period=1,
                        A_h=float(omega3_branch.value[-1]), Omega=3.0, max_points=400)
    assert back.end == "stop" and back.value[-1] == 1.5
    assert back.theta[-1] == pytest.approx(omega3_branch.theta[0], abs=1e-9)
    assert back.dtheta[-1] == pytest.approx(omega3_branch.dtheta[0], abs=1e-9)
    assert [b.kind for b in back.bifurcations] == ["branch_point"]
    assert back.bifurcations[0].value == pytest.approx(omega3_branch.bifurcations[0].value, abs=1e-8)


def test_a_branch_that_runs_into_lift_off_ends_there_and_says_so():
    branch = continuation("A_v", 3.9, **FIG13, max_points=1000)
    assert branch.end in ("lift_off", "grazing", "overturn", "stop"), branch.summary()
    if branch.end == "stop":
        pytest.fail(f"expected an end before A_v = 3.9: {branch.summary()}")
    assert branch.end_reason and branch.complete
    assert branch.end_precision < 1e-8


def test_the_budget_of_points_ends_a_branch_marked_incomplete():
    branch = continuation("A_v", 2.0, **FIG13, max_points=5)
    assert len(branch) == 5 and branch.end == "max_points" and not branch.complete
    assert "goes on" in branch.end_reason


@pytest.mark.parametrize("cell, words", [
    (dict(A_h=0.5, Omega=3.0), "rest"),
    (dict(A_h=30.0, Omega=3.0), "invalid"),
    (dict(A_h=3.0, A_v=2.4, e=0.912), "chaotic"),
])
def test_a_seed_that_reaches_no_orbit_says_what_it_reached(cell, words):
    with pytest.raises(SeedError, match=words) as caught:
        continuation("A_h", cell["A_h"] + 1.0, **cell)
    assert "\n" not in str(caught.value) and "theta0=0.0" in str(caught.value)


def test_newton_from_a_point_far_from_any_orbit_fails_in_one_line():
    with pytest.raises(SeedError, match="Newton on P\\^1") as caught:
        continuation("A_h", 3.0, point=(0.9, -3.0), period=1, A_h=1.5, Omega=3.0)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("param, stop, cell, words", [
    ("B", 1.0, dict(A_h=1.5), "`param` must be one of"),
    ("e", 1.5, dict(A_h=1.5), "`stop` for e must be a number in \\[0, 1\\] \\(got stop=1.5\\)"),
    ("A_h", 1.5, dict(A_h=1.5), "`stop` must differ from the start A_h=1.5"),
    ("A_h", math.nan, dict(A_h=1.5), "`stop` for A_h must be"),
    ("A_h", 2.0, dict(A_h=1.5, psi=2.0), "`psi` must be an angle"),
    ("Omega_v", 2.0, dict(A_h=1.5, A_v=1.0), "continuation in `Omega_v`"),
    ("A_h", 2.0, dict(A_h=1.5, A_v=1.0, Omega_v=1.234), "`Omega_v` / `Omega` must be an integer"),
])
def test_bad_inputs_are_refused_naming_the_key_and_value(param, stop, cell, words):
    with pytest.raises(ValueError, match=words):
        continuation(param, stop, point=(0.0, 1.0), period=1, **cell)


def test_a_point_with_no_period_is_refused():
    with pytest.raises(ValueError, match="`period` must be an integer >= 1"):
        continuation("A_h", 2.0, point=(0.0, 1.0), A_h=1.5)


def test_the_dataset_holds_the_branch_and_its_bifurcations(fig13_branch):
    ds = fig13_branch.to_dataset()
    assert ds.sizes["point"] == len(fig13_branch) and ds.sizes["bifurcation"] == 1
    assert str(ds["bifurcation_kind"].values[0]) == "period_doubling"
    assert ds["A_v"].attrs["units"] == "1" and ds["theta"].attrs["long_name"]
    assert ds.attrs["end"] == "stop" and ds.attrs["complete"] == 1 and ds.attrs["param"] == "A_v"
    i = int(ds["bifurcation_point"].values[0])
    assert str(ds["located"].values[i]) == "period_doubling"
    assert float(ds["A_v"].values[i]) == fig13_branch.bifurcations[0].value


def test_the_unstable_orbit_past_the_fold_ends_where_a_near_miss_grazes_the_base():
    """Omega = 3: down from A_h = 1.5 the (1, 1) orbit folds at A_h = 0.108 and comes back unstable;
    that orbit's near miss (a turn towards the base that does not reach it) closes on Theta = 0."""
    branch = continuation("A_h", 0.01, A_h=1.5, Omega=3.0, max_points=1000)
    assert [b.kind for b in branch.bifurcations] == ["fold"]
    assert branch.end == "grazing" and "near miss" in branch.end_reason, branch.summary()
    assert branch.min_turning_height[-1] < 1e-5 and branch.end_precision < 1e-8
    assert not branch.stable[branch.bifurcations[0].index + 1:].any()
    # where the strobe fell near an impact the section was moved off it
    assert np.any(branch.section_phase != 0.0)


def test_without_damping_the_map_keeps_areas_and_no_orbit_attracts_or_reports_a_neimark_sacker():
    """e = 1: det M = 1 on every orbit (model.md §7: no attracting periodic orbit), so the
    Neimark-Sacker test function is identically zero and its sign is noise."""
    branch = continuation("A_h", 3.0, point=(0.0395, 0.83), period=1, A_h=1.5, Omega=3.0, e=1.0, max_points=300)
    det = (branch.multipliers[:, 0] * branch.multipliers[:, 1]).real
    assert det == pytest.approx(1.0, abs=1e-9)
    assert not branch.stable.any()
    assert "neimark_sacker" not in [b.kind for b in branch.bifurcations]
