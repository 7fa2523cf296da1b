"""The command line: the single-cell command (regime as the atlas gives it, --json, --plot), usage,
--version, one spelling of flags, errors in the user's words, and defaults in every --help."""
import json
import math
import re

import pytest

import rocksweep
from rocksweep.settings import ClassifySettings
from rocksweep.cli.main import build_parser, main, normalise_flags

SHORT = ["--t_end", "40", "--transient", "30"]


def test_cell_json_holds_the_result_fields(capsys):
    assert main(["cell", "--A_h", "3", "--A_v", "0", "--e", "0.912", *SHORT, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("state", "status", "t_eval", "theta", "dtheta", "impact_times", "impact_velocities",
                "strobe_times", "strobe_theta", "strobe_dtheta", "t_overturn", "t_unstable", "max_abs_theta",
                "min_normal_force", "mu_required", "lyapunov", "lyapunov_stderr", "n_steps", "n_rhs",
                "regime", "period", "mode", "impacts_per_period", "zero_one_K", "classification"):
        assert key in out, key
    assert out["state"] == "rocking" and out["n_impacts"] == len(out["impact_times"]) > 0
    assert out["t_overturn"] is None  # NaN becomes null: the output is strict JSON
    assert out["lyapunov"] < 0.0      # the exponent is computed by default, as in an atlas
    assert all(t >= 30.0 - 1e-9 for t in out["strobe_times"])
    assert len(out["t_eval"]) == len(out["theta"]) > 0


@pytest.mark.parametrize("cell", [dict(A_h=3.0, e=0.912), dict(A_h=2.0, e=1.0), dict(A_h=3.0, A_v=5.0)])
def test_cell_regime_is_the_classifiers(cell, capsys):
    """`rocksweep cell` says what rocksweep.classify_cell (the atlas's classifier) says."""
    argv = ["cell", *SHORT, "--json"] + [x for k, v in cell.items() for x in (f"--{k}", str(v))]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    expected = rocksweep.classify_cell(ClassifySettings(transient=30.0, window=10.0), **cell)
    assert out["regime"] == expected.regime and out["period"] == expected.period
    assert out["mode"] == expected.mode and out["impacts_per_period"] == expected.impacts_per_period
    record = out["classification"]
    assert record["regime"] == expected.code and record["status_code"] == expected.status_code
    assert (record["lyapunov"] is None) == math.isnan(expected.lyapunov)
    if record["lyapunov"] is not None:
        assert record["lyapunov"] == float(expected.as_record()["lyapunov"])   # as the atlas stores it


def test_cell_summary_names_the_regime_and_plots(tmp_path, capsys):
    png = tmp_path / "cell.png"
    assert main(["cell", "--A_h", "3", "--e", "0.912", *SHORT, "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert re.search(r"^regime periodic, period 1, mode \(1, 1\), 2 impacts per period", text, re.MULTILINE), text
    assert "largest Lyapunov exponent" in text and f"figure: {png}" in text
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_label_from_a_later_window_says_so_before_the_run_printed():
    """The strip cell (4.4, 0.9, 0.912) is undecided over 600-800 and labelled over the extended
    window 1200-2000: its K and bands are the label's and are printed with it, and the lines
    after them are the first run's, to tau 800, said in a line of its own."""
    import io
    from contextlib import redirect_stdout

    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["cell", "--A_h", "4.4", "--A_v", "0.9", "--e", "0.912"]) == 0
    lines = out.getvalue().splitlines()
    text = "\n".join(lines)
    assert "(window tau 1200-2000:" in text
    order = [next(i for i, line in enumerate(lines) if line.startswith(start)) for start in (
        "0-1 test K of the label", "undecided over the window 600-800", "the run below (and its figure) is the first",
        "state at the end")]
    assert order == sorted(order), text
    assert "from the window tau 1200-2000" in text


@pytest.mark.parametrize("suffix, magic", [(".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_cell_figure_in_vector_formats(suffix, magic, tmp_path, capsys):
    out = tmp_path / f"cell{suffix}"
    assert main(["cell", "--A_h", "3", *SHORT, "--plot", str(out)]) == 0
    assert out.read_bytes()[:len(magic)] == magic


def test_cell_figure_of_a_cell_that_left_the_model(tmp_path, capsys):
    out = tmp_path / "invalid.png"
    assert main(["cell", "--A_h", "3", "--A_v", "5", *SHORT, "--plot", str(out)]) == 0
    assert "regime invalid" in capsys.readouterr().out
    assert out.stat().st_size > 5_000


def test_amplitude_is_required(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["cell", "--t_end", "5"])
    assert exit_.value.code == 2 and "--A_h" in capsys.readouterr().err


def test_errors_name_the_flag_the_user_typed(capsys):
    assert main(["cell", "--A_h", "3", "--e", "1.5", "--t_end", "10"]) == 2
    assert "`--e`" in capsys.readouterr().err
    assert main(["cell", "--A_h", "3", "--t_end", "10", "--transient", "20"]) == 2
    err = capsys.readouterr().err
    assert "`--transient`" in err and "strobe_from" not in err


def test_bare_call_prints_usage_and_runs_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: rocksweep") and "status" in err
    assert not any(tmp_path.iterdir())  # no ./out/ written


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    from importlib.metadata import version

    assert capsys.readouterr().out.strip() == f"rocksweep {version('rocksweep')}"


def test_old_hyphenated_flags_work_with_a_warning(capsys):
    import io

    stream = io.StringIO()
    assert normalise_flags(["cell", "--t-end", "5", "--t-end=6", "--out", "my-file.nc", "-0.5"], stream) == \
        ["cell", "--t_end", "5", "--t_end=6", "--out", "my-file.nc", "-0.5"]
    assert stream.getvalue().count("`--t-end` is now spelled `--t_end`") == 1
    assert main(["cell", "--A_h", "3", "--t-end", "5", "--json"]) == 0
    captured = capsys.readouterr()
    assert "--t_end" in captured.err and json.loads(captured.out)["t_end"] == 5.0


def _option_blocks(help_text: str) -> list[str]:
    """The help text of each option of one command, continuation lines joined."""
    blocks: list[str] = []
    for line in help_text.splitlines():
        if re.match(r"^  \S", line):  # an option or a positional argument
            blocks.append(line.strip())
        elif blocks and line.startswith("    ") and line.strip():
            blocks[-1] += " " + line.strip()
        elif not line.strip():
            blocks.append("")
    return [b for b in blocks if b.startswith("-")]


@pytest.mark.parametrize("command", ["cell", "run", "verify", "plot", "bifurcation", "status"])
def test_every_option_states_its_default(command, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args([command, "--help"])
    blocks = [b for b in _option_blocks(capsys.readouterr().out) if not b.startswith("-h, --help")]
    assert blocks or command in ("status", "verify"), command
    for block in blocks:
        assert "default" in block or "required" in block, block
    for block in blocks:  # one spelling: no hyphen inside a flag's name
        name = block.split()[0]
        assert "-" not in name.lstrip("-").split("=")[0], name


@pytest.mark.parametrize("psi", [None, math.atan(0.2)])
def test_cell_psi_defaults_to_the_paper_block(psi, capsys):
    args = ["cell", "--A_h", "3", "--t_end", "5", "--json"] + ([] if psi is None else ["--psi", str(psi)])
    main(args)
    out = json.loads(capsys.readouterr().out)
    assert out["parameters"]["psi"] == pytest.approx(math.atan(0.25) if psi is None else psi)


def test_compile_notice_when_the_kernel_is_not_cached(tmp_path):
    """A cache folder without this installation's kernel: the notice is due (numba keys its files by
    the source folder's path, so another checkout's kernel does not count)."""
    import os
    import subprocess
    import sys

    other = tmp_path / "cache" / "kernel_0123456789abcdef0123456789abcdef01234567"
    other.mkdir(parents=True)
    (other / "loop.simulate_cell-224.py311.nbi").write_bytes(b"")
    code = "from rocksweep.kernel.cache import kernel_is_compiled; print(kernel_is_compiled())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.stdout.strip() == "False", done.stderr
    import hashlib
    from pathlib import Path

    import rocksweep

    here = str(Path(rocksweep.__file__).resolve().parent / "kernel")
    mine = tmp_path / "cache" / f"kernel_{hashlib.sha1(here.encode()).hexdigest()}"
    mine.mkdir()
    (mine / "loop.simulate_cell-224.py311.nbi").write_bytes(b"")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert done.stdout.strip() == "True", done.stderr


@pytest.mark.parametrize("flags, named", [(["--step", "0"], "`--step`"), (["--step", "0.5", "--e", "2"], "`--e`"),
                                          (["--step", "0.5", "--rtol", "2"], "`--rtol`")])
def test_bifurcation_errors_name_its_flags(flags, named, tmp_path, capsys):
    argv = ["bifurcation", "--param", "A_v", "--start", "0", "--stop", "1", "--A_h", "3",
            "--out", str(tmp_path / "x.nc"), *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert named in err and "grid." not in err and "parameters." not in err and "settings." not in err
    assert not (tmp_path / "x.nc").exists()


def test_close_up_holds_whole_rocking_cycles():
    import numpy as np

    from rocksweep.plot.cell import LAST_CYCLES, MAX_CYCLES, close_up_cycles

    T = 0.4
    fast = np.arange(0.0, 100.0, T / 2)          # two impacts per forcing cycle
    assert close_up_cycles(fast, 100.0, T) == LAST_CYCLES
    assert close_up_cycles(fast, 100.0, T, period=8) == 16
    slow = np.arange(0.0, 100.0, 2.5)           # a rocking cycle of 5 tau: 6 impacts span 15 tau
    assert close_up_cycles(slow, 100.0, T) == int(np.ceil((100.0 - slow[-6]) / T)) + 1 > 30
    assert close_up_cycles(np.arange(0.0, 200.0, 20.0), 200.0, T) == MAX_CYCLES


def test_a_converged_poincare_map_is_drawn_in_the_frame_of_the_motion():
    import numpy as np

    from rocksweep.plot.cell import phase_frame

    t = np.linspace(0.0, 10.0, 1001)
    theta, dtheta = 0.02 * np.sin(5 * t), 0.1 * np.cos(5 * t)
    converged = phase_frame(np.full(500, 0.0005) + 1e-12 * np.arange(500), np.full(500, 0.0326), theta, dtheta)
    (x0, x1), (y0, y1) = converged
    assert x0 < -0.02 < 0.02 < x1 and y0 < -0.1 < 0.1 < y1
    assert phase_frame(theta[::2], dtheta[::2], theta, dtheta) is None   # a spread map is fitted as drawn


def test_the_cache_key_covers_every_module_the_kernel_compiles():
    """kernel.cache keys the compiled kernel by every file of kernel/ and KERNEL_BASE_MODULES: every
    rocksweep module the kernel imports, directly or through another, must be among them, or an
    edit to it would run stale code."""
    import ast
    from pathlib import Path

    import rocksweep
    from rocksweep.kernel.cache import kernel_sources

    package = Path(rocksweep.__file__).resolve().parent
    seen, todo = set(), ["kernel.loop"]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for node in ast.walk(ast.parse((package / (name.replace(".", "/") + ".py")).read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("rocksweep"):
                base = node.module.removeprefix("rocksweep").lstrip(".")
                if (package / (base.replace(".", "/") + ".py")).exists():
                    todo.append(base)
                else:  # from rocksweep.kernel import a, b: modules of a package
                    todo += [f"{base}.{alias.name}".lstrip(".") for alias in node.names]
    assert {package / (name.replace(".", "/") + ".py") for name in seen} <= set(kernel_sources())


@pytest.mark.parametrize("argv, prefix", [(["cell", "--A_h", "3", "--t_en", "10"], "--t_en"),
                                          (["run", "--ye"], "--ye"),
                                          (["plot", "x.nc", "--colo", "period"], "--colo")])
def test_flag_prefixes_are_refused(argv, prefix, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert f"unrecognized arguments: {prefix}" in capsys.readouterr().err


def test_every_parser_refuses_abbreviations():
    parser = build_parser()
    subparsers = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert not parser.allow_abbrev
    assert subparsers.choices and all(not p.allow_abbrev for p in subparsers.choices.values())


def test_status_into_a_closed_pipe_ends_quietly(tmp_path):
    import os
    import subprocess
    import sys

    from rocksweep.jobspec import parse_job
    from rocksweep.sweep import engine as sweep
    from sweep_jobs import TINY

    out = tmp_path / "tiny.nc"
    sweep.run(parse_job(TINY), out=out, comm=None, progress=False)
    # the reader has gone before anything is written: the first write meets a closed pipe
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run([sys.executable, "-m", "rocksweep", "status", str(out)], stdout=write_end,
                              stderr=subprocess.PIPE, text=True)
    finally:
        os.close(write_end)
    assert done.returncode == 128 + 13
    assert done.stderr == "", done.stderr


def test_a_short_window_is_said_to_be_short(capsys):
    assert main(["cell", "--A_h", "3", "--t_end", "10"]) == 0
    out = capsys.readouterr().out
    assert "warning: the window holds" in out and "lengthen --t_end" in out
    assert "a short window:" in out


def test_a_cell_that_lost_contact_at_once_has_no_window(capsys):
    assert main(["cell", "--A_h", "3", "--A_v", "5"]) == 0
    regime = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("regime"))
    assert "no window: the motion ended at tau 0.2608, before tau 600" in regime
    assert "window tau 600-800" not in regime


def test_cell_help_states_one_default_method_and_what_rtol_sets(capsys):
    with pytest.raises(SystemExit):
        main(["cell", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.count("default") and "(the default)" not in text
    assert "taylor's order and step size" in text


def test_bifurcation_size_guard_and_missing_amplitude_speak_in_its_flags(tmp_path, capsys):
    out = tmp_path / "b.nc"
    assert main(["bifurcation", "--param", "A_v", "--start", "0", "--stop", "3", "--step", "0.02",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "give `--A_h` or sweep it with `--param A_h`" in err and "grid." not in err
    assert main(["bifurcation", "--param", "A_v", "--start", "0", "--stop", "3", "--step", "1e-6", "--A_h", "3",
                 "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Check --step or --num; to run it, confirm with --yes" in err
    assert "sweep.max_cells" not in err and "<rocksweep bifurcation>" not in err and not out.exists()
    assert build_parser().parse_args(["bifurcation", "--param", "A_v", "--start", "0", "--stop", "1",
                                      "--num", "2", "--out", "x.nc", "--yes"]).yes


def test_a_complete_atlas_run_again_says_it_is_complete(tmp_path, capsys):
    from sweep_jobs import TINY

    job = tmp_path / "tiny.toml"
    job.write_text(TINY)
    out = tmp_path / "tiny.nc"
    assert main(["run", str(job), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["run", str(job), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == f"{out}: already complete, all 12 cells done; nothing to compute"
    assert "already complete: all 12 cells were done before this run" in captured.err
    assert "0.0 cells/s" not in captured.out + captured.err


def test_cell_figure_keeps_few_strobe_points_off_the_frame(tmp_path, monkeypatch):
    """A period-2 orbit's two strobe points spread over the motion, so the map is fitted to them:
    with a margin, neither sits on a corner of the panel (nor under its note); and the whole run
    points at the close-up's span, a few cycles of 800 tau that its shading alone would not show."""
    import numpy as np

    import rocksweep.plot.cell as cell_figure
    from rocksweep.cell import simulate

    drawn = {}
    monkeypatch.setattr(cell_figure, "write_figure", lambda figure, path, dpi: drawn.setdefault("figure", figure) and path)
    T = 2.0 * np.pi / 15.708
    r = simulate(A_h=3.0, A_v=1.7, e=0.912, t_end=200.0, t_eval=np.arange(0.0, 200.0, T / 20), strobe_from=150.0)
    cell_figure.plot_cell(r, tmp_path / "cell.png", transient=150.0)
    whole, close, spectrum, poincare = drawn["figure"].axes[:4]
    points = np.isfinite(r.strobe_theta)
    x, y = r.strobe_theta[points], r.strobe_dtheta[points]
    assert np.ptp(x) > 0 and np.ptp(y) > 0          # two distinct points, fitted, not framed by the motion
    (x0, x1), (y0, y1) = poincare.get_xlim(), poincare.get_ylim()
    assert x0 < x.min() - 0.1 * np.ptp(x) and x1 > x.max() + 0.1 * np.ptp(x)
    assert y0 < y.min() - 0.1 * np.ptp(y) and y1 > y.max() + 0.1 * np.ptp(y)
    assert "(b)" in [text.get_text() for text in whole.texts]
