"""One cell: ``rocksweep.simulate``, checked parameters in, a ``Response`` out.

A thin layer over ``rocksweep.kernel.loop.simulate_cell``: it validates, builds the parameter vector,
the sample and strobe times, and names what the kernel returns. All quantities are normalised as
in docs/model.md §1: Theta = theta/psi, tau = p t, Omega = omega/p, accelerations A psi g.
"""
from __future__ import annotations

import inspect
import math
import struct
from operator import itemgetter
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from rocksweep import status as statuses
from rocksweep.kernel import loop as kernel
from rocksweep.model import housner_restitution
from rocksweep.plain import plain
from rocksweep.kernel.dynamics import (I_A_H, I_A_V, I_E, I_IN_PHASE, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI,
                                N_PAR)
from rocksweep.validation import check, check_cell, check_inputs
from rocksweep.vocabulary import (DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, DEFAULT_T_END, PAPER_OMEGA,
                                  PAPER_PSI)

# the kernel's code for each method of rocksweep.vocabulary.METHODS
METHOD_CODES = {"taylor": kernel.METHOD_TAYLOR, "dop853": kernel.METHOD_DOP853, "paper": kernel.METHOD_PAPER}


@dataclass
class Response:
    """What one cell did. Times in tau, angles in Theta = theta/psi, rates in dTheta/dtau."""

    state: str                   # "rest" | "rocking" | "overturned" | "invalid", at the end
    status: str                  # how the integration ended, in words
    status_code: int             # rocksweep.status.STATUS_* (decisions use the code, not the words)
    t_end: float                 # the requested end time
    t_final: float               # where the integration stopped
    t_eval: np.ndarray
    theta: np.ndarray            # Theta at t_eval (NaN after overturning or lift-off)
    dtheta: np.ndarray
    impact_times: np.ndarray
    impact_velocities: np.ndarray  # pre-impact Theta'
    strobe_times: np.ndarray
    strobe_theta: np.ndarray
    strobe_dtheta: np.ndarray
    t_overturn: float            # NaN if it did not overturn (a fall: when it lost contact)
    t_unstable: float            # first |Theta| > 1 (centre of mass over the pivot), NaN if never
    t_liftoff: float             # when the normal force reached zero (a fall or lift-off), NaN if never
    max_abs_theta: float
    min_normal_force: float      # min N/(M g) over the continuous trajectory (rocking and rest)
    mu_required: float           # max |F|/N over it: friction coefficient needed not to slide
    lyapunov: float              # largest exponent per unit tau over the window (NaN if not asked)
    lyapunov_stderr: float
    lyapunov_from: float
    n_steps: int
    n_rhs: int
    n_rest: int                  # times the block came to rest
    time_at_rest: float
    parameters: dict[str, Any] = field(default_factory=dict)
    theta_final: float = math.nan  # the state where the integration stopped (t_final)
    dtheta_final: float = math.nan
    min_impact_speed: float = math.inf    # smallest |Theta'| at an impact: near 0 at a grazing impact
    min_turning_height: float = math.inf  # smallest |Theta| at a turn towards the base that missed it
    candidate_period: int = 0       # the online periodicity test: period n of the candidate (0: none)
    candidate_strobe: int = -1      # and the index in strobe_times of its strobe point
    run: CellRun | None = field(default=None, repr=False, compare=False)  # how it was run (None: no kernel run)

    @property
    def n_impacts(self) -> int:
        return int(self.impact_times.size)

    @property
    def forcing_period(self) -> float:
        return 2.0 * math.pi / self.parameters["Omega"]

    @property
    def lyapunov_per_period(self) -> float:
        """The exponent per forcing period (the strobe map's exponent)."""
        return self.lyapunov * self.forcing_period

    def to_dict(self) -> dict[str, Any]:
        """Plain types only (arrays as lists, non-finite floats as None): ready for JSON."""
        out: dict[str, Any] = {}
        for key, value in asdict(replace(self, run=None)).items():
            if key != "run":
                out[key] = plain(value)
        out["n_impacts"] = self.n_impacts
        return out


def _finite(name: str, value: Any) -> float:
    if type(value) is float:  # the common case: no conversion to try
        if math.isfinite(value):
            return value
        raise ValueError(f"`{name}` must be finite (got {value!r})")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a real number (got {value!r})") from None
    if not math.isfinite(number):
        raise ValueError(f"`{name}` must be finite (got {value!r})")
    return number


def _strobe_times(Omega: float, Phi: float, start: float, t_end: float) -> np.ndarray:
    """tau_k = (2 pi k - Phi)/Omega for every k with start <= tau_k <= t_end (docs/model.md §6)."""
    k_first = math.ceil((start * Omega + Phi) / (2.0 * math.pi) - 1e-12)
    k_last = math.floor((t_end * Omega + Phi) / (2.0 * math.pi) + 1e-12)
    k = np.arange(k_first, k_last + 1, dtype=np.float64)
    times = (2.0 * math.pi * k - Phi) / Omega
    return times[(times >= start - 1e-12) & (times <= t_end)]


# Strobe times by (Omega, Phi, first time, t_end): every cell of a job with the same forcing and
# window has the same ones, and computing them costs as much as the kernel's set-up. Kept up to
# STROBE_CACHE_ENTRIES windows (the oldest dropped first) of at most STROBE_CACHE_POINTS points each.
# The kernel only reads them; a Response that leaves ``simulate`` gets its own copy.
STROBE_CACHE_ENTRIES = 64
STROBE_CACHE_POINTS = 1 << 16
_STROBE_CACHE: dict[tuple[float, float, float, float], np.ndarray] = {}


def strobe_times(Omega: float, Phi: float, start: float, t_end: float) -> np.ndarray:
    """``_strobe_times``, computed once per window and shared: do not write into the array."""
    key = (Omega, Phi, start, t_end)
    times = _STROBE_CACHE.get(key)
    if times is None:
        times = _strobe_times(Omega, Phi, start, t_end)
        if times.size <= STROBE_CACHE_POINTS:
            if len(_STROBE_CACHE) >= STROBE_CACHE_ENTRIES:
                del _STROBE_CACHE[next(iter(_STROBE_CACHE))]
            _STROBE_CACHE[key] = times
    return times


