"""The colours of every rocksweep figure: one per regime, the same in regime maps, bifurcation
diagrams, basins and outcome maps, and told apart by readers with colour-vision deficiency.

The regimes take the Okabe-Ito palette (periodic blue, quasi-periodic bluish green, chaotic
vermillion, undecided orange, invalid reddish purple), a near-black for overturned, pale tones for
rest and for cells not computed, and wine for failed. The periods of a ``color_by="period"`` map
and of the basins' cycles are a categorical palette (a period is a category, not a magnitude),
chosen so that no period looks like a regime drawn beside it.

"Told apart" is measured: ``separation`` is the smallest CIE 1976 colour difference (Delta E in
CIELAB) between any two colours of a set, as seen with normal vision and as simulated for
protanopia, deuteranopia and tritanopia (Machado, Oliveira & Fernandes, IEEE TVCG 15 (2009) 1291,
severity 1, applied to linear RGB). The palettes here keep it above ``MIN_SEPARATION`` (regimes:
14.9, regimes and periods together: 13.5; tests/plot/test_plot_maps.py); the previous ones fell to
9.2 between chaotic red and quasi-periodic green for a deuteranope.
"""
from __future__ import annotations

import itertools
from typing import Iterable

import numpy as np

REGIME_COLOURS: dict[str, str] = {
    "not_computed": "#d0d0d0",
    "rest": "#fae9a0",
    "periodic": "#0072b2",
    "quasi_periodic": "#009e73",
    "chaotic": "#d55e00",
    "overturned": "#1a1a1a",
    "invalid": "#cc79a7",
    "undecided": "#e69f00",
    "failed": "#882255",
}
# ``color_by="period"`` and the cycles of a basins figure: the periodic cells by their period;
# other periods share "longer period" (a map) or take it too (basins). The periods of a doubling
# cascade (2, 4, 8, 16), which sit beside chaos, take the colours farthest from chaotic vermillion.
PERIOD_COLOURS: dict[str, str] = {
    "P1": "#0077bb", "P2": "#a6d854", "P3": "#8c564b", "P4": "#00441b", "P5": "#e5c494", "P6": "#40004b",
    "P8": "#4b0082", "P16": "#17becf", "longer period": "#999933",
}
# continued branches and two-parameter curves (rocksweep.plot.branches): lines by period, drawn over
# a bifurcation diagram's regime-coloured points, so each is kept apart from the others and from
# every regime colour beneath (23.5 and 15.5, tests/plot/test_plot_maps.py). The periods of a
# doubling cascade (1, 2, 4, 8, 16, then "longer period") take hues apart from one another: the
# dark green and dark brown the cascade's 4 and 16 had were 8.9 apart for a protanope.
BRANCH_COLOURS: dict[str, str] = {
    "P1": "#0000dd", "P2": "#bb0000", "P3": "#770011", "P4": "#779955", "P6": "#550099", "P8": "#771177",
    "P16": "#dd55dd", "longer period": "#555555",
}
# ``kind="outcomes"``: overturned and invalid cells split by how they ended, in the greys and purples
# of their regimes, the other regimes in theirs
OUTCOME_COLOURS: dict[str, str] = {
    "not_computed": REGIME_COLOURS["not_computed"],
    "rest": REGIME_COLOURS["rest"],
    "periodic": REGIME_COLOURS["periodic"],
    "quasi_periodic": REGIME_COLOURS["quasi_periodic"],
    "chaotic": REGIME_COLOURS["chaotic"],
    "undecided": REGIME_COLOURS["undecided"],
    "overturned (lay flat)": "#1a1a1a",
    "overturned (lost contact while falling)": "#808080",
    "overturned (over the pivot)": "#b0b0b0",
    "invalid (lifted off while rocking)": REGIME_COLOURS["invalid"],
    "invalid (|A_v| psi >= 1)": "#c2a5cf",
    "invalid (over the pivot, then lifted off)": "#8e3b70",
    "failed": REGIME_COLOURS["failed"],
    "unknown": "#ffffff",
}
# ``color_by="n_attractors"``: 0 (every run came to rest or fell), 1, 2, 3, 4 or more distinct
# attractors among a cell's runs; a light-to-dark ramp (a count is a magnitude)
N_ATTRACTORS_COLOURS: dict[str, str] = {"0": "#f7f7f7", "1": "#cccccc", "2": "#fdb863", "3": "#e66101",
                                        "4 or more": "#5e3c99"}
MIN_SEPARATION = 12.0
# the outcome map has 14 colours, 4 of them shades of its regimes' grey and purple: 9 (9.5 measured)
MIN_OUTCOME_SEPARATION = 9.0

# Machado, Oliveira & Fernandes (2009), severity 1.0, on linear RGB
_VISION = {
    "normal": np.eye(3),
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}
_SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
_WHITE = np.array([0.95047, 1.0, 1.08883])


def _linear(colour: str) -> np.ndarray:
    code = colour.lstrip("#")
    c = np.array([int(code[i:i + 2], 16) for i in (0, 2, 4)]) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _lab(linear: np.ndarray) -> np.ndarray:
    xyz = _SRGB_TO_XYZ @ linear / _WHITE
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16.0 / 116.0)
    return np.array([116.0 * f[1] - 16.0, 500.0 * (f[0] - f[1]), 200.0 * (f[1] - f[2])])


def separation(colours: Iterable[str]) -> tuple[float, str, str, str]:
    """The smallest Delta E (CIE 1976) between two of ``colours`` over the four kinds of vision,
    with the vision and the two colours where it occurs."""
    colours = list(dict.fromkeys(colours))
    worst = (float("inf"), "", "", "")
    for vision, matrix in _VISION.items():
        seen = {c: _lab(np.clip(matrix @ _linear(c), 0.0, 1.0)) for c in colours}
        for a, b in itertools.combinations(colours, 2):
            distance = float(np.linalg.norm(seen[a] - seen[b]))
            if distance < worst[0]:
                worst = (distance, vision, a, b)
    return worst


def period_colour(period: int, palette: dict[str, str] = PERIOD_COLOURS) -> str:
    """The colour of a period-``period`` cycle in ``palette`` (``longer period`` beyond its periods)."""
    return palette.get(f"P{int(period)}", palette["longer period"])


__all__ = ["BRANCH_COLOURS", "MIN_OUTCOME_SEPARATION", "MIN_SEPARATION", "N_ATTRACTORS_COLOURS", "OUTCOME_COLOURS", "PERIOD_COLOURS", "REGIME_COLOURS",
           "period_colour", "separation"]
