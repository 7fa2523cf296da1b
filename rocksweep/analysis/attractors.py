"""One cell from many initial conditions: which attractors coexist there, and how large their basins are.

``attractors(A_h=5, e=0.912, n=25)`` runs ``classify_cell`` once per initial condition (given
points, or ``n`` drawn uniformly in a box with a seed) and groups the runs that reached the same
attractor. Attractors are the cells labelled ``periodic``, ``quasi_periodic`` or ``chaotic``; the
other labels (``rest``, ``overturned``, ``invalid``, ``undecided``, ``failed``) are outcomes of their
own, each with its fraction, so that the fractions of attractors and outcomes sum to 1.

The grouping is ``group_runs`` over ``Run`` records, which hold only what the rules need (label,
cycle or cloud, residual): built from a ``Classification`` here and in a sweep's ``[robustness]``
cells (``rocksweep.sweep.engine``), and from an atlas cell's record and kept strobe points in
``rocksweep basins`` (``rocksweep.sweep.basins``), so that the three agree run for run.

States are (Theta, Theta') = (theta/psi, dTheta/dtau) at the strobe times (docs/model.md §6).
Distances between strobe points are taken, as everywhere in rocksweep, in the max norm of
(Theta, Theta'/Omega): both components then measure a tilt in units of psi.

When two runs reached the same attractor
-----------------------------------------
Periodic: the same period n and the same cycle as a *set* of n strobe points, whatever the phase
at which each run entered it: every point of one cycle lies within ``tol`` of a point of the other
and the other way round (a Hausdorff distance). ``tol`` is ``SAME_CYCLE_TOL`` (Theta units), or ten
times the larger repeat residual of the two cycles if that is larger: a cycle confirmed by Newton
is known to its Newton residual, one found over the window only to its repeat residual (below
``period_tol``, or below ``converging_tol`` for a slowly contracting one). ``SAME_CYCLE_TOL`` sits
decades above those residuals and decades below the distance between distinct cycles of one cell.

Chaotic and quasi-periodic: the same regime and overlapping strobe clouds. For clouds A and B,
let s(A) be the median distance from a point of A to its nearest other point of A (the cloud's own
graininess) and d(A -> B) the median distance from a point of A to its nearest point of B. They are
one attractor when max(d(A -> B), d(B -> A)) <= ``CLOUD_FACTOR`` * max(s(A), s(B)) (a ratio, 1:
nondimensional), and when neither holds more than ``CLOUD_SIZES`` times the other's points (every
run of one call has the same window, 500 strobe points by default). Two samples of one invariant
measure interleave, and their cross distances are about their own; a shifted cloud or another
cell's cloud lies farther. The larger s, not the smaller, because windows of one attractor spread
differently. A few points, a cycle, cannot be told by distances from a sample of a cloud they lie
in: the size rule keeps them apart. The median keeps a few transient points from deciding.
The distances and ratios these thresholds were set on, and the command that prints them, are in
docs/calibration.md.

A new run is compared with the group's pooled cloud: evenly spaced points of the clouds of up to
``CLOUD_POOL`` runs, as many as one run has; the runs that join the pool are those that match the
group's first run directly, so that the pool cannot creep, run by run, towards a neighbouring
cloud. One run's window is a sample of the measure that a sticky episode can bend: compared with
the first run alone, a run of the same chaotic cloud can exceed the limit where against a pool it
does not (one cloud split in two by the first run's sample alone). Runs that stay apart even from
the pool are, at the Fig. 18 cell, windows on their way out of the chaotic set towards the
period-8 orbit (REPRODUCTION.md, the basins at the Fig. 18 cell).

The attractor's ``points`` are its cycle (periodic; the Newton points when a run confirmed it) or
that pooled sample of its cloud (up to ``CLOUD_SAMPLE`` strobe points). Its exponent is
the exact Floquet one of a Newton-confirmed cycle, else the mean of its runs' window estimates
(``lyapunov_std`` their spread).
"""
from __future__ import annotations

import inspect
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from rocksweep.analysis.classify import Classification, classify_cell, mode_of
from rocksweep.model import strobe_coordinates
from rocksweep.plain import plain
from rocksweep.settings import ClassifySettings
from rocksweep.starts import DEFAULT_BOX, DEFAULT_N, initial_conditions_for  # noqa: F401 - part of this module's API
from rocksweep.regimes import REGIMES, regime_words

