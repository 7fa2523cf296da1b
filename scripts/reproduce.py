#!/usr/bin/env python
"""Regenerate the figures and the numbers of REPRODUCTION.md (the paper's Figs. 2-21 and the atlases).

    python scripts/reproduce.py figures [--quick] [--only fig03,fig18] [--mpi N]
    python scripts/reproduce.py cells [--quick] [--only ...]   # response figures: label, exponent, checks
    python scripts/reproduce.py fig18 [--quick]                 # Fig. 18: transient chaos vs tolerance
    python scripts/reproduce.py twotrajectory [--quick]         # the paper's kind of exponent, both schemes
    python scripts/reproduce.py sensitivity [--quick]           # Figs. 20-21: divergence time vs 1/exponent
    python scripts/reproduce.py atlases [--quick]               # regime fractions, overturning boundary
    python scripts/reproduce.py all [--quick]
    python scripts/reproduce.py list                            # every figure and its command

Each figure is one ``rocksweep`` command (printed by ``list`` and quoted in REPRODUCTION.md); this
script runs those commands and copies their images, shrunk to about 90 dpi, into docs/figures/.
With ``--quick`` every job runs on a grid 5x coarser per axis with transient 300 and window 100,
every response cell to tau = 300, and the images go to out/quick/figures/ instead (docs/figures/
keeps the full runs); use it to check that the pipeline works, not for conclusions.

All quantities are normalised as in docs/model.md: Theta = theta/psi, tau = p t, Omega = omega/p,
amplitudes A in units of psi g. Every run is from rest unless a theta0 is given; B/H = 1/4.
"""
from __future__ import annotations

import argparse
import math
import os
import shlex
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rocksweep.vocabulary import DEFAULT_METHOD

ROOT = Path(__file__).resolve().parent.parent
FIGURE_DIR = ROOT / "docs" / "figures"
OUT_DIR = Path("out") / "repro"            # relative to ROOT: the commands quote it so
QUICK_DIR = Path("out") / "quick"
FIGURE_WIDTH_PX = 1100                    # response figures: 15 in wide at about 73 dpi
MAP_WIDTH_PX = 760                        # maps and diagrams: about 95 dpi
QUICK_COARSEN = 5                         # --quick: grid steps times this
QUICK_TRANSIENT, QUICK_WINDOW = 300.0, 100.0
OMEGA = 15.708
# The convergence checks of `cells`: each changes one thing against the default run
# (the default method, rtol 1e-10, atol 1e-12, transient 600, window 200; the Taylor method reads rtol only).
CHECK_TIGHT = dict(rtol=1e-12, atol=1e-14)
CHECK_LONG = (1800.0, 200.0)               # transient, window
PAPER_STEP = 0.004
# The other adaptive method, run beside the default as a cross-check (the numbers of REPRODUCTION.md
# were DOP853's before the Taylor kernel became the default).
CROSS_CHECK_METHOD = "dop853" if DEFAULT_METHOD != "dop853" else "taylor"
# The paper's fixed-step scheme places impacts only to within its step-cutting tolerance: its strobe
# points of a converged periodic orbit jitter by about 2e-6 (Figs. 15-17), above the default
# period_tol of 1e-8, so its column is classified with this looser tolerance.
PAPER_PERIOD_TOL = 1e-5


@dataclass(frozen=True)
class Figure:
    """One figure of REPRODUCTION.md: how it is made and what the paper says of it."""

    name: str
    kind: str                      # "bifurcation" | "cell" | "atlas" | "sensitivity"
    job: str = ""                  # jobs/*.toml for bifurcation and atlas figures
    cell: dict[str, float] = field(default_factory=dict)   # rocksweep cell parameters
    paper: str = ""                # the paper's stated result, in brief
    alternatives: tuple[tuple[str, dict[str, float]], ...] = ()  # other readings of a caption

    def png(self, quick: bool) -> Path:
        return (QUICK_DIR / "figures" if quick else FIGURE_DIR.relative_to(ROOT)) / f"{self.name}.png"


def _cell(A_h: float, A_v: float, e: float, **extra: float) -> dict[str, float]:
    return dict(A_h=A_h, A_v=A_v, e=e, **extra)


