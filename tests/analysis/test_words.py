"""What a reader is shown is words, not codes: regime names, bifurcation kinds and branch ends are
printed and drawn without underscores ("period drop", "quasi-periodic"), while the codes stay the
keys of atlases, branch files, job files and the atlas accessor."""
import dataclasses
from types import SimpleNamespace

import pytest

from rocksweep.analysis.branch import ENDS, KINDS, in_words
from rocksweep.regimes import REGIMES, regime_words


def test_every_code_has_words_without_underscores():
    for code in list(ENDS) + list(KINDS) + list(REGIMES):
        words = in_words(code) if code not in REGIMES else regime_words(code)
        assert "_" not in words, (code, words)
    assert in_words("period_drop") == "period drop" and regime_words("quasi_periodic") == "quasi-periodic"
    # the codes themselves are the files' values: unchanged
    assert "period_drop" in ENDS and "quasi_periodic" in REGIMES


@pytest.fixture(scope="module")
def short_branch():
    from rocksweep.analysis.continuation import continuation

    return continuation("A_v", 0.3, A_h=3.0, e=0.912, max_points=6)


def test_a_branch_says_its_end_and_bifurcations_in_words(short_branch):
    from rocksweep.analysis.branch import Bifurcation

    dropped = dataclasses.replace(short_branch, end="period_drop", end_reason="the orbit's period falls to 1")
    text = dropped.summary()
    assert "ends (period drop): the orbit's period falls to 1" in text and "period_drop" not in text
    doubling = Bifurcation(kind="period_doubling", value=1.65, theta=0.0, dtheta=0.0,
                           multipliers=short_branch.multipliers[0], precision=1e-12, index=0, period=1)
    assert str(doubling).startswith("period doubling at 1.65")
    ds = dropped.to_dataset()
    assert ds.attrs["end"] == "period_drop"   # the file keeps the code


def test_the_branch_figure_names_the_end_in_words(short_branch):
    from rocksweep.plot.branches import plot_branches

    dropped = dataclasses.replace(short_branch, end="period_drop", end_reason="merges")
    figure = plot_branches([dropped.to_dataset()], None)
    texts = [t.get_text() for t in figure.axes[0].texts]
    assert "period drop" in texts and "period_drop" not in texts


def test_rocksweep_cell_and_status_print_regimes_in_words(tmp_path):
    from rocksweep.cli.main import regime_text

    assert regime_text(SimpleNamespace(regime="quasi_periodic")) == "quasi-periodic"
    from rocksweep.cli.status import atlas_status
    from rocksweep.sweep import engine as sweep
    from rocksweep.jobspec import parse_job

    from sweep_jobs import TINY

    import h5py

    out = tmp_path / "tiny.nc"
    sweep.run(parse_job(TINY), out=out, comm=None, progress=False)
    with h5py.File(out, "r+", locking=False) as h5:   # one cell quasi-periodic, whatever the tiny job gave
        regime = h5["regime"][...]
        regime.flat[0] = REGIMES["quasi_periodic"]
        h5["regime"][...] = regime
    line = next(x for x in atlas_status(out).splitlines() if x.startswith("regimes of the cells done"))
    assert "quasi-periodic" in line and "_" not in line