def parameter_vector(A_h: float, A_v: float, e: float, Omega: float, Omega_v: float, Phi_h: float,
                     Phi_v: float, psi: float) -> np.ndarray:
    """The kernel's parameter vector (layout: the ``I_*`` indices of ``rocksweep.kernel.dynamics``)."""
    par = [0.0] * N_PAR
    par[I_A_H], par[I_A_V], par[I_E], par[I_PSI] = A_h, A_v, e, psi
    par[I_OMEGA_H], par[I_OMEGA_V], par[I_PHI_H], par[I_PHI_V] = Omega, Omega_v, Phi_h, Phi_v
    both = A_h != 0.0 and A_v != 0.0
    par[I_IN_PHASE] = 1.0 if both and Omega_v == Omega and Phi_v == Phi_h else 0.0
    return np.array(par, dtype=np.float64)


def simulate(A_h: float, A_v: float = 0.0, e: float | None = None, Omega: float = PAPER_OMEGA,
             t_end: float = DEFAULT_T_END, Omega_v: float | None = None, Phi_h: float = 0.0,
             Phi_v: float = 0.0, psi: float = PAPER_PSI, theta0: float = 0.0, dtheta0: float = 0.0,
             t_eval: Any = None, strobe_from: float | None = None, lyapunov: bool = False,
             lyapunov_from: float | None = None, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL,
             method: str = DEFAULT_METHOD, overturn_angle: float = math.pi / 2,
             overturn_criterion: str = "fall", strobe_on: str = "horizontal",
             paper_step: float = kernel.PAPER_STEP, max_steps: int = 20_000_000,
             max_events: int = 2_000_000, periodic_candidates: int = 0, candidate_tol: float = 1e-5,
             candidate_after: float = 0.0) -> Response:
    """Integrate one cell of the rocking block under two-dimensional harmonic excitation.

    The defaults are the ones of ``rocksweep cell`` and of job files (``rocksweep.vocabulary``, the
    README's table): the horizontal amplitude is required, the vertical one is 0.

    A_h, A_v    horizontal / vertical acceleration amplitudes in units of psi g (A_h = 1 is the
                static uplift threshold to first order in psi); A_h required, A_v 0
    e           restitution coefficient in [0, 1]; None (the default): Housner's 1 - 1.5 sin^2 psi
    Omega       horizontal forcing frequency omega/p (15.708, the paper's); Omega_v the vertical
                one (None: = Omega)
    Phi_h, Phi_v phases (rad, 0); psi slenderness atan(B/H) in (0, pi/2) (atan(1/4), the paper's)
    theta0, dtheta0  initial Theta and dTheta/dtau (0, 0: at rest)
    t_end       end of the run in tau (800, the paper's)
    t_eval      sample times for the time history (None: none kept)
    strobe_from first Poincare time kept (None: 0); strobes are at the same phase of the
                horizontal (or, with strobe_on="vertical", the vertical) excitation
    lyapunov    integrate the tangent dynamics and return the largest exponent over
                [lyapunov_from, t_end] (None: the last quarter of the run)
    rtol, atol  tolerances of the adaptive methods (ignored by method="paper"; "taylor" takes
                its order and steps from rtol alone)
    method      "taylor" (Taylor series, events on the series), "dop853" (adaptive, events on its
                dense output) or "paper" (Ralston RK2 at a fixed
                step ``paper_step``, 0.004 in the paper, cut by 10 at an impact until |Theta| <= 1e-6)
    max_steps, max_events  budgets: a cell that exhausts one ends with a status that says so
    overturn_angle  |theta| (rad) at which the block counts as overturned (pi/2: on its side)
    periodic_candidates  > 0: the online periodicity test looks for periods up to this many
                forcing cycles in the strobe points (kept from tau = 0, whatever strobe_from says,
                and all returned); the run stops at the first candidate (|x_k - x_(k-n)| <=
                ``candidate_tol`` in max(|Theta|, |Theta'|/Omega) and not growing, at tau >=
                ``candidate_after``) with status STATUS_CANDIDATE; ``rocksweep.analysis.periodic`` confirms it
    overturn_criterion  "fall" (default): overturned when |theta| reaches ``overturn_angle`` or
                the block loses contact while past the pivot and moving away (docs/model.md §5);
                "over_pivot": overturned at the first |Theta| > 1 (the centre of mass passes over
                the pivot), as in much of the engineering literature
    """
    # check_cell's checks in its order (psi, e, the inputs of _SIMULATE_CHECKED, Omega_v), positional:
    # a keyword call of twenty inputs, and the dicts made from it, cost microseconds
    psi = check("psi", psi)
    e = housner_restitution(psi) if e is None else check("e", e)
    (A_h, A_v, Omega, Phi_h, Phi_v, theta0, dtheta0, rtol, atol, method, overturn_angle, overturn_criterion, strobe_on,
     paper_step, max_steps, max_events) = check_inputs(
        _SIMULATE_CHECKED, (A_h, A_v, Omega, Phi_h, Phi_v, theta0, dtheta0, rtol, atol, method, overturn_angle,
                            overturn_criterion, strobe_on, paper_step, max_steps, max_events),
        _SIMULATE_CHECKED_DEFAULTS, psi)
    Omega_v = Omega if Omega_v is None else check("Omega_v", Omega_v)
    # CheckedCell.simulate's run, without the CheckedCell: made to share a cell's checks between its
    # runs, it would serve one run here, and making it, the keyword call into it, its copy of the
    # parameters and its table of CellRuns were 8-9 % of a call (``benchmarks/simulate_overhead.py``;
    # the window's checks and the Response are the same functions, ``_checked_window`` and ``_run_response``)
    par = parameter_vector(A_h, A_v, e, Omega, Omega_v, Phi_h, Phi_v, psi)
    t_end, times, first_strobe, lyapunov, lyapunov_from, periodic_candidates, candidate_tol, candidate_after = (
        _checked_window(t_end, t_eval, strobe_from, lyapunov, lyapunov_from, periodic_candidates, candidate_tol,
                        candidate_after))
    strobes = strobe_times(*_strobe_excitation(strobe_on, Omega, Omega_v, Phi_h, Phi_v), first_strobe, t_end)
    # in PARAMETER_KEYS' order (tests/test_cell.py checks it): a dict display costs half of a zip's
    parameters = {"A_h": A_h, "A_v": A_v, "e": e, "Omega": Omega, "Omega_v": Omega_v, "Phi_h": Phi_h, "Phi_v": Phi_v,
                  "psi": psi, "theta0": theta0, "dtheta0": dtheta0, "t_end": t_end, "rtol": rtol, "atol": atol,
                  "method": method, "overturn_angle": overturn_angle, "overturn_criterion": overturn_criterion,
                  "paper_step": paper_step, "max_steps": max_steps, "max_events": max_events}
    # the strobe times are shared between the runs of the same window (``strobe_times``): the
    # caller gets its own
    if _lifts_off(A_v, psi):
        return _lift_off_response(par, parameters, times, strobes.copy(), t_end, lyapunov_from)
    run = _settings_run(par, _RUN_VALUES(parameters) + (psi,), _spacing(strobes, Omega))   # as CheckedCell.cell_run
    return _run_response(run, parameters, t_end, times, strobes, strobes.copy(), lyapunov, lyapunov_from,
                         periodic_candidates, candidate_tol, candidate_after)