FIGURES: dict[str, Figure] = {f.name: f for f in [
    Figure("fig02", "bifurcation", job="jobs/fig02.toml",
           paper="e = 1, horizontal only: no stable periodic response, quasi-periodic / chaotic / overturning; "
                 "amplitude < 0.1 for A_h < 3.8; overturning likely above A_h = 10",
           alternatives=tuple((f"A_h = {a:g}", _cell(a, 0.0, 1.0)) for a in (4.85, 6.5, 9.0))),
    Figure("fig03", "cell", cell=_cell(2.0, 0.0, 1.0), paper="chaotic, exponent 1.5, |Theta| about 0.1"),
    Figure("fig04", "cell", cell=_cell(3.0, 0.0, 1.0), paper="chaotic, exponent 0.95, |Theta| about 0.1"),
    Figure("fig05", "cell", cell=_cell(3.3957, 0.0, 1.0), paper="chaotic, exponent 0.9; overturns (contrast with Fig. 6)"),
    Figure("fig06", "cell", cell=_cell(3.3958, 0.0, 1.0),
           paper="does not overturn; goes out to an outer trajectory and comes back"),
    Figure("fig07", "cell", cell=_cell(3.959, 0.0, 1.0), paper="quasi-periodic, exponent 0"),
    Figure("fig08", "bifurcation", job="jobs/fig08.toml",
           paper="A_h = 2, e = 1: chaotic; overturning for A_v > 1.25",
           alternatives=tuple((f"A_v = {a:g}", _cell(2.0, a, 1.0)) for a in (0.44, 2.5))),
    Figure("fig09", "bifurcation", job="jobs/fig09.toml",
           paper="A_h = 3, e = 1: chaotic; overturning for A_v > 1.25"),
    Figure("fig10", "cell", cell=_cell(2.0, 0.15, 1.0),
           paper="caption A_v = 15; chaotic, four interconnected whirling domains, exponent 1.1",
           alternatives=(("A_v = 1.5", _cell(2.0, 1.5, 1.0)),)),
    Figure("fig11", "cell", cell=_cell(3.0, 0.35, 1.0),
           paper="caption A_h = 2, A_v = 35, text A_h = 3, A_v = 0.35; chaotic, spreads over phase space "
                 "(overturning), exponent 0.31",
           alternatives=(("A_h = 2, A_v = 0.35", _cell(2.0, 0.35, 1.0)), ("A_h = 2, A_v = 3.5", _cell(2.0, 3.5, 1.0)))),
    Figure("fig12", "bifurcation", job="jobs/fig12.toml",
           paper="e = 0.912, horizontal only: all periodic, (1, 1) or (1, 3), no chaos or quasi-periodicity"),
    Figure("fig13", "bifurcation", job="jobs/fig13.toml",
           paper="A_h = 3: period doubling below A_v = 2.15, intermittency into chaos 2.15-2.6, "
                 "chaos coexisting with periodic responses"),
    Figure("fig14", "bifurcation", job="jobs/fig14.toml",
           paper="A_h = 4: chaotic above A_v = 2.7; periodic, chaotic and overturning coexist",
           alternatives=(("A_v = 2.9", _cell(4.0, 2.9, 0.912)),)),
    Figure("fig15", "cell", cell=_cell(3.0, 1.7, 0.912), paper="periodic, exponent 0"),
    Figure("fig16", "cell", cell=_cell(4.0, 0.3, 0.912),
           paper="long transient, then periodic (1, 2), two neighbouring fixed points; exponent 0"),
    Figure("fig17", "cell", cell=_cell(4.0, 0.85, 0.912), paper="periodic, two separate fixed points; exponent 0"),
    Figure("fig18", "cell", cell=_cell(3.0, 2.3, 0.912), paper="chaotic, six attraction domains, exponent 1.52"),
    Figure("fig19", "cell", cell=_cell(4.0, 2.8, 0.912), paper="chaotic, more domains than Fig. 18, exponent 0.98"),
    Figure("fig20", "cell", cell=_cell(4.0, 2.8, 0.912, theta0=4e-5),
           paper="as Fig. 19 from Theta0 = 0.00004: differs after tau = 3, same attractor"),
    Figure("fig21", "cell", cell=_cell(4.0, 2.8, 0.912, theta0=1e-5),
           paper="as Fig. 19 from Theta0 = 0.00001 (text: 0.0001): differs after tau = 3, same attractor"),
    Figure("sensitivity", "sensitivity", cell=_cell(4.0, 2.8, 0.912),
           paper="nearby initial conditions diverge (Figs. 20-21)"),
    Figure("atlas_ah_av_e1", "atlas", job="jobs/atlas_ah_av_e1.toml"),
    Figure("atlas_ah_av_e0912", "atlas", job="jobs/atlas_ah_av_e0912.toml"),
    Figure("atlas_ah_omega", "atlas", job="jobs/atlas_ah_omega.toml"),
]}


# --- commands ----------------------------------------------------------------------------------------

def _number(value: float) -> str:
    return f"{value:g}"


def cell_command(figure: Figure, quick: bool = False, png: Path | None = None) -> list[str]:
    """The ``rocksweep cell`` command of a response figure (Omega_h = Omega_v = 15.708)."""
    argv = ["rocksweep", "cell"]
    for key, value in figure.cell.items():
        argv += [f"--{key}", _number(value)]
    if quick:
        argv += ["--t_end", _number(QUICK_TRANSIENT)]
    argv += ["--plot", str(png if png is not None else _raw_png(figure, quick))]
    return argv


def _raw_png(figure: Figure, quick: bool) -> Path:
    return (QUICK_DIR if quick else OUT_DIR) / f"{figure.name}.png"


def _atlas_path(figure: Figure, quick: bool) -> Path:
    return (QUICK_DIR if quick else OUT_DIR) / f"{figure.name}.nc"


def run_command(figure: Figure, quick: bool, mpi: int) -> list[str]:
    """``rocksweep run`` of a job figure (under mpiexec with --mpi N > 1)."""
    job = _quick_job(figure) if quick else Path(figure.job)
    argv = ["rocksweep", "run", str(job), "--out", str(_atlas_path(figure, quick))]
    if mpi > 1:
        argv = ["mpiexec", "-n", str(mpi), "python", "-m", "mpi4py", "-m"] + argv
    return argv


def plot_command(figure: Figure, quick: bool) -> list[str]:
    return ["rocksweep", "plot", str(_atlas_path(figure, quick)), "--out", str(_raw_png(figure, quick))]


def commands(figure: Figure, quick: bool = False, mpi: int = 1) -> list[list[str]]:
    """Every command that makes ``figure``'s raw image (before it is shrunk into docs/figures)."""
    if figure.kind == "cell":
        return [cell_command(figure, quick)]
    if figure.kind in ("bifurcation", "atlas"):
        return [run_command(figure, quick, mpi), plot_command(figure, quick)]
    if figure.kind == "sensitivity":
        argv = ["python", "scripts/reproduce.py", "sensitivity"]
        return [argv + (["--quick"] if quick else [])]
    raise ValueError(f"unknown figure kind {figure.kind!r} of {figure.name}")


