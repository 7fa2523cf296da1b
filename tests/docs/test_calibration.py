"""docs/calibration.md against the code and the record of scripts/calibration.py: every threshold
the page names has the value the code uses, the numbers it quotes are those of the recorded run
(benchmarks/results/calibration.json, formatted as the command prints them), and the command runs."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rocksweep.analysis import attractors, indicators, periodic
from rocksweep.settings import ClassifySettings

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "calibration.md"
RECORD = ROOT / "benchmarks" / "results" / "calibration.json"
SCRIPT = ROOT / "scripts" / "calibration.py"


@pytest.fixture(scope="module")
def doc() -> str:
    return DOC.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def record() -> dict:
    return json.loads(RECORD.read_text(encoding="utf-8"))


def code_value(name: str) -> float:
    settings = ClassifySettings()
    if hasattr(settings, name):
        return float(getattr(settings, name))
    for module in (attractors, periodic, indicators):
        if hasattr(module, name):
            return float(getattr(module, name))
    raise AssertionError(f"docs/calibration.md names `{name}`, which is no setting or constant of the code")


def test_every_threshold_in_the_headings_has_the_codes_value(doc):
    headings = re.findall(r"^## .*$", doc, flags=re.MULTILINE)
    pairs = [pair for heading in headings for pair in re.findall(r"`(\w+) = ([-+.\deE]+)`", heading)]
    assert len(pairs) >= 12, pairs
    for name, value in pairs:
        assert code_value(name) == float(value), f"`{name}`: the page says {value}, the code {code_value(name)}"


def test_the_record_is_a_full_run(record):
    assert record["quick"] is False
    assert {"zero_one_sequences", "period_tol", "converging", "rocking_cells", "bands", "attractor_rules",
            "confirmed_orbits"} <= set(record)


def test_the_quoted_numbers_are_the_recorded_ones(doc, record):
    quoted = []
    for row in record["period_tol"]["cells"]:
        quoted += [f"{row['residual']:.1e}", f"{row['residual_tight']:.1e}"]
    converging = record["converging"]
    quoted += [f"{converging['first_quarter']:.1e}", f"{converging['last_quarter']:.1e}",
               f"{converging['lyapunov']:+.3f} ± {converging['stderr']:.3f}", f"{converging['floquet_exponent']:.4f}"]
    cells = record["rocking_cells"]
    quoted += [f"{cells['linear_growth']:.4f}", f"{cells['quasi_max_abs_lyapunov']:.4f}", f"{cells['quasi_max_K']:.3f}",
               f"{cells['chaotic_min_K']:.3f}", f"{cells['chaotic_min_K_theta']:.3f}",
               f"{cells['chaotic_lyapunov'][0]:.3f}-{cells['chaotic_lyapunov'][1]:.3f}"]
    for name, values in record["zero_one_sequences"]["chaotic"].items():
        quoted.append(f"{min(values):.3f}-{max(values):.3f}")
    strip = record["bands"]["strip"]
    quoted.append(f"{strip['ratio']:.3f}")
    rules = record["attractor_rules"]
    quoted += [f"{min(rules['same_attractor']):.2f}-{max(rules['same_attractor']):.2f}", f"{rules['shifted']:.2f}"]
    quoted += [f"{d:.3f}" for _, _, d in rules["A_h = 5, A_v = 0"]["distances"]]
    for orbit in record["confirmed_orbits"]["orbits"]:
        quoted += [f"{orbit['residual']:.1e}", f"{orbit['largest_modulus']:.4f}", f"{orbit['exponent']:+.4f}",
                   f"| {orbit['min_impact_speed']:.3g} | {orbit['min_turning_height']:.3g} | {orbit['min_normal_force']:.3g} |"]
    missing = [number for number in quoted if number not in doc]
    assert not missing, f"recorded by scripts/calibration.py but not on the page: {missing}"


@pytest.mark.slow
def test_the_command_runs_quick_and_prints_every_section(tmp_path):
    out = tmp_path / "calibration.json"
    done = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--out", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    for heading in ("## The 0-1 test", "## period_tol", "## converging_tol", "## The exponent and the 0-1 test",
                    "## BAND_FRACTION", "## SAME_CYCLE_TOL", "## NEWTON_TOL"):
        assert heading in done.stdout, heading
    assert json.loads(out.read_text())["quick"] is True
