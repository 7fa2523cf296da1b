"""The one vocabulary: every parameter, record field and method with its name, units, long name
and default, defined here once.

Read by ``cell.py`` (the defaults of ``simulate``), ``cli.py`` / ``cli_sweep.py`` (flags and their
``--help``), ``jobspec.py`` (what a job may give and what it gets when it gives nothing), ``atlas.py``
(the ``units`` and ``long_name`` of every variable) and the plots (axis labels). A name means the
same thing in Python, on the command line (``--A_h``), in a job file (``[parameters] A_h``) and in
the netCDF atlas (variable ``A_h``). Normalisation (docs/model.md §1): Theta = theta/psi, tau = p t,
Omega = omega/p, base accelerations in units of psi g.

This module imports nothing but the standard library, so that the MPI master, the job parser and
``--help`` stay light.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

PAPER_PSI = math.atan(0.25)     # the seed paper's block, B/H = 1/4 (0.24498 rad)
PAPER_OMEGA = 15.708            # the seed paper's forcing frequency omega/p in nearly every figure
REQUIRED = "required"           # the default of a parameter that has none


@dataclass(frozen=True)
class Parameter:
    """A cell parameter: what a job may fix or sweep and a flag of ``rocksweep cell``.

    What values it may take is ``rocksweep.validation``'s one table of rules, not repeated here.
    ``default`` is the one default of Python, command line and jobs: a number, ``REQUIRED``, or a
    word (``"housner"``: 1 - 1.5 sin^2 psi; ``"Omega"``: the horizontal frequency).
    ``label`` is the axis label of a plot (mathtext), ``definition`` what the symbol stands for.
    """

    units: str
    long_name: str
    default: float | str
    label: str
    definition: str = ""

    @property
    def default_text(self) -> str:
        """The default as --help and the README say it."""
        if self.default == REQUIRED:
            return "required"
        if self.default == "housner":
            return "Housner's 1 - 1.5 sin^2 psi (0.912 at B/H = 1/4)"
        if self.default == "Omega":
            return "= Omega"
        if self.default == PAPER_PSI:
            return "atan(1/4) = 0.24498, the paper's block B/H = 1/4"
        return f"{self.default:g}"


PARAMETERS: dict[str, Parameter] = {
    "A_h": Parameter("1", "horizontal acceleration amplitude a_h / (psi g)", REQUIRED,
                     r"$A_h = a_h / (\psi g)$", "a_h: peak horizontal base acceleration"),
    "A_v": Parameter("1", "vertical acceleration amplitude a_v / (psi g)", 0.0,
                     r"$A_v = a_v / (\psi g)$", "a_v: peak vertical base acceleration"),
    "e": Parameter("1", "coefficient of restitution", "housner", r"$e$",
                   "Theta' after an impact = e Theta' before"),
    "Omega": Parameter("1", "horizontal forcing frequency omega_h / p", PAPER_OMEGA,
                       r"$\Omega = \omega_h / p$", "p = sqrt(3 g / (4 R)), R the half-diagonal"),
    "Omega_v": Parameter("1", "vertical forcing frequency omega_v / p", "Omega",
                         r"$\Omega_v = \omega_v / p$"),
    "Phi_h": Parameter("rad", "phase of the horizontal excitation", 0.0, r"$\Phi_h$ (rad)"),
    "Phi_v": Parameter("rad", "phase of the vertical excitation", 0.0, r"$\Phi_v$ (rad)"),
    "psi": Parameter("rad", "slenderness atan(B/H)", PAPER_PSI, r"$\psi = \arctan(B/H)$ (rad)"),
    "theta0": Parameter("1", "initial tilt Theta(0) = theta(0) / psi", 0.0,
                        r"$\Theta_0 = \theta(0) / \psi$"),
    "dtheta0": Parameter("1", "initial rate dTheta/dtau at tau = 0", 0.0,
                         r"$\Theta'_0 = d\Theta/d\tau\,(0)$"),
}

# The block's dimensions, when a job gives them instead of psi (only their ratio enters the model).
BLOCK_PARAMETERS: dict[str, tuple[str, str]] = {"B": ("m", "full width of the block"),
                                                "H": ("m", "full height of the block")}

# name -> (numpy dtype, CF units, long_name) of every scalar the atlas stores per cell
# (the classifier's ``Classification.as_record`` fills them).
#
# The dtype of a float field follows its own error: float32 (2^-24 = 6e-8 relative) where that
# error is far above float32's, float64 where the value is computed to better than float32 keeps.
# The errors: ``python benchmarks/field_precision.py`` (80 cells classified at rtol 1e-10 and at
# 1e-13; benchmarks/results/field_precision.json): the integration's own error of every float
# field is 1e-13 to 1e-11 (medians), far below float32's, so the fields that are float32 are those
# whose error is not the integration's: the statistical estimates (the exponent and its stderr,
# the 0-1 test's K), the repeat residual (it differs by 66 % between the two tolerances: the
# rounding noise of a difference of two nearby states) and a measurement (cpu_seconds).
RECORD_FIELDS: dict[str, tuple[str, str, str]] = {
    "regime": ("int8", "1", "regime code (rocksweep.regimes.REGIMES)"),
    "period": ("int16", "1", "period of the strobe sequence in forcing cycles (0: not periodic)"),
    "impacts_per_period": ("int32", "1", "impacts per period (0: not periodic)"),
    # a finite-time estimate: its error is its stderr (1e-3 .. 1e-2 per tau), not float32's; an
    # early-stopped orbit's exact one is ln|floquet_1| / (period 2 pi / Omega), from float64 fields
    "lyapunov": ("float32", "1", "largest Lyapunov exponent per unit normalised time tau"),
    "lyapunov_stderr": ("float32", "1", "standard error of the largest Lyapunov exponent"),  # an error itself
    # a statistic of the strobe sequence, decided against thresholds 0.1 / 0.9 (docs/calibration.md)
    "zero_one_K": ("float32", "1", "K of the 0-1 test for chaos on strobe Theta^2 (NaN: not computed)"),
    "bands": ("int16", "1", "n of the strobe sequence's band lag: it comes back within half its extent "
                            "after n cycles (0: not tested or none); tested where the exponent is positive"),
    "zero_one_K_bands": ("float32", "1", "K of the 0-1 test on every n-th strobe Theta^2, n = bands, median over "
                                         "the n phases (NaN: not computed)"),
    # a multiple of the job's window, exact: float64 keeps the job's value
    "window": ("float64", "1", "length in normalised time tau of the window the label was decided over; a cell "
                               "extended while undecided: longer than the job's window w0 and starting at "
                               "transient + window - w0 (NaN: stopped early, see t_stopped)"),
    # a residual near the rounding of two nearby states: 66 % apart between rtol 1e-10 and 1e-13
    "repeat_distance": ("float32", "1",
                        "strobe repeat residual at the period, or its minimum over periods if not periodic"),
    # the integration's values, to 1e-12: field_precision's medians 2e-12 (max_abs_theta), 1e-13
    # (t_liftoff), 2e-13 (mu_required), 3e-13 (min_normal_force); t_overturn and t_unstable are events
    # located as t_liftoff is (no cell of the measured grid fell)
    "max_abs_theta": ("float64", "1", "largest |Theta| = |theta|/psi reached"),
    "t_overturn": ("float64", "1", "normalised time tau of overturning (NaN: never); a fall: when contact was lost"),
    "t_unstable": ("float64", "1", "first normalised time tau with |Theta| > 1 (NaN: never)"),
    "t_liftoff": ("float64", "1", "normalised time tau at which the normal force reached zero (NaN: never)"),
    "n_impacts": ("int32", "1", "impacts over the whole run"),
    "mu_required": ("float64", "1", "largest |F|/N seen: friction coefficient needed not to slide"),
    "min_normal_force": ("float64", "1", "smallest normal force on the pivot seen, N/(M g), M the block's mass"),
    "status_code": ("int8", "1", "how the integration ended (the codes and texts: this variable's flag_values, "
                                 "flag_meanings and comment; rocksweep.status; -1: failed or not computed)"),
    "t_stopped": ("float64", "1", "normalised time tau at which an early-stopped cell stopped (NaN: full protocol)"),
    # Newton's orbit and its multipliers: to 1e-11 (field_precision's medians: 1e-12 and 2e-12 the
    # multipliers' parts, 8e-12 and 4e-13 the orbit's point); t_stopped, a strobe time, the same in
    # both runs (median 0)
    "floquet_1_re": ("float64", "1", "Floquet multiplier of largest modulus of the periodic orbit, real part (NaN: none)"),
    "floquet_1_im": ("float64", "1", "Floquet multiplier of largest modulus, imaginary part"),
    "floquet_2_re": ("float64", "1", "the other Floquet multiplier, real part"),
    "floquet_2_im": ("float64", "1", "the other Floquet multiplier, imaginary part"),
    "periodic_theta": ("float64", "1", "Theta of the periodic orbit at the strobe phase, first point of its cycle"),
    "periodic_dtheta": ("float64", "1", "dTheta/dtau of the periodic orbit at that point"),
    # what an early stop's status text names besides the fields above (rocksweep.status.early_stop_message)
    "newton_steps": ("int8", "1", "Newton steps of the solve that converged the periodic orbit an early-stopped "
                                  "cell stopped on, on its own period (0: none)"),
    "floquet_first": ("int8", "1", "which Floquet multiplier the eigenvalue solver gave first, as the status text "
                                   "names their moduli: 1 or 2 (0: no orbit)"),
}

# What a job's ``[robustness]`` table adds per cell (``rocksweep.sweep.engine``; the rules of
# ``rocksweep.analysis.attractors``): the cell is multistable where n_attractors > 1.
ROBUSTNESS_FIELDS: dict[str, tuple[str, str, str]] = {
    "n_attractors": ("int16", "1",
                     "distinct attractors reached from the cell's start and its robustness.starts extra starts"),
    # a fraction of a few starts: its own error is 1 / sqrt(starts), not float32's
    "label_agreement": ("float32", "1",
                        "fraction of the extra starts whose label (regime and period) is the cell's"),
}

# Plot labels of the record fields a map can be coloured by (``rocksweep plot --color_by``).
FIELD_LABELS: dict[str, str] = {
    "regime": "regime",
    "period": "period (forcing cycles)",
    "lyapunov": r"largest Lyapunov exponent $\lambda$ (per unit $\tau$)",
    "mu_required": r"friction needed not to slide, $\max |F|/N$",
    "zero_one_K": "K of the 0-1 test",
    "max_abs_theta": r"$\max |\Theta|$",
    "min_normal_force": r"$\min N/(M g)$",
    "n_attractors": "distinct attractors from the extra starts",
    "label_agreement": "fraction of extra starts with the cell's label",
}

# The integration methods of ``simulate(method=...)`` (their kernel codes: ``rocksweep.cell.METHOD_CODES``).
METHODS: dict[str, str] = {
    "taylor": "Taylor series of the equation, order and step from rtol (Jorba & Zou), events on the series",
    "dop853": "adaptive Dormand-Prince 8(5,3), events located on its dense output",
    "paper": "the seed paper's scheme: Ralston RK2 at a fixed step (0.004), cut near impacts",
}
DEFAULT_METHOD = "taylor"

# What counts as overturning (``simulate(overturn_criterion=...)``, docs/model.md §5).
OVERTURN_CRITERIA: dict[str, str] = {
    "fall": "the block lies flat, or loses contact past the pivot moving away",
    "over_pivot": "the first |Theta| > 1, the centre of mass over the pivot",
}

# The run of one cell, as ``simulate``, ``rocksweep cell`` and the classifier's defaults set it.
DEFAULT_T_END = 800.0           # tau: the paper's run
DEFAULT_TRANSIENT_FRACTION = 0.75   # strobes and exponent over the last quarter (600-800 of 800)
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-12

# Names of simulate keywords as the command line spells them, for errors in the user's words.
CLI_NAMES: dict[str, str] = {"strobe_from": "--transient", "lyapunov_from": "--transient",
                             "t_eval": "--samples"}


def flag(name: str) -> str:
    """The command-line flag of a vocabulary name: ``A_h`` -> ``--A_h``, ``t_end`` -> ``--t_end``."""
    return CLI_NAMES.get(name, f"--{name}")


def parameter_help(name: str) -> str:
    """``--help`` text of a parameter flag: long name, units, definition, default."""
    p = PARAMETERS[name]
    units = "nondimensional" if p.units == "1" else p.units
    text = f"{p.long_name} [{units}]"
    if p.definition:
        text += f"; {p.definition}"
    return f"{text} (required)" if p.default == REQUIRED else f"{text} (default: {p.default_text})"


def axis_label(name: str, units: str | None = None) -> str:
    """A plot's label for a parameter or record field, with its definition where it has one."""
    if name in PARAMETERS:
        return PARAMETERS[name].label
    if name in FIELD_LABELS:
        return FIELD_LABELS[name]
    return name if units in (None, "", "1") else f"{name} ({units})"