def quick_document(figure: Figure) -> dict[str, Any]:
    """The figure's job document made coarse and short for --quick (grid steps x QUICK_COARSEN,
    transient QUICK_TRANSIENT, window QUICK_WINDOW, atlas under out/quick/)."""
    document = tomllib.loads((ROOT / figure.job).read_text(encoding="utf-8"))
    for axis in document["grid"].values():
        if isinstance(axis, dict) and "step" in axis:
            axis["step"] = axis["step"] * QUICK_COARSEN
    document["settings"] = {**document.get("settings", {}), "transient": QUICK_TRANSIENT, "window": QUICK_WINDOW}
    if document["output"].get("strobe_points"):
        document["output"]["strobe_points"] = int(QUICK_WINDOW * OMEGA / (2 * math.pi)) + 1
    document["name"] = f"{document['name']}_quick"
    document["output"]["path"] = str(_atlas_path(figure, True))
    return document


def _quick_job(figure: Figure) -> Path:
    """``quick_document`` written to out/quick/jobs/NAME.toml; returns its path (relative to ROOT)."""
    from rocksweep.jobspec import dumps_toml

    path = QUICK_DIR / "jobs" / f"{figure.name}.toml"
    (ROOT / path).parent.mkdir(parents=True, exist_ok=True)
    (ROOT / path).write_text(dumps_toml(quick_document(figure)), encoding="utf-8")
    return path


def _resolve(argv: list[str]) -> list[str]:
    """The documented command with `rocksweep`, `python` and `mpiexec` taken from this interpreter's
    environment, so that the script works without an activated venv."""
    bin_dir = Path(sys.executable).parent
    out: list[str] = []
    for word in argv:
        if word == "rocksweep" and not out[-1:] == ["-m"]:
            out += [sys.executable, "-m", "rocksweep"]
        elif word == "python":
            out.append(sys.executable)
        elif word == "mpiexec" and (bin_dir / "mpiexec").exists():
            out.append(str(bin_dir / "mpiexec"))
        else:
            out.append(word)
    return out


def _run(argv: list[str]) -> None:
    print("$", shlex.join(argv), flush=True)
    started = time.monotonic()
    subprocess.run(_resolve(argv), cwd=ROOT, check=True)
    print(f"  ({time.monotonic() - started:.1f} s)", flush=True)


def shrink(source: Path, target: Path, width: int) -> int:
    """Resample ``source`` to ``width`` pixels wide, 256 colours, into ``target``; returns its bytes.

    The palette holds every rocksweep colour exactly (``rocksweep.plot.colours``) and the image's
    own most common ones besides: a median cut alone drops a regime seen in a few cells (undecided
    orange became chaotic vermillion) and no figure may change a regime's colour."""
    from PIL import Image

    from rocksweep.plot import colours

    image = Image.open(source).convert("RGB")
    if image.width > width:
        image = image.resize((width, round(image.height * width / image.width)), Image.LANCZOS)
    target.parent.mkdir(parents=True, exist_ok=True)
    fixed = list(dict.fromkeys(["#ffffff", "#000000"] + [
        c.lower() for table in (colours.REGIME_COLOURS, colours.PERIOD_COLOURS, colours.OUTCOME_COLOURS,
                                colours.N_ATTRACTORS_COLOURS) for c in table.values()]))
    rest = image.quantize(colors=256 - len(fixed), method=Image.Quantize.MEDIANCUT).getpalette()
    palette = np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in fixed]
                       + np.asarray(rest[:3 * (256 - len(fixed))]).reshape(-1, 3).tolist(), dtype=np.int64)
    # each colour of the image to its nearest palette entry: a rocksweep colour maps to itself
    pixels = np.asarray(image, dtype=np.int64)
    packed = (pixels[..., 0] << 16) | (pixels[..., 1] << 8) | pixels[..., 2]
    unique, inverse = np.unique(packed.ravel(), return_inverse=True)
    rgb = np.stack([(unique >> 16) & 255, (unique >> 8) & 255, unique & 255], axis=1)
    nearest = np.argmin(((rgb[:, None, :] - palette[None, :, :]) ** 2).sum(axis=2), axis=1)
    indexed = Image.fromarray(nearest[inverse].reshape(packed.shape).astype(np.uint8), mode="P")
    indexed.putpalette(palette.astype(np.uint8).ravel().tolist())
    indexed.save(target, optimize=True)
    return target.stat().st_size


def _any_fall(path: Path) -> bool:
    """Whether any cell of the atlas overturned (else its overturning spectrum is empty)."""
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.regimes import REGIMES

    ds = open_atlas(ROOT / path)
    try:
        return bool((ds["regime"].values == REGIMES["overturned"]).any())
    finally:
        ds.close()


def make_figure(figure: Figure, quick: bool, mpi: int) -> None:
    for argv in commands(figure, quick, mpi):
        _run(argv)
    width = FIGURE_WIDTH_PX if figure.kind == "cell" else MAP_WIDTH_PX
    size = shrink(ROOT / _raw_png(figure, quick), ROOT / figure.png(quick), width)
    print(f"  -> {figure.png(quick)} ({size / 1024:.0f} kB)", flush=True)
    if figure.kind == "atlas":
        raw = _raw_png(figure, quick).with_name(f"{figure.name}_reading.png")
        reading_map(_atlas_path(figure, quick), raw)
        target = figure.png(quick).with_name(f"{figure.name}_reading.png")
        size = shrink(ROOT / raw, ROOT / target, MAP_WIDTH_PX)
        print(f"  -> {target} ({size / 1024:.0f} kB)", flush=True)
        if _any_fall(_atlas_path(figure, quick)):
            raw = _raw_png(figure, quick).with_name(f"{figure.name}_spectrum.png")
            _run(["rocksweep", "plot", str(_atlas_path(figure, quick)), "--kind", "spectrum", "--out", str(raw)])
            target = figure.png(quick).with_name(f"{figure.name}_spectrum.png")
            size = shrink(ROOT / raw, ROOT / target, MAP_WIDTH_PX)
            print(f"  -> {target} ({size / 1024:.0f} kB)", flush=True)
        if "e1" not in figure.name:   # e = 1 has no periodic cells
            raw = _raw_png(figure, quick).with_name(f"{figure.name}_periods.png")
            _run(["rocksweep", "plot", str(_atlas_path(figure, quick)), "--color_by", "period", "--out", str(raw)])
            target = figure.png(quick).with_name(f"{figure.name}_periods.png")
            size = shrink(ROOT / raw, ROOT / target, MAP_WIDTH_PX)
            print(f"  -> {target} ({size / 1024:.0f} kB)", flush=True)


