"""The rules a cell's inputs obey: one table, read by ``rocksweep.simulate`` and by the job parser.

Why one table: a rule known to ``simulate`` but not to the parser lets a job parse and then fail
in every cell (``overturn_angle = 3.0``, ``paper_step = 5.0`` did: the whole atlas ``failed``).
Here each parameter and run setting has one rule; ``simulate`` checks a cell against it, and the
job parser checks every value of the grid (rules that depend on psi at the job's largest psi,
where they are strictest), so that a job that parses cannot fail on its inputs in any cell.

Besides what the model needs (e in [0, 1], psi in (0, pi/2), ...), the rules refuse inputs no
experiment has, with generous bounds stated below. They are typos, and the kernel meets them as
a "step size underflow" (A_h = 1e200) or a run that never ends; refusing them up front names the
key and the value instead. Amplitudes are in units of psi g, frequencies in units of p, times in
tau = p t (docs/model.md §1).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from operator import is_
from typing import Any, Callable

from rocksweep.model import housner_restitution
from rocksweep.vocabulary import METHODS, OVERTURN_CRITERIA

# |A| psi g is the base acceleration. A = 1e3 is 10 g for the most slender block anyone rocks
# (psi = 0.01, B/H = 1/100) and 250 g for the paper's (psi = 0.245): beyond any shaking table
# or earthquake (recorded peaks stay below 5 g).
MAX_AMPLITUDE = 1e3
# Omega = omega / p. Ground motion spans about 0.05-50 Hz and p = sqrt(3 g / (4 R)) runs from 0.3
# (R = 100 m) to 27 rad/s (R = 1 cm): Omega from 1e-2 to 1e3. One decade more each way.
MIN_FREQUENCY, MAX_FREQUENCY = 1e-3, 1e4
# A phase is taken modulo 2 pi; beyond 1e3 rad the sine of (Omega tau + Phi) loses digits.
MAX_PHASE = 1e3
# tau = p t: 1e7 is a month of shaking for a 10 m block, 10^6 forcing periods at Omega = 1.
MAX_T_END = 1e7
# dTheta/dtau: released from Theta = 1 the block reaches |dTheta/dtau| ~ 1; 1e3 is a hammer blow.
MAX_RATE = 1e3
# Budgets are int64 in the kernel; 1e12 steps would be days of one core for one cell.
MAX_BUDGET = 10 ** 12


class InvalidInput(ValueError):
    """An input outside its rule. ``name``, ``value`` and ``expected`` let a caller say it in its
    own vocabulary (the job parser names ``settings.overturn_angle``, simulate ``overturn_angle``)."""

    def __init__(self, name: str, value: Any, expected: str) -> None:
        self.name, self.value, self.expected = name, value, expected
        super().__init__(f"`{name}` must be {expected} (got {value!r})")


@dataclass(frozen=True)
class Rule:
    """What one input must be: ``ok(value, psi)`` and the words for it. ``psi`` is None for rules
    that do not depend on the slenderness."""

    expected: str
    ok: Callable[[Any, float], bool]
    kind: type = float
    needs_psi: bool = False


def _within(low: float, high: float, low_open: bool = False, high_open: bool = False) -> Callable[[Any, float], bool]:
    # one comparison chain per kind of interval, decided here rather than at every check
    if low_open and high_open:
        return lambda value, psi: low < value < high
    if low_open:
        return lambda value, psi: low < value <= high
    if high_open:
        return lambda value, psi: low <= value < high
    return lambda value, psi: low <= value <= high


PARAMETER_RULES: dict[str, Rule] = {
    "A_h": Rule(f"a number in [-{MAX_AMPLITUDE:g}, {MAX_AMPLITUDE:g}] (units of psi g)",
                _within(-MAX_AMPLITUDE, MAX_AMPLITUDE)),
    # negative A_v is a phase shift of pi, allowed; |A_v| psi >= 1 is lift-off, a result, not an error
    "A_v": Rule(f"a number in [-{MAX_AMPLITUDE:g}, {MAX_AMPLITUDE:g}] (units of psi g)",
                _within(-MAX_AMPLITUDE, MAX_AMPLITUDE)),
    "e": Rule("a number in [0, 1]", _within(0.0, 1.0)),
    "Omega": Rule(f"a frequency in [{MIN_FREQUENCY:g}, {MAX_FREQUENCY:g}] (units of p)",
                  _within(MIN_FREQUENCY, MAX_FREQUENCY)),
    "Omega_v": Rule(f"a frequency in [{MIN_FREQUENCY:g}, {MAX_FREQUENCY:g}] (units of p)",
                    _within(MIN_FREQUENCY, MAX_FREQUENCY)),
    "Phi_h": Rule(f"a phase in [-{MAX_PHASE:g}, {MAX_PHASE:g}] rad", _within(-MAX_PHASE, MAX_PHASE)),
    "Phi_v": Rule(f"a phase in [-{MAX_PHASE:g}, {MAX_PHASE:g}] rad", _within(-MAX_PHASE, MAX_PHASE)),
    "psi": Rule("an angle in (0, pi/2) rad", _within(0.0, math.pi / 2, low_open=True, high_open=True)),
    # past Theta psi = pi/2 the block lies on its side: no rocking starts there
    "theta0": Rule("a tilt with |theta0| psi <= pi/2 (the block on its side)",
                   lambda v, psi: abs(v) * psi <= math.pi / 2, needs_psi=True),
    "dtheta0": Rule(f"a rate in [-{MAX_RATE:g}, {MAX_RATE:g}]", _within(-MAX_RATE, MAX_RATE)),
}

RUN_RULES: dict[str, Rule] = {
    "t_end": Rule(f"a time in (0, {MAX_T_END:g}] (tau)", _within(0.0, MAX_T_END, low_open=True)),
    "rtol": Rule("a number in [1e-15, 1)", _within(1e-15, 1.0, high_open=True)),
    "atol": Rule("a number in (0, 1)", _within(0.0, 1.0, low_open=True, high_open=True)),
    "method": Rule("one of " + ", ".join(f'"{m}"' for m in METHODS), lambda v, psi: v in METHODS, kind=str),
    # past psi the centre of mass is over the pivot; at pi/2 the block lies on its side
    "overturn_angle": Rule("an angle in (psi, pi/2] rad", lambda v, psi: psi < v <= math.pi / 2, needs_psi=True),
    "overturn_criterion": Rule("one of " + ", ".join(f'"{c}"' for c in OVERTURN_CRITERIA),
                               lambda v, psi: v in OVERTURN_CRITERIA, kind=str),
    "strobe_on": Rule('one of "horizontal", "vertical"', lambda v, psi: v in ("horizontal", "vertical"), kind=str),
    # the paper's 0.004; above 1 tau a step spans a sixth of a forcing period at Omega = 1
    "paper_step": Rule("a step in (0, 1] (tau)", _within(0.0, 1.0, low_open=True)),
    "max_steps": Rule(f"an integer in [1, {MAX_BUDGET:.0e}]", _within(1, MAX_BUDGET), kind=int),
    "max_events": Rule(f"an integer in [0, {MAX_BUDGET:.0e}]", _within(0, MAX_BUDGET), kind=int),
}
RULES = {**PARAMETER_RULES, **RUN_RULES}


def problem(name: str, value: Any, psi: float | None = None) -> str | None:
    """What ``value`` of input ``name`` should have been, or None when it obeys its rule. A rule
    that needs psi is skipped when ``psi`` is None."""
    rule = RULES[name]
    if rule.kind is str:
        return None if isinstance(value, str) and rule.ok(value, psi) else rule.expected
    # Python's float and int first: the abstract-class check below costs a microsecond a call, and
    # simulate checks some twenty inputs per cell
    if type(value) is not float and type(value) is not int and (
            isinstance(value, bool) or not isinstance(value, numbers.Real)):
        return rule.expected
    if rule.kind is int and value != int(value):
        return rule.expected
    if not math.isfinite(value):
        return rule.expected
    if rule.needs_psi and psi is None:
        return None
    return None if rule.ok(value, psi) else rule.expected


def check(name: str, value: Any, psi: float | None = None) -> Any:
    """``value`` as its kind (float, int, str); InvalidInput if it breaks the rule of ``name``."""
    rule = RULES[name]
    kind = rule.kind
    if type(value) is kind and kind is not str:
        # a Python float for a float rule, an int for an int rule: ``problem``'s type and integer
        # checks pass by themselves (simulate checks some twenty inputs per cell)
        if kind is int or math.isfinite(value):
            if (rule.needs_psi and psi is None) or rule.ok(value, psi):
                return value
        raise InvalidInput(name, value, rule.expected)
    if kind is float and type(value) is not float and not isinstance(value, bool):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise InvalidInput(name, value, RULES[name].expected) from None
    expected = problem(name, value, psi)
    if expected is not None:
        raise InvalidInput(name, value, expected)
    return int(value) if kind is int else value


def check_cell(*, psi: float, e: float | None, Omega_v: float | None, defaults: dict[str, Any] | None = None,
               **inputs: Any) -> dict[str, Any]:
    """Every input of one cell checked, as ``simulate`` takes them (``e`` None: Housner's value
    for psi; ``Omega_v`` None: equal to Omega). Returns them converted (floats, ints, strings).

    ``defaults``: name -> the caller's default of that input, which obeys its rule at every psi
    (tests/test_validation.py checks simulate's): an input that *is* that object (the caller's
    default, passed on) is not checked again, which saves most of a call's checks."""
    out = {"psi": check("psi", psi)}
    out["e"] = housner_restitution(out["psi"]) if e is None else check("e", e)
    if defaults is None:
        defaults = {}
    names = tuple(inputs)
    values = check_inputs(names, tuple(inputs.values()), tuple(defaults.get(name, _NOTHING) for name in names),
                          out["psi"])
    out.update(zip(names, values))
    out["Omega_v"] = out["Omega"] if Omega_v is None else check("Omega_v", Omega_v)
    return out


