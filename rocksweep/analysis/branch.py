"""What a continuation returns: a followed branch of periodic orbits and its located bifurcations
(``rocksweep.analysis.continuation`` computes them; the kinds and ends are explained there), and
the branch as an xarray Dataset, the form the command line writes to netCDF."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# |mu| this close to 1 is the unit circle, within the noise of M (~1e-12 at the default tolerances)
STABILITY_NOISE = 1e-9
KINDS = ("fold", "branch_point", "period_doubling", "neimark_sacker")
ENDS = ("stop", "max_points", "grazing", "lift_off", "overturn", "rest", "period_drop", "bound", "newton_failure",
        "budget")
# the kinds and ends as printed and drawn for a reader; the codes above stay the values of the
# branch files' `end` and `bifurcation_kind` and of ``Branch.end``
WORDS = {"fold": "fold", "branch_point": "branch point", "period_doubling": "period doubling",
         "neimark_sacker": "Neimark-Sacker", "stop": "stop reached", "max_points": "point budget spent",
         "grazing": "grazing", "lift_off": "lift-off", "overturn": "overturn", "rest": "rest",
         "period_drop": "period drop", "bound": "parameter bound", "newton_failure": "Newton failed",
         "budget": "kernel budget spent"}


def in_words(code: str) -> str:
    """A bifurcation kind or a branch end as words ("period_drop" -> "period drop")."""
    return WORDS.get(code, code.replace("_", " "))


class SeedError(ValueError):
    """A seed that gives no periodic orbit to follow (chaotic, at rest, fell, Newton failed)."""


@dataclass
class Bifurcation:
    """A located bifurcation: ``kind`` (``KINDS``), the parameter ``value``, the periodic point
    (Theta, Theta') at the strobe phase and the multipliers there; ``precision`` is the width in the
    parameter of the last bracket (or secant step) of its location."""

    kind: str
    value: float
    theta: float
    dtheta: float
    multipliers: np.ndarray
    precision: float
    index: int                      # its position in the branch's points
    period: int
    section_phase: float = 0.0      # where Newton located it: the section's phase and point there
    section_point: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))

    def __str__(self) -> str:
        mods = ", ".join(f"{m:.6g}" for m in self.multipliers)
        return (f"{in_words(self.kind)} at {self.value:.12g} (+- {self.precision:.1e}): point ({self.theta:.8g}, "
                f"{self.dtheta:.8g}), multipliers {mods}")


@dataclass
class Branch:
    """A followed branch of period-n orbits. Arrays along the branch, in order of arclength;
    ``end`` (one of ``ENDS``) and ``end_reason`` say why it stops; ``complete`` is False when it
    stopped on a budget (``max_points``) with the branch going on."""

    param: str
    period: int
    stop: float
    cell: dict[str, Any]
    arclength: np.ndarray
    value: np.ndarray
    theta: np.ndarray                # the periodic point at the paper's strobe phase 0 (first of the cycle)
    dtheta: np.ndarray
    strobe_theta: np.ndarray         # (points, n): the whole cycle at phase 0, the bifurcation diagram's dots
    strobe_dtheta: np.ndarray
    section_phase: np.ndarray        # the section's forcing phase (rad) Newton worked on (module doc)
    section_theta: np.ndarray
    section_dtheta: np.ndarray
    multipliers: np.ndarray          # (points, 2) complex, largest modulus first
    impacts: np.ndarray
    min_impact_speed: np.ndarray
    min_turning_height: np.ndarray
    min_normal_force: np.ndarray
    max_abs_theta: np.ndarray
    mu_required: np.ndarray
    newton_iterations: np.ndarray
    bifurcations: list[Bifurcation]
    end: str
    end_reason: str
    end_value: float
    end_precision: float
    kernel_runs: int
    seconds: float
    located: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=object))   # kind at the point, or ""
    Omega_v_tied: bool = True        # Omega_v moves with Omega (it was not given)

    @property
    def complete(self) -> bool:
        return self.end != "max_points"

    @property
    def stable(self) -> np.ndarray:
        """Attracting: both multipliers inside the unit circle by more than the integration's noise
        (at e = 1 the map keeps areas and no orbit attracts: |mu| = 1 to ~1e-12 is neutral, not stable)."""
        return np.max(np.abs(self.multipliers), axis=1) < 1.0 - STABILITY_NOISE

    @property
    def mode(self) -> list[tuple[int, int]]:
        """(m, n) at each point: n forcing cycles, 2m impacts per period (docs/model.md §7)."""
        return [(int(k) // 2, self.period) for k in self.impacts]

    def __len__(self) -> int:
        return int(self.value.size)

    def summary(self) -> str:
        lines = [f"period-{self.period} branch in {self.param}: {len(self)} points, {self.param} from "
                 f"{self.value[0]:.8g} to {self.value[-1]:.8g}; ends ({in_words(self.end)}): {self.end_reason}"]
        lines += [f"  {b}" for b in self.bifurcations]
        lines.append(f"  cost: {self.kernel_runs} kernel runs, {self.seconds:.3g} s")
        return "\n".join(lines)

    def to_dataset(self):
        """The branch as an xarray Dataset over ``point``, the bifurcations over ``bifurcation``, each
        variable with its ``long_name`` and ``units``; the cell and the end in the attributes."""
        import xarray as xr

        from rocksweep.vocabulary import PARAMETERS as VOCABULARY

        unit = VOCABULARY[self.param].units if self.param in VOCABULARY else "1"
        mu = self.multipliers
        point_vars = {
            self.param: (self.value, f"continued parameter {self.param}", unit),
            "arclength": (self.arclength, "arclength along the branch in (Theta, Theta'/Omega, parameter)", "1"),
            "theta": (self.theta, "Theta of the periodic point at the strobe phase", "1"),
            "section_phase": (self.section_phase, "forcing phase of the section Newton worked on", "rad"),
            "section_theta": (self.section_theta, "Theta of the periodic point on that section", "1"),
            "section_dtheta": (self.section_dtheta, "dTheta/dtau of the periodic point on that section", "1"),
            "dtheta": (self.dtheta, "dTheta/dtau of the periodic point at the strobe phase", "1"),
            "multiplier_1_re": (mu[:, 0].real, "Floquet multiplier of largest modulus, real part", "1"),
            "multiplier_1_im": (mu[:, 0].imag, "Floquet multiplier of largest modulus, imaginary part", "1"),
            "multiplier_2_re": (mu[:, 1].real, "second Floquet multiplier, real part", "1"),
            "multiplier_2_im": (mu[:, 1].imag, "second Floquet multiplier, imaginary part", "1"),
            "stable": (self.stable.astype(np.int8), "1 if both multipliers lie inside the unit circle", "1"),
            "impacts_per_period": (self.impacts.astype(np.int32), "impacts per period (2m of the mode (m, n))", "1"),
            "min_impact_speed": (self.min_impact_speed, "smallest |dTheta/dtau| at an impact", "1"),
            "min_turning_height": (self.min_turning_height, "smallest |Theta| at a turn that misses the base", "1"),
            "min_normal_force": (self.min_normal_force, "smallest normal force N/(M g) on the orbit", "1"),
            "max_abs_theta": (self.max_abs_theta, "largest |Theta| on the orbit", "1"),
            "mu_required": (self.mu_required, "largest |F|/N on the orbit (friction needed not to slide)", "1"),
            "newton_iterations": (self.newton_iterations.astype(np.int32), "Newton iterations of the corrector", "1"),
            "located": (np.array([str(k) for k in self.located], dtype=str), "bifurcation located at this point, or empty", "1"),
        }
        data = {name: ("point", values, {"long_name": long, "units": u}) for name, (values, long, u) in point_vars.items()}
        data["strobe_theta"] = (("point", "cycle"), self.strobe_theta,
                                {"long_name": "Theta at the strobe phase, each point of the cycle", "units": "1"})
        data["strobe_dtheta"] = (("point", "cycle"), self.strobe_dtheta,
                                 {"long_name": "dTheta/dtau at the strobe phase, each point of the cycle", "units": "1"})
        b = self.bifurcations
        bif_vars = {
            "bifurcation_kind": (np.array([x.kind for x in b], dtype=str), "kind of the bifurcation", "1"),
            "bifurcation_value": (np.array([x.value for x in b], dtype=float), f"{self.param} at the bifurcation", unit),
            "bifurcation_precision": (np.array([x.precision for x in b], dtype=float), "width of the last bracket in the parameter", unit),
            "bifurcation_theta": (np.array([x.theta for x in b], dtype=float), "Theta of the periodic point there", "1"),
            "bifurcation_dtheta": (np.array([x.dtheta for x in b], dtype=float), "dTheta/dtau of the periodic point there", "1"),
            "bifurcation_point": (np.array([x.index for x in b], dtype=np.int32), "index of its point on the branch", "1"),
        }
        for i in (0, 1):
            m = np.array([x.multipliers[i] for x in b], dtype=complex)
            bif_vars[f"bifurcation_multiplier_{i + 1}_re"] = (m.real, f"multiplier {i + 1} there, real part", "1")
            bif_vars[f"bifurcation_multiplier_{i + 1}_im"] = (m.imag, f"multiplier {i + 1} there, imaginary part", "1")
        data.update({name: ("bifurcation", values, {"long_name": long, "units": u})
                     for name, (values, long, u) in bif_vars.items()})
        attrs = {f"cell_{k}": (v if isinstance(v, (int, float, str)) else str(v)) for k, v in self.cell.items()}
        attrs.update(param=self.param, period=self.period, stop=self.stop, end=self.end, end_reason=self.end_reason,
                     end_value=self.end_value, end_precision=self.end_precision, complete=int(self.complete),
                     kernel_runs=self.kernel_runs, seconds=self.seconds)
        return xr.Dataset(data, attrs=attrs)


__all__ = ["Bifurcation", "Branch", "ENDS", "KINDS", "SeedError", "WORDS", "in_words"]