# the run settings of a cell (keywords of ``simulate`` and of ``checked_cell``), in ``Response.parameters``' order
RUN_KEYS = ("rtol", "atol", "method", "overturn_angle", "overturn_criterion", "paper_step", "max_steps",
            "max_events")
CELL_PARAMETERS = ("A_h", "A_v", "e", "Omega", "Omega_v", "Phi_h", "Phi_v", "psi", "theta0", "dtheta0")
PARAMETER_KEYS = CELL_PARAMETERS + ("t_end",) + RUN_KEYS        # ``Response.parameters``
_CELL_VALUES, _RUN_VALUES = itemgetter(*CELL_PARAMETERS), itemgetter(*RUN_KEYS)
_NOT_GIVEN = object()   # no default (A_h): never the object passed, so always checked
_VECTOR_VALUES = itemgetter(*CELL_PARAMETERS[:8])      # parameter_vector's arguments, in its order


def checked_cell(*, A_h: float, A_v: float = 0.0, e: float | None = None, Omega: float = PAPER_OMEGA,
                 Omega_v: float | None = None, Phi_h: float = 0.0, Phi_v: float = 0.0, psi: float = PAPER_PSI,
                 theta0: float = 0.0, dtheta0: float = 0.0, rtol: float = DEFAULT_RTOL,
                 atol: float = DEFAULT_ATOL, method: str = DEFAULT_METHOD, overturn_angle: float = math.pi / 2,
                 overturn_criterion: str = "fall", strobe_on: str = "horizontal",
                 paper_step: float = kernel.PAPER_STEP, max_steps: int = 20_000_000,
                 max_events: int = 2_000_000) -> "CheckedCell":
    """The ``CheckedCell`` of ``simulate``'s cell keywords (its defaults), every input checked by
    ``rocksweep.validation``'s rules: an InvalidInput names the key and the value."""
    checked = check_cell(A_h=A_h, A_v=A_v, e=e, Omega=Omega, Omega_v=Omega_v, Phi_h=Phi_h, Phi_v=Phi_v, psi=psi,
                         theta0=theta0, dtheta0=dtheta0, rtol=rtol, atol=atol, method=method,
                         overturn_angle=overturn_angle, overturn_criterion=overturn_criterion, strobe_on=strobe_on,
                         paper_step=paper_step, max_steps=max_steps, max_events=max_events,
                         defaults=_CHECKED_CELL_DEFAULTS)  # the parser's rules too
    return prepared_cell(checked)


# checked_cell's and simulate's defaults (they obey their rules at every psi, and simulate's cell
# defaults are checked_cell's: tests/test_validation.py, tests/test_cell.py): passed on as they
# are, they are not checked again
_CHECKED_CELL_DEFAULTS = {name: p.default for name, p in inspect.signature(checked_cell).parameters.items()
                          if p.default is not inspect.Parameter.empty}
_SIMULATE_DEFAULTS = {name: p.default for name, p in inspect.signature(simulate).parameters.items()
                      if p.default is not inspect.Parameter.empty and name in _CHECKED_CELL_DEFAULTS}
# the inputs simulate checks after psi and e, in check_cell's order (its keywords'), and its default of
# each (A_h has none: always checked)
_SIMULATE_CHECKED = ("A_h", "A_v", "Omega", "Phi_h", "Phi_v", "theta0", "dtheta0", "rtol", "atol", "method",
                     "overturn_angle", "overturn_criterion", "strobe_on", "paper_step", "max_steps", "max_events")
_SIMULATE_CHECKED_DEFAULTS = tuple(_SIMULATE_DEFAULTS.get(name, _NOT_GIVEN) for name in _SIMULATE_CHECKED)


def prepared_cell(values: dict[str, Any]) -> "CheckedCell":
    """The ``CheckedCell`` of values that obey their rules already, not checked again: every
    parameter of ``CELL_PARAMETERS`` (``e`` and ``Omega_v`` given, not None), every run setting of
    ``RUN_KEYS`` and ``strobe_on``, as Python floats, ints and strings. ``checked_cell`` calls it
    after its checks; a sweep calls it with its job's values, checked once for the whole job
    (``JobCells``)."""
    # t_end is set per run (``CheckedCell.simulate``): NaN here, for the keys' order
    parameters = dict(zip(PARAMETER_KEYS, _CELL_VALUES(values) + (math.nan,) + _RUN_VALUES(values)))
    return _cell_of(parameters, values["strobe_on"])


def _strobe_excitation(strobe_on: str, Omega: float, Omega_v: float, Phi_h: float, Phi_v: float) -> tuple[float, float]:
    """(frequency, phase) of the excitation the strobes follow: the horizontal one, or with
    ``strobe_on`` "vertical" the vertical one."""
    return (Omega, Phi_h) if strobe_on == "horizontal" else (Omega_v, Phi_v)


def _lifts_off(A_v: float, psi: float) -> bool:
    """|A_v| psi >= 1: the base falls faster than gravity at some phase, and the block leaves it
    whatever it does (no kernel run: ``_lift_off_response``)."""
    return abs(A_v) * psi >= 1.0


def _cell_of(parameters: dict[str, Any], strobe_on: str) -> "CheckedCell":
    """The ``CheckedCell`` of a complete, checked ``Response.parameters`` dict (``PARAMETER_KEYS``)."""
    A_h, A_v, e, Omega, Omega_v, Phi_h, Phi_v, psi = _VECTOR_VALUES(parameters)
    return CheckedCell(parameters, parameter_vector(A_h, A_v, e, Omega, Omega_v, Phi_h, Phi_v, psi),
                       *_strobe_excitation(strobe_on, Omega, Omega_v, Phi_h, Phi_v), _lifts_off(A_v, psi))


