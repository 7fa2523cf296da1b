"""The n-th strobe map P^n(x; p) of one cell, with its Jacobian in x and its derivative in one
parameter: what a continuation of periodic orbits needs at each point.

x = (Theta, Theta') is the state at the strobe phase of the horizontal forcing,
tau0 = (2 pi k - Phi_h)/Omega (docs/model.md §6), and P^n takes it n forcing periods on. The
Jacobian M = dP^n/dx is the monodromy matrix, from the tangent dynamics through the impacts with
their saltation matrices (the kernel's ``lyapunov`` run): two runs from the unit tangents give its
columns. The parameter derivative dP^n/dp is a central difference of two state runs, at a step
``DIFFERENCE_STEP`` times the parameter's scale (benchmarks/continuation_cost.py compares it with a
forward difference and measures its error): the kernel's tangent dynamics carries no parameter
column, and a difference costs two runs of the state alone, cheaper than a tangent run.

Every kernel call goes through ``_run_periods``, so that a change of how the kernel is called from
a state is made in one place.

A symmetric orbit (horizontal forcing only, n odd: Theta(tau + nT/2) = -Theta(tau),
docs/model.md §7) is a fixed point of the half map H(x) = -(the state n T/2 after x), with
P^n = H o H. Followed through H, its symmetry-breaking pitchfork (a multiplier +1 of P^n, where
Newton on P^n is singular) is a period doubling of H (a multiplier -1 of H), where Newton on H is
regular: located as precisely as any other bifurcation.

The forcing must repeat after one strobe period for P to be a map of the plane: horizontal forcing
alone, or a vertical one at an integer multiple of Omega. An orbit's time-shift does not matter:
the system is T-periodic, so the fixed point at phase 0 is the same for every k.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rocksweep import status as statuses
from rocksweep.validation import check, check_cell
from rocksweep.vocabulary import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL, PAPER_OMEGA, PAPER_PSI
from rocksweep.vocabulary import PARAMETERS as VOCABULARY_PARAMETERS

# The parameters an orbit can be followed in (rocksweep.vocabulary's names).
PARAMETERS = tuple(name for name in VOCABULARY_PARAMETERS if name not in ("theta0", "dtheta0"))  # all but the start
# dP/dp by central differences at this step times max(1, |p|): the truncation error h^2 |P'''| and
# the integration noise (~1e-13 at rtol 1e-10) over h balance near 1e-6
DIFFERENCE_STEP = 1e-6
# Omega_v / Omega within this of an integer: the forcing repeats after one strobe period
INTEGER_RATIO = 1e-12


@dataclass
class MapPoint:
    """P^n at one (x, p), and what the orbit through it did over the n periods.

    States (Theta, Theta'); ``monodromy`` is dP^n/dx (None if not asked), ``dP_dp`` the derivative
    in the continued parameter (None if not asked). ``status`` is the kernel's code (0: finished
    rocking or at rest at the end); the rest are the kernel's extremes over the n periods."""

    end: np.ndarray
    status: int
    impacts: int
    n_rest: int
    min_impact_speed: float
    min_turning_height: float
    min_normal_force: float
    max_abs_theta: float
    mu_required: float
    points: np.ndarray                       # (n, 2): the strobe points of the cycle from x
    monodromy: np.ndarray | None = None
    dP_dp: np.ndarray | None = None
    runs: int = 1                            # kernel runs spent on this point

    @property
    def ok(self) -> bool:
        return self.status == statuses.STATUS_FINISHED