# the identity rules' thresholds (module doc; the measurements behind them: docs/calibration.md)
SAME_CYCLE_TOL = 1e-6      # Theta units: two cycles this close, as sets, are one
CLOUD_FACTOR = 2.0         # overlap ratio (1): cross over own nearest-neighbour distance
CLOUD_SIZES = 2.0          # the largest ratio of two clouds' point counts that may be one attractor
CLOUD_SAMPLE = 500
CLOUD_POOL = 8             # runs whose clouds make a group's pooled cloud
ATTRACTOR_REGIMES = ("periodic", "quasi_periodic", "chaotic")
OUTCOME_REGIMES = ("rest", "overturned", "invalid", "undecided", "failed")


@dataclass(eq=False)
class Attractor:
    """One attractor of the cell, and the initial conditions that reached it.

    points: (k, 2) strobe points (Theta, Theta'): the cycle of a periodic attractor, a sample of
    the cloud otherwise. lyapunov per unit tau."""

    id: int
    regime: str
    period: int
    mode: str
    lyapunov: float
    lyapunov_std: float
    count: int
    basin_fraction: float
    points: np.ndarray
    members: np.ndarray               # indices into ``Attractors.initial_conditions``
    confirmed: bool = False           # the cycle is Newton's (an early-stopped run)
    multipliers: np.ndarray | None = None
    repeat_distance: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        out = {name: plain(getattr(self, name)) for name in
               ("id", "regime", "period", "mode", "lyapunov", "lyapunov_std", "count", "basin_fraction", "points",
                "members", "confirmed", "repeat_distance")}
        out["multipliers"] = None if self.multipliers is None else \
            [[float(m.real), float(m.imag)] for m in self.multipliers]
        return out


@dataclass(eq=False)
class Outcome:
    """Runs that ended on no attractor of the model: rest, overturned, invalid, undecided, failed."""

    regime: str
    count: int
    fraction: float
    members: np.ndarray
    reasons: list[str] = field(default_factory=list)   # one per member (failed: the message)

    @property
    def id(self) -> int:
        return -REGIMES[self.regime]

    def to_dict(self) -> dict[str, Any]:
        return dict(id=self.id, regime=self.regime, count=self.count, fraction=self.fraction,
                    members=plain(self.members), reasons=list(self.reasons))


@dataclass(eq=False)
class Attractors:
    """What ``attractors`` found. ``attractor_id[i]`` is the id of what initial condition i reached:
    >= 0 an entry of ``attractors``, < 0 an outcome, -id being its regime code (rocksweep.regimes)."""

    cell: dict[str, Any]
    settings: ClassifySettings
    initial_conditions: np.ndarray    # (n, 2): (Theta0, Theta0')
    attractor_id: np.ndarray          # (n,) int
    regime: list[str]                 # the label of each run
    attractors: list[Attractor]
    outcomes: list[Outcome]
    box: tuple | None = None
    seed: int | None = None

    @property
    def fractions(self) -> dict[str, float]:
        """Attractor ids (as 'A0', 'A1', ...) and outcome names -> fraction; they sum to 1."""
        out = {f"A{a.id}": a.basin_fraction for a in self.attractors}
        out.update({o.regime: o.fraction for o in self.outcomes})
        return out

    def find(self, regime: str, period: int = 0) -> list[Attractor]:
        """The attractors of a regime (and period, if given)."""
        return [a for a in self.attractors if a.regime == regime and (not period or a.period == period)]

    def summary(self) -> str:
        cell = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.cell.items())
        n = len(self.attractor_id)
        lines = [f"{len(self.attractors)} attractor(s) of the cell {cell} from {n} initial condition(s)",
                 f"{'id':>4}  {'regime':<15}{'period':>7}  {'mode':<9}{'exponent':>10}  {'basin':>7}{'count':>7}"]
        for a in self.attractors:
            exponent = f"{a.lyapunov:.4g}" if not math.isnan(a.lyapunov) else "-"
            lines.append(f"{a.id:>4}  {regime_words(a.regime):<15}{(a.period or '-'):>7}  {a.mode or '-':<9}{exponent:>10}  "
                         f"{a.basin_fraction:>7.3f}{a.count:>7}")
        for o in self.outcomes:
            lines.append(f"{o.id:>4}  {regime_words(o.regime):<15}{'':>7}  {'':<9}{'':>10}  {o.fraction:>7.3f}{o.count:>7}")
        return "\n".join(lines)

    __str__ = summary

    def to_dict(self) -> dict[str, Any]:
        """Plain types only (non-finite floats as None): ready for JSON."""
        return dict(cell=plain(self.cell), settings=plain(asdict(self.settings)),
                    initial_conditions=plain(self.initial_conditions), box=plain(self.box), seed=self.seed,
                    attractor_id=plain(self.attractor_id), regime=list(self.regime),
                    attractors=[a.to_dict() for a in self.attractors], outcomes=[o.to_dict() for o in self.outcomes])