class CheckedCell:
    """One cell, its inputs checked: what every run of the cell shares (the parameter vector, the
    run settings, the strobe phase), made once per cell by ``checked_cell`` (or, in a sweep, from
    the job's values checked once, ``JobCells``). ``simulate`` runs it over a window. The
    classifier runs a cell several times (the early stop's candidates, longer windows) through
    one CheckedCell, so that its inputs are checked once.

    parameters      the cell's inputs as ``Response.parameters`` holds them (``t_end`` NaN here)
    par             the kernel's parameter vector
    strobe_frequency, strobe_phase  Omega and Phi of the excitation the strobes follow
    lifts_off       |A_v| psi >= 1: the base falls faster than gravity, no kernel run
    """

    # a plain class with slots: made once per cell of a sweep, where a dataclass's (frozen) __init__
    # cost microseconds
    __slots__ = ("parameters", "par", "strobe_frequency", "strobe_phase", "lifts_off", "_runs")

    def __init__(self, parameters: dict[str, Any], par: np.ndarray, strobe_frequency: float, strobe_phase: float,
                 lifts_off: bool, runs: dict[float, "CellRun"] | None = None) -> None:
        self.parameters, self.par = parameters, par
        self.strobe_frequency, self.strobe_phase, self.lifts_off = strobe_frequency, strobe_phase, lifts_off
        self._runs = {} if runs is None else runs    # the CellRun by strobe period (``cell_run``)

    def __repr__(self) -> str:
        return f"CheckedCell({self.parameters!r})"

    def with_start(self, theta0: float, dtheta0: float) -> "CheckedCell":
        """The same cell from another start (``theta0``, ``dtheta0``), checked by their rules."""
        values = dict(self.parameters, theta0=check("theta0", theta0, self.parameters["psi"]),
                      dtheta0=check("dtheta0", dtheta0))
        return CheckedCell(values, self.par, self.strobe_frequency, self.strobe_phase, self.lifts_off, self._runs)

    def cell_run(self, strobe_period: float) -> "CellRun":
        """The cell's ``CellRun`` with the strobe period ``strobe_period`` (made once per period)."""
        run = self._runs.get(strobe_period)
        if run is None:
            p = self.parameters
            run = _settings_run(self.par, _RUN_VALUES(p) + (p["psi"],), strobe_period)
            self._runs[strobe_period] = run
        return run

    def simulate(self, t_end: float, *, t_eval: Any = None, strobe_from: float | None = None,
                 lyapunov: bool = False, lyapunov_from: float | None = None, periodic_candidates: int = 0,
                 candidate_tol: float = 1e-5, candidate_after: float = 0.0) -> Response:
        """Run the cell from its start to ``t_end``: ``rocksweep.simulate``'s run keywords (the
        window's, checked here: they change from run to run). The Response's ``strobe_times`` are
        shared with the other runs of the same window (``strobe_times``): read them, do not write."""
        t_end, times, first_strobe, lyapunov, lyapunov_from, periodic_candidates, candidate_tol, candidate_after = (
            _checked_window(t_end, t_eval, strobe_from, lyapunov, lyapunov_from, periodic_candidates, candidate_tol,
                            candidate_after))
        strobes = strobe_times(self.strobe_frequency, self.strobe_phase, first_strobe, t_end)
        parameters = dict(self.parameters)
        parameters["t_end"] = t_end
        if self.lifts_off:
            # The base falls faster than gravity at some phase: the block leaves the base whatever it does.
            return _lift_off_response(self.par, parameters, times, strobes, t_end, lyapunov_from)
        run = self.cell_run(_spacing(strobes, parameters["Omega"]))
        return _run_response(run, parameters, t_end, times, strobes, strobes, lyapunov, lyapunov_from,
                             periodic_candidates, candidate_tol, candidate_after)


def _checked_window(t_end: Any, t_eval: Any, strobe_from: Any, lyapunov: Any, lyapunov_from: Any,
                    periodic_candidates: Any, candidate_tol: Any, candidate_after: Any) -> tuple:
    """A run's window checked (``CheckedCell.simulate``'s keywords, which change from run to run):
    (t_end, the sample times as a float array, the first strobe time, lyapunov as a bool,
    lyapunov_from, periodic_candidates, candidate_tol, candidate_after), each of the kernel's type."""
    t_end = check("t_end", t_end)
    if t_eval is None:
        times = NO_TIMES
    else:
        times = np.ascontiguousarray(np.asarray(t_eval, dtype=np.float64).ravel())
        if times.size and not sample_times_fit(times, t_end):
            raise ValueError(sample_times_problem(times, t_end))
    strobe_from = 0.0 if strobe_from is None else _finite("strobe_from", strobe_from)
    if not 0.0 <= strobe_from <= t_end:
        raise ValueError(f"`strobe_from` must lie in [0, t_end={t_end}] (got {strobe_from!r})")
    if type(periodic_candidates) is not int:
        periodic_candidates = int(periodic_candidates)
    if not 0 <= periodic_candidates <= 32767:
        raise ValueError(f"`periodic_candidates` must be an integer in [0, 32767] (got {periodic_candidates!r})")
    candidate_tol = _finite("candidate_tol", candidate_tol)
    if not candidate_tol > 0.0:
        raise ValueError(f"`candidate_tol` must be > 0 (got {candidate_tol!r})")
    candidate_after = _finite("candidate_after", candidate_after)
    lyapunov_from = 0.75 * t_end if lyapunov_from is None else _finite("lyapunov_from", lyapunov_from)
    if lyapunov and not 0.0 <= lyapunov_from < t_end:
        raise ValueError(f"`lyapunov_from` must lie in [0, t_end={t_end}) (got {lyapunov_from!r})")
    first_strobe = 0.0 if periodic_candidates else strobe_from
    return (t_end, times, first_strobe, bool(lyapunov), lyapunov_from, periodic_candidates, candidate_tol,
            candidate_after)