# --- numbers: the response figures ----------------------------------------------------------------

def _settings(transient: float = 600.0, window: float = 200.0, **more: Any) -> Any:
    """The response table's settings: its columns are fixed windows, so an undecided cell is not run
    again over longer ones (``max_window = 0``; the undecided strip's section does that)."""
    from rocksweep.settings import ClassifySettings

    return ClassifySettings(transient=transient, window=window, **{"max_window": 0.0, **more})


def _label(c: Any) -> str:
    """regime [period, mode] lambda +- stderr, or where it left the model."""
    if c.regime == "periodic":
        text = f"periodic P{c.period} {c.mode or '(impacts ' + str(c.impacts_per_period) + ')'}"
    elif c.regime in ("invalid", "overturned"):
        over = f"over the pivot at tau {c.t_unstable:.0f}" if math.isfinite(c.t_unstable) else "never over the pivot"
        lost = f", contact lost at {c.t_liftoff:.0f}" if math.isfinite(c.t_liftoff) else ""
        return f"{c.regime}, {over}{lost}"
    else:
        text = c.regime
        if math.isfinite(c.zero_one_K):
            text += f" K={c.zero_one_K:.2f}"
    if math.isfinite(c.lyapunov):
        text += f", {c.lyapunov:+.3f} ± {c.lyapunov_stderr:.3f}"
    return text.replace("|", "\\|")


def classify_figure(params: dict[str, float], quick: bool, **extra: Any) -> Any:
    from rocksweep.analysis.classify import classify_cell

    transient, window = extra.pop("window", (QUICK_TRANSIENT, QUICK_WINDOW) if quick else (600.0, 200.0))
    more = {"period_tol": PAPER_PERIOD_TOL} if extra.get("method") == "paper" else {}
    return classify_cell(settings=_settings(transient, window, **more), Omega=OMEGA, **params, **extra)


# Cells of the atlases that the text discusses, checked as the response figures are.
SPOT_CHECKS: tuple[tuple[str, dict[str, float]], ...] = (
    ("atlas e = 0.912, undecided strip", _cell(4.4, 0.9, 0.912)),
)