# --- identity rules (module doc) ------------------------------------------------------------------

def _scaled(points: np.ndarray, Omega: float) -> np.ndarray:
    """(Theta, Theta') -> (Theta, Theta'/Omega), finite rows only."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    points = points[np.all(np.isfinite(points), axis=1)]
    return strobe_coordinates(points[:, 0], points[:, 1], Omega)


def cycle_distance(a: np.ndarray, b: np.ndarray, Omega: float) -> float:
    """Hausdorff distance between two sets of strobe points (max norm of (Theta, Theta'/Omega))."""
    a, b = _scaled(a, Omega), _scaled(b, Omega)
    if len(a) == 0 or len(b) == 0:
        return math.inf
    pairwise = np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)
    return float(max(pairwise.min(axis=1).max(), pairwise.min(axis=0).max()))


def same_cycle(a: np.ndarray, b: np.ndarray, Omega: float, tol: float = SAME_CYCLE_TOL) -> bool:
    """Two periodic cycles are one: the same number of points, the same set within ``tol``."""
    return len(a) == len(b) and cycle_distance(a, b, Omega) <= tol


def cloud_overlap(a: np.ndarray, b: np.ndarray, Omega: float) -> float:
    """max(d(A -> B), d(B -> A)) / max(s(A), s(B)) (module doc): <= CLOUD_FACTOR for one attractor."""
    from scipy.spatial import cKDTree

    a, b = _scaled(a, Omega), _scaled(b, Omega)
    if len(a) < 2 or len(b) < 2:
        return math.inf
    tree_a, tree_b = cKDTree(a), cKDTree(b)
    own = max(float(np.median(tree_a.query(a, k=2, p=np.inf)[0][:, 1])),
              float(np.median(tree_b.query(b, k=2, p=np.inf)[0][:, 1])))
    cross = max(float(np.median(tree_b.query(a, k=1, p=np.inf)[0])),
                float(np.median(tree_a.query(b, k=1, p=np.inf)[0])))
    if own == 0.0:
        return 0.0 if cross == 0.0 else math.inf
    return cross / own


def same_cloud(a: np.ndarray, b: np.ndarray, Omega: float, factor: float = CLOUD_FACTOR) -> bool:
    """Two strobe clouds are one attractor (module doc): samples of comparable size (within a factor
    CLOUD_SIZES) whose overlap ratio is at most ``factor``."""
    sizes = sorted((len(_scaled(a, Omega)), len(_scaled(b, Omega))))
    return sizes[0] * CLOUD_SIZES >= sizes[1] and cloud_overlap(a, b, Omega) <= factor


# --- the runs -------------------------------------------------------------------------------------

def _check_cell(cell: dict[str, Any]) -> None:
    from rocksweep.cell import simulate
    from rocksweep.validation import check_cell

    for key in ("theta0", "dtheta0"):
        if key in cell:
            raise ValueError(f"`{key}` is set by the initial conditions; do not pass it to attractors "
                             f"(got {key}={cell[key]!r})")
    known = set(inspect.signature(simulate).parameters)
    unknown = [key for key in cell if key not in known]
    if unknown:
        raise ValueError(f"unknown cell parameter `{unknown[0]}` (got {unknown[0]}={cell[unknown[0]]!r})")
    if "A_h" not in cell:
        raise ValueError("`A_h` is required (the horizontal amplitude, units of psi g)")
    simulation_only = ("t_eval", "strobe_from", "lyapunov", "lyapunov_from", "t_end", "periodic_candidates",
                       "candidate_tol", "candidate_after")
    given = {k: v for k, v in cell.items() if k not in ("psi", "e", "Omega_v") + simulation_only}
    from rocksweep.vocabulary import PAPER_OMEGA, PAPER_PSI

    given.setdefault("Omega", PAPER_OMEGA)   # Omega_v defaults to it
    check_cell(psi=cell.get("psi", PAPER_PSI), e=cell.get("e"), Omega_v=cell.get("Omega_v"), **given)


def run_from(settings: ClassifySettings, theta0: float, dtheta0: float, cell: dict[str, Any]) -> Classification:
    """``classify_cell`` of ``cell`` from (theta0, dtheta0); a run that raises is a ``failed`` label."""
    try:
        return classify_cell(settings, theta0=float(theta0), dtheta0=float(dtheta0), **cell)
    except Exception as exc:  # a run that raises is an outcome, as in a sweep; the others go on
        return Classification.failed(f"failed: {type(exc).__name__}: {exc}", settings)


# --- grouping runs into attractors -------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Run:
    """What the identity rules need of one run: its label and its strobe points.

    ``points`` are the cycle of a periodic run (``period`` points; Newton's when ``confirmed``),
    the window's strobe points otherwise. ``residual`` is how well the cycle is known (Newton's
    residual, or the repeat residual). Built from a ``Classification`` (``from_classification``)
    or from an atlas cell's record and kept strobe points (``from_record``), so that
    ``attractors`` and ``rocksweep basins`` group runs by the same rules."""

    regime: str
    period: int = 0
    mode: str = ""
    lyapunov: float = math.nan
    points: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    residual: float = math.nan
    confirmed: bool = False
    multipliers: np.ndarray | None = None
    reason: str = ""

    @classmethod
    def from_classification(cls, c: Classification) -> "Run":
        if c.regime == "periodic":
            points, residual, confirmed = _cycle(c)
        else:
            points, residual, confirmed = _cloud(c.strobe_theta, c.strobe_dtheta), math.nan, False
        return cls(regime=c.regime, period=int(c.period), mode=c.mode, lyapunov=float(c.lyapunov), points=points,
                   residual=residual, confirmed=confirmed,
                   multipliers=None if not confirmed else np.asarray(c.orbit.multipliers), reason=c.reason)

    @classmethod
    def from_record(cls, record: dict[str, Any], strobe_theta: np.ndarray, strobe_dtheta: np.ndarray,
                    reason: str = "") -> "Run":
        """A run from an atlas cell: ``record`` holds its RECORD_FIELDS values (``regime`` as its name),
        ``strobe_*`` the last strobe points the atlas kept (NaN-padded in front)."""
        regime = str(record["regime"])
        points = _cloud(strobe_theta, strobe_dtheta, sample=0)
        if regime != "periodic":
            points = points[-CLOUD_SAMPLE:]
        period = int(record.get("period", 0) or 0)
        impacts = int(record.get("impacts_per_period", 0) or 0)
        confirmed = math.isfinite(float(record.get("t_stopped", math.nan)))
        multipliers = None
        if regime == "periodic":
            if period > len(points):
                # a longer cycle than the atlas kept points for (the window extension finds periods
                # up to max_period_extended): grouping its last points would group a piece of it
                raise ValueError(f"a period-{period} cell has only {len(points)} strobe points kept: the job's "
                                 f"[output] strobe_points must be at least the longest period it can find")
            points = points[-period:] if period > 0 else points[:0]
            if confirmed:
                multipliers = np.array([complex(record["floquet_1_re"], record["floquet_1_im"]),
                                        complex(record["floquet_2_re"], record["floquet_2_im"])])
        mode = mode_of(impacts, period) if regime == "periodic" else ""
        return cls(regime=regime, period=period if regime == "periodic" else 0, mode=mode,
                   lyapunov=float(record.get("lyapunov", math.nan)), points=points,
                   residual=float(record.get("repeat_distance", math.nan)) if regime == "periodic" else math.nan,
                   confirmed=confirmed and regime == "periodic", multipliers=multipliers, reason=reason)


def _cloud(strobe_theta: Any, strobe_dtheta: Any, sample: int = CLOUD_SAMPLE) -> np.ndarray:
    """The finite strobe points, the last ``sample`` of them (0: all). A cloud is compared by its
    last CLOUD_SAMPLE points wherever a run is made, so that a run over a longer window (the
    classifier's extension) is not set apart from its own attractor by its number of points."""
    points = np.column_stack([np.asarray(strobe_theta, dtype=float), np.asarray(strobe_dtheta, dtype=float)])
    points = points[np.all(np.isfinite(points), axis=1)]
    return points[-sample:] if sample else points


def _cycle(c: Classification) -> tuple[np.ndarray, float, bool]:
    """The cycle's points, how well they are known (their residual), and whether Newton's."""
    if c.orbit is not None:
        return np.asarray(c.orbit.points, dtype=float), float(c.orbit.residual), True
    points = np.column_stack([c.strobe_theta[-c.period:], c.strobe_dtheta[-c.period:]])
    return points, float(c.repeat_distance), False


class _Group:
    def __init__(self, run: Run, index: int, Omega: float):
        self.Omega = Omega
        self.regime, self.period, self.mode = run.regime, run.period, run.mode
        self.members = [index]
        self.exponents = [run.lyapunov]
        self.multipliers = None
        self.exact = math.nan
        if run.regime == "periodic":
            self.points, self.residual = run.points, run.residual
            if run.confirmed:
                self.exact, self.multipliers = run.lyapunov, run.multipliers
        else:
            self.clouds = [run.points]
            self.points = self.clouds[0]
            self.residual = math.nan

    def takes(self, run: Run) -> bool:
        Omega = self.Omega
        if run.regime != self.regime:
            return False
        if run.regime == "periodic":
            if run.period != self.period:
                return False
            tol = max(SAME_CYCLE_TOL, 10.0 * max(run.residual, self.residual))
            return same_cycle(run.points, self.points, Omega, tol)
        return same_cloud(run.points, self.points, Omega)

    def add(self, run: Run, index: int) -> None:
        self.members.append(index)
        self.exponents.append(run.lyapunov)
        # (with one cloud in the pool, ``takes`` has just compared the run with it)
        if run.regime != "periodic" and len(self.clouds) < CLOUD_POOL and \
                (self.points is self.clouds[0] or same_cloud(run.points, self.clouds[0], self.Omega)):
            # only runs that match the first one directly join the pool: a run taken by the pool
            # alone cannot drag it towards a neighbouring cloud, run by run
            self.clouds.append(run.points)
            self.points = _pooled(self.clouds)
        if run.regime == "periodic" and run.confirmed and self.multipliers is None:
            # a Newton cycle replaces one read off the window: exact points and exponent
            self.points, self.residual = run.points, run.residual
            self.exact, self.multipliers = run.lyapunov, run.multipliers


def _pooled(clouds: list[np.ndarray]) -> np.ndarray:
    """Evenly spaced points of the clouds together, as many as the first has (finite rows only)."""
    finite = [c[np.all(np.isfinite(c), axis=1)] for c in clouds]
    pool = np.concatenate(finite)
    size = len(finite[0])
    if len(pool) <= size or size == 0:
        return pool
    return pool[np.linspace(0, len(pool) - 1, size).round().astype(int)]


def group_runs(runs: Sequence[Run], Omega: float) -> tuple[list[Attractor], list[Outcome], np.ndarray]:
    """The distinct attractors the ``runs`` reached (module doc), most visited first (ties: the
    first reached), the outcomes that are not attractors, and the id each run reached (>= 0 an
    attractor, < 0 minus the regime code of an outcome). Fractions are of ``len(runs)``."""
    groups: list[_Group] = []
    outcome_members: dict[str, list[int]] = {}
    outcome_reasons: dict[str, list[str]] = {}
    reached: list[Any] = []
    for index, run in enumerate(runs):
        if run.regime not in ATTRACTOR_REGIMES + OUTCOME_REGIMES:  # not_computed: nothing to group yet
            raise ValueError(f"run {index} has no result to group (regime {run.regime!r}); known: "
                             f"{', '.join(ATTRACTOR_REGIMES + OUTCOME_REGIMES)}")
        if run.regime not in ATTRACTOR_REGIMES:
            outcome_members.setdefault(run.regime, []).append(index)
            outcome_reasons.setdefault(run.regime, []).append(run.reason)
            reached.append(run.regime)
            continue
        group = next((g for g in groups if g.takes(run)), None)
        if group is None:
            group = _Group(run, index, Omega)
            groups.append(group)
        else:
            group.add(run, index)
        reached.append(group)

    total = max(1, len(runs))
    order = sorted(groups, key=lambda g: (-len(g.members), g.members[0]))
    found = []
    for number, g in enumerate(order):
        exponents = np.array(g.exponents, dtype=float)
        finite = exponents[np.isfinite(exponents)]
        exact = not math.isnan(g.exact)
        found.append(Attractor(
            id=number, regime=g.regime, period=g.period, mode=g.mode,
            lyapunov=g.exact if exact else (float(finite.mean()) if finite.size else math.nan),
            lyapunov_std=0.0 if exact else (float(finite.std(ddof=1)) if finite.size > 1 else math.nan),
            count=len(g.members), basin_fraction=len(g.members) / total, points=g.points,
            members=np.array(g.members, dtype=int), confirmed=exact, multipliers=g.multipliers,
            repeat_distance=g.residual))
    outcomes = [Outcome(regime=name, count=len(outcome_members[name]), fraction=len(outcome_members[name]) / total,
                        members=np.array(outcome_members[name], dtype=int), reasons=outcome_reasons[name])
                for name in OUTCOME_REGIMES if name in outcome_members]
    ids = {id(g): number for number, g in enumerate(order)}
    attractor_id = np.array([-REGIMES[r] if isinstance(r, str) else ids[id(r)] for r in reached], dtype=int)
    return found, outcomes, attractor_id


def attractors(*, initial_conditions: Sequence[Sequence[float]] | np.ndarray | None = None, n: int | None = None,
               box: Any = None, seed: int | None = None, settings: ClassifySettings | None = None,
               **cell: Any) -> Attractors:
    """Run one cell from many initial conditions and return its distinct attractors (module doc).

    cell                the cell's parameters as ``rocksweep.simulate`` takes them (A_h, A_v, e, Omega,
                        ...; not theta0, dtheta0)
    initial_conditions  the starts [(theta0, dtheta0), ...] (Theta0 = theta0/psi, Theta0' = dTheta/dtau at
                        tau = 0); or none, and then
    n, box, seed        n starts (25) drawn uniformly in box ((Theta0_min, Theta0_max), (Theta0'_min,
                        Theta0'_max)), by default |Theta0| <= 0.1, |Theta0'| <= 0.5 (``DEFAULT_BOX``: a
                        disturbed block near upright, far from toppling), with numpy's default_rng(seed)
                        (seed 0 by default: the same starts every time)
    settings            the ``ClassifySettings`` of every run (default: the atlas's, early stop on)

    Returns ``Attractors``: the attractors, most visited first, with their basin fractions, the
    outcomes that are not attractors with theirs (all fractions sum to 1), and the id reached from
    each start (``attractor_id``), for a basin map.
    """
    settings = ClassifySettings() if settings is None else settings
    if not isinstance(settings, ClassifySettings):
        raise ValueError(f"`settings` must be a rocksweep.ClassifySettings (got {settings!r})")
    _check_cell(cell)
    starts, used_box = initial_conditions_for(initial_conditions, n, box, seed)
    from rocksweep.vocabulary import PAPER_OMEGA

    Omega = float(cell.get("Omega", PAPER_OMEGA))
    classifications = [run_from(settings, theta0, dtheta0, cell) for theta0, dtheta0 in starts]
    found, outcomes, attractor_id = group_runs([Run.from_classification(c) for c in classifications], Omega)
    labels = [c.regime for c in classifications]
    return Attractors(cell=dict(cell), settings=settings, initial_conditions=starts, attractor_id=attractor_id,
                      regime=labels, attractors=found, outcomes=outcomes, box=used_box,
                      seed=None if used_box is None else (0 if seed is None else seed))


__all__ = ["Attractor", "Attractors", "Outcome", "Run", "attractors", "group_runs", "run_from", "cloud_overlap", "cycle_distance", "same_cloud",
           "same_cycle", "CLOUD_FACTOR", "DEFAULT_BOX", "SAME_CYCLE_TOL"]