@dataclass
class OrbitMap:
    """One cell's strobe map, all inputs checked: ``values`` holds A_h, A_v, e, Omega, Omega_v,
    Phi_h, Phi_v, psi and the run settings. ``Omega_v_tied``: Omega_v was not given and moves
    with Omega (as in ``rocksweep.simulate``)."""

    values: dict[str, Any]
    Omega_v_tied: bool = True
    # the section: the phase of the horizontal forcing (rad) at which x is taken; 0 is the paper's strobe
    phase: float = 0.0
    runs: int = field(default=0, compare=False)   # kernel runs so far (the cost of a branch)
    # the kernel's run description by strobe period (``_cell_run``): made once per map, not per run
    _cell_runs: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_cell(cls, A_h: float, A_v: float = 0.0, e: float | None = None, Omega: float = PAPER_OMEGA,
                  Omega_v: float | None = None, Phi_h: float = 0.0, Phi_v: float = 0.0, psi: float = PAPER_PSI,
                  rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, method: str = DEFAULT_METHOD,
                  overturn_angle: float = math.pi / 2, overturn_criterion: str = "fall",
                  max_steps: int = 2_000_000, max_events: int = 200_000) -> "OrbitMap":
        """The map of the cell ``rocksweep.simulate`` would run with these keywords (its defaults)."""
        checked = check_cell(A_h=A_h, A_v=A_v, e=e, Omega=Omega, Omega_v=Omega_v, Phi_h=Phi_h, Phi_v=Phi_v,
                             psi=psi, rtol=rtol, atol=atol, method=method, overturn_angle=overturn_angle,
                             overturn_criterion=overturn_criterion, max_steps=max_steps, max_events=max_events)
        orbit_map = cls(values=checked, Omega_v_tied=Omega_v is None)
        orbit_map.check_periodic_forcing()
        return orbit_map

    def check_periodic_forcing(self) -> None:
        v = self.values
        if v["A_v"] != 0.0:
            ratio = v["Omega_v"] / v["Omega"]
            if abs(ratio - round(ratio)) > INTEGER_RATIO:
                raise ValueError(f"the forcing must repeat after one strobe period 2 pi/Omega for a periodic orbit "
                                 f"to be a fixed point of the strobe map: `Omega_v` / `Omega` must be an integer "
                                 f"with A_v != 0 (got Omega_v={v['Omega_v']!r}, Omega={v['Omega']!r})")

    def with_value(self, name: str, value: float) -> "OrbitMap":
        """The same cell with parameter ``name`` set to ``value`` (checked by its rule)."""
        if name not in PARAMETERS:
            raise ValueError(f"`param` must be one of {', '.join(PARAMETERS)} (got {name!r})")
        values = dict(self.values)
        values[name] = check(name, value, values["psi"])
        if name == "psi":
            # the overturn angle is a rule that depends on psi
            check("overturn_angle", values["overturn_angle"], values["psi"])
        tied = self.Omega_v_tied and name != "Omega_v"
        if name == "Omega" and tied:
            values["Omega_v"] = values["Omega"]
        return OrbitMap(values=values, Omega_v_tied=tied, phase=self.phase)

    def at_phase(self, phase: float) -> "OrbitMap":
        """The same cell with its section at forcing phase ``phase`` (rad)."""
        return OrbitMap(values=dict(self.values), Omega_v_tied=self.Omega_v_tied, phase=float(phase))

    @property
    def period(self) -> float:
        return 2.0 * math.pi / self.values["Omega"]

    @property
    def tau0(self) -> float:
        """The first time at or after 0 at which the horizontal forcing is at the section's phase."""
        v = self.values
        k = math.ceil((v["Phi_h"] - self.phase) / (2.0 * math.pi))
        return (2.0 * math.pi * k + self.phase - v["Phi_h"]) / v["Omega"]

    def evaluate(self, x: np.ndarray, n: int, monodromy: bool = True, parameter: str | None = None,
                 half: bool = False, fraction: float | None = None, difference: str = "central") -> MapPoint:
        """P^n(x) with, on request, M = dP^n/dx and dP^n/d``parameter``. ``half``: the symmetric
        half map H(x) = -(the state n T/2 later) instead (module doc), n odd. ``fraction``: the
        state ``fraction`` of one period later instead (to move the section). ``difference``:
        "central" (two runs) or "forward" (one run) for dP/dp."""
        x = np.asarray(x, dtype=float)
        self._fraction = fraction
        if monodromy:
            first = self._run_periods(x, n, np.array([1.0, 0.0]), half)
            point = first
            if first.ok:
                second = self._run_periods(x, n, np.array([0.0, 1.0]), half)
                if not second.ok:
                    point = second
                else:
                    columns = np.column_stack([first.monodromy[:, 0], second.monodromy[:, 0]])
                    # through rest every perturbation is forgotten: the cycle restarts at a time the forcing sets
                    point.monodromy = np.zeros((2, 2)) if first.n_rest > 0 else columns
                    point.runs = 2
        else:
            point = self._run_periods(x, n, None, half)
        if parameter is not None and point.ok:
            forward = point if difference == "forward" else None
            point.dP_dp = self.parameter_derivative(x, n, parameter, forward=forward, half=half)
            point.runs += 1 if forward is not None else 2
            if not np.all(np.isfinite(point.dP_dp)):
                # a run a difference step away left the model: the orbit is at that edge
                point.status = self.failed_status
        return point

    def parameter_derivative(self, x: np.ndarray, n: int, name: str, forward: MapPoint | None = None,
                             half: bool = False, step: float = DIFFERENCE_STEP) -> np.ndarray:
        """dP^n/d``name`` at x by central differences (or forward, from ``forward`` = P^n at the
        point itself) at ``step`` times max(1, |p|); NaN if a shifted run leaves the model."""
        value = self.values[name]
        h = step * max(1.0, abs(value))
        shifted_up, shifted_down = self._shifted(name, value + h), self._shifted(name, value - h)
        shifted_up._fraction = shifted_down._fraction = getattr(self, "_fraction", None)
        up = shifted_up._run_periods(x, n, None, half)
        if forward is not None:
            self.runs += 1
            if not up.ok:
                self.failed_status = up.status
                return np.full(2, np.nan)
            return (up.end - forward.end) / h
        down = shifted_down._run_periods(x, n, None, half)
        self.runs += 2
        if not (up.ok and down.ok):
            self.failed_status = up.status if not up.ok else down.status
            return np.full(2, np.nan)
        return (up.end - down.end) / (2.0 * h)

    def _shifted(self, name: str, value: float) -> "OrbitMap":
        # no rule check: a difference step may step a hair past a bound (e = 1 + 1e-6 is still a model)
        values = dict(self.values)
        values[name] = value
        if name == "Omega" and self.Omega_v_tied:
            values["Omega_v"] = value
        return OrbitMap(values=values, Omega_v_tied=self.Omega_v_tied and name != "Omega_v", phase=self.phase)

    def _run_periods(self, x: np.ndarray, n: int, tangent: np.ndarray | None, half: bool = False) -> MapPoint:
        """The one kernel call: from x at tau0 over n forcing periods, strobing at each; the tangent
        from ``tangent`` when given (its end, times its growth, is the column of M it starts).
        ``half``: over n half periods, the end state and tangent reflected (-x)."""
        v = self.values
        self.runs += 1
        if abs(v["A_v"]) * v["psi"] >= 1.0:   # the base falls faster than gravity: lift-off at once
            return _left_model(statuses.STATUS_LIFTOFF_PRECHECK, x, n)
        tau0, period = self.tau0, self.period * (0.5 if half else 1.0)
        fraction = getattr(self, "_fraction", None)
        if fraction is not None:
            n, period = 1, self.period * fraction
        strobes = tau0 + period * np.arange(1, n + 1, dtype=np.float64)
        t_end = float(strobes[-1])
        run = self._cell_run(period)
        arrays, r = run.from_state(tau0, (float(x[0]), float(x[1])), t_end, strobes=strobes,
                                   lyapunov=tangent is not None, lyapunov_from=tau0,
                                   tangent0=np.array([1.0, 0.0]) if tangent is None else tangent)
        status = int(r["status"])
        if status != statuses.STATUS_FINISHED:
            return _left_model(status, x, n, r)
        strobe_theta, strobe_dtheta = arrays[4], arrays[5]
        points = np.column_stack([np.concatenate([[x[0]], strobe_theta[:-1]]),
                                  np.concatenate([[x[1]], strobe_dtheta[:-1]])])
        column = None
        sign = -1.0 if half else 1.0
        if half:
            points = np.array([x])       # the half map's strobes are at the opposite phase
        if tangent is not None:
            scale = sign * (math.exp(r["log_growth"]) if r["log_growth"] < 700.0 else math.inf)
            column = np.array([[scale * r["tangent_theta"]], [scale * r["tangent_dtheta"]]])
        return MapPoint(end=sign * np.array([r["theta_final"], r["dtheta_final"]]), status=status,
                        impacts=int(arrays[2].size), n_rest=int(r["n_rest"]),
                        min_impact_speed=float(r["min_impact_speed"]), min_turning_height=float(r["min_turning_height"]),
                        min_normal_force=float(r["min_normal_force"]), max_abs_theta=float(r["max_abs_theta"]),
                        mu_required=float(r["mu_required"]), points=points, monodromy=column)


    def _cell_run(self, strobe_period: float) -> Any:
        """The ``rocksweep.cell.CellRun`` of this map's values with ``strobe_period``: made at the
        first run with that period and kept (a map's values do not change; ``with_value`` and the
        difference steps make new maps)."""
        run = self._cell_runs.get(strobe_period)
        if run is None:
            from rocksweep.cell import cell_run, parameter_vector

            v = self.values
            par = parameter_vector(v["A_h"], v["A_v"], v["e"], v["Omega"], v["Omega_v"], v["Phi_h"], v["Phi_v"],
                                   v["psi"])
            run = cell_run(par, method=v["method"], rtol=v["rtol"], atol=v["atol"],
                           overturn_angle=v["overturn_angle"], overturn_criterion=v["overturn_criterion"],
                           max_steps=int(v["max_steps"]), max_events=int(v["max_events"]), strobe_period=strobe_period)
            self._cell_runs[strobe_period] = run
        return run


def _left_model(status: int, x: np.ndarray, n: int, record: Any = None) -> MapPoint:
    nan = math.nan
    get = (lambda key: float(record[key])) if record is not None else (lambda key: nan)
    return MapPoint(end=np.full(2, nan), status=status, impacts=0, n_rest=0,
                    min_impact_speed=get("min_impact_speed"), min_turning_height=get("min_turning_height"),
                    min_normal_force=get("min_normal_force"), max_abs_theta=get("max_abs_theta"),
                    mu_required=get("mu_required"), points=np.array([x]))


__all__ = ["DIFFERENCE_STEP", "MapPoint", "OrbitMap", "PARAMETERS"]