def cells_table(names: list[str], quick: bool, spots: bool = True) -> None:
    """Markdown table: each response figure at the default settings and under the three checks."""
    print(f"| fig | parameters | ours ({DEFAULT_METHOD}, rtol 1e-10, 600-800) | max abs Theta | min N/mg | rtol 1e-12 "
          f"| window {CHECK_LONG[0]:g}-{sum(CHECK_LONG):g} | paper scheme, h = {PAPER_STEP:g}, period_tol {PAPER_PERIOD_TOL:g} "
          f"| cross-check: {CROSS_CHECK_METHOD}, rtol 1e-10, 600-800 |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in names:
        figure = FIGURES[name]
        variants = ([("", figure.cell)] if figure.cell else []) + list(figure.alternatives)
        _rows(name[3:], variants, quick)
    if spots:
        _rows("", SPOT_CHECKS, quick)


def _rows(number: str, variants: Any, quick: bool) -> None:
    """One table row per (label, parameters): the default run and the three checks."""
    for alt, params in variants:
        started = time.monotonic()
        base = classify_figure(params, quick)
        tight = classify_figure(params, quick, **CHECK_TIGHT)
        long_window = classify_figure(params, quick, window=CHECK_LONG if not quick else (600.0, 100.0))
        paper = classify_figure(params, quick, method="paper", paper_step=PAPER_STEP)
        other = classify_figure(params, quick, method=CROSS_CHECK_METHOD)
        described = ", ".join(f"{k}={_number(v)}" for k, v in params.items())
        row = f"{number} ({alt})" if number and alt else (number or alt)
        paper_text = _label(paper)
        if paper.regime == "periodic":   # how far the scheme's strobe points are from repeating
            paper_text += f", residual {paper.repeat_distance:.0e}"
        print(f"| {row} | {described} | {_label(base)} | {base.max_abs_theta:.3g} | {base.min_normal_force:.3f} "
              f"| {_label(tight)} | {_label(long_window)} | {paper_text} | {_label(other)} |", flush=True)
        print(f"<!-- {row}: {time.monotonic() - started:.1f} s -->", flush=True)


def _method_label(rtol: float, atol: float) -> str:
    """How a row of the default method is named: the Taylor method reads rtol alone, DOP853 both."""
    if DEFAULT_METHOD == "taylor":
        return f"taylor rtol {rtol:g}"
    return f"{DEFAULT_METHOD} rtol {rtol:g}, atol {atol:g}"


def _settling(params: dict[str, float], t_end: float, period: int, **extra: Any) -> tuple[float | None, float]:
    """From rest to ``t_end``: the tau after which the strobe Theta repeats every ``period`` cycles to
    within 1e-3 (None if it still does not at the end), and the largest such residual over the
    last 100 strobe points."""
    from rocksweep import simulate

    r = simulate(Omega=OMEGA, t_end=t_end, strobe_from=0.0, **params, **extra)
    gap = np.abs(r.strobe_theta[period:] - r.strobe_theta[:-period])
    late = np.flatnonzero(~(gap < 1e-3))
    if late.size and late[-1] == gap.size - 1:
        return None, float(np.max(gap[-100:]))
    return (float(r.strobe_times[late[-1] + period]) if late.size else 0.0), float(np.max(gap[-100:]))


def fig18_transient(quick: bool) -> None:
    """Fig. 18's cell (A_h = 3, A_v = 2.3, e = 0.912) under several tolerances and the paper's scheme at
    three steps: the label over 600-800 and over 1800-2000, and the tau after which the strobe
    points repeat every 8 cycles to within 1e-3 (the end of the chaotic transient). A run still
    chaotic at tau 2000 is followed on to tau 10000 (``--quick``: 1000 and 3000), labelled over the
    last 200 tau, and its settling time read from that longer run."""
    params = dict(FIGURES["fig18"].cell)
    t_long = 1000.0 if quick else 2000.0
    t_follow = 3000.0 if quick else 10000.0
    windows = [(600.0, 200.0), (t_long - 200.0, 200.0)]
    print("| integration | label, window 600-800 | label, window "
          f"{windows[1][0]:g}-{t_long:g} | final period P: residual < 1e-3 from tau | P residual at the end |")
    print("| --- | --- | --- | --- | --- |")
    tolerances = ((1e-9, 1e-11), (1e-10, 1e-12), (1e-11, 1e-13), (1e-12, 1e-14), (1e-13, 1e-15))
    runs = [(_method_label(rtol, atol), dict(rtol=rtol, atol=atol)) for rtol, atol in tolerances]
    runs += [(f"cross-check: {CROSS_CHECK_METHOD} rtol {rtol:g}, atol {atol:g}",
              dict(rtol=rtol, atol=atol, method=CROSS_CHECK_METHOD)) for rtol, atol in tolerances]
    runs += [(f"paper scheme h = {h:g}", dict(method="paper", paper_step=h)) for h in (0.004, 0.002, 0.001)]
    for label, extra in runs:
        cells = [classify_figure(params, quick, window=w, **extra) for w in windows]
        settled, residual = _settling(params, t_long, cells[1].period or 8, **extra)
        since = f"{settled:.0f}" if settled is not None else f"not by {t_long:g}"
        if settled is None:   # follow the transient on
            last = classify_figure(params, quick, window=(t_follow - 200.0, 200.0), **extra)
            settled, residual = _settling(params, t_follow, last.period or 8, **extra)
            since += (f"; {_label(last)} over {t_follow - 200:g}-{t_follow:g}, from tau {settled:.0f}"
                      if settled is not None else f", nor by {t_follow:g} ({_label(last)})")
        print(f"| {label} | {_label(cells[0])} | {_label(cells[1])} | {since} | {residual:.1e} |", flush=True)


def two_trajectory(params: dict[str, float], d0: float, start: float, window: float, **extra: Any) -> float:
    """The largest exponent (per tau) by the two-trajectory method
    (``rocksweep.analysis.divergence.two_trajectory_exponent``: a copy d0 away in Theta, both
    renormalised every forcing period) from ``start`` for ``window``, at Omega = 15.708. ``extra``
    goes to simulate (method, paper_step, rtol). NaN if either trajectory leaves the model."""
    from rocksweep.analysis.divergence import two_trajectory_exponent

    return two_trajectory_exponent(dict(params, Omega=OMEGA), d0, start, window, **extra)


def two_trajectory_table(quick: bool) -> None:
    """The paper's kind of exponent: two trajectories d0 apart, renormalised every forcing period,
    over 600-800, on our integrator and on the paper's scheme, for a (1, 1) orbit (Fig. 16), the
    period-8 cell (Fig. 18) and a chaotic cell (Fig. 19); beside the tangent-dynamics exponent."""
    start, window = (300.0, 50.0) if quick else (600.0, 200.0)
    d0s = (1e-4, 1e-6, 1e-8)
    print(f"| fig | tangent exponent ({DEFAULT_METHOD}) | integration | " + " | ".join(f"d0 = {d:.0e}" for d in d0s) + " |")
    print("| --- | --- | --- | " + " | ".join("---" for _ in d0s) + " |")
    for name in ("fig16", "fig18", "fig19"):
        params = dict(FIGURES[name].cell)
        tangent = classify_figure(params, quick)
        for label, extra in ((_method_label(1e-10, 1e-12), {}), ("paper scheme h = 0.004", dict(method="paper", paper_step=PAPER_STEP))):
            values = [two_trajectory(params, d0, start, window, **extra) for d0 in d0s]
            print(f"| {name[3:]} | {tangent.lyapunov:+.3f} ± {tangent.lyapunov_stderr:.3f} | {label} | "
                  + " | ".join(f"{v:+.3f}" for v in values) + " |", flush=True)


# --- numbers: sensitivity to initial conditions (Figs. 20-21) -------------------------------------

def _history(params: dict[str, float], t_end: float, samples: int, **extra: Any) -> tuple[np.ndarray, np.ndarray]:
    from rocksweep import simulate

    t = np.linspace(0.0, t_end, samples)
    r = simulate(Omega=OMEGA, t_end=t_end, t_eval=t, **params, **extra)
    return t, r.theta


def sensitivity(quick: bool, plot: bool = True) -> None:
    """Two experiments on the cell of Figs. 19-21 (A_h = 4, A_v = 2.8, e = 0.912).

    (1) From the paper's initial tilts (Theta0 = 0, 1e-5, 4e-5, 1e-4; 1e-5/psi and 4e-5/psi, the
        tilts read in rad; and a ball of 8 tilts within 1e-5 of 0): when |Delta Theta| from the
        run at Theta0 = 0 first exceeds 0.01 and 0.1.
    (2) On the attractor: the state at tau = 600 (after the transient), perturbed in Theta by
        delta0 = 1e-10 ... 1e-4, restarted with the excitation phase of tau = 600; divergence time
        to |Delta Theta| > 0.1 against the prediction ln(0.1 / delta0) / lambda, lambda the largest
        exponent over 600-800.
    The computations are ``rocksweep.analysis.divergence``.
    """
    from rocksweep import simulate
    from rocksweep.analysis.divergence import (divergence_slope, divergence_time, perturbed_restarts,
                                               predicted_divergence_time)

    params = dict(FIGURES["sensitivity"].cell)
    horizon = 150.0 if quick else 300.0
    samples = int(horizon * 200) + 1
    t, reference = _history(params, horizon, samples)
    print("(1) from rest and from the paper's tilts; divergence from Theta0 = 0:")
    print("| Theta0 | tau at abs(dTheta) > 0.01 | tau at abs(dTheta) > 0.1 |")
    print("| --- | --- | --- |")
    rng = np.random.default_rng(20)
    ball = rng.uniform(-1e-5, 1e-5, 4 if quick else 8)
    psi = math.atan(0.25)
    # The paper's tilts read as Theta0 (normalised, our choice), then as theta0 in rad (Theta0 = theta0/psi).
    tilts = [1e-5, 4e-5, 1e-4, 1e-5 / psi, 4e-5 / psi] + sorted(ball.tolist())
    histories = {}
    for theta0 in tilts:
        _, theta = _history({**params, "theta0": theta0}, horizon, samples)
        histories[theta0] = theta
        print(f"| {theta0:.3g} | {divergence_time(t, reference, theta, 0.01):.2f} "
              f"| {divergence_time(t, reference, theta, 0.1):.2f} |")
    start = 300.0 if quick else 600.0
    window = 100.0 if quick else 200.0
    restarts = [start + 20.0 * k for k in range(3 if quick else 6)]
    ref = simulate(Omega=OMEGA, t_end=start + window, t_eval=np.array(restarts), lyapunov=True,
                   lyapunov_from=start, **params)
    lam, err = ref.lyapunov, ref.lyapunov_stderr
    print(f"\n(2) on the attractor: restarts from the states at tau = {restarts[0]:g}, {restarts[1]:g}, ..., "
          f"{restarts[-1]:g}, Theta perturbed by delta0; largest exponent over {start:g}-{start + window:g}: "
          f"{lam:.4f} ± {err:.4f} per tau (1/lambda = {1 / lam:.3f} tau)")
    print("| delta0 | divergence time to abs(dTheta) > 0.1, mean ± sd over restarts (tau) | ln(0.1/delta0)/lambda (tau) |")
    print("| --- | --- | --- |")
    span = 120.0
    ts = np.linspace(0.0, span, int(span * 200) + 1)
    deltas = [1e-12, 1e-10, 1e-8, 1e-6, 1e-4]
    growth: dict[float, np.ndarray] = {}
    fitted_deltas: list[float] = []
    fitted_times: list[float] = []
    times = {d: [] for d in deltas}
    for k, tau0 in enumerate(restarts):
        found, separations = perturbed_restarts(dict(params, Omega=OMEGA), tau0, float(ref.theta[k]),
                                                float(ref.dtheta[k]), deltas, ts, 0.1)
        for delta0, td, separation in zip(deltas, found, separations):
            if k == 0:
                growth[delta0] = separation
            times[delta0].append(td)
            if math.isfinite(td):
                fitted_deltas.append(delta0)
                fitted_times.append(td)
    for delta0 in deltas:
        values = np.array(times[delta0])
        tp = predicted_divergence_time(delta0, 0.1, lam)
        print(f"| {delta0:.0e} | {np.nanmean(values):.2f} ± {np.nanstd(values):.2f} | {tp:.2f} |")
    if len(fitted_times) >= 3:
        slope, slope_error = divergence_slope(fitted_deltas, fitted_times, 0.1)
        print(f"fit: divergence time = a + b ln(0.1/delta0), b = {slope:.3f} ± {slope_error:.3f} tau "
              f"over {len(fitted_times)} runs; 1/lambda = {1 / lam:.3f} ± {err / lam ** 2:.3f} tau")
    if plot:
        _plot_sensitivity(t, reference, histories, ts, growth, lam, quick)


def _plot_sensitivity(t, reference, histories, ts, growth, lam, quick: bool) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.0))
    shown = t <= 20.0
    a.plot(t[shown], reference[shown], color="k", lw=0.8, label=r"$\Theta_0 = 0$")
    for theta0, colour in zip((1e-5, 4e-5, 1e-4), ("tab:blue", "tab:orange", "tab:red")):
        a.plot(t[shown], histories[theta0][shown], color=colour, lw=0.6, label=rf"$\Theta_0$ = {theta0:g}")
    a.set_xlabel(r"$\tau$")
    a.set_ylabel(r"$\Theta$")
    a.set_title("(a) from rest and from the paper's tilts")
    a.legend(fontsize="small", loc="upper left")
    for delta0, g in growth.items():
        positive = g > 0
        b.semilogy(ts[positive], g[positive], lw=0.6, label=rf"$\delta_0$ = {delta0:.0e}")
        if lam > 0:
            b.semilogy(ts, delta0 * np.exp(lam * ts), color="grey", lw=0.5, ls=":")
    b.axhline(0.1, color="k", lw=0.5, ls="--")
    b.set_ylim(1e-13, 1.0)
    b.set_xlim(0.0, 60.0)
    b.set_xlabel(r"$\tau$ after the restart at $\tau = 600$")
    b.set_ylabel(r"$|\Delta\Theta|$")
    b.set_title(rf"(b) on the attractor; dotted: $\delta_0 e^{{\lambda\tau}}$, $\lambda$ = {lam:.3f}")
    b.legend(fontsize="small", loc="lower right")
    fig.suptitle(r"$A_h$ = 4, $A_v$ = 2.8, e = 0.912, $\Omega_h = \Omega_v$ = 15.708")
    fig.tight_layout()
    raw = ROOT / _raw_png(FIGURES["sensitivity"], quick)
    raw.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(raw, dpi=100)
    plt.close(fig)
    print(f"figure: {raw.relative_to(ROOT)}")


