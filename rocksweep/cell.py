"""One cell: ``rocksweep.simulate``, checked parameters in, a ``Response`` out.

A thin layer over ``rocksweep.kernel.loop.simulate_cell``: it validates, builds the parameter vector,
the sample and strobe times, and names what the kernel returns. All quantities are normalised as
in docs/model.md §1: Theta = theta/psi, tau = p t, Omega = omega/p, accelerations A psi g.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from rocksweep import status as statuses
from rocksweep.kernel import loop as kernel
from rocksweep.plain import plain
from rocksweep.kernel.dynamics import (I_A_H, I_A_V, I_E, I_IN_PHASE, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI,
                                N_PAR)
from rocksweep.validation import check_cell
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
    min_normal_force: float      # min N/(m g) over the continuous trajectory (rocking and rest)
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


def parameter_vector(A_h: float, A_v: float, e: float, Omega: float, Omega_v: float, Phi_h: float,
                     Phi_v: float, psi: float) -> np.ndarray:
    """The kernel's parameter vector (layout: the ``I_*`` indices of ``rocksweep.kernel.dynamics``)."""
    par = np.zeros(N_PAR)
    par[I_A_H], par[I_A_V], par[I_E], par[I_PSI] = A_h, A_v, e, psi
    par[I_OMEGA_H], par[I_OMEGA_V], par[I_PHI_H], par[I_PHI_V] = Omega, Omega_v, Phi_h, Phi_v
    both = A_h != 0.0 and A_v != 0.0
    par[I_IN_PHASE] = 1.0 if both and Omega_v == Omega and Phi_v == Phi_h else 0.0
    return par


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
    checked = check_cell(A_h=A_h, A_v=A_v, e=e, Omega=Omega, Omega_v=Omega_v, Phi_h=Phi_h, Phi_v=Phi_v, psi=psi,
                         theta0=theta0, dtheta0=dtheta0, t_end=t_end, rtol=rtol, atol=atol, method=method,
                         overturn_angle=overturn_angle, overturn_criterion=overturn_criterion, strobe_on=strobe_on,
                         paper_step=paper_step, max_steps=max_steps, max_events=max_events)  # the parser's rules too
    (A_h, A_v, e, Omega, Omega_v, Phi_h, Phi_v, psi, theta0, dtheta0, t_end, rtol, atol, overturn_angle,
     paper_step, max_steps, max_events) = (checked[k] for k in (
        "A_h", "A_v", "e", "Omega", "Omega_v", "Phi_h", "Phi_v", "psi", "theta0", "dtheta0", "t_end", "rtol",
        "atol", "overturn_angle", "paper_step", "max_steps", "max_events"))

    if t_eval is None:
        times = np.empty(0)
    else:
        times = np.ascontiguousarray(np.asarray(t_eval, dtype=np.float64).ravel())
        if times.size and not np.all(np.isfinite(times)):
            raise ValueError("`t_eval` must hold finite times")
        if times.size and (times[0] < 0.0 or times[-1] > t_end or np.any(np.diff(times) < 0.0)):
            raise ValueError(f"`t_eval` must be sorted within [0, t_end={t_end}]")
    strobe_from = 0.0 if strobe_from is None else _finite("strobe_from", strobe_from)
    if not 0.0 <= strobe_from <= t_end:
        raise ValueError(f"`strobe_from` must lie in [0, t_end={t_end}] (got {strobe_from!r})")
    periodic_candidates = int(periodic_candidates)
    if not 0 <= periodic_candidates <= 32767:
        raise ValueError(f"`periodic_candidates` must be an integer in [0, 32767] (got {periodic_candidates!r})")
    candidate_tol = _finite("candidate_tol", candidate_tol)
    if not candidate_tol > 0.0:
        raise ValueError(f"`candidate_tol` must be > 0 (got {candidate_tol!r})")
    candidate_after = _finite("candidate_after", candidate_after)
    first_strobe = 0.0 if periodic_candidates else strobe_from
    if strobe_on == "horizontal":
        strobes = _strobe_times(Omega, Phi_h, first_strobe, t_end)
    else:
        strobes = _strobe_times(Omega_v, Phi_v, first_strobe, t_end)
    lyapunov_from = 0.75 * t_end if lyapunov_from is None else _finite("lyapunov_from", lyapunov_from)
    if lyapunov and not 0.0 <= lyapunov_from < t_end:
        raise ValueError(f"`lyapunov_from` must lie in [0, t_end={t_end}) (got {lyapunov_from!r})")

    par = parameter_vector(A_h, A_v, e, Omega, Omega_v, Phi_h, Phi_v, psi)
    parameters = dict(A_h=A_h, A_v=A_v, e=e, Omega=Omega, Omega_v=Omega_v, Phi_h=Phi_h, Phi_v=Phi_v,
                      psi=psi, theta0=theta0, dtheta0=dtheta0, t_end=t_end, rtol=rtol, atol=atol,
                      method=method, overturn_angle=overturn_angle, overturn_criterion=overturn_criterion,
                      paper_step=paper_step, max_steps=int(max_steps), max_events=int(max_events))

    if abs(A_v) * psi >= 1.0:
        # The base falls faster than gravity at some phase: the block leaves the base whatever it does.
        return _lift_off_response(par, parameters, times, strobes, t_end, lyapunov_from)

    run = cell_run(par, method=method, rtol=rtol, atol=atol, overturn_angle=overturn_angle,
                   overturn_criterion=overturn_criterion, max_steps=max_steps, max_events=max_events,
                   paper_step=paper_step, strobe_period=_spacing(strobes, Omega))
    arrays, r = run.from_state(0.0, (theta0, dtheta0), t_end, t_eval=times, strobes=strobes,
                               lyapunov=bool(lyapunov), lyapunov_from=lyapunov_from,
                               periodic_candidates=periodic_candidates, candidate_tol=candidate_tol,
                               candidate_after=candidate_after)
    theta, dtheta, impact_times, impact_velocities, strobe_theta, strobe_dtheta = arrays
    # the record's fields as Python numbers in one call (a field read off a numpy record costs a
    # microsecond, and there are twenty-five)
    r = dict(zip(r.dtype.names, r.item()))
    return Response(
        state=statuses.STATE_NAMES[r["state"]], status=statuses.STATUS_MESSAGES[r["status"]],
        status_code=int(r["status"]), t_end=t_end, t_final=float(r["tau_final"]), t_eval=times, theta=theta,
        dtheta=dtheta, impact_times=impact_times, impact_velocities=impact_velocities, strobe_times=strobes,
        strobe_theta=strobe_theta, strobe_dtheta=strobe_dtheta, t_overturn=float(r["t_overturn"]),
        t_unstable=float(r["t_unstable"]), t_liftoff=float(r["t_liftoff"]), max_abs_theta=float(r["max_abs_theta"]),
        min_normal_force=float(r["min_normal_force"]), mu_required=float(r["mu_required"]),
        lyapunov=float(r["lyapunov"]), lyapunov_stderr=float(r["lyapunov_stderr"]), lyapunov_from=lyapunov_from,
        n_steps=int(r["n_steps"]), n_rhs=int(r["n_rhs"]), n_rest=int(r["n_rest"]),
        time_at_rest=float(r["time_at_rest"]), parameters=parameters, theta_final=float(r["theta_final"]),
        dtheta_final=float(r["dtheta_final"]), min_impact_speed=float(r["min_impact_speed"]),
        min_turning_height=float(r["min_turning_height"]), candidate_period=int(r["candidate_period"]),
        candidate_strobe=int(r["candidate_strobe"]), run=run)


