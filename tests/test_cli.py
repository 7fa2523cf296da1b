"""The single-cell command: summary, --json with the result's fields, --plot writing the three panels."""
import json
import math

import pytest

from rocksweep.cli import main


def test_cell_json_holds_the_result_fields(capsys):
    assert main(["cell", "--A_h", "3", "--A_v", "0", "--e", "0.912", "--t-end", "40", "--transient", "30",
                 "--lyapunov", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("state", "status", "t_eval", "theta", "dtheta", "impact_times", "impact_velocities",
                "strobe_times", "strobe_theta", "strobe_dtheta", "t_overturn", "t_unstable", "max_abs_theta",
                "min_normal_force", "mu_required", "lyapunov", "lyapunov_stderr", "n_steps", "n_rhs"):
        assert key in out, key
    assert out["state"] == "rocking" and out["n_impacts"] == len(out["impact_times"]) > 0
    assert out["t_overturn"] is None  # NaN becomes null: the output is strict JSON
    assert out["lyapunov"] < 0.0
    assert all(t >= 30.0 - 1e-9 for t in out["strobe_times"])
    assert len(out["t_eval"]) == len(out["theta"]) > 0


def test_cell_summary_and_plot(tmp_path, capsys):
    png = tmp_path / "cell.png"
    assert main(["cell", "--A_h", "3", "--A_v", "2.3", "--t-end", "20", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "state rocking" in text and f"figure: {png}" in text
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cell_bad_parameter_is_an_error_naming_it(capsys):
    assert main(["cell", "--e", "1.5", "--t-end", "10"]) == 2
    assert "`e`" in capsys.readouterr().err


@pytest.mark.parametrize("psi", [None, math.atan(0.2)])
def test_cell_psi_defaults_to_the_paper_block(psi, capsys):
    args = ["cell", "--A_h", "3", "--t-end", "5", "--json"] + ([] if psi is None else ["--psi", str(psi)])
    main(args)
    out = json.loads(capsys.readouterr().out)
    assert out["parameters"]["psi"] == pytest.approx(math.atan(0.25) if psi is None else psi)
