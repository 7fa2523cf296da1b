"""``rocksweep continue``, the branch file, the branch plot, seeds from an atlas cell, and the
switch onto the period-doubled branch."""
from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from rocksweep.analysis.continuation import SeedError, continuation, seed_from_atlas, switch_at_period_doubling
from rocksweep.atlas.branches import open_branch, write_branch
from rocksweep.atlas.writer import open_atlas
from rocksweep.cli.main import main

FIG13 = dict(A_h=3.0, e=0.912)


@pytest.fixture(scope="module")
def period_one():
    return continuation("A_v", 2.3, **FIG13, max_points=300)


def test_the_period_two_branch_is_born_at_the_doubling_and_doubles_again(period_one):
    pd = period_one.bifurcations[0]
    doubled = switch_at_period_doubling(period_one, pd, 2.3)
    assert doubled.period == 2 and doubled.end == "stop"
    # supercritical: the period-2 orbits exist past the doubling and are stable there
    assert doubled.value[0] > pd.value and doubled.stable[0]
    # its two strobe points close on the period-1 point towards the doubling (a square-root pitchfork)
    gap = np.abs(doubled.strobe_theta[0, 0] - doubled.strobe_theta[0, 1])
    assert gap < 0.05 and gap > 0.0
    x = np.array([doubled.strobe_theta[0, 0], doubled.strobe_dtheta[0, 0]])
    assert np.hypot(*(x - [pd.theta, pd.dtheta])) < 0.02
    assert [b.kind for b in doubled.bifurcations][:1] == ["period_doubling"]
    assert doubled.bifurcations[0].value > pd.value
    assert doubled.bifurcations[0].multipliers[0].real == pytest.approx(-1.0, abs=1e-7)


def test_switching_needs_a_period_doubling(period_one):
    fake = period_one.bifurcations[0]
    other = type(fake)(**{**fake.__dict__, "kind": "fold"})
    with pytest.raises(ValueError, match="must be a period_doubling"):
        switch_at_period_doubling(period_one, other, 2.3)


def test_the_branch_file_round_trips(period_one, tmp_path):
    path = write_branch(period_one.to_dataset(), tmp_path / "b.nc")
    with open_branch(path) as ds:
        assert ds.attrs["param"] == "A_v" and ds.sizes["point"] == len(period_one)
        np.testing.assert_array_equal(ds["A_v"].values, period_one.value)
        assert str(ds["bifurcation_kind"].values[0]) == "period_doubling"
    (tmp_path / "not.nc").write_text("no")
    with pytest.raises(Exception, match="not a readable netCDF file"):
        open_branch(tmp_path / "not.nc")


def test_a_seed_from_an_atlas_cell_follows_its_stored_orbit(tmp_path):
    atlas = tmp_path / "atlas.nc"
    assert main(["bifurcation", "--param", "A_v", "--start", "1.0", "--stop", "1.2", "--step", "0.1", "--A_h", "3",
                 "--e", "0.912", "--out", str(atlas), "--quiet"]) == 0
    with open_atlas(atlas) as ds:
        seed = seed_from_atlas(ds, A_v=1.1)
        stored = float(ds["periodic_theta"].sel(A_v=1.1, method="nearest"))
        with pytest.raises(ValueError, match="missing A_v"):
            seed_from_atlas(ds)
    assert seed["period"] == 1 and seed["A_v"] == pytest.approx(1.1)
    branch = continuation("A_v", 1.2, **seed)
    assert branch.theta[0] == pytest.approx(stored, abs=1e-9)