# --- numbers: the atlases ---------------------------------------------------------------------------

FELL = "overturned (lost contact while falling)"
LIFTED = "invalid (lifted off while rocking)"


def reading(ds: Any) -> np.ndarray:
    """Regime names per cell with overturned and invalid split by how the cells ended (the
    package's reading, ``rocksweep.analysis.falls.outcome_names``)."""
    from rocksweep.analysis.falls import outcome_names

    return outcome_names(ds)


def atlas_fractions(path: Path) -> None:
    from rocksweep.atlas.writer import open_atlas

    ds = open_atlas(ROOT / path)
    try:
        names = reading(ds)
        total = names.size
        done = int(np.count_nonzero(names != "not_computed"))
        print(f"\n{path}: {done} of {total} cells computed, axes "
              + " x ".join(f"{d} ({ds[d].size}: {float(ds[d][0]):g}..{float(ds[d][-1]):g})" for d in ds["regime"].dims))
        print("| reading | cells | fraction |")
        print("| --- | --- | --- |")
        values, counts = np.unique(names[names != "not_computed"], return_counts=True)
        for value, count in sorted(zip(values, counts), key=lambda vc: -vc[1]):
            print(f"| {value} | {count} | {count / max(done, 1):.3f} |")
        rocking = np.isin(names, ("periodic", "quasi_periodic", "chaotic", "undecided"))
        if rocking.any():
            shares = ", ".join(f"{k} {np.count_nonzero(names == k) / rocking.sum():.3f}"
                               for k in ("chaotic", "periodic", "quasi_periodic", "undecided"))
            print(f"of the {int(rocking.sum())} cells that rock through the window: {shares}")
        dims = ds["regime"].dims
        if len(dims) == 2:
            for kind in ("chaotic", "undecided", "quasi_periodic", LIFTED, FELL, "overturned (lay flat)"):
                i, j = np.nonzero(names == kind)
                if i.size:
                    a, b = ds[dims[0]].values, ds[dims[1]].values
                    print(f"{kind}: {i.size} cells within {dims[0]} {a[i].min():g}-{a[i].max():g}, "
                          f"{dims[1]} {b[j].min():g}-{b[j].max():g}")
        periods = ds["period"].values[names == "periodic"]
        if periods.size:
            p, n = np.unique(periods, return_counts=True)
            top = sorted(zip(p, n), key=lambda pn: -pn[1])[:8]
            print("periodic cells by period: " + ", ".join(f"P{int(a)}: {b}" for a, b in top))
            if len(dims) == 2:
                a_axis, b_axis = ds[dims[0]].values, ds[dims[1]].values
                for value, _ in top:
                    i, j = np.nonzero((names == "periodic") & (ds["period"].values == value))
                    print(f"  P{int(value)} within {dims[0]} {a_axis[i].min():g}-{a_axis[i].max():g}, "
                          f"{dims[1]} {b_axis[j].min():g}-{b_axis[j].max():g}")
        if len(ds["regime"].dims) == 1:
            _runs(ds, names)
        _boundary(ds, names)
    finally:
        ds.close()