def _spacing(strobes: np.ndarray, Omega: float) -> float:
    """The strobe period as the kernel sees it: the spacing of the first two strobe times (one
    horizontal forcing period when there are fewer)."""
    return float(strobes[1] - strobes[0]) if strobes.size > 1 else 2.0 * math.pi / Omega


UNIT_TANGENT = np.array([math.sqrt(0.5), math.sqrt(0.5)])
NO_TIMES = np.empty(0)
NO_FORCE_SEED = (math.inf, 0.0)   # (smallest N, largest |F|/N) seen before a run: nothing yet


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
    force_seed      (smallest N/(m g), largest |F|/N) seen before a run starts: the contact scan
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

    def seeded(self, min_normal_force: float, mu_required: float) -> "CellRun":
        """The same runs, told the force extremes already seen (a continuation of a cell's run)."""
        return replace(self, force_seed=(float(min_normal_force), float(mu_required)))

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
        result = np.zeros(1, dtype=kernel.RESULT)
        function = kernel.simulate_cell if kernel_function is None else kernel_function
        arrays = function(self.par, float(tau0), float(x[0]), float(x[1]),
                          np.ascontiguousarray(tangent0, dtype=np.float64), float(t_end), t_eval, strobes,
                          float(tau0 if lyapunov_from is None else lyapunov_from), bool(lyapunov), float(self.rtol),
                          float(self.atol), float(self.theta_overturn), bool(self.over_pivot), int(self.max_steps),
                          int(self.max_events), int(self.method), float(self.paper_step), int(periodic_candidates),
                          float(candidate_tol), float(candidate_after), np.array(self.force_seed, dtype=np.float64),
                          result, *extra_arguments)
        return arrays, result[0]


def cell_run(par: np.ndarray, *, method: str = DEFAULT_METHOD, rtol: float = DEFAULT_RTOL,
             atol: float = DEFAULT_ATOL, overturn_angle: float = math.pi / 2, overturn_criterion: str = "fall",
             max_steps: int = 20_000_000, max_events: int = 2_000_000, paper_step: float = kernel.PAPER_STEP,
             strobe_period: float | None = None) -> CellRun:
    """The ``CellRun`` of checked settings (the overturn criterion turned into the kernel's threshold
    here only); ``strobe_period`` None: one horizontal forcing period."""
    over_pivot = overturn_criterion == "over_pivot"
    return CellRun(par=par, method=METHOD_CODES[method], rtol=rtol, atol=atol,
                   theta_overturn=1.0 if over_pivot else overturn_angle / par[I_PSI], over_pivot=over_pivot,
                   max_steps=int(max_steps), max_events=int(max_events), paper_step=paper_step,
                   Omega=float(par[I_OMEGA_H]),
                   strobe_period=2.0 * math.pi / par[I_OMEGA_H] if strobe_period is None else float(strobe_period))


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