def test_rocksweep_continue_writes_branches_and_a_figure(tmp_path, capsys):
    out, figure = tmp_path / "fig13.nc", tmp_path / "fig13.png"
    code = main(["continue", "--param", "A_v", "--stop", "2.0", "--A_h", "3", "--e", "0.912", "--out", str(out),
                 "--plot", str(figure), "--period_doublings", "1"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "period doubling at 1.6536652" in printed and "period-2 branch" in printed
    assert figure.stat().st_size > 10_000
    with xr.open_dataset(tmp_path / "fig13_period2.nc", engine="h5netcdf") as ds:
        assert ds.attrs["period"] == 2 and ds.sizes["cycle"] == 2


def test_rocksweep_continue_exits_1_when_the_budget_runs_out(tmp_path, capsys):
    assert main(["continue", "--param", "A_v", "--stop", "2.0", "--A_h", "3", "--e", "0.912", "--max_points", "3"]) == 1
    assert "goes on" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--param", "e", "--stop", "1.5", "--A_h", "3"], "`stop` for e must be a number in [0, 1] (got stop=1.5)"),
    (["--param", "A_h", "--stop", "4", "--A_h", "0.5", "--Omega", "3"], "reaches no periodic orbit"),
])
def test_rocksweep_continue_refuses_in_one_line(argv, words, capsys):
    assert main(["continue"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert words in err[-1] and err[-1].startswith("rocksweep continue: error:")


def test_the_fig13_cascade_doubles_with_feigenbaum_ratios_and_brute_force_agrees():
    """Five doublings followed one into the next; each period is what a run from rest settles on
    between two located doublings, and the ratios of successive intervals approach 4.669."""
    from rocksweep.analysis.classify import classify_cell

    chain = [continuation("A_v", 2.24, **FIG13)]
    while len(chain) < 6:
        doublings = [b for b in chain[-1].bifurcations if b.kind == "period_doubling"]
        assert doublings, chain[-1].summary()
        chain.append(switch_at_period_doubling(chain[-1], doublings[0], 2.24))
    values = [next(b.value for b in c.bifurcations if b.kind == "period_doubling") for c in chain[:5]]
    assert all(b > a for a, b in zip(values, values[1:]))
    for branch, (low, high) in zip(chain[1:5], zip(values, values[1:])):
        # started 1e-4 off the branch's orbit (from rest, A_v = 2.21 reaches a coexisting period-6 orbit)
        i = int(np.argmin(np.abs(branch.value - 0.5 * (low + high))))
        cell = classify_cell(A_v=float(branch.value[i]), theta0=float(branch.theta[i]) + 1e-4,
                             dtheta0=float(branch.dtheta[i]), **FIG13)
        assert (cell.regime, cell.period) == ("periodic", branch.period), (low, high, cell.reason)
        assert cell.periodic_theta == pytest.approx(float(branch.theta[i]), abs=1e-8) or \
            np.min(np.abs(branch.strobe_theta[i] - cell.periodic_theta)) < 1e-8
    gaps = np.diff(values)
    ratios = gaps[:-1] / gaps[1:]
    assert ratios[-1] == pytest.approx(4.669, rel=0.1), ratios


def test_a_period_doubling_curve_agrees_with_the_branch_at_each_value(period_one):
    from rocksweep.analysis.bifurcation_curves import bifurcation_curve

    point = (float(period_one.theta[0]), float(period_one.dtheta[0]))
    curve = bifurcation_curve("period_doubling", "A_v", 0.0, 3.0, "A_h", [3.0, 3.5, 2.5], point=point, period=1, e=0.912)
    assert curve.values[0] == pytest.approx(period_one.bifurcations[0].value, abs=1e-9)
    assert curve.values[2] < curve.values[0] < curve.values[1]     # later with more horizontal forcing
    direct = continuation("A_v", 3.0, A_h=3.5, e=0.912)
    assert curve.values[1] == pytest.approx(direct.bifurcations[0].value, abs=1e-8)
    ds = curve.to_dataset()
    assert ds.attrs["kind"] == "period_doubling" and list(ds["A_h"].values) == [3.0, 3.5, 2.5]
    with pytest.raises(ValueError, match="`kind` must be one of"):
        bifurcation_curve("crisis", "A_v", 0.0, 3.0, "A_h", [3.0], point=point, period=1, e=0.912)


def test_the_plots_draw_branches_and_curves_and_refuse_mixed_parameters(period_one, tmp_path):
    from rocksweep.plot.branches import plot_bifurcation_curves, plot_branches

    ds = period_one.to_dataset()
    assert plot_branches([ds], tmp_path / "b.png").stat().st_size > 10_000
    other = continuation("A_h", 3.2, A_h=3.0, e=0.912, max_points=20).to_dataset()
    with pytest.raises(ValueError, match="same parameter"):
        plot_branches([ds, other], tmp_path / "c.png")
    from rocksweep.analysis.bifurcation_curves import BifurcationCurve

    curve = BifurcationCurve("period_doubling", "A_v", "A_h", 1, np.array([2.0, 3.0]), np.array([0.84, 1.65]),
                             np.array([1e-12, 1e-12]), ["located", "located"], {})
    assert plot_bifurcation_curves([curve.to_dataset()], tmp_path / "d.png").stat().st_size > 10_000


def test_the_cost_benchmark_runs_quick(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "continuation_cost.py"
    done = subprocess.run([sys.executable, str(script), "--quick", "--out", str(tmp_path)], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    results = json.loads((tmp_path / "continuation_cost_quick.json").read_text())
    assert {r["difference"] for r in results["branch_cost"]} == {"central", "forward"}
    assert all(r["points"] == 100 for r in results["branch_cost"])
    central = [r["central"] for r in results["derivative_accuracy"] if r["step"] == 1e-5]
    assert central and central[0] < 1e-8


def test_rocksweep_plot_draws_branch_files_over_a_one_axis_atlas(tmp_path, capsys):
    atlas, branch, figure = tmp_path / "atlas.nc", tmp_path / "branch.nc", tmp_path / "over.png"
    assert main(["bifurcation", "--param", "A_v", "--start", "1.5", "--stop", "1.8", "--step", "0.1", "--A_h", "3",
                 "--e", "0.912", "--out", str(atlas), "--quiet"]) == 0
    assert main(["continue", "--param", "A_v", "--stop", "1.8", "--A_h", "3", "--e", "0.912", "--A_v", "1.5",
                 "--out", str(branch)]) == 0
    assert main(["plot", str(atlas), "--branch", str(branch), "--out", str(figure)]) == 0
    assert figure.stat().st_size > 10_000
    capsys.readouterr()
    assert main(["plot", str(atlas), "--branch", str(tmp_path / "none.nc")]) == 2
    assert "none.nc: no such file" in capsys.readouterr().err


def test_every_option_of_continue_states_its_default(capsys):
    with pytest.raises(SystemExit):
        main(["continue", "--help"])
    text = capsys.readouterr().out.split("options:", 1)[1]
    blocks, current = [], []
    for line in text.splitlines():
        if line.startswith("  -") and current:
            blocks.append(" ".join(current))
            current = []
        if line.strip():
            current.append(line.strip())
    blocks.append(" ".join(current))
    for block in blocks:
        if not block.startswith("-h, --help"):
            assert "default" in block or "required" in block, block
