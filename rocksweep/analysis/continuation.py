"""Following a periodic orbit as one parameter moves: pseudo-arclength continuation of
P^n(x; p) - x = 0, the orbit's multipliers along the way, and its bifurcations located.

Why: an atlas cell is one run from one start, so a regime boundary in an atlas is where that start
stops reaching an orbit, not where the orbit ends or loses stability. Here the orbit itself is
followed, stable or not, until it turns, loses stability or stops existing.

The unknowns are z = (Theta, Theta'/Omega_0, p): the strobe point and the parameter, Theta' scaled
by the seed's forcing frequency so that both components are O(1). Each step predicts along the
branch's unit tangent t and corrects by Newton on

    P^n(x; p) - x = 0,     t . (z - z_predicted) = 0,

whose Jacobian is [[M - I, dP/dp], [t]] (M = dP^n/dx, ``orbit_map``). The tangent at a point is
the cross product c of the two rows of [M - I, dP/dp] (the null vector of a 2 x 3 matrix), oriented
along the previous one; its last component is det(M - I). The step grows after an easy correction
and shrinks after a hard or failed one.

What is located, between two accepted points where its test function changes sign, by the secant
(Illinois) method on the arclength with a correction at each trial point:

- ``fold``: the parameter turns (t_p = 0; a multiplier +1);
- ``branch_point``: c passes through 0 (a multiplier +1 without a turn: det(M - I) = 0 on a
  branch that goes on, as at the symmetry-breaking pitchfork of a symmetric orbit);
- ``period_doubling``: det(M + I) = 0 (a multiplier -1);
- ``neimark_sacker``: det M = 1 with a complex pair. The flow between impacts keeps areas
  (Theta'' has no Theta' term) and each impact's saltation matrix has determinant e^2, so det M =
  e^(2k) for an orbit with k impacts per period: no Neimark-Sacker bifurcation exists for e < 1, and
  at e = 1 det M = 1 everywhere (the test is kept for what a changed model might do).

And the ends a branch of an impacting orbit has, where the orbit changes its kind of motion
(found by bisection on the step, to ``END_TOLERANCE`` in arclength):

- ``grazing``: the impact sequence changes (an impact speed or a near miss goes to zero);
- ``lift_off``: the normal force reaches zero on the orbit (the model ends);
- ``overturn``: the orbit reaches |Theta| = 1 (the centre of mass over the pivot), or falls;
- ``rest``: the orbit starts (or stops) passing through rest;
- ``period_drop``: a period-2n orbit closes onto the period-n orbit it was born from;
- ``bound``: the parameter reaches the limit of its rule (``rocksweep.validation``);
- ``newton_failure``: the corrector fails at steps below ``MIN_STEP`` for no reason seen above.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rocksweep import status as statuses
from rocksweep.analysis.branch import ENDS, KINDS, Bifurcation, Branch, SeedError
from rocksweep.analysis.orbit_map import PARAMETERS, MapPoint, OrbitMap
from rocksweep.validation import InvalidInput

# Newton's corrector: residual |P^n(x) - x| (max norm of (Theta, Theta'/Omega_0)) at most this
# per forcing period of the orbit: the integration error of P^n grows with n (and with the
# orbit's instability), and a period-8 orbit's residual stalls near 1e-10
CORRECTOR_TOL = 1e-10
# a residual below this that a Newton step no longer divides by FLOOR_GAIN is at the floor: accepted
STALL_TOL = 1e-8
CORRECTOR_ITERATIONS = 10
FLOOR_GAIN = 3.0
# arclength steps (in the scaled z): first, largest, smallest; growth after an easy correction
FIRST_STEP, MAX_STEP, MIN_STEP = 0.01, 0.1, 1e-7
GROWTH, SHRINK = 1.5, 0.5
# successive tangents closer than this in angle (cos 30 deg): a larger turn is a step too long
MIN_TANGENT_COSINE = math.cos(math.radians(30.0))
# a non-smooth end is bracketed to this in arclength; a smooth bifurcation to this in the parameter
END_TOLERANCE = 1e-10
LOCATE_TOLERANCE = 1e-11
LOCATE_ITERATIONS = 40
# a period-n orbit whose half map returns its point to this is symmetric (followed through the half map)
SYMMETRIC_TOL = 1e-8
# the section is moved when the orbit crosses it this close to an impact (a fraction of the period)
SECTION_MARGIN = 0.05
# a margin (impact speed, near miss, N) below this at the last point names a failed corrector's end
FAILURE_MARGIN = 1e-3
# det M - 1 smaller than this on both sides of a step is the noise of an area-preserving map (e = 1)
NOISE_DET = 1e-8


@dataclass
class _Point:
    z: np.ndarray
    tangent: np.ndarray
    cross: np.ndarray
    map_point: MapPoint
    iterations: int
    s: float = 0.0
    phase: float = 0.0                # the section's forcing phase (rad) where z is taken


def continuation(param: str, stop: float, *, point: tuple[float, float] | None = None, period: int | None = None,
                 theta0: float = 0.0, dtheta0: float = 0.0, max_points: int = 1000, first_step: float = FIRST_STEP,
                 max_step: float = MAX_STEP, min_step: float = MIN_STEP, difference: str = "central",
                 **cell: Any) -> Branch:
    """Follow a period-n orbit in parameter ``param`` from its value in ``cell`` towards ``stop``.

    The seed is either ``point`` = (Theta, Theta') at the strobe phase of the horizontal forcing with
    its ``period`` n (a fixed point of P^n found from there by Newton), or the orbit a run from
    ``theta0``, ``dtheta0`` settles on (the atlas's early stop: its Newton confirms the orbit).
    ``cell`` holds the keywords of ``rocksweep.simulate`` (A_h required; e None: Housner's). Steps
    are arclengths in (Theta, Theta'/Omega, p). Raises ``SeedError`` (one line: what the seed reached)
    or ``ValueError`` (a bad input, named with its value); a branch that cannot go on ends with its
    reason in ``Branch.end`` and ``Branch.end_reason``. ``difference``: dP/dp by "central" (the
    default) or "forward" differences (benchmarks/continuation_cost.py compares them).
    """
    started = time.perf_counter()
    if param not in PARAMETERS:
        raise ValueError(f"`param` must be one of {', '.join(PARAMETERS)} (got {param!r})")
    if "A_h" not in cell:
        raise ValueError("`A_h` is required (the horizontal amplitude, as in rocksweep.simulate)")
    orbit_map = OrbitMap.from_cell(**cell)
    start_value = orbit_map.values[param]
    try:
        stop = float(stop)
    except (TypeError, ValueError):
        raise ValueError(f"`stop` must be a number (got {stop!r})") from None
    try:
        orbit_map.with_value(param, stop)
    except InvalidInput as error:
        raise ValueError(f"`stop` for {param} must be {error.expected} (got stop={stop!r})") from None
    if stop == start_value:
        raise ValueError(f"`stop` must differ from the start {param}={start_value!r} (got stop={stop!r})")
    if param == "Omega_v" and orbit_map.values["A_v"] != 0.0:
        raise ValueError("continuation in `Omega_v` moves Omega_v/Omega off the integers, where no strobe map "
                         f"exists (A_v={orbit_map.values['A_v']!r}); continue in `Omega` instead")
    if not (isinstance(max_points, int) and max_points >= 2):
        raise ValueError(f"`max_points` must be an integer >= 2 (got {max_points!r})")
    if not 0.0 < min_step <= first_step <= max_step:
        raise ValueError(f"steps must obey 0 < min_step <= first_step <= max_step (got {min_step!r}, "
                         f"{first_step!r}, {max_step!r})")
    if difference not in ("central", "forward"):
        raise ValueError(f'`difference` must be "central" or "forward" (got {difference!r})')
    x, n = _seed(orbit_map, point, period, theta0, dtheta0)
    follower = _Follower(orbit_map, param, n)
    follower.difference = difference
    first = follower.natural_newton(x, start_value)
    direction = math.copysign(1.0, stop - start_value)
    if first.cross[2] == 0.0 or not np.all(np.isfinite(first.cross)):
        raise SeedError(f"the seed orbit at {param}={start_value!r} has a multiplier 1 (det(M - I) = 0): "
                        "it sits on a fold or branch point; start a little away from it")
    first.tangent = first.cross / np.linalg.norm(first.cross) * math.copysign(1.0, first.cross[2]) * direction
    if follower._near_section(first.z / follower.scale):
        first = follower._move_section(first)
    return follower.run(first, stop, max_points, first_step, max_step, min_step, started)


def switch_at_period_doubling(branch: Branch, bifurcation: Bifurcation, stop: float, *, amplitude: float = 1e-3,
                              max_points: int = 1000, first_step: float = FIRST_STEP, max_step: float = MAX_STEP,
                              min_step: float = MIN_STEP) -> Branch:
    """The period-2n branch born at ``bifurcation`` (a ``period_doubling`` of ``branch``), followed
    towards ``stop``.

    At the doubling P^n has the multiplier -1 with eigenvector v, and the period-2n orbits leave
    the period-n point x* along v (a pitchfork of P^2n). The first point is corrected from
    x* + ``amplitude`` v on the plane through it normal to v, which meets the new branch and
    not the old one; the branch is then followed away from the doubling.
    """
    started = time.perf_counter()
    if bifurcation.kind != "period_doubling":
        raise ValueError(f"`bifurcation` must be a period_doubling to switch at (got {bifurcation.kind!r})")
    n = branch.period
    base = OrbitMap(values=dict(branch.cell), Omega_v_tied=branch.Omega_v_tied)
    orbit_map = base.at_phase(bifurcation.section_phase).with_value(branch.param, bifurcation.value)
    x_star = np.asarray(bifurcation.section_point, dtype=float)
    old = orbit_map.evaluate(x_star, n, monodromy=True)
    if not old.ok:
        raise SeedError(f"the period-{n} orbit at the doubling {branch.param}={bifurcation.value!r} leaves the model")
    mu, vectors = np.linalg.eig(old.monodromy)
    v = np.real(vectors[:, int(np.argmin(np.abs(mu + 1.0)))])
    follower = _Follower(base, branch.param, 2 * n)
    follower.phase = bifurcation.section_phase
    follower.runs = orbit_map.runs
    reference = orbit_map.evaluate(x_star, 2 * n, monodromy=False)
    follower.reference = reference
    from rocksweep.analysis.periodic import minimal_period

    # Newton on P^2n at a parameter a little past the doubling, from the period-n point pushed
    # along v: far enough from the pitchfork (where the period-n branch crosses and the branch
    # curves sharply, p - p* ~ c eps^2 with c up to 1e5 in the Fig. 13 cascade) for the tangent to
    # be well defined, near enough for Newton
    z_star = np.append(x_star, bifurcation.value) * follower.scale
    along_p = np.array([0.0, 0.0, 1.0])
    unit = max(1.0, abs(bifurcation.value)) * follower.scale[2]
    first = None
    # 1e-3 of the parameter first (nearer, Newton can land on another period-2n orbit), then nearer
    # and no farther than a tenth of the way back to where this branch began: a cascade's doublings close in
    gap = abs(bifurcation.value - float(branch.value[0])) * follower.scale[2] / unit
    sizes = (min(1e-3, 0.1 * gap) if gap > 0.0 else 1e-3, 1e-4, 1e-5)
    for delta in (s * size * unit for size in sizes for s in (1.0, -1.0)):
        for size in (amplitude * 10.0, amplitude, amplitude / 10.0, amplitude / 100.0):
            for sign in (1.0, -1.0):
                guess = np.append(x_star + sign * size * v, bifurcation.value) * follower.scale + delta * along_p
                trial, _, _ = follower.correct(guess, along_p, to_floor=True)
                if trial is None:
                    continue
                y = trial.z / follower.scale
                if minimal_period(trial.map_point.points, base.values["Omega"]) != 2 * n:
                    continue      # fell back onto the period-n orbit, or onto another
                if np.max(np.abs(y[:2] - x_star)) > 0.2 * max(1.0, float(np.max(np.abs(x_star)))):
                    continue      # another orbit far away
                first = trial
                break
            if first is not None:
                break
        if first is not None:
            break
    if first is None:
        raise SeedError(f"no period-{2 * n} orbit found near the doubling at {branch.param}={bifurcation.value!r} "
                        f"(+- {bifurcation.precision:.1e}) on either side")
    first.tangent = _oriented(first.cross, np.sign(first.z[2] - z_star[2]) * along_p)
    # steps no longer than the way from the doubling, and a tenth of the mother branch's span: the
    # next doubling of a cascade comes about 4.7 times sooner than this one did
    first_step = min(first_step, abs(float(first.z[2] - z_star[2])))
    if gap > 0.0:
        max_step = max(min(max_step, 0.1 * gap * unit * 2 * n), first_step)
    return follower.run(first, float(stop), max_points, first_step, max_step, min_step, started)


def seed_from_atlas(atlas: Any, **where: float) -> dict[str, Any]:
    """The keywords of ``continuation`` that start from the periodic point an atlas cell stored.

    ``atlas`` is an open atlas (``rocksweep.open_atlas``); ``where`` gives the cell's value on every
    axis (the nearest cell is taken). The cell's parameters are its axis values and the atlas's fixed
    ones; its periodic point (``periodic_theta``, ``periodic_dtheta``, at the strobe phase) and
    ``period`` exist where the early stop confirmed an orbit. SeedError otherwise, naming the regime.
    """
    from rocksweep.regimes import REGIME_NAMES
    from rocksweep.vocabulary import PARAMETERS as VOCABULARY

    axes = [d for d in atlas["regime"].dims]
    missing = [a for a in axes if a not in where]
    if missing:
        raise ValueError(f"give the cell's value on every axis of the atlas: missing {', '.join(missing)} "
                         f"(axes: {', '.join(axes)})")
    unknown = [k for k in where if k not in axes]
    if unknown:
        raise ValueError(f"`{unknown[0]}` is not an axis of the atlas (axes: {', '.join(axes)})")
    cell = atlas.sel({k: float(v) for k, v in where.items()}, method="nearest")
    kwargs: dict[str, Any] = {}
    for name in VOCABULARY:
        if name in cell.variables and cell[name].ndim == 0:
            kwargs[name] = float(cell[name].values)
    if "psi" not in kwargs and "B" in cell.variables and "H" in cell.variables:
        kwargs["psi"] = math.atan(float(cell["B"].values) / float(cell["H"].values))
    at = ", ".join(f"{a}={float(cell[a].values):.6g}" for a in axes)
    regime = REGIME_NAMES.get(int(cell["regime"].values), "unknown")
    names = ("periodic_theta", "periodic_dtheta", "period")
    if not all(n in cell.variables for n in names):
        raise SeedError(f"the atlas keeps no periodic points ({', '.join(names)}): it was made without the early stop")
    theta, dtheta, period = (float(cell[n].values) for n in names)
    if not (math.isfinite(theta) and math.isfinite(dtheta)) or not period >= 1:
        raise SeedError(f"the atlas cell at {at} is {regime} with no confirmed periodic orbit stored: nothing to follow")
    kwargs.pop("theta0", None), kwargs.pop("dtheta0", None)
    return dict(point=(theta, dtheta), period=int(period), **kwargs)


def _seed(orbit_map: OrbitMap, point, period, theta0: float, dtheta0: float) -> tuple[np.ndarray, int]:
    """(x, n): a start for Newton on P^n at the strobe phase."""
    if point is not None:
        if period is None or not isinstance(period, (int, np.integer)) or period < 1:
            raise ValueError(f"`period` must be an integer >= 1 with `point` (got {period!r})")
        x = np.asarray(point, dtype=float)
        if x.shape != (2,) or not np.all(np.isfinite(x)):
            raise ValueError(f"`point` must be two finite numbers (Theta, Theta') (got {point!r})")
        return x, int(period)
    from rocksweep.analysis.classify import classify_cell

    v = orbit_map.values
    keys = ("A_h", "A_v", "e", "Omega", "Phi_h", "Phi_v", "psi", "rtol", "atol", "method", "overturn_criterion",
            "overturn_angle")
    kwargs = {k: v[k] for k in keys}
    kwargs["Omega_v"] = None if orbit_map.Omega_v_tied else v["Omega_v"]
    label = classify_cell(theta0=theta0, dtheta0=dtheta0, **kwargs)
    where = f"the run from theta0={theta0!r}, dtheta0={dtheta0!r}"
    if label.orbit is None:
        raise SeedError(f"{where} reaches no periodic orbit the early stop confirms: {label.regime} ({label.reason})")
    if period is not None and label.period != period:
        raise SeedError(f"{where} reaches a period-{label.period} orbit, not the period {period} asked for")
    return np.array(label.orbit.points[0], dtype=float), int(label.period)


class _Follower:
    """The stepping, correcting and locating of one branch (module doc)."""

    def __init__(self, orbit_map: OrbitMap, param: str, n: int) -> None:
        self.base, self.param, self.n = orbit_map, param, n
        self.scale = np.array([1.0, 1.0 / orbit_map.values["Omega"], 1.0])
        self.runs = 0
        self.reference: MapPoint | None = None
        self.half = False        # follow the symmetric half map H (orbit_map's doc), set by the seed
        self.phase = 0.0         # the section's forcing phase, moved away from impacts (``_move_section``)
        self.difference = "central"

    # --- the map in the scaled unknowns ---
    def _evaluate(self, z: np.ndarray) -> tuple[MapPoint, np.ndarray | None, np.ndarray | None]:
        """(map point, residual G, Jacobian [M - I, dP/dp] scaled) at z; G None if the run left the model."""
        y = z / self.scale
        orbit_map = self.base.at_phase(self.phase).with_value(self.param, float(y[2]))   # InvalidInput past a rule
        mp = orbit_map.evaluate(y[:2], self.n, monodromy=True, parameter=self.param, half=self.half,
                                difference=self.difference)
        self.runs += orbit_map.runs
        if not mp.ok or mp.dP_dp is None or not np.all(np.isfinite(mp.dP_dp)):
            return mp, None, None
        s2 = self.scale[:2]
        residual = s2 * (mp.end - y[:2])
        jacobian = np.column_stack([(mp.monodromy - np.eye(2)) * s2[:, None] / s2[None, :], s2 * mp.dP_dp])
        return mp, residual, jacobian

    def natural_newton(self, x: np.ndarray, value: float) -> _Point:
        z = np.array([x[0], x[1], value]) * self.scale
        for iteration in range(1, 2 * CORRECTOR_ITERATIONS + 1):
            mp, residual, jacobian = self._evaluate(z)
            if residual is None:
                raise SeedError(f"Newton on P^{self.n} from ({float(x[0])!r}, {float(x[1])!r}) at {self.param}={value!r}: the orbit "
                                f"leaves the model ({statuses.STATUS_MESSAGES[mp.status]})")
            if np.max(np.abs(residual)) <= CORRECTOR_TOL * self.n:
                from rocksweep.analysis.periodic import minimal_period

                if not self.half:
                    d = minimal_period(mp.points, self.base.values["Omega"])
                    if d != self.n:
                        raise SeedError(f"the seed's orbit has period {d}, not {self.n}: continue it as period {d}")
                    if self._symmetric(z / self.scale):
                        self.half = True
                        return self.natural_newton(x, value)
                self.reference = mp
                return _Point(z, np.zeros(3), np.cross(jacobian[0], jacobian[1]), mp, iteration, phase=self.phase)
            try:
                step = np.linalg.solve(jacobian[:, :2], residual)
            except np.linalg.LinAlgError:
                break
            z = z - np.append(step, 0.0)
        raise SeedError(f"Newton on P^{self.n} from ({float(x[0])!r}, {float(x[1])!r}) at {self.param}={value!r} does not "
                        f"converge (residual {np.max(np.abs(residual)):.2e} > {CORRECTOR_TOL * self.n:g})")

    def _near_section(self, y: np.ndarray, factor: float = 1.0) -> bool:
        """Whether the orbit is at Theta = 0 within ``SECTION_MARGIN`` of a period of the section
        (|Theta / Theta'| estimates the time to the base)."""
        period = 2.0 * math.pi / (y[2] if self.param == "Omega" else self.base.values["Omega"])
        return abs(y[0]) < factor * SECTION_MARGIN * period * abs(y[1])

    def _move_section(self, q: _Point) -> _Point:
        """The same point of the branch on a section moved by a fraction of the period, away from
        the orbit's impacts. Why: where an impact falls on the section, the strobe map is not
        smooth (a start just before the impact lands after it, with its rate times e), and the fixed
        point jumps across; Newton and the test functions need the orbit to cross the section in
        mid-flight. The tangent is carried over by the advance's Jacobian."""
        y = q.z / self.scale
        for offset in (0.25, 0.125, 0.375, 0.0625):
            orbit_map = self.base.at_phase(self.phase).with_value(self.param, float(y[2]))
            advance = orbit_map.evaluate(y[:2], 1, monodromy=True, parameter=self.param, fraction=offset)
            self.runs += orbit_map.runs
            if not advance.ok or not np.all(np.isfinite(advance.dP_dp)):
                continue
            if self._near_section(np.append(advance.end, y[2]), 2.0):
                continue
            t = q.tangent / self.scale
            carried = np.append(advance.monodromy @ t[:2] + advance.dP_dp * t[2], t[2]) * self.scale
            old_phase = self.phase
            self.phase = (self.phase + 2.0 * math.pi * offset) % (2.0 * math.pi)
            moved, _, _ = self.correct(np.append(advance.end * self.scale[:2], q.z[2]), np.array([0.0, 0.0, 1.0]),
                                       to_floor=True)
            if moved is None:
                self.phase = old_phase
                continue
            moved.tangent = _oriented(moved.cross, carried / np.linalg.norm(carried))
            moved.s, moved.phase = q.s, self.phase
            return moved
        return q

    def _symmetric(self, y: np.ndarray) -> bool:
        """A symmetric orbit under horizontal forcing alone, in a parameter that keeps it so."""
        if self.base.values["A_v"] != 0.0 or self.param == "A_v" or self.n % 2 == 0:
            return False
        orbit_map = self.base.with_value(self.param, float(y[2]))
        h = orbit_map.evaluate(y[:2], self.n, monodromy=False, half=True)
        self.runs += orbit_map.runs
        return h.ok and float(np.max(np.abs(self.scale[:2] * (h.end - y[:2])))) <= SYMMETRIC_TOL

    def correct(self, z_predicted: np.ndarray, tangent: np.ndarray,
                to_floor: bool = False) -> tuple[_Point | None, str, str]:
        """Newton on the augmented system; (point, "", "") or (None, end kind, reason). ``to_floor``:
        past ``CORRECTOR_TOL`` go on while a step still divides the residual by ``FLOOR_GAIN`` (the
        integration's noise floor, ~1e-13): a located bifurcation rests on its point's accuracy."""
        z = z_predicted.copy()
        accepted, previous = None, math.inf
        for iteration in range(1, CORRECTOR_ITERATIONS + 5):
            try:
                mp, residual, jacobian = self._evaluate(z)
            except InvalidInput as error:
                return None, "bound", f"{self.param} leaves its rule: {error}"
            if residual is None:
                if accepted is not None:
                    return accepted, "", ""
                # a Newton iterate (or the predictor) that leaves the model says little about the
                # orbit: the margins of the last good orbit name the end (``_failure_kind``)
                return None, "newton_failure", f"a corrector iterate {_left_model(mp)[1].removeprefix('the orbit ')}"
            size = float(np.max(np.abs(residual)))
            if accepted is not None and size * FLOOR_GAIN > previous:
                return accepted, "", ""            # no better: the last point was at the floor
            stalled = iteration > 2 and size <= STALL_TOL and size * FLOOR_GAIN > previous
            if (size <= CORRECTOR_TOL * self.n or stalled) and iteration > 1:
                change = self._changed(mp)
                if change is not None:
                    return None, *change
                accepted = _Point(z, np.zeros(3), np.cross(jacobian[0], jacobian[1]), mp, iteration, phase=self.phase)
                if not to_floor or iteration >= CORRECTOR_ITERATIONS + 4:
                    return accepted, "", ""
            elif iteration >= CORRECTOR_ITERATIONS and not (size <= STALL_TOL and size * FLOOR_GAIN < previous):
                break            # out of iterations, unless still converging fast within reach of the tolerance
            previous = size
            augmented = np.vstack([jacobian, tangent])
            rhs = np.append(residual, tangent @ (z - z_predicted))
            try:
                step = np.linalg.solve(augmented, rhs)
            except np.linalg.LinAlgError:
                return None, "newton_failure", "the augmented Jacobian is singular"
            z = z - step
        if accepted is not None:
            return accepted, "", ""
        return None, "newton_failure", (f"the corrector does not converge in {CORRECTOR_ITERATIONS} steps "
                                        f"(residual {np.max(np.abs(residual)):.2e})")

    def _changed(self, mp: MapPoint) -> tuple[str, str] | None:
        """The orbit's kind of motion changed from the seed's: which end that is, in words."""
        ref = self.reference
        if mp.impacts != ref.impacts:
            return "grazing", (f"the impact sequence changes ({ref.impacts} -> {mp.impacts} impacts per period): "
                               f"an impact speed or a near miss reaches 0")
        if (mp.n_rest > 0) != (ref.n_rest > 0):
            return "rest", "the orbit " + ("starts" if mp.n_rest > 0 else "stops") + " passing through rest"
        if self.n > 1 and not self.half:
            from rocksweep.analysis.periodic import minimal_period

            d = minimal_period(mp.points, self.base.values["Omega"])
            if d < self.n:
                return "period_drop", (f"the orbit's period falls to {d}: the branch merges with a period-{d} orbit "
                                       "at its period doubling")
        if mp.max_abs_theta > 1.0 >= ref.max_abs_theta:
            return "overturn", "the orbit reaches |Theta| = 1 (the centre of mass over the pivot)"
        return None

    # --- the branch ---
    def run(self, first: _Point, stop: float, max_points: int, ds: float, max_step: float, min_step: float,
            started: float) -> Branch:
        # a period-n orbit's point moves about n times as fast along the branch as a period-1 orbit's
        max_step = max(min_step, max_step / self.n)
        ds = min(ds, max_step)
        points = [first]
        located: list[str] = [""]
        bifurcations: list[Bifurcation] = []
        stop_z = stop * self.scale[2]
        end, reason, end_value, end_precision = "max_points", "", math.nan, math.nan
        current = first
        while len(points) < max_points:
            trial, kind, why = self.correct(current.z + ds * current.tangent, current.tangent)
            if trial is not None and np.linalg.norm(trial.z - current.z - ds * current.tangent) > ds:
                # corrected farther than the step: Newton jumped to another orbit
                trial, kind, why = None, "newton_failure", "the corrector jumps off the branch at every step"
            if trial is not None:
                trial.tangent = _oriented(trial.cross, current.tangent)
                if trial.tangent @ current.tangent < MIN_TANGENT_COSINE and ds > min_step:
                    ds *= SHRINK
                    continue
                trial.s = current.s + ds
            if trial is None:
                if ds > min_step and kind == "newton_failure":
                    ds *= SHRINK
                    continue
                last, kind, why, precision = self._bisect_end(current, ds, kind, why)
                if last is not None:
                    points.append(last)
                    located.append("")
                    current = last
                end, reason = kind, why
                end_value, end_precision = current.z[2] / self.scale[2], precision
                break
            for found in self._smooth_events(current, trial, ds):
                bifurcations.append(found[0])
                found[0].index = len(points)
                points.append(found[1])
                located.append(found[0].kind)
            if (trial.z[2] - stop_z) * (current.z[2] - stop_z) <= 0.0:
                final = self._locate(current, ds, lambda q: q.z[2] - stop_z)[0]
                # the last point at stop exactly: Newton in x alone at p = stop
                exact, _, _ = self.correct(np.append(final.z[:2], stop_z), np.array([0.0, 0.0, 1.0]), to_floor=True)
                if exact is not None:
                    exact.tangent, exact.s = _oriented(exact.cross, final.tangent), final.s
                    final = exact
                points.append(final)
                located.append("")
                end, reason = "stop", f"reached stop {self.param}={stop!r}"
                end_value, end_precision = stop, 0.0
                break
            if self._near_section(trial.z / self.scale):
                trial = self._move_section(trial)
            points.append(trial)
            located.append("")
            current = trial
            ds = min(max_step, ds * GROWTH) if trial.iterations <= 3 else (ds * SHRINK if trial.iterations >= 5 else ds)
            ds = max(ds, min_step)
        if end == "max_points":
            reason = f"the budget of {max_points} points ran out at {self.param}={current.z[2] / self.scale[2]:.10g}: the branch goes on"
            end_value = current.z[2] / self.scale[2]
        order = sorted(range(len(bifurcations)), key=lambda i: bifurcations[i].index)
        return self._branch(points, located, [bifurcations[i] for i in order], stop, end, reason, end_value,
                            end_precision, started)

    def _bisect_end(self, good: _Point, ds: float, kind: str, why: str):
        """Bisect the step between the last good point and a failed trial to ``END_TOLERANCE``."""
        low, high = 0.0, ds
        last = None
        while high - low > END_TOLERANCE:
            mid = 0.5 * (low + high)
            trial, k, w = self.correct(good.z + mid * good.tangent, good.tangent)
            if trial is None:
                high, kind, why = mid, k, w
            else:
                trial.tangent = _oriented(trial.cross, good.tangent)
                trial.s = good.s + mid
                low, last = mid, trial
        if kind == "newton_failure":
            kind, why = _failure_kind(last or good, why)
        end_point = last or good
        precision = abs(good.tangent[2] / self.scale[2]) * (high - low) if last is None else \
            abs(end_point.tangent[2] / self.scale[2]) * (high - low)
        return last, kind, why, max(precision, 0.0)

    def _smooth_events(self, a: _Point, b: _Point, ds: float) -> list[tuple[Bifurcation, _Point]]:
        found = []
        full = self._full
        tests = [
            ("fold", lambda q: q.tangent[2]),
            ("branch_point", lambda q: q.cross @ a.cross),
            ("period_doubling", lambda q: np.linalg.det(full(q) + np.eye(2))),
            ("neimark_sacker", lambda q: np.linalg.det(full(q)) - 1.0),
        ]
        if self.half:
            # H's period doubling is P^n's symmetry-breaking pitchfork: a multiplier +1 without a turn
            tests.append(("branch_point", lambda q: np.linalg.det(q.map_point.monodromy + np.eye(2))))
        for kind, test in tests:
            fa, fb = test(a), test(b)
            if kind == "neimark_sacker" and (not (_complex_pair(full(a)) or _complex_pair(full(b)))
                                             or max(abs(fa), abs(fb)) < NOISE_DET):
                continue      # at e = 1, det M = 1 on every orbit: its sign is noise, not a crossing
            if kind == "fold" and a.tangent[2] * b.tangent[2] < 0.0 and (b.cross @ a.cross) < 0.0:
                continue      # the sign of t_p flipped with c itself: a branch point, not a turn
            if fa * fb < 0.0:
                q, precision = self._locate(a, ds, test, fa, fb)
                y = q.z / self.scale
                mults = _multipliers(full(q))
                found.append((Bifurcation(kind, float(y[2]), float(y[0]), float(y[1]), mults, precision, 0, self.n,
                                          q.phase, y[:2].copy()), q))
        found.sort(key=lambda f: f[1].s)
        return found

    def _full(self, q: _Point) -> np.ndarray:
        """P^n's monodromy matrix at q (through the half map: M_H squared)."""
        m = q.map_point.monodromy
        return m @ m if self.half else m

    def _locate(self, a: _Point, ds: float, test, fa: float | None = None, fb: float | None = None):
        """The root in (0, ds) of ``test`` along the step from ``a``: Illinois on the arclength.
        Returns (point, precision): the parameter's change over the last secant step, or the
        bracket's width in the parameter where a trial point failed to correct."""
        s0, s1 = 0.0, ds
        f0 = test(a) if fa is None else fa
        q1, _, _ = self.correct(a.z + s1 * a.tangent, a.tangent)
        if q1 is None:
            return a, math.inf
        q1.tangent = _oriented(q1.cross, a.tangent)
        q1.s = a.s + s1
        f1 = test(q1) if fb is None else fb
        best, precision, side = q1, math.inf, 0
        p0, p1 = a.z[2], q1.z[2]
        p_previous = a.z[2]
        for _ in range(LOCATE_ITERATIONS):
            s = s1 - f1 * (s1 - s0) / (f1 - f0) if f1 != f0 else 0.5 * (s0 + s1)
            if not min(s0, s1) < s < max(s0, s1):
                s = 0.5 * (s0 + s1)
            q, _, _ = self.correct(a.z + s * a.tangent, a.tangent, to_floor=True)
            if q is None:
                q, _, _ = self.correct(a.z + s * a.tangent, a.tangent)
            if q is None:
                precision = abs(p1 - p0) / self.scale[2]
                break
            q.tangent = _oriented(q.cross, a.tangent)
            q.s = a.s + s
            f = test(q)
            precision = abs(q.z[2] - p_previous) / self.scale[2]
            p_previous, best = q.z[2], q
            if f == 0.0 or precision <= LOCATE_TOLERANCE or abs(s1 - s0) <= END_TOLERANCE:
                break
            if f * f1 < 0.0:
                s0, f0, p0 = s1, f1, p1
                side = 0
            else:
                side += 1
                if side >= 2:
                    f0 *= 0.5        # Illinois: halve the stale end so the bracket shrinks from both sides
            s1, f1, p1 = s, f, q.z[2]
        return best, precision

    def _strobe_cycle(self, q: _Point) -> np.ndarray:
        """(n, 2): the cycle's points at the paper's strobe phase 0, in order (NaN if a run fails)."""
        y = q.z / self.scale
        x = y[:2]
        if q.phase != 0.0:
            orbit_map = self.base.at_phase(q.phase).with_value(self.param, float(y[2]))
            advance = orbit_map.evaluate(x, 1, monodromy=False, fraction=(2.0 * math.pi - q.phase) / (2.0 * math.pi))
            self.runs += orbit_map.runs
            if not advance.ok:
                return np.full((self.n, 2), np.nan)
            x = advance.end
        orbit_map = self.base.with_value(self.param, float(y[2]))
        cycle = orbit_map.evaluate(x, self.n, monodromy=False)
        self.runs += orbit_map.runs
        return cycle.points if cycle.ok else np.full((self.n, 2), np.nan)

    def _branch(self, points, located, bifurcations, stop, end, reason, end_value, end_precision, started) -> Branch:
        y = np.array([p.z / self.scale for p in points])
        mps = [p.map_point for p in points]
        cycles = np.array([self._strobe_cycle(p) for p in points])
        for b in bifurcations:
            b.theta, b.dtheta = float(cycles[b.index, 0, 0]), float(cycles[b.index, 0, 1])
        return Branch(
            param=self.param, period=self.n, stop=stop, cell=dict(self.base.values), Omega_v_tied=self.base.Omega_v_tied,
            arclength=np.array([p.s for p in points]), value=y[:, 2], theta=cycles[:, 0, 0], dtheta=cycles[:, 0, 1],
            strobe_theta=cycles[:, :, 0], strobe_dtheta=cycles[:, :, 1], section_phase=np.array([p.phase for p in points]),
            section_theta=y[:, 0], section_dtheta=y[:, 1],
            multipliers=np.array([_multipliers(self._full(p)) for p in points]),
            impacts=np.array([m.impacts for m in mps]) * (2 if self.half else 1), min_impact_speed=np.array([m.min_impact_speed for m in mps]),
            min_turning_height=np.array([m.min_turning_height for m in mps]),
            min_normal_force=np.array([m.min_normal_force for m in mps]),
            max_abs_theta=np.array([m.max_abs_theta for m in mps]), mu_required=np.array([m.mu_required for m in mps]),
            newton_iterations=np.array([p.iterations for p in points]), bifurcations=bifurcations, end=end,
            end_reason=reason, end_value=float(end_value), end_precision=float(end_precision), kernel_runs=self.runs,
            seconds=time.perf_counter() - started, located=np.array(located, dtype=object))


def _oriented(cross: np.ndarray, previous: np.ndarray) -> np.ndarray:
    t = cross / np.linalg.norm(cross)
    return t if t @ previous >= 0.0 else -t


def _multipliers(monodromy: np.ndarray) -> np.ndarray:
    mu = np.linalg.eigvals(monodromy).astype(complex)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


def _complex_pair(m: np.ndarray) -> bool:
    return np.trace(m) ** 2 < 4.0 * np.linalg.det(m)


def _left_model(mp: MapPoint) -> tuple[str, str]:
    message = statuses.STATUS_MESSAGES[mp.status] if 0 <= mp.status < len(statuses.STATUS_MESSAGES) else str(mp.status)
    if mp.status in statuses.OVERTURN_STATUSES:
        return "overturn", f"the orbit overturns ({message})"
    if mp.status in statuses.LIFTOFF_STATUSES:
        return "lift_off", f"the normal force reaches 0 on the orbit ({message})"
    if mp.status in statuses.BUDGET_STATUSES:
        return "budget", f"a kernel budget ran out ({message})"
    return "newton_failure", f"the run ended with status {message}"


def _failure_kind(last: _Point, why: str) -> tuple[str, str]:
    """A corrector that fails with no change seen: the margin of the last good orbit that is
    nearly gone says which end it is."""
    mp = last.map_point
    margins = {"impact speed": mp.min_impact_speed, "near miss |Theta|": mp.min_turning_height,
               "normal force N/(M g)": mp.min_normal_force, "distance 1 - max |Theta| to the pivot": 1.0 - mp.max_abs_theta}
    kinds = {"impact speed": "grazing", "near miss |Theta|": "grazing", "normal force N/(M g)": "lift_off",
             "distance 1 - max |Theta| to the pivot": "overturn"}
    name = min(margins, key=margins.get)
    if margins[name] < FAILURE_MARGIN:
        kind = kinds[name]
        return kind, f"the smallest {name} on the orbit goes to 0 ({margins[name]:.2e} at the last point); beyond, {why}"
    return "newton_failure", why


__all__ = ["Bifurcation", "Branch", "ENDS", "KINDS", "SeedError", "continuation", "seed_from_atlas",
           "switch_at_period_doubling"]
