"""One cell -> one regime (docs/model.md §7), with every value the decision rests on.

``classify(response)`` labels a simulated cell; ``classify_cell(**params)`` simulates and labels
it; ``reclassify(record)`` re-decides a stored cell with other thresholds, without rerunning.
Codes and names come from the one table ``rocksweep.regimes.REGIMES``.

The decision, in order (``Classification.reason`` says which branch was taken):

1. ``overturned`` / ``invalid`` from the state the kernel reports (at any time of the run).
2. A budget exhausted (max_steps, max_events, step underflow): ``undecided``.
3. ``rest``: at rest at the end and no impact inside the window; or at rest since the last
   impact without excitation, or under an excitation of one period for at least
   ``rest_periods`` of its periods (the uplift condition is periodic: a block that stayed down
   through a whole period stays down for good).
4. ``periodic``: the strobe points (Theta, Theta'/Omega) repeat after n forcing cycles, n the
   smallest in 1..``max_period``: every point of the window within ``period_tol`` (max norm) of
   the point n cycles later; or, with e < 1 only, the residuals are all below ``converging_tol``
   and shrink over the window (a slowly contracting orbit, ``converging_ratio``; n <= 64, at least
   32 strobe points, and not where the exponent is positive: a contracting orbit's is negative). With e = 1 the
   strobe map preserves area and has no attracting orbit: only the strict tolerance applies, so
   that the island chain of a quasi-periodic orbit, whose points come back near but never onto
   themselves, is not called periodic.
   Either way the period reported is the minimal one of the orbit the window ends on
   (``indicators.minimal_period``): a transient that spirals onto a period-d orbit can pass at a
   multiple k d first, so a divisor of n at which the last half of the window repeats (within
   ``period_tol``, or within ``converging_tol`` and shrinking where e < 1) replaces n.
   Mode (m, n) (Hogan; Granados, Hogan & Seara): n forcing cycles per period and 2m impacts per
   period, m = impacts_per_period / 2; "" when the impacts per period are 0 or odd.
5. Otherwise the largest Lyapunov exponent (per unit tau, from the kernel's tangent dynamics with
   saltation) and the 0-1 test K on the strobe sequence Theta^2 decide together:

   ========================  =================  =====================  =============
   exponent \\ K              K >= K_chaotic     in between             K <= K_regular
   ========================  =================  =====================  =============
   positive                  chaotic            undecided              undecided
   zero                      undecided          undecided              quasi_periodic
   negative                  undecided          undecided              undecided [*]
   unclear                   undecided          undecided              undecided
   not computed (NaN)        chaotic            undecided              quasi_periodic
   ========================  =================  =====================  =============

   A positive exponent with K below K_chaotic is looked at once more: when the strobe points come
   back within half their extent after n cycles (``indicators.band_period``), the attractor
   may be a chaotic one in n bands, visited in turn (the orbit of a period-doubling cascade
   beyond its end). The 0-1 test on the whole sequence sees the periodic visit and reads regular;
   on every n-th point (the n-th return map on one band) it sees the chaos: K_bands >= K_chaotic
   with a positive exponent is ``chaotic`` ("chaotic in n bands"). K_bands needs 100 points per
   band, so n bands need a window of 100 n cycles.

   positive: lambda > max(lyapunov_sigmas * stderr, lyapunov_floor); zero: |lambda| <=
   max(lyapunov_sigmas * stderr, lyapunov_floor) and |lambda| <= lyapunov_zero_max; negative: lambda <
   -max(lyapunov_sigmas * stderr, lyapunov_floor) (a -inf exponent, rest inside the window, is
   negative). [*] Under two incommensurate excitation frequencies the forcing phase itself is a
   neutral direction that the 2-D tangent dynamics does not see: there a negative exponent with
   a regular K is a quasi-periodic response. Elsewhere a contracting, non-repeating sequence is
   a long period or an unfinished transient: undecided, with both values kept.

6. An ``undecided`` cell (not a budget) is run again with its window doubled, up to
   ``max_window``, each new window starting where the last one ended (transient + window, so that
   window w starts at transient + w - window), and classified over it (with periods sought up to
   ``max_period_extended``, as far as the window holds three of them), until it is decided; the
   length of the window it was decided over is kept (``Classification.window``). This resolves
   long transients, periods longer than ``max_period`` and bands that need more points. A longer
   run that falls, lifts off or exhausts a budget ends the extension: the cell stays undecided (a
   fall after the job's t_end is not what its atlas asks about).

7. With ``confirm_chaos_until`` (off by default), a cell labelled chaotic is run again to that
   tau and labelled over the window of the same length that ends there (the full protocol, periods
   up to ``max_period_extended``): chaos that ends on an orbit later is a transient, and the cell
   takes the later label, its reason saying so (``window_start`` is where the later window
   starts). Still chaotic there, or undecided, the label stays with a note; a run that falls or
   lifts off before that tau keeps the label with a note. ``rocksweep.analysis.transient_chaos``
   measures how often it matters.

The thresholds (``ClassifySettings``) were calibrated on sequences of known type (the logistic
and standard maps, circle rotations, KAM tori) and checked on rocking cells: the measurements, and
the command that prints them, are in docs/calibration.md; tests/analysis/test_indicators.py and
tests/analysis/test_classify.py hold the sequences and cells as tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from rocksweep.analysis.indicators import (band_period, converging_period, minimal_period, period_within,
                                          repeat_distances, zero_one_bands, zero_one_test)
from rocksweep.model import strobe_coordinates
from rocksweep.regimes import REGIMES, REGIME_NAMES
from rocksweep.settings import ClassifySettings
from rocksweep.status import (BUDGET_STATUSES, STATUS_CANDIDATE, STATUS_NONE, STATUS_PERIODIC_CONFIRMED,
                             STATUS_PERIODIC_THROUGH_REST, STATUS_REST_FOR_GOOD, early_stop_message)
from rocksweep.vocabulary import PAPER_OMEGA, RECORD_FIELDS  # the atlas's per-cell scalars, in the one vocabulary

if TYPE_CHECKING:  # the kernel (numba) is imported only where a cell is simulated, not by the MPI master
    from rocksweep.cell import CheckedCell, Response

# The slow-convergence rule looks at lags up to this (the default max_period, on which it was
# calibrated); longer periods of an extended window must repeat within period_tol.
CONVERGING_MAX_PERIOD = 64
# The 0-1 test needs this many strobe points (Gottwald & Melbourne recommend thousands; 100 is
# the least at which its correlation over N/10 lags means anything).
MIN_STROBES_ZERO_ONE = 100
# The slow-convergence rule compares the residuals of the first and last quarters of the window: a
# trend needs at least 8 residuals in each (a handful of points shrink or grow by chance).
MIN_STROBES_CONVERGING = 32


@dataclass(frozen=True, eq=False)
class Classification:
    """The label of one cell and everything it rests on (times in tau, exponents per tau)."""

    regime: str
    code: int
    reason: str
    period: int = 0
    impacts_per_period: int = 0
    mode: str = ""
    lyapunov: float = math.nan
    lyapunov_stderr: float = math.nan
    zero_one_K: float = math.nan
    bands: int = 0                    # n of a chaotic attractor in n bands (0: not banded or not tested)
    zero_one_K_bands: float = math.nan  # K of the 0-1 test on every n-th strobe point
    window: float = math.nan          # the window (tau) the label was decided over
    window_start: float = math.nan    # where that window starts (tau), when not transient + window - window
    repeat_distance: float = math.nan
    strobe_theta: np.ndarray = field(default_factory=lambda: np.empty(0))
    strobe_dtheta: np.ndarray = field(default_factory=lambda: np.empty(0))
    max_abs_theta: float = math.nan
    t_overturn: float = math.nan
    t_unstable: float = math.nan
    t_liftoff: float = math.nan
    n_impacts: int = 0
    mu_required: float = math.nan
    min_normal_force: float = math.nan
    status: str = ""
    status_code: int = STATUS_NONE
    t_stopped: float = math.nan
    floquet_1_re: float = math.nan
    floquet_1_im: float = math.nan
    floquet_2_re: float = math.nan
    floquet_2_im: float = math.nan
    periodic_theta: float = math.nan
    periodic_dtheta: float = math.nan
    orbit: Any = None                 # rocksweep.analysis.periodic.PeriodicOrbit of an early-stopped cell
    settings: ClassifySettings = field(default_factory=ClassifySettings)

    @property
    def newton_steps(self) -> int:
        """Newton steps of the solve that converged the orbit an early-stopped cell stopped on (0: none)."""
        return int(self.orbit.solve_iterations) if self.orbit is not None else 0

    @property
    def floquet_first(self) -> int:
        """Which Floquet multiplier the eigenvalue solver gave first, as the early stop's status
        text names their moduli: 1 (``floquet_1``, the largest) or 2 (0: no orbit)."""
        return 0 if self.orbit is None else _largest_first(self.orbit.multipliers)

    def as_record(self) -> dict[str, Any]:
        """The scalars of ``RECORD_FIELDS``, as numpy scalars of the stored dtype."""
        code = self.code
        return {name: scalar(code if name == "regime" else getattr(self, name))
                for name, scalar in _RECORD_SCALARS.items()}

    @classmethod
    def failed(cls, message: str, settings: ClassifySettings | None = None) -> "Classification":
        """The record of a cell that raised: regime ``failed``, the message as its status."""
        return cls(regime="failed", code=REGIMES["failed"], reason=message, status=message,
                   settings=settings or ClassifySettings())


# each field of RECORD_FIELDS and the numpy scalar type it is stored as (made once: a dtype made
# per field and cell cost ~20 us a record)
_RECORD_SCALARS = {name: np.dtype(dtype).type for name, (dtype, _, _) in RECORD_FIELDS.items()}


def _incommensurate(parameters: Mapping[str, Any], max_period: int) -> bool:
    """Both excitations present with an Omega_v/Omega_h that no p/q with q <= max_period matches."""
    if not (parameters.get("A_h", 0.0) and parameters.get("A_v", 0.0)):
        return False
    ratio = parameters["Omega_v"] / parameters["Omega"]
    nearest = Fraction(ratio).limit_denominator(max_period)
    return abs(ratio - float(nearest)) > 1e-9 * ratio


def _single_period(parameters: Mapping[str, Any]) -> float:
    """The period (tau) of the excitation: 0 without any (a rest is then for good), NaN with two
    different frequencies (the uplift condition then need not come back to its values)."""
    periods = []
    if parameters.get("A_h", 0.0):
        periods.append(2.0 * math.pi / parameters["Omega"])
    if parameters.get("A_v", 0.0):
        periods.append(2.0 * math.pi / parameters["Omega_v"])
    if not periods:
        return 0.0
    if len(periods) == 2 and abs(periods[0] - periods[1]) > 1e-12 * periods[0]:
        return math.nan
    return periods[0]


def exponent_class(lyapunov: float, stderr: float, settings: ClassifySettings) -> str:
    """'positive' | 'zero' | 'negative' | 'unclear' | 'missing' (rules in the module doc)."""
    if math.isnan(lyapunov):
        return "missing"
    if lyapunov == -math.inf:
        return "negative"
    margin = settings.lyapunov_sigmas * stderr if math.isfinite(stderr) else math.inf
    if lyapunov > max(margin, settings.lyapunov_floor):
        return "positive"
    if lyapunov < -max(margin, settings.lyapunov_floor):
        return "negative"
    if abs(lyapunov) <= max(margin, settings.lyapunov_floor) and abs(lyapunov) <= settings.lyapunov_zero_max:
        return "zero"
    return "unclear"


def zero_one_class(K: float, settings: ClassifySettings) -> str:
    """'chaotic' | 'regular' | 'unclear' | 'missing' from K of the 0-1 test."""
    if math.isnan(K):
        return "missing"
    if K >= settings.zero_one_chaotic:
        return "chaotic"
    if K <= settings.zero_one_regular:
        return "regular"
    return "unclear"


def decide_irregular(lyapunov: float, stderr: float, K: float, settings: ClassifySettings,
                     incommensurate: bool = False, bands: int = 0, K_bands: float = math.nan) -> tuple[str, str]:
    """Regime name and reason for a cell that rocks through the window without repeating.

    ``bands``, ``K_bands``: the band lag of the strobe sequence and K on every ``bands``-th point
    (module doc, 5.), used only to confirm chaos where the exponent is positive."""
    by_exponent = exponent_class(lyapunov, stderr, settings)
    by_K = zero_one_class(K, settings)
    values = f"exponent {lyapunov:.4g} +- {stderr:.2g} per tau ({by_exponent}), K = {K:.3f} ({by_K})"
    if by_K == "chaotic" and by_exponent in ("positive", "missing"):
        return "chaotic", values
    if bands > 1 and by_exponent == "positive":
        values += f", K on every {bands}th point = {K_bands:.3f}"
        if zero_one_class(K_bands, settings) == "chaotic":
            return "chaotic", f"chaotic in {bands} bands: " + values
    if by_K == "regular" and by_exponent in ("zero", "missing"):
        return "quasi_periodic", values
    if by_K == "regular" and by_exponent == "negative" and incommensurate:
        return "quasi_periodic", values + "; two incommensurate excitation frequencies"
    return "undecided", "indicators disagree or are unclear: " + values


def _impacts_per_period(impact_times: np.ndarray, strobe_times: np.ndarray, period: int) -> int:
    """Impacts per period over the longest run of whole periods between strobe times."""
    cycles = (strobe_times.size - 1) // period
    if cycles < 1:
        return 0
    start, stop = strobe_times[0], strobe_times[cycles * period]
    count = int(np.count_nonzero((impact_times >= start) & (impact_times < stop)))
    return int(round(count / cycles))


def _summary(response: Response) -> dict[str, Any]:
    return dict(max_abs_theta=response.max_abs_theta, t_overturn=response.t_overturn,
                t_unstable=response.t_unstable, t_liftoff=response.t_liftoff, n_impacts=response.n_impacts,
                mu_required=response.mu_required, min_normal_force=response.min_normal_force,
                status=response.status, status_code=response.status_code)



def _stored(name: str, value: Any) -> Any:
    """``value`` as the atlas stores the record field ``name`` (its dtype): what a status text is
    made from, so that a reader of the atlas remakes the same words."""
    return np.dtype(RECORD_FIELDS[name][0]).type(value)


def mode_of(impacts_per_period: int, period: int) -> str:
    """The mode "(m, n)" of a period-n orbit with 2m impacts a period (docs/model.md §7); "" when
    its impacts are not an even, positive number."""
    if impacts_per_period > 0 and impacts_per_period % 2 == 0:
        return f"({impacts_per_period // 2}, {period})"
    return ""

def classify(response: Response, settings: ClassifySettings = ClassifySettings()) -> Classification:
    """Label a simulated cell (rules in the module doc).

    The strobes and impacts used are those at tau >= ``settings.transient``; the exponent is the
    one the response carries (``simulate(lyapunov=True, lyapunov_from=settings.transient)``, as
    ``classify_cell`` runs it). Raises ValueError if the run ended before the transient did.
    """
    if not response.t_end > settings.transient:
        raise ValueError(f"the run ends at t_end={response.t_end} tau, not after the transient "
                         f"`transient`={settings.transient}")
    in_window = response.strobe_times >= settings.transient
    strobe_times = response.strobe_times[in_window]
    theta = response.strobe_theta[in_window]
    dtheta = response.strobe_dtheta[in_window]
    base = dict(_summary(response), strobe_theta=theta, strobe_dtheta=dtheta,
                lyapunov=response.lyapunov, lyapunov_stderr=response.lyapunov_stderr, settings=settings,
                window=min(response.t_end, settings.t_end) - settings.transient)

    # a window of few strobe points decides little: the label says so (the default window has 500)
    short = (f"; a short window: {theta.size} strobe point(s), the 0-1 test needs {MIN_STROBES_ZERO_ONE}"
             if theta.size < MIN_STROBES_ZERO_ONE else "")

    def result(regime: str, reason: str, **values: Any) -> Classification:
        if regime in ("periodic", "quasi_periodic", "chaotic", "undecided") and \
                response.status_code not in BUDGET_STATUSES:
            reason += short
        return Classification(regime=regime, code=REGIMES[regime], reason=reason, **{**base, **values})

    if response.state in ("overturned", "invalid"):
        return result(response.state, response.status)
    if response.status_code in BUDGET_STATUSES:
        return result("undecided", response.status)

    impacts = response.impact_times[response.impact_times >= settings.transient]
    parameters = response.parameters
    if response.state == "rest":
        if impacts.size == 0:
            return result("rest", "at rest through the window")
        forcing_period = _single_period(parameters)
        resting = response.t_end - impacts[-1]
        if forcing_period == 0.0:
            return result("rest", f"at rest for the last {resting:.4g} tau, without excitation")
        if resting >= settings.rest_periods * forcing_period:
            return result("rest", f"at rest for the last {resting:.4g} tau, >= {settings.rest_periods:g} "
                                  "forcing periods")

    Omega = parameters["Omega"]
    points = strobe_coordinates(theta, dtheta, Omega)
    incommensurate = _incommensurate(parameters, settings.max_period)
    distances = repeat_distances(points, settings.max_period)
    period, repeat_distance = period_within(distances, settings.period_tol)
    how = f"strobes repeat within period_tol = {settings.period_tol:g}"
    # a contracting orbit has a negative exponent; and the rule's "shrinking" means little at lags
    # beyond the ones it was calibrated on (a band attractor 1e-3 wide passed at lag 240)
    if parameters["e"] < 1.0 and not incommensurate and theta.size >= MIN_STROBES_CONVERGING and \
            exponent_class(response.lyapunov, response.lyapunov_stderr, settings) != "positive":
        longest = min(period - 1 if period else settings.max_period, CONVERGING_MAX_PERIOD)
        slow, slow_residual = converging_period(points, longest, settings.converging_tol, settings.converging_ratio,
                                                distances)
        if slow:
            period, repeat_distance = slow, slow_residual
            how = f"strobe residuals <= converging_tol = {settings.converging_tol:g} and shrinking"
    if period:
        if how.startswith("strobes repeat"):
            repeat_distance = float(distances[period - 1])
        # the first lag that passes over the whole window may be a multiple of the tail's period (a
        # transient spiralling onto the orbit); the period reported is the tail's minimal one
        dissipative = parameters["e"] < 1.0 and not incommensurate
        minimal = minimal_period(points, period, settings.period_tol,
                                 settings.converging_tol if dissipative else settings.period_tol,
                                 settings.converging_ratio)
        if minimal != period:
            how += f" at lag {period}; the last half of the window repeats at lag {minimal}, its minimal period"
            period = minimal
            repeat_distance = float(np.max(np.abs(points[len(points) // 2 + period:] -
                                                  points[len(points) // 2:-period])))
        impacts_per_period = _impacts_per_period(impacts, strobe_times, period)
        mode = mode_of(impacts_per_period, period)
        return result("periodic", f"period {period}: {how}", period=period, impacts_per_period=impacts_per_period,
                      mode=mode, repeat_distance=repeat_distance)

    finite = np.isfinite(theta)
    K = zero_one_test(theta ** 2) if finite.all() and theta.size >= MIN_STROBES_ZERO_ONE else math.nan
    bands, K_bands = 0, math.nan
    if not K >= settings.zero_one_chaotic and exponent_class(response.lyapunov, response.lyapunov_stderr,
                                                             settings) == "positive":
        bands, _ = band_period(points, settings.max_period, distances=distances)
        if bands > 1:
            K_bands = zero_one_bands(theta ** 2, bands, MIN_STROBES_ZERO_ONE)
    regime, reason = decide_irregular(response.lyapunov, response.lyapunov_stderr, K, settings, incommensurate,
                                      bands, K_bands)
    if bands > 1 and math.isnan(K_bands):
        reason += f"; {bands} bands, too few points for the 0-1 test on every {bands}th"
    return result(regime, reason, zero_one_K=K, bands=bands, zero_one_K_bands=K_bands,
                  repeat_distance=repeat_distance)


_CELL_KEYS = ("t_end", "strobe_from", "lyapunov", "lyapunov_from", "periodic_candidates", "candidate_tol",
              "candidate_after")


def classify_cell(settings: ClassifySettings | None = None, cell: CheckedCell | None = None,
                  **simulate_kwargs: Any) -> Classification:
    """Simulate one cell to ``settings.t_end`` with strobes and the exponent over the window, and
    label it. ``simulate_kwargs`` go to ``rocksweep.simulate`` (A_h, A_v, e, Omega, ...); the
    window's own keys (t_end, strobe_from, lyapunov, lyapunov_from) come from the settings. The
    cell's inputs are checked once, for all the runs the label takes.

    ``cell``: the same cell, checked already (a ``rocksweep.cell.CheckedCell``; the sweep's, made
    from its job's values checked once per job): its keywords are then not checked again, and
    ``simulate_kwargs`` (the sweep passes them too, for whatever wraps this function) are not read.
    """
    settings = ClassifySettings() if settings is None else settings
    if cell is None:
        clash = [key for key in _CELL_KEYS if key in simulate_kwargs]
        if clash:
            raise ValueError(f"`{clash[0]}` is set by the ClassifySettings (transient, window, lyapunov); "
                             f"do not pass it to classify_cell (got {clash[0]}={simulate_kwargs[clash[0]]!r})")
        from rocksweep.cell import checked_cell, simulate

        _check_cell_keys(simulate, simulate_kwargs)
        if "t_eval" in simulate_kwargs:
            raise ValueError("`t_eval` asks for a time history, which classify_cell does not keep: run "
                             f"rocksweep.simulate for it (got t_eval={simulate_kwargs['t_eval']!r})")
        cell = checked_cell(**simulate_kwargs)
    if settings.early_stop:
        label = _classify_early(settings, cell)
    else:
        response = cell.simulate(settings.t_end, strobe_from=settings.transient, lyapunov=settings.lyapunov,
                                 lyapunov_from=settings.transient)
        label = classify(response, settings)
    label = _extend_window(label, settings, cell)
    if label.regime == "chaotic" and settings.confirm_chaos_until:
        label = _confirm_chaos(label, settings, cell)
    return label


def late_settings(settings: ClassifySettings, until: float, Omega: float = PAPER_OMEGA) -> ClassifySettings:
    """The settings of the window of ``settings.window`` that ends at ``until`` (tau), with periods
    sought up to ``max_period_extended`` as far as the window holds three of them, the full
    protocol, and no further extension or check."""
    longest = max(settings.max_period,
                  min(settings.max_period_extended, int(settings.window * Omega / (2.0 * math.pi)) // 3))
    return replace(settings, transient=until - settings.window, max_period=longest, early_stop=False,
                   max_window=settings.window, confirm_chaos_until=0.0)


def _confirm_chaos(label: Classification, settings: ClassifySettings, cell: CheckedCell) -> Classification:
    """A chaotic cell run again to ``settings.confirm_chaos_until`` and labelled over the window that
    ends there (module doc, 7.): still chaotic, the label stays and says so; else the later label,
    which says that the chaos was a transient."""
    late = late_settings(settings, settings.confirm_chaos_until, cell.parameters["Omega"])
    response = cell.simulate(late.t_end, strobe_from=late.transient, lyapunov=late.lyapunov,
                             lyapunov_from=late.transient)
    span = f"tau {late.transient:g}-{late.t_end:g}"
    if response.state in ("overturned", "invalid") or response.status_code in BUDGET_STATUSES:
        return replace(label, reason=f"{label.reason}; the run to tau {late.t_end:g} ended: {response.status}")
    later = classify(response, late)
    if later.regime in ("chaotic", "undecided"):   # an undecided window does not overrule the chaotic one
        return replace(label, reason=f"{label.reason}; {'still chaotic' if later.regime == 'chaotic' else 'undecided'}"
                                     f" over {span}")
    first = label.window_start if math.isfinite(label.window_start) else \
        settings.transient + label.window - settings.window
    return replace(later, settings=settings, window_start=late.transient,
                   reason=f"{later.reason} (over {span}; chaotic over tau {first:g}-{first + label.window:g} "
                          "was a transient)")


_SIMULATE_KEYWORDS: tuple[Any, frozenset[str]] | None = None   # (simulate, its keywords), read once


def _check_cell_keys(simulate: Any, simulate_kwargs: Mapping[str, Any]) -> None:
    """A keyword that ``simulate`` does not take, named in one line: a classifier setting points to
    ``ClassifySettings``, anything else lists the cell's keywords."""
    global _SIMULATE_KEYWORDS
    if _SIMULATE_KEYWORDS is None or _SIMULATE_KEYWORDS[0] is not simulate:
        import inspect   # once per process: reading the signature costs ~60 us, more than the kernel's set-up

        _SIMULATE_KEYWORDS = (simulate, frozenset(inspect.signature(simulate).parameters))
    known = _SIMULATE_KEYWORDS[1]
    unknown = [key for key in simulate_kwargs if key not in known]
    if not unknown:
        return
    from dataclasses import fields

    key, value = unknown[0], simulate_kwargs[unknown[0]]
    if key in {f.name for f in fields(ClassifySettings)}:
        raise TypeError(f"`{key}` is a classifier setting, not a cell parameter: pass "
                        f"settings=ClassifySettings({key}={value!r}) to classify_cell")
    keywords = ", ".join(sorted(known - set(_CELL_KEYS)))
    raise TypeError(f"classify_cell got an unknown cell keyword `{key}` (got {key}={value!r}); "
                    f"it takes {keywords}")


def _extend_window(label: Classification, settings: ClassifySettings, cell: CheckedCell) -> Classification:
    """An undecided cell run again over doubled, later windows up to ``max_window`` (module doc, 6.).
    At the defaults at most four more runs, to tau 1200, 2000, 3600 and 6800 (13 600 tau in all, 17
    times the cell's own 800)."""
    strobes_per_tau = cell.parameters["Omega"] / (2.0 * math.pi)
    # the next window starts where the last one ended: a transient that outlasted it is left behind
    for transient, window in settings.extended_windows():
        if label.regime != "undecided" or label.status_code in BUDGET_STATUSES:
            break
        longest = max(settings.max_period, min(settings.max_period_extended, int(window * strobes_per_tau) // 3))
        longer = replace(settings, transient=transient, window=window, max_period=longest, early_stop=False)
        response = cell.simulate(longer.t_end, strobe_from=longer.transient, lyapunov=longer.lyapunov,
                                 lyapunov_from=longer.transient)
        if response.state in ("overturned", "invalid") or response.status_code in BUDGET_STATUSES:
            # a fall or a lift-off after the job's t_end is not this cell's (its atlas asks what it
            # does by t_end): it stays undecided, and says so
            return replace(label, reason=f"{label.reason}; a run to tau {longer.t_end:g} ended: {response.status}")
        label = replace(classify(response, longer), settings=settings)
    return label


# Candidates a cell may reject (a saddle passed near in a transient, a grazing orbit) before it runs
# the full protocol with the online test off.
MAX_CANDIDATES = 3


def _classify_early(settings: ClassifySettings, cell: CheckedCell) -> Classification:
    """``classify_cell`` with the early stop (``ClassifySettings.early_stop``).

    The cell runs exactly as under the full protocol (the online test only reads the strobe
    points), with the exponent on, until the test fires; Newton then confirms the candidate orbit
    or rejects it. A rejected candidate reruns the cell from the start with the test armed only
    after it, so that the trajectory stays the full protocol's; a cell with no candidate has run
    the full protocol already and is classified as it would have been.
    """
    after = 0.0
    for _ in range(MAX_CANDIDATES):
        response = cell.simulate(settings.t_end, strobe_from=settings.transient, lyapunov=settings.lyapunov,
                                 lyapunov_from=settings.transient, periodic_candidates=settings.max_period,
                                 candidate_tol=settings.candidate_tol, candidate_after=after)
        if response.status_code != STATUS_CANDIDATE:
            return classify(response, settings)
        stopped = _stop_on_candidate(response, settings)
        if stopped is not None:
            return stopped
        after = response.t_final + 1e-9
    response = cell.simulate(settings.t_end, strobe_from=settings.transient, lyapunov=settings.lyapunov,
                             lyapunov_from=settings.transient)
    return classify(response, settings)


def _stop_on_candidate(response: Response, settings: ClassifySettings) -> Classification | None:
    """The label of a cell whose run stopped at a candidate orbit, if Newton confirms it, else None."""
    from rocksweep.analysis.periodic import candidate_period, newton_orbit, orbit_run

    run = orbit_run(response)
    k = response.candidate_strobe
    tau0 = float(response.strobe_times[k])
    x0 = np.array([response.theta_final, response.dtheta_final])
    if x0[0] == 0.0 and x0[1] == 0.0:
        at_rest = _rest_for_good(run, tau0, response, settings)
        if at_rest is not None:
            return at_rest
    n = candidate_period(response.strobe_theta, response.strobe_dtheta, k, response.candidate_period, run.Omega,
                         settings.candidate_tol)
    orbit = newton_orbit(run, tau0, x0, n)
    if not orbit.confirmed and n != response.candidate_period:
        # the divisor's orbit may be another one (an unstable P8 beside the stable P16 at (3, 2.3))
        orbit = newton_orbit(run, tau0, x0, response.candidate_period)
    if not orbit.confirmed:
        return None
    d = orbit.period
    strobe_times = response.strobe_times
    # the strobes in the window (times >= the transient: the sorted times' last ones), each as the
    # orbit's point at its offset from the candidate's strobe k
    first_in_window = int(np.searchsorted(strobe_times, settings.transient, side="left"))
    if d == 1:
        theta_in_window = np.full(strobe_times.size - first_in_window, orbit.points[0, 0])
        dtheta_in_window = np.full(strobe_times.size - first_in_window, orbit.points[0, 1])
    else:
        offsets = np.arange(first_in_window - k, strobe_times.size - k) % d
        theta_in_window, dtheta_in_window = orbit.points[offsets, 0].copy(), orbit.points[offsets, 1].copy()
    mode = mode_of(orbit.impacts_per_period, d)
    first = _largest_first(orbit.multipliers)
    mu_1, mu_2 = orbit.multipliers[first - 1], orbit.multipliers[2 - first]
    # the status as a code and the record's fields: its text (the words of f"stopped early at tau
    # {tau0:.6g}: periodic orbit {orbit.reason}") is remade from them, here and by an atlas's readers
    code = STATUS_PERIODIC_THROUGH_REST if orbit.through_rest else STATUS_PERIODIC_CONFIRMED
    summary = _summary(response)
    summary.update(max_abs_theta=max(response.max_abs_theta, orbit.max_abs_theta),
                   mu_required=max(response.mu_required, orbit.mu_required),
                   min_normal_force=min(response.min_normal_force, orbit.min_normal_force),
                   status=early_stop_message(code, tau0, d, float(_stored("repeat_distance", orbit.residual)),
                                             orbit.solve_iterations,
                                             complex(float(mu_1.real), float(mu_1.imag)),
                                             complex(float(mu_2.real), float(mu_2.imag)), first),
                   status_code=code)
    return Classification(
        regime="periodic", code=REGIMES["periodic"], reason=f"period {d}: {orbit.reason}", period=d,
        impacts_per_period=orbit.impacts_per_period, mode=mode, lyapunov=orbit.exponent, lyapunov_stderr=0.0,
        repeat_distance=orbit.residual, strobe_theta=theta_in_window, strobe_dtheta=dtheta_in_window, t_stopped=tau0, floquet_1_re=float(mu_1.real),
        floquet_1_im=float(mu_1.imag), floquet_2_re=float(mu_2.real), floquet_2_im=float(mu_2.imag),
        periodic_theta=float(orbit.points[0, 0]), periodic_dtheta=float(orbit.points[0, 1]), orbit=orbit,
        settings=settings, **summary)


def _largest_first(multipliers: np.ndarray) -> int:
    """1 if the first of the two multipliers is the largest in modulus (or as large), else 2: the
    order a stable sort of -|mu| gives, NaN last."""
    first, second = np.abs(multipliers).tolist()
    return 2 if second > first or (first != first and second == second) else 1


def _rest_for_good(run: Any, tau0: float, response: Response,
                   settings: ClassifySettings) -> Classification | None:
    """A candidate at rest: if the block stays down for a whole forcing period it stays down for
    good (the uplift condition is periodic), and the cell is ``rest``; else None (no early stop)."""
    from rocksweep.analysis.periodic import stays_at_rest

    period = _single_period(response.parameters)
    if math.isnan(period) or not stays_at_rest(run, tau0):
        return None
    summary = _summary(response)
    summary.update(status=early_stop_message(STATUS_REST_FOR_GOOD, tau0), status_code=STATUS_REST_FOR_GOOD)
    in_window = int(np.count_nonzero(response.strobe_times >= settings.transient))
    return Classification(regime="rest", code=REGIMES["rest"], reason=f"at rest for good from tau {tau0:.6g} "
                          "(early stop)", lyapunov=-math.inf if settings.lyapunov else math.nan,
                          lyapunov_stderr=0.0 if settings.lyapunov else math.nan, strobe_theta=np.zeros(in_window),
                          strobe_dtheta=np.zeros(in_window), t_stopped=tau0, settings=settings, **summary)


def reclassify(record: Mapping[str, Any], settings: ClassifySettings = ClassifySettings(),
               incommensurate: bool = False) -> int:
    """Regime code of a stored cell re-decided with ``settings``, without rerunning it.

    ``record`` holds at least regime, period, lyapunov, lyapunov_stderr and zero_one_K (as
    ``Classification.as_record`` writes them). Labels that do not depend on thresholds (rest,
    overturned, invalid, failed, not computed, a budget-exhausted undecided cell: exponent and K
    both NaN) and periodic cells (the period test needs the strobe sequence; rerun
    ``classify`` on stored strobes to change its tolerances) are returned as stored. The others
    are re-decided from the exponent and K with the new thresholds; ``incommensurate`` says the
    cell had two incommensurate excitation frequencies.
    """
    code = int(record["regime"])
    name = REGIME_NAMES.get(code)
    if name is None:
        raise ValueError(f"`regime` must be one of the codes {sorted(REGIME_NAMES)} (got {code!r})")
    if name not in ("quasi_periodic", "chaotic", "undecided") or int(record["period"]) > 0:
        return code
    lyapunov = float(record["lyapunov"])
    stderr = float(record["lyapunov_stderr"])
    K = float(record["zero_one_K"])
    if math.isnan(lyapunov) and math.isnan(K):
        return code
    bands = int(record.get("bands", 0))
    K_bands = float(record.get("zero_one_K_bands", math.nan))
    regime, _ = decide_irregular(lyapunov, stderr, K, settings, incommensurate, bands, K_bands)
    return REGIMES[regime]


__all__ = ["Classification", "ClassifySettings", "RECORD_FIELDS", "classify", "classify_cell", "reclassify",
           "decide_irregular", "exponent_class", "zero_one_class"]