def _run_response(run: "CellRun", parameters: dict[str, Any], t_end: float, times: np.ndarray, strobes: np.ndarray,
                  strobes_kept: np.ndarray, lyapunov: bool, lyapunov_from: float, periodic_candidates: int,
                  candidate_tol: float, candidate_after: float) -> Response:
    """The kernel's run of a cell from its start (``parameters``' theta0 and dtheta0) over a window
    ``_checked_window`` checked, and its Response (``parameters`` its own, with t_end; its strobe
    times ``strobes_kept``: ``strobes`` or a copy of them)."""
    # the kernel through CellRun._call, not run_values: the window's arguments are Python floats,
    # ints and bools by now (``_checked_window``), so they are not converted again (the start's, from
    # the cell, are: another type would be another compilation of the kernel)
    arrays, _, buffer = run._call(kernel.simulate_cell, 0.0, float(parameters["theta0"]),
                                  float(parameters["dtheta0"]), UNIT_TANGENT, t_end, times, strobes,
                                  lyapunov_from, lyapunov, periodic_candidates, candidate_tol,
                                  candidate_after)
    # the record's fields as Python numbers (a field read off a numpy record costs a microsecond,
    # and there are twenty-four); floats and ints already, by their dtypes
    (status, state, tau_final, theta_final, dtheta_final, t_overturn, t_unstable, t_liftoff, max_abs_theta,
     min_normal_force, mu_required, lyapunov_estimate, lyapunov_stderr, n_steps, n_rhs, n_rest, time_at_rest,
     min_impact_speed, min_turning_height, candidate_period, candidate_strobe) = _RESPONSE_FIELDS(
        record_values(buffer))
    # every field of the Response set as an attribute, in the class's order, on an instance made
    # without its __init__: the dataclass's __init__ of 35 keywords costs more than the kernel's
    # dispatch, and a dict of 35 built and set as __dict__ more than these stores into the
    # instance's own values (tests/test_cell.py checks that no field is left out)
    theta, dtheta, impact_times, impact_velocities, strobe_theta, strobe_dtheta = arrays
    response = _new_object(Response)
    response.state = statuses.STATE_NAMES[state]
    response.status = statuses.STATUS_MESSAGES[status]
    response.status_code = status
    response.t_end = t_end
    response.t_final = tau_final
    response.t_eval = times
    response.theta = theta
    response.dtheta = dtheta
    response.impact_times = impact_times
    response.impact_velocities = impact_velocities
    response.strobe_times = strobes_kept
    response.strobe_theta = strobe_theta
    response.strobe_dtheta = strobe_dtheta
    response.t_overturn = t_overturn
    response.t_unstable = t_unstable
    response.t_liftoff = t_liftoff
    response.max_abs_theta = max_abs_theta
    response.min_normal_force = min_normal_force
    response.mu_required = mu_required
    response.lyapunov = lyapunov_estimate
    response.lyapunov_stderr = lyapunov_stderr
    response.lyapunov_from = lyapunov_from
    response.n_steps = n_steps
    response.n_rhs = n_rhs
    response.n_rest = n_rest
    response.time_at_rest = time_at_rest
    response.parameters = parameters
    response.theta_final = theta_final
    response.dtheta_final = dtheta_final
    response.min_impact_speed = min_impact_speed
    response.min_turning_height = min_turning_height
    response.candidate_period = candidate_period
    response.candidate_strobe = candidate_strobe
    response.run = run
    return response


class JobCells:
    """The cells of one job, their values checked once for the whole job: a sweep makes one per
    job (``rocksweep.sweep.engine``) and takes each cell's ``CheckedCell`` from it (``cell``)
    without checking the cell's values again.

    ``fixed``, ``axes`` and ``run`` as a job holds them (``CellRecipe``: the simulate parameters it
    holds fixed, ``e`` None for Housner's value per psi; the axes' values; the run settings), and
    the classifier's ``settings``. Checked here by ``rocksweep.validation``'s rules, as the job
    parser checks them: every fixed and every axis value; the rules that depend on psi at the
    job's largest psi, where they are strictest (a |theta0| allowed there is allowed at every
    smaller psi, and so is an overturn angle above it); and what the classifier's runs ask of
    simulate beyond its settings' own checks (``classifier_run_problem``). Each run's window is
    still checked by ``CheckedCell.simulate``, as it changes from run to run."""

    def __init__(self, fixed: Any, axes: Any, run: Any, settings: Any = None) -> None:
        from rocksweep.validation import InvalidInput, classifier_run_problem

        values = dict(_CHECKED_CELL_DEFAULTS)
        values.update(dict(fixed))
        values.update(dict(run))
        self.axes = tuple((name, _axis_array(name, axis_values)) for name, axis_values in axes)
        on_grid = {name: axis_values for name, axis_values in self.axes}
        psi_max = check("psi", values["psi"]) if "psi" not in on_grid else _checked_axis("psi", on_grid["psi"], None)
        for name, value in list(values.items()):
            if value is not None and name not in on_grid:
                values[name] = check(name, value, psi_max)
        for name, axis_values in self.axes:
            _checked_axis(name, axis_values, psi_max)
        if settings is not None:
            runs = classifier_run_problem(settings)
            if runs is not None:
                raise InvalidInput(*runs)
        self.values = values      # every input but the axes', checked; e and Omega_v None: from psi and Omega
        # every cell's Response.parameters, but for the axes' values (and e, Omega_v where derived)
        self._parameters = {key: values.get(key) for key in PARAMETER_KEYS}
        self._parameters["t_end"] = math.nan
        self._housner = "e" not in on_grid and values["e"] is None
        self._tied = "Omega_v" not in on_grid and values["Omega_v"] is None
        self._strobe_on = values["strobe_on"]

    def cell(self, index: tuple[int, ...]) -> CheckedCell:
        """The ``CheckedCell`` of the cell at grid ``index`` (one integer per axis)."""
        parameters = dict(self._parameters)
        for (name, axis_values), i in zip(self.axes, index):
            parameters[name] = axis_values.item(i)   # a Python float
        if self._housner:
            parameters["e"] = housner_restitution(parameters["psi"])
        if self._tied:
            parameters["Omega_v"] = parameters["Omega"]
        return _cell_of(parameters, self._strobe_on)


