"""Smoke tests of the benchmarks: ``--quick`` runs end to end and writes outputs that parse.

No timing is asserted (the machine is shared); what is checked is that the scripts run, that
their files hold what BENCHMARKS.md reads from them, and that the accuracy side is sane: the
reference is far tighter than the errors measured, and the kernel at its default tolerance finds
every impact the reference finds.

heyoka.py is optional (the ``bench`` extra; CI installs only ``test`` and ``mpi``): where it is
installed the scripts run once with it and once with its import blocked, so that both paths are
tested; where it is not, the run without it is the only one. The methods expected follow
``rocksweep.vocabulary.METHODS``.
"""
import csv
import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rocksweep.vocabulary import METHODS

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
CASE_NAMES = {"periodic", "damped_chaotic", "undamped_chaotic", "grazing", "free_rocking"}
HEYOKA_INSTALLED = importlib.util.find_spec("heyoka") is not None
# run a script as __main__ with heyoka's import failing, as where it is not installed
WITHOUT_HEYOKA = ("import runpy, sys; sys.modules['heyoka'] = None; sys.argv = sys.argv[1:]; "
                  "runpy.run_path(sys.argv[0], run_name='__main__')")
HEYOKA_MODES = [pytest.param(True, id="with-heyoka", marks=pytest.mark.skipif(not HEYOKA_INSTALLED,
                                                                              reason="heyoka not installed")),
                pytest.param(False, id="without-heyoka")]