SHORT = {FELL: "fell", "overturned (lay flat)": "lay flat", LIFTED: "lifted off", "quasi_periodic": "quasi-periodic"}


def _runs(ds: Any, names: np.ndarray) -> None:
    """A 1-axis atlas as runs of equal readings (periodic ones with their period and mode), and where
    the strobe amplitude first exceeds 0.1."""
    axis = ds["regime"].dims[0]
    x = ds[axis].values
    labels = []
    for i, name in enumerate(names):
        if name == "periodic":
            period, impacts = int(ds["period"][i]), int(ds["impacts_per_period"][i])
            labels.append(f"P{period} ({impacts // 2}, {period})" if impacts % 2 == 0 else f"P{period}")
        else:
            labels.append(SHORT.get(name, name))
    runs, start = [], 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            span = f"{x[start]:g}" if i - 1 == start else f"{x[start]:g}-{x[i - 1]:g}"
            runs.append(f"{span} {labels[start]}")
            start = i
    print(f"along {axis}: " + "; ".join(runs))
    big = np.flatnonzero(ds["max_abs_theta"].values > 0.1)
    if big.size:
        print(f"max abs Theta first exceeds 0.1 at {axis} = {x[big[0]]:g}")


def _boundary(ds: Any, names: np.ndarray) -> None:
    """Along the second axis: the largest A_h at rest (against the uplift threshold), the smallest A_h
    at which the block falls (overturned, or invalid after |Theta| > 1), and the smallest A_h above
    which every cell falls or lifts off."""
    dims = ds["regime"].dims
    if "A_h" not in dims or len(dims) != 2:
        return
    other = dims[1] if dims[0] == "A_h" else dims[0]
    grid = names if dims[0] == "A_h" else names.T          # (A_h, other)
    falls = np.char.startswith(grid.astype(str), "overturned")
    leaves = falls | np.char.startswith(grid.astype(str), "invalid")
    from rocksweep.analysis.falls import overturning_spectrum

    over_pivot = overturning_spectrum(ds, "A_h", "over_pivot")["onset"].values
    A_h = ds["A_h"].values
    values = ds[other].values
    psi = float(ds["psi"]) if "psi" in ds.coords else math.atan(0.25)
    rows = []
    for j, value in enumerate(values):
        if (grid[:, j] == "not_computed").any():
            continue
        rest = A_h[grid[:, j] == "rest"]
        first = A_h[np.argmax(falls[:, j])] if falls[:, j].any() else math.nan
        stays = np.flatnonzero(~leaves[:, j])
        every = math.nan if stays.size and stays[-1] == A_h.size - 1 else A_h[stays[-1] + 1 if stays.size else 0]
        A_v = value if other == "A_v" else 0.0
        uplift = (1 - psi * A_v) * math.tan(psi) / psi
        rows.append((value, rest.max() if rest.size else math.nan, uplift, first, every, over_pivot[j]))
    if not rows:
        return
    gaps = [row[2] - row[1] for row in rows if math.isfinite(row[1])]
    if gaps:
        print(f"uplift threshold minus largest A_h at rest, over all {len(gaps)} rows: "
              f"{min(gaps):.3f} to {max(gaps):.3f}")
    apart = [row for row in rows if math.isfinite(row[3]) != math.isfinite(row[5])
             or (math.isfinite(row[3]) and not math.isclose(row[3], row[5]))]
    print(f"rows whose first A_h over the pivot is not their first A_h that falls: {len(apart)} of {len(rows)}"
          + "".join(f"; {other} {row[0]:g}: {row[5]:g} over, {row[3]:g} falls" for row in apart[:12]))
    falling = [i for i, row in enumerate(rows) if math.isfinite(row[3])]
    if falling and len(falling) < len(rows):
        print(f"rows with a fall: {len(falling)} of {len(rows)}, {other} {rows[falling[0]][0]:g} to "
              f"{rows[falling[-1]][0]:g}; shown: those rows, and the first row without a fall")
        shown = [falling[i] for i in np.unique(np.linspace(0, len(falling) - 1, min(len(falling), 12)).round().astype(int))]
        after = [i for i in range(len(rows)) if i > falling[-1]]
        pick = np.array(shown + after[:1])
    else:
        pick = np.unique(np.linspace(0, len(rows) - 1, min(len(rows), 11)).round().astype(int))
    print(f"boundaries along {other}:")
    print(f"| {other} | largest A_h at rest | uplift threshold (1 - psi A_v) tan(psi)/psi "
          "| first A_h over the pivot | first A_h that falls | every cell falls or lifts off above A_h |")
    print("| --- | --- | --- | --- | --- | --- |")
    for i in pick:
        value, rest, uplift, first, every, over = rows[i]
        print(f"| {value:g} | {_or_none(rest)} | {uplift:.3f} | {_or_none(over)} | {_or_none(first)} | {_or_none(every)} |")
    print("(none: no such cell in the row's grid)")