def _axis_array(name: str, values: Any) -> np.ndarray:
    """An axis's values as a float64 array (the job's own read-only array, not copied); a value that
    is not a number is refused by its rule, as ``check`` refuses it."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1:
        return values
    try:
        return np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        for value in values:
            check(name, value)
        raise


def _checked_axis(name: str, values: np.ndarray, psi: float | None) -> float:
    """The largest of an axis's values, all checked by the rule of ``name`` at ``psi``. The rules of
    the parameters are intervals (tests/test_validation.py checks it): an axis obeys its rule when
    its smallest and largest values do. Otherwise the first that breaks it is raised, as ``check``
    raises it."""
    from rocksweep.validation import InvalidInput

    low, high = float(values.min()), float(values.max())
    try:
        check(name, low, psi)
        check(name, high, psi)
        return high
    except InvalidInput:
        for value in values:
            check(name, float(value), psi)
        raise


_new_object = object.__new__
# where each field sits in ``record_values`` (and ``record.item()``): the kernel's RESULT layout
RESULT_INDEX = {name: i for i, name in enumerate(kernel.RESULT.names)}
# the record's fields a Response holds, in the order CheckedCell.simulate unpacks them: one C call
# and one unpacking instead of a subscript per field
_RESPONSE_FIELDS = itemgetter(*(RESULT_INDEX[name] for name in (
    "status", "state", "tau_final", "theta_final", "dtheta_final", "t_overturn", "t_unstable", "t_liftoff",
    "max_abs_theta", "min_normal_force", "mu_required", "lyapunov", "lyapunov_stderr", "n_steps", "n_rhs", "n_rest",
    "time_at_rest", "min_impact_speed", "min_turning_height", "candidate_period", "candidate_strobe")))


def _spacing(strobes: np.ndarray, Omega: float) -> float:
    """The strobe period as the kernel sees it: the spacing of the first two strobe times (one
    horizontal forcing period when there are fewer)."""
    return float(strobes[1] - strobes[0]) if strobes.size > 1 else 2.0 * math.pi / Omega


UNIT_TANGENT = np.array([math.sqrt(0.5), math.sqrt(0.5)])
NO_TIMES = np.empty(0)


def sample_times_fit(times: np.ndarray, t_end: float) -> bool:
    """Whether the sample times (a non-empty float array) are sorted within [0, t_end], every one
    finite: the ends compared with 0 and t_end, then each time with the next (one slice comparison,
    none for a single time). A NaN fails a comparison wherever it is and an infinity an end's, so
    finiteness needs no pass of its own. Checked as np.all(np.isfinite(.)) and np.any(np.diff(.) < 0)
    before, a user's simulate with one sample time cost 59.2 us, now 28.8 (27.4 with none;
    ``benchmarks/simulate_overhead.py --base 32bfa56``, results/sample_times/simulate_overhead.log)."""
    if not (times[0] >= 0.0 and times[-1] <= t_end):
        return False
    return times.size == 1 or bool((times[1:] >= times[:-1]).all())


def sample_times_problem(times: np.ndarray, t_end: float) -> str:
    """What is wrong with sample times that ``sample_times_fit`` refused: the first time (by its
    index in the flattened times) that is not finite, outside [0, t_end] or before the one ahead
    of it, and which of these it is."""
    finite = np.isfinite(times)
    wrong = ~finite | (times < 0.0) | (times > t_end)
    wrong[1:] |= times[1:] < times[:-1]
    k = int(np.flatnonzero(wrong)[0])
    value = float(times[k])
    if not finite[k]:
        return f"`t_eval` must hold finite times (got {value!r} at index {k})"
    if not 0.0 <= value <= t_end:
        return f"`t_eval` must be sorted within [0, t_end={t_end}] (got {value!r} at index {k})"
    return (f"`t_eval` must be sorted within [0, t_end={t_end}] (got {value!r} after {float(times[k - 1])!r} "
            f"at index {k})")


NO_FORCE_SEED = (math.inf, 0.0)   # (smallest N, largest |F|/N) seen before a run: nothing yet
_NO_FORCE_SEED_ARRAY = np.array(NO_FORCE_SEED)


@dataclass(frozen=True, eq=False)
class CellRun:
    """How the kernel integrates one cell: its parameter vector and every setting and budget of
    its runs, made once by ``simulate`` and kept on the ``Response`` (``Response.run``). Where a run
    starts and ends, and what it records, is given per call (``from_state``), so that Newton on the
    return map, the exponent's error and the benchmarks continue a cell from any state through the
    same description instead of rebuilding the kernel's arguments.

    par             the kernel's parameter vector (``parameter_vector``; layout ``kernel.dynamics.I_*``)
    method          the kernel's method code (``METHOD_CODES``)
    rtol, atol      tolerances of the adaptive methods
    theta_overturn  |Theta| at which the block is overturned (1 with ``over_pivot``)
    over_pivot      overturned at the first |Theta| > 1 instead of at the overturn angle
    max_steps, max_events  budgets of each run
    paper_step      the fixed step of the paper's scheme, in tau
    Omega           the horizontal forcing frequency (the scale of Theta' in strobe distances)
    strobe_period   the spacing of the cell's strobe times, in tau
    force_seed      (smallest N/(M g), largest |F|/N) seen before a run starts: the contact scan
                    refines only where a step could beat them (``seeded``)
    """

    par: np.ndarray
    method: int
    rtol: float
    atol: float
    theta_overturn: float
    over_pivot: bool
    max_steps: int
    max_events: int
    paper_step: float
    Omega: float
    strobe_period: float
    force_seed: tuple[float, float] = NO_FORCE_SEED

    def __post_init__(self) -> None:
        # the kernel's arguments that do not change from run to run, converted once (a CellRun
        # serves every run of a cell, and Newton makes a dozen)
        settings = _kernel_settings(self.rtol, self.atol, self.theta_overturn, self.over_pivot, self.max_steps,
                                    self.max_events, self.method, self.paper_step)
        object.__setattr__(self, "_kernel_settings", settings)
        object.__setattr__(self, "_force_seed", _force_seed_array(self.force_seed))

    @classmethod
    def _of_fields(cls, fields: dict[str, Any]) -> "CellRun":
        """The CellRun whose ``__dict__`` is ``fields``: every field, and ``_kernel_settings`` and
        ``_force_seed`` as ``__post_init__`` makes them. Made without the dataclass's ``__init__``,
        whose frozen assignments of fourteen attributes cost microseconds, once per cell."""
        run = _new_object(cls)
        object.__setattr__(run, "__dict__", fields)
        return run

    def seeded(self, min_normal_force: float, mu_required: float) -> "CellRun":
        """The same runs, told the force extremes already seen (a continuation of a cell's run)."""
        fields = dict(self.__dict__)
        fields["force_seed"] = seed = (float(min_normal_force), float(mu_required))
        fields["_force_seed"] = _force_seed_array(seed)
        return CellRun._of_fields(fields)

    def from_state(self, tau0: float, x: Any, t_end: float, *, t_eval: np.ndarray = NO_TIMES,
                   strobes: np.ndarray = NO_TIMES, lyapunov: bool = False, lyapunov_from: float | None = None,
                   tangent0: np.ndarray = UNIT_TANGENT, periodic_candidates: int = 0, candidate_tol: float = 1e-5,
                   candidate_after: float = 0.0, kernel_function: Any = None,
                   extra_arguments: tuple = ()) -> tuple[tuple, np.void]:
        """Run the kernel from the state x = (Theta, Theta') at tau0 to t_end: (its arrays, its
        ``kernel.RESULT`` record). The arrays are Theta and Theta' at ``t_eval``, the impact times
        and pre-impact speeds, Theta and Theta' at ``strobes``. With ``lyapunov`` the tangent starts
        at ``tangent0`` and the exponent is estimated from ``lyapunov_from`` (None: tau0).
        ``kernel_function`` replaces ``loop.simulate_cell`` by a compiled variant with the same
        arguments (and ``extra_arguments`` after them), for benchmarks that modify the loop."""
        arrays, result, _ = self._run(tau0, x, t_end, t_eval, strobes, lyapunov, lyapunov_from, tangent0,
                                      periodic_candidates, candidate_tol, candidate_after, kernel_function,
                                      extra_arguments)
        return arrays, result[0]

    def run_values(self, tau0: float, x: Any, t_end: float, *, t_eval: np.ndarray = NO_TIMES,
                   strobes: np.ndarray = NO_TIMES, lyapunov: bool = False, lyapunov_from: float | None = None,
                   tangent0: np.ndarray = UNIT_TANGENT, periodic_candidates: int = 0, candidate_tol: float = 1e-5,
                   candidate_after: float = 0.0) -> tuple[tuple, tuple]:
        """``from_state``, with the record's fields as Python numbers in ``kernel.RESULT``'s order
        (``record_values``; ``RESULT_INDEX`` names the positions) instead of a numpy record, whose
        every field read costs a microsecond or two: for the callers that read many (benchmarks;
        ``CheckedCell.simulate`` and Newton's ``run_fields`` read the record the same way)."""
        arrays, _, buffer = self._run(tau0, x, t_end, t_eval, strobes, lyapunov, lyapunov_from, tangent0,
                                      periodic_candidates, candidate_tol, candidate_after, None, ())
        return arrays, record_values(buffer)

    def run_fields(self, tau0: float, x: Any, t_end: float, *, strobes: np.ndarray = NO_TIMES,
                   lyapunov: bool = False, lyapunov_from: float | None = None,
                   tangent0: np.ndarray = UNIT_TANGENT) -> tuple[tuple, dict[str, Any]]:
        """``from_state`` without samples or the online test, the record as a dict of Python numbers
        by field name (``record_values``): Newton's runs on the return map read a handful of fields."""
        arrays, _, buffer = self._run(tau0, x, t_end, NO_TIMES, strobes, lyapunov, lyapunov_from, tangent0, 0,
                                      1e-5, 0.0, None, ())
        return arrays, dict(zip(_RESULT_NAMES, record_values(buffer)))

    def _run(self, tau0, x, t_end, t_eval, strobes, lyapunov, lyapunov_from, tangent0, periodic_candidates,
             candidate_tol, candidate_after, kernel_function, extra_arguments) -> tuple[tuple, np.ndarray, Any]:
        """The kernel call of ``from_state``: (its arrays, the 1-element ``kernel.RESULT`` array, the
        buffer it was written into, for ``record_values``), its arguments converted to the kernel's
        types first (``_call``)."""
        return self._call(kernel.simulate_cell if kernel_function is None else kernel_function, float(tau0),
                          float(x[0]), float(x[1]), np.ascontiguousarray(tangent0, dtype=np.float64), float(t_end),
                          t_eval, strobes, float(tau0 if lyapunov_from is None else lyapunov_from), bool(lyapunov),
                          int(periodic_candidates), float(candidate_tol), float(candidate_after), extra_arguments)

    def _call(self, function, tau0: float, theta0: float, dtheta0: float, tangent0: np.ndarray, t_end: float,
              t_eval: np.ndarray, strobes: np.ndarray, lyapunov_from: float, lyapunov: bool, periodic_candidates: int,
              candidate_tol: float, candidate_after: float, extra_arguments: tuple = ()) -> tuple[tuple, np.ndarray, Any]:
        """The one place the kernel is called with a CellRun's settings, its arguments already of the
        kernel's types (another type would be another compilation): ``_run`` converts them, and
        ``CheckedCell.simulate``, whose window's arguments are checked Python numbers, does not."""
        result, buffer = new_result()
        arrays = function(self.par, tau0, theta0, dtheta0, tangent0, t_end, t_eval, strobes, lyapunov_from, lyapunov,
                          *self._kernel_settings, periodic_candidates, candidate_tol, candidate_after,
                          self._force_seed, result, *extra_arguments)
        return arrays, result, buffer


# A zeroed record for the kernel to write, as an array over a zeroed bytearray (``np.zeros`` of the
# structured dtype costs several us), and its fields read back as Python numbers in one
# ``struct.unpack_from`` of that buffer (a numpy record's field read costs 1-2 us, its ``item()``
# a few). ``tests/test_cell.py`` checks that they read what ``record.item()`` reads.
_RESULT_NAMES = kernel.RESULT.names
_RESULT_STRUCT = struct.Struct("<" + "".join(
    {np.dtype("<i8"): "q", np.dtype("<f8"): "d"}[kernel.RESULT.fields[name][0]] for name in _RESULT_NAMES))
if _RESULT_STRUCT.size != kernel.RESULT.itemsize:
    raise ImportError(f"the kernel's RESULT record has padding ({kernel.RESULT.itemsize} bytes against "
                      f"{_RESULT_STRUCT.size} in its fields): record_values cannot read it")


def new_result() -> tuple[np.ndarray, Any]:
    """A zeroed 1-element array of the kernel's ``RESULT`` dtype for the kernel to write, and the
    buffer under it (``record_values`` reads the fields from it)."""
    buffer = bytearray(kernel.RESULT.itemsize)
    result = np.ndarray(1, kernel.RESULT, buffer)
    if not result.flags.aligned:   # an unaligned array is another type to numba: another compilation
        result = np.zeros(1, dtype=kernel.RESULT)
        buffer = result
    return result, buffer


def record_values(buffer: Any) -> tuple:
    """The fields of a ``RESULT`` record as Python numbers, in the dtype's order, from the buffer
    ``new_result`` gave with it: what ``record.item()`` gives."""
    return _RESULT_STRUCT.unpack_from(buffer)


def _kernel_settings(rtol, atol, theta_overturn, over_pivot, max_steps, max_events, method, paper_step) -> tuple:
    """The kernel's arguments of a CellRun that do not change from run to run, in the kernel's
    order and types."""
    return (float(rtol), float(atol), float(theta_overturn), bool(over_pivot), int(max_steps), int(max_events),
            int(method), float(paper_step))


def _force_seed_array(force_seed: tuple[float, float]) -> np.ndarray:
    # the kernel reads it, never writes: the seed of no extremes is one array for every run
    return _NO_FORCE_SEED_ARRAY if force_seed == NO_FORCE_SEED else np.array(force_seed, dtype=np.float64)


# A CellRun's fields that follow from its run settings and psi alone (all but the parameter vector,
# Omega and the strobe period), by (the settings in ``RUN_KEYS``' order, psi): every cell of a job,
# and a user's calls with the same settings, share them. Up to RUN_SETTINGS_CACHE_ENTRIES sets of
# settings, the oldest dropped first. Equal keys are equal numbers, so a shared entry gives the
# kernel the same arguments as a new one would.
RUN_SETTINGS_CACHE_ENTRIES = 64
_RUN_SETTINGS_CACHE: dict[tuple, dict[str, Any]] = {}


def _settings_fields(settings: tuple) -> dict[str, Any]:
    """The CellRun fields of ``settings`` = (rtol, atol, method, overturn_angle, overturn_criterion,
    paper_step, max_steps, max_events, psi), with ``par``, ``Omega`` and ``strobe_period`` None, in
    the dataclass's order: computed once per set of settings; copy it before filling it in."""
    fields = _RUN_SETTINGS_CACHE.get(settings)
    if fields is None:
        rtol, atol, method, overturn_angle, overturn_criterion, paper_step, max_steps, max_events, psi = settings
        over_pivot = overturn_criterion == "over_pivot"
        code, theta_overturn = METHOD_CODES[method], 1.0 if over_pivot else overturn_angle / psi
        fields = {"par": None, "method": code, "rtol": rtol, "atol": atol, "theta_overturn": theta_overturn,
                  "over_pivot": over_pivot, "max_steps": int(max_steps), "max_events": int(max_events),
                  "paper_step": paper_step, "Omega": None, "strobe_period": None, "force_seed": NO_FORCE_SEED,
                  "_kernel_settings": _kernel_settings(rtol, atol, theta_overturn, over_pivot, max_steps, max_events,
                                                       code, paper_step),
                  "_force_seed": _NO_FORCE_SEED_ARRAY}
        if len(_RUN_SETTINGS_CACHE) >= RUN_SETTINGS_CACHE_ENTRIES:
            del _RUN_SETTINGS_CACHE[next(iter(_RUN_SETTINGS_CACHE))]
        _RUN_SETTINGS_CACHE[settings] = fields
    return fields


def _settings_run(par: np.ndarray, settings: tuple, strobe_period: float | None) -> CellRun:
    """The ``CellRun`` of ``par`` and ``settings`` (as ``_settings_fields`` takes them)."""
    fields = dict(_settings_fields(settings))
    Omega = par.item(I_OMEGA_H)    # a Python float: numpy scalars' arithmetic is slower
    fields["par"], fields["Omega"] = par, Omega
    fields["strobe_period"] = 2.0 * math.pi / Omega if strobe_period is None else float(strobe_period)
    return CellRun._of_fields(fields)


def cell_run(par: np.ndarray, *, method: str = DEFAULT_METHOD, rtol: float = DEFAULT_RTOL,
             atol: float = DEFAULT_ATOL, overturn_angle: float = math.pi / 2, overturn_criterion: str = "fall",
             max_steps: int = 20_000_000, max_events: int = 2_000_000, paper_step: float = kernel.PAPER_STEP,
             strobe_period: float | None = None) -> CellRun:
    """The ``CellRun`` of checked settings (the overturn criterion turned into the kernel's threshold
    here only); ``strobe_period`` None: one horizontal forcing period."""
    return _settings_run(par, (rtol, atol, method, overturn_angle, overturn_criterion, paper_step, max_steps,
                               max_events, par.item(I_PSI)), strobe_period)


def _gravity_vanishes(par: np.ndarray) -> float:
    """First tau at which 1 + A_v psi sin(Omega_v tau + Phi_v) reaches 0: the base falls faster than
    gravity there, and no contact can hold whatever the block does (|A_v| psi >= 1)."""
    c = -1.0 / (par[I_A_V] * par[I_PSI])        # sin(phase) = c, |c| <= 1
    base = math.asin(c)                         # the two phases of one period where the sine equals c
    phase0 = par[I_PHI_V]
    two_pi = 2.0 * math.pi
    first = min(((root - phase0) % two_pi) for root in (base, math.pi - base))
    return first / par[I_OMEGA_V]


def _lift_off_response(par, parameters, times, strobes, t_end, lyapunov_from) -> Response:
    nan = math.nan
    empty = np.empty(0)
    psi, A_v = par[I_PSI], par[I_A_V]
    return Response(
        state="invalid", status=statuses.STATUS_MESSAGES[statuses.STATUS_LIFTOFF_PRECHECK],
        status_code=statuses.STATUS_LIFTOFF_PRECHECK, t_end=t_end,
        t_final=0.0, t_eval=times, theta=np.full(times.size, nan), dtheta=np.full(times.size, nan),
        impact_times=empty, impact_velocities=empty, strobe_times=strobes,
        strobe_theta=np.full(strobes.size, nan), strobe_dtheta=np.full(strobes.size, nan), t_overturn=nan,
        t_unstable=nan, t_liftoff=_gravity_vanishes(par), max_abs_theta=abs(parameters["theta0"]),
        min_normal_force=1.0 - abs(A_v) * psi,
        mu_required=nan, lyapunov=nan, lyapunov_stderr=nan, lyapunov_from=lyapunov_from, n_steps=0, n_rhs=0,
        n_rest=0, time_at_rest=0.0, parameters=parameters)