def run_quick(script: str, out: Path, heyoka: bool = True) -> str:
    command = [sys.executable] + ([] if heyoka else ["-c", WITHOUT_HEYOKA])
    done = subprocess.run(command + [str(BENCHMARKS / script), "--quick", "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, f"{script} failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.mark.slow
@pytest.mark.parametrize("heyoka", HEYOKA_MODES)
def test_work_precision_quick_writes_parsable_results(tmp_path, heyoka):
    stdout = run_quick("work_precision.py", tmp_path, heyoka)
    assert "speed-up vs scipy DOP853" in stdout
    assert ("vs heyoka" in stdout) == heyoka
    assert ("heyoka not installed" in stdout) == (not heyoka)

    with open(tmp_path / "work_precision_quick.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert {r["case"] for r in rows} == CASE_NAMES
    expected = {f"rocksweep {m}" for m in METHODS} | {"scipy DOP853", "scipy RK45"} | ({"heyoka"} if heyoka else set())
    assert {r["method"] for r in rows} == expected
    for r in rows:
        # a Taylor step evaluates no right-hand side: such a run counts its steps
        assert float(r["seconds"]) > 0.0 and (int(r["n_rhs"]) > 0 or int(r["n_steps"]) > 0), r

    payload = json.loads((tmp_path / "work_precision_quick.json").read_text())
    assert set(payload["summary"]) == CASE_NAMES
    for name, case in payload["cases"].items():
        assert case["reference_floor"] < 1e-10, (name, case["reference_floor"])
    for row in payload["rows"]:
        if row["method"] == "rocksweep dop853" and row["value"] <= 1e-10:
            assert row["impacts_ok"] and row["error"] < 1e-5, row
    for entry in payload["summary"].values():
        levels = {lv["level"] for lv in entry["levels"]}
        assert {"1e-06", "1e-08", "1e-10", "1e-12", "1e-13"} <= levels
        for lv in entry["levels"]:
            assert ("vs_heyoka" in lv) == heyoka
            if heyoka:
                assert set(lv["vs_heyoka"]) == {f"rocksweep {m}" for m in METHODS if m != "paper"}
                paired = lv["vs_heyoka"]["rocksweep taylor"].get("paired")
                if paired is not None:   # round by round, where both fronts reach the level
                    assert paired["rounds"] == 3 and paired["speedup"] > 0.0 and paired["kind"]
    if heyoka:
        assert any("paired" in lv["vs_heyoka"]["rocksweep taylor"] for entry in payload["summary"].values()
                   for lv in entry["levels"] if "vs_heyoka" in lv)
    if heyoka:
        # heyoka at tol 1e-15 finds the scipy reference's impact times (and the reference is long double)
        assert set(payload["heyoka_validation"]) == CASE_NAMES
        for name, check in payload["heyoka_validation"].items():
            assert not check["flagged"], (name, check)
        for name, case in payload["cases"].items():
            assert case["reference"].startswith("exact" if name == "free_rocking" else "heyoka long double"), case
        for row in payload["rows"]:
            if row["method"] == "heyoka" and row["value"] <= 1e-12:
                assert row["impacts_ok"] and row["error"] < 1e-9, row
    else:
        assert payload["heyoka_validation"] == {}

    png = (tmp_path / "work_precision_quick.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
@pytest.mark.parametrize("heyoka", HEYOKA_MODES)
def test_kernel_throughput_quick_writes_parsable_results(tmp_path, heyoka):
    run_quick("kernel_throughput.py", tmp_path, heyoka)

    payload = json.loads((tmp_path / "kernel_throughput_quick.json").read_text())
    for key in ("rhs_n2", "rhs_n4", "step_n2", "step_n4", "dense_n2", "dense_n4", "taylor_step_n2", "taylor_step_n4"):
        for costs in payload["raw_costs_seconds"].values():
            median, fastest = costs[key]
            assert 0.0 < fastest <= median < 1e-4, (key, costs[key])
    methods = set(METHODS) | ({"heyoka"} if heyoka else set())
    assert set(payload["summary"]) == {f"{m} exponent {s}" for m in methods for s in ("on", "off")}
    for row in payload["rows"]:
        if row["method"] == "heyoka":   # the ratio taken pair by pair, beside the ratio of medians
            assert row["heyoka_over_taylor_paired"] > 0.0 and row["pairs"] >= 3, row["cell"]
    for key, entry in payload["summary"].items():
        assert entry["cells_per_second"] > 0.0, key
        if key.startswith("heyoka"):
            assert 0.0 < entry["callback_share"] < 1.0 and all(entry[f"heyoka_over_{m}"] > 0.0 for m in METHODS)
        elif key.startswith("taylor"):   # no right-hand side: its overhead is against its own steps
            assert entry["overhead_vs_steps"] > 1.0 and entry["overhead_vs_rhs"] is None, key
        else:
            assert entry["overhead_vs_rhs"] > 0.0, key
    for n in (2, 4):
        ops = payload["taylor_step_operations"][f"n{n}"]
        assert ops["multiply_adds"] > 100 and 0.0 < ops["ns_per_multiply_add"] < 100.0, ops
    table = {(r["method"], r["setting"]): r for r in payload["tolerance_table"]["rows"]}
    for method in ("taylor", "dop853"):
        default = table[(method, 1e-10)]
        assert default["impacts"] == default["impacts_ref"] and default["strobe_error"] < 1e-8, default
    if heyoka:
        assert math.isfinite(payload["heyoka_event_cost"]["seconds_per_trigger"])
        taylor = table[("heyoka", 1e-10)]
        assert taylor["impacts"] == taylor["impacts_ref"] and taylor["strobe_error"] < 1e-8, taylor
    else:
        assert payload["heyoka_event_cost"] is None
        assert not any(method == "heyoka" for method, _ in table)

    with open(tmp_path / "kernel_throughput_quick.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(payload["rows"]) and all(math.isfinite(float(r["seconds"])) for r in rows)


@pytest.mark.slow
def test_compare_revisions_quick_times_two_trees_and_checks_their_answers(tmp_path):
    # HEAD against the working tree: in CI the same sources, so every answer must agree
    done = subprocess.run([sys.executable, str(BENCHMARKS / "compare_revisions.py"), "HEAD", "--quick",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=600, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    payload = json.loads((tmp_path / "compare_revisions_quick.json").read_text())
    assert len(payload["cases"]) == 2
    for case in payload["cases"].values():
        for entry in case.values():
            assert entry["ratio_median"] > 0.0 and entry["ratio_fastest"] > 0.0 and entry["base"]["n_steps"] > 0
            assert entry["base"]["state"] == entry["head"]["state"]


@pytest.mark.slow
def test_early_stop_benchmark_quick_compares_both_protocols(tmp_path):
    run_quick("early_stop.py", tmp_path)
    payload = json.loads((tmp_path / "early_stop_quick.json").read_text())
    assert payload["cells"] >= 10 and payload["identical"] + len(payload["differences"]) == payload["cells"]
    assert payload["cpu_early"] > 0.0 and payload["cpu_full"] > 0.0 and payload["stopped"] > 0


def test_same_outputs_reports_every_field_that_moved_and_nothing_else():
    """scripts/same_outputs.py is how a kernel restructuring shows it moved no answer: its
    comparison must see a last-bit change and a refusal, and take NaN as equal to NaN."""
    import numpy as np

    spec = importlib.util.spec_from_file_location("same_outputs", BENCHMARKS.parent / "scripts" / "same_outputs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    run = {"theta": np.array([0.1, np.nan]), "n_steps": 10, "state": "rocking", "lyapunov": math.nan}
    assert module.differences({"a": run}, {"a": dict(run, theta=np.array([0.1, np.nan]))}) == []
    moved = dict(run, theta=np.array([np.nextafter(0.1, 1.0), np.nan]), n_steps=11)
    assert module.differences({"a": run}, {"a": moved}) == ["a: n_steps differs", "a: theta differs"]
    nested = {"window": (600.0, np.array([1.0, np.nan])), "mode": (2, 8)}
    assert module.differences({"c": nested}, {"c": dict(nested, window=(600.0, np.array([1.0, np.nan])))}) == []
    assert module.differences({"c": nested}, {"c": dict(nested, mode=(2, 16))}) == ["c: mode differs"]
    refused = module.differences({"a": "InvalidInput('method')"}, {"a": run})
    assert refused == ["a: InvalidInput('method') against a result"]


def test_simulate_overhead_times_every_path(tmp_path):
    done = subprocess.run([sys.executable, str(BENCHMARKS / "simulate_overhead.py"), "--rounds", "1", "--repeats", "5",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    payload = json.loads((tmp_path / "simulate_overhead.json").read_text())
    micro = payload["microseconds_per_call"]["head"]
    assert set(micro) == {"simulate", "1 sample", "100 samples", "sweep cell", "cell run", "from_state", "simulate_cell"}
    assert all(value > 0.0 for value in micro.values())


def test_seeded_extremes_times_both_runs_and_finds_the_same_answers(tmp_path):
    done = subprocess.run([sys.executable, str(BENCHMARKS / "seeded_extremes.py"), "--rounds", "2", "--seconds",
                           "0.001", "--cells", "damped chaotic (4, 2.8)", "free rocking, Theta0 = 0.5",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    payload = json.loads((tmp_path / "seeded_extremes.json").read_text())
    assert set(payload) == {"damped chaotic (4, 2.8)", "free rocking, Theta0 = 0.5"}
    for row in payload.values():
        # the seed changes which steps are scanned, never what the run finds (t_liftoff NaN in both)
        assert row["same_answers"] and row["unseeded_ms"] > 0.0 and row["seeded_ms"] > 0.0
        assert row["min_normal_force"] > 0.0 and row["mu_required"] > 0.0


def test_returned_arrays_counts_one_unpickle_per_array_the_kernel_returns(tmp_path):
    done = subprocess.run([sys.executable, str(BENCHMARKS / "returned_arrays.py"), "--rounds", "1", "--repeats", "5",
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    payload = json.loads((tmp_path / "returned_arrays.json").read_text())
    assert set(payload["nanoseconds_per_call"]) == {"returns nothing", "returns one array", "returns six arrays",
                                                    "fills six given arrays"}
    assert payload["unpickle_calls_per_simulate"] == 6    # simulate_cell returns six arrays


@pytest.mark.slow
def test_atlas_cell_cost_times_a_jobs_cells_in_two_trees(tmp_path):
    # HEAD against the working tree on a few cells: the atlases must agree cell by cell
    job = tmp_path / "few.toml"
    job.write_text('schema_version = 1\nname = "few"\n[parameters]\ne = 0.912\n[grid]\nA_h = [0.5, 3.0]\n'
                   'A_v = [0.0, 2.3]\n[settings]\ntransient = 30.0\nwindow = 10.0\n')
    done = subprocess.run([sys.executable, str(BENCHMARKS / "atlas_cell_cost.py"), "HEAD", "--job", str(job),
                           "--rounds", "1", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600,
                          cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    payload = json.loads((tmp_path / "atlas_cell_cost_few.json").read_text())
    assert payload["same_atlas"] and payload["cells"] == 4
    assert payload["kinds"]["all cells"]["base_total_s"] > 0.0


def test_mantissa_rounding_measures_a_real_atlas_and_rounds_to_nearest(tmp_path):
    """The 50-byte measurement of issue #21 on a small real atlas: every float64 field counted, the
    sizes at 52 bits those of the fields as stored, fewer bytes for fewer bits; and its rounding is
    to nearest at the bits kept, NaN left alone."""
    import numpy as np

    sys.path.insert(0, str(BENCHMARKS.parent / "tests"))
    from sweep_jobs import tiny_job

    from rocksweep.sweep import engine

    atlas = tmp_path / "tiny.nc"
    engine.run(tiny_job(), out=atlas, comm=None, progress=False)
    done = subprocess.run([sys.executable, str(BENCHMARKS / "mantissa_rounding.py"), str(atlas), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300, cwd=BENCHMARKS.parent)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads((tmp_path / "mantissa_rounding.json").read_text())["atlases"][0]
    assert result["cells"] == 12 and "floquet_1_re" in result["float64_fields"]
    rows = {row["bits"]: row for row in result["rows"]}
    assert rows[52]["largest_change"] == 0.0 and rows[23]["float64_fields"] <= rows[52]["float64_fields"]

    sys.path.insert(0, str(BENCHMARKS))
    from mantissa_rounding import rounded

    values = np.array([1.0 + 2.0 ** -40 + 2.0 ** -42, 1.0 + 2.0 ** -41 - 2.0 ** -50, -3.3, np.nan])
    out = rounded(values, 40)
    assert out[0] == 1.0 + 2.0 ** -40 and out[1] == 1.0   # to nearest at 40 bits: 2^-40 units
    assert abs(out[2] + 3.3) <= 3.3 * 2.0 ** -41 and np.isnan(out[3])