def _or_none(x: float) -> str:
    return f"{x:g}" if math.isfinite(x) else "none"


def reading_map(path: Path, out: Path) -> None:
    """The atlas's regimes with overturned and invalid split by how the cells ended, and the uplift
    line (``rocksweep plot ATLAS --kind outcomes``)."""
    from rocksweep.atlas.writer import open_atlas
    from rocksweep.plot.maps import outcome_map

    ds = open_atlas(ROOT / path)
    try:
        x, y = ds["regime"].dims
        (ROOT / out).parent.mkdir(parents=True, exist_ok=True)
        outcome_map(ds, x, y, ROOT / out)
    finally:
        ds.close()


def atlases(quick: bool) -> None:
    for name in ("fig02", "fig08", "fig09", "fig12", "fig13", "fig14", "atlas_ah_av_e1", "atlas_ah_av_e0912", "atlas_ah_omega"):
        path = _atlas_path(FIGURES[name], quick)
        if (ROOT / path).exists():
            atlas_fractions(path)
        else:
            print(f"\n{path}: not computed (run `python scripts/reproduce.py figures --only {name}`)")


# --- command line --------------------------------------------------------------------------------------

def _selected(only: str | None, kinds: tuple[str, ...]) -> list[str]:
    names = [n for n, f in FIGURES.items() if f.kind in kinds]
    if only is None:
        return names
    wanted = [w.strip() for w in only.split(",") if w.strip()]
    unknown = [w for w in wanted if w not in FIGURES]
    if unknown:
        raise SystemExit(f"reproduce.py: unknown figure {unknown[0]!r}; known: {', '.join(FIGURES)}")
    return [w for w in wanted if FIGURES[w].kind in kinds]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="reproduce.py", description=__doc__.splitlines()[0], allow_abbrev=False,
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="\n".join(__doc__.splitlines()[1:]))
    parser.add_argument("what", choices=("figures", "cells", "fig18", "twotrajectory", "sensitivity", "atlases", "all",
                                         "list"))
    parser.add_argument("--quick", action="store_true", help="coarse grids, short runs, images to out/quick/")
    parser.add_argument("--only", default=None, help="comma-separated figure names (fig02, ..., atlas_ah_omega)")
    parser.add_argument("--mpi", type=int, default=1, help="ranks for the job figures (mpiexec -n N; 1: serial)")
    args = parser.parse_args(argv)
    os.chdir(ROOT)
    if args.what == "list":
        for figure in FIGURES.values():
            print(f"{figure.name}:")
            for command in commands(figure, mpi=args.mpi):
                print("   ", shlex.join(command))
        return 0
    if args.what in ("figures", "all"):
        for name in _selected(args.only, ("bifurcation", "cell", "atlas")):
            make_figure(FIGURES[name], args.quick, args.mpi)
    if args.what in ("cells", "all"):
        names = [n for n in _selected(args.only, ("cell", "bifurcation")) if FIGURES[n].kind == "cell" or FIGURES[n].alternatives]
        cells_table(names, args.quick, spots=args.only is None)
    if args.what in ("fig18", "all"):
        fig18_transient(args.quick)
    if args.what in ("twotrajectory", "all"):
        two_trajectory_table(args.quick)
    if args.what in ("sensitivity", "all") or (args.what == "figures" and "sensitivity" in _selected(args.only, ("sensitivity",))):
        sensitivity(args.quick)
        figure = FIGURES["sensitivity"]
        size = shrink(ROOT / _raw_png(figure, args.quick), ROOT / figure.png(args.quick), FIGURE_WIDTH_PX)
        print(f"  -> {figure.png(args.quick)} ({size / 1024:.0f} kB)")
    if args.what in ("atlases", "all"):
        atlases(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