_NOTHING = object()   # no default: every value is checked


def check_inputs(names: tuple[str, ...], values: tuple, defaults: tuple, psi: float) -> tuple:
    """``values`` of the inputs ``names`` as ``check`` returns them, checked in that order (at
    ``psi``), but for a value that *is* its caller's default in ``defaults``, which obeys its rule
    at every psi and is passed on as it is (``check_cell``'s rule; ``rocksweep.simulate`` calls
    this with its own defaults, positionally, as a keyword call of twenty inputs costs microseconds)."""
    if all(map(is_, values, defaults)):   # every value its caller's default: one pass of identity tests
        return values
    return tuple([value if value is default else check(name, value, psi)
                  for name, value, default in zip(names, values, defaults)])


def classifier_run_problem(settings: Any) -> tuple[str, Any, str] | None:
    """(key, value, expected) of a classifier setting (a ``ClassifySettings``) that would make one
    of the runs the classifier asks of ``simulate`` break a rule, or None. The settings' own checks
    allow what the runs do not: a ``candidate_tol`` of 0 for the early stop's online test, and
    runs longer than ``MAX_T_END`` (the longest window an undecided cell is extended to, under
    ``max_window``; the run to ``confirm_chaos_until``)."""
    if settings.early_stop and not settings.candidate_tol > 0.0:
        return "candidate_tol", settings.candidate_tol, "a number > 0 with early_stop (the online test's threshold)"
    transient, window = settings.transient, settings.window
    for transient, window in settings.extended_windows():   # the longest is the last
        pass
    if transient + window > MAX_T_END:
        return ("max_window", settings.max_window, f"small enough for the longest extended run to end by "
                f"tau {MAX_T_END:g} (it ends at {transient + window:g})")
    if settings.confirm_chaos_until > MAX_T_END:
        return "confirm_chaos_until", settings.confirm_chaos_until, f"0 (off) or a tau <= {MAX_T_END:g}"
    return None
