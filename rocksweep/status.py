"""How a cell's integration ended: the status codes and their messages, in one place.

Numba-free, so that the classifier, the atlas and the MPI master read the codes without loading
the kernel. The kernel (``rocksweep.kernel.loop``) imports the same constants; the classifier decides
on these codes, never on the message text, so that rewording a message changes no label.

A cell's status text is a function of its stored record (``cell_status``): the message of its
code, and for a cell that stopped early the stop time and the orbit Newton confirmed, from the
record's fields (``early_stop_message``). Only a failed cell's text (an exception's message) is
free text; the atlas keeps those in a table of its own (``rocksweep.atlas.writer``).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

# --- what the block is doing when the cell ends
STATE_REST, STATE_ROCKING, STATE_OVERTURNED, STATE_INVALID = 0, 1, 2, 3
STATE_NAMES = ("rest", "rocking", "overturned", "invalid")

# --- how the cell ended
STATUS_FINISHED = 0
STATUS_OVERTURNED = 1        # |theta| reached the overturn angle (pi/2: the block lies on its side)
STATUS_LIFTOFF = 2           # N = 0 while rocking: the no-lift-off model ends, the cell is invalid
STATUS_MAX_STEPS = 3
STATUS_MAX_EVENTS = 4
STATUS_STEP_UNDERFLOW = 5
STATUS_FELL = 6              # N = 0 past the point of no return, moving away: a fall (docs/model.md §5)
STATUS_OVER_PIVOT = 7        # overturn_criterion="over_pivot": first |Theta| > 1 counts as overturning
STATUS_LIFTOFF_PRECHECK = 8  # |A_v| psi >= 1: the base falls faster than gravity at some phase
STATUS_CANDIDATE = 9         # the online periodicity test fired: the run stopped at a candidate orbit
# set by the classifier, never by the kernel: the cell stopped early on an attractor it knows
STATUS_PERIODIC_CONFIRMED = 10   # a periodic orbit confirmed by Newton
STATUS_PERIODIC_THROUGH_REST = 11  # the same, an orbit that passes through rest (its multipliers are 0)
STATUS_REST_FOR_GOOD = 12        # at rest, and no uplift over a whole forcing period: at rest for good
STATUS_MESSAGES = (
    "reached t_end",
    "overturned: |theta| reached the overturn angle",
    "left the model: the normal force on the pivot fell to zero while rocking (lift-off)",
    "stopped: max_steps budget exhausted",
    "stopped: max_events budget exhausted",
    "stopped: step size underflow",
    "overturned: lost contact while falling (past the pivot, moving away from the upright)",
    "overturned: the centre of mass passed over the pivot (|Theta| > 1)",
    "left the model: |A_v| psi >= 1, the base falls faster than gravity (lift-off)",
    "stopped: the strobe points repeat (a candidate periodic orbit, to be confirmed)",
    "stopped early: a periodic orbit confirmed by Newton",
    "stopped early: a periodic orbit through rest confirmed by Newton",
    "stopped early: at rest for good (no uplift over a forcing period)",
)
# A status code stored for a cell that raised (no kernel status exists), or not computed yet.
STATUS_NONE = -1
# The codes of a cell that stopped early on a known attractor (their text carries the stop time).
EARLY_STOP_STATUSES = (STATUS_PERIODIC_CONFIRMED, STATUS_PERIODIC_THROUGH_REST, STATUS_REST_FOR_GOOD)
PERIODIC_STOP_STATUSES = (STATUS_PERIODIC_CONFIRMED, STATUS_PERIODIC_THROUGH_REST)
# The words of every code, for the atlas's attributes (CF flag_meanings: one word a code).
STATUS_WORDS = ("finished", "overturned", "lift_off", "max_steps", "max_events", "step_underflow", "fell",
                "over_pivot", "lift_off_precheck", "candidate", "periodic_confirmed", "periodic_through_rest",
                "rest_for_good")
# What the status of a cell that is not computed yet reads.
NOT_COMPUTED_TEXT = "not computed"
# The fields of a cell's record its status text is rebuilt from (``cell_status``).
STATUS_FIELDS = ("status_code", "t_stopped", "period", "repeat_distance", "newton_steps", "floquet_first",
                 "floquet_1_re", "floquet_1_im", "floquet_2_re", "floquet_2_im")

OVERTURN_STATUSES = (STATUS_OVERTURNED, STATUS_FELL, STATUS_OVER_PIVOT)
LIFTOFF_STATUSES = (STATUS_LIFTOFF, STATUS_LIFTOFF_PRECHECK)
# "A budget ran out" rather than "the physics ended the run": such a cell is undecided.
BUDGET_STATUSES = (STATUS_MAX_STEPS, STATUS_MAX_EVENTS, STATUS_STEP_UNDERFLOW)

# How a fall is told in words, by status code (the atlas accessor and the maps use these).
FALL_KINDS = {
    STATUS_OVERTURNED: "lay flat",
    STATUS_FELL: "lost contact while falling",
    STATUS_OVER_PIVOT: "over the pivot",
}


def status_message(code: int) -> str:
    """The message of a status code; a ValueError names an unknown code."""
    if 0 <= code < len(STATUS_MESSAGES):
        return STATUS_MESSAGES[code]
    raise ValueError(f"unknown kernel status code {code!r}; known: 0..{len(STATUS_MESSAGES) - 1}")


def early_stop_message(code: int, t_stopped: float, period: int = 0, residual: float = math.nan,
                       newton_steps: int = 0, mu_1: complex = 0j, mu_2: complex = 0j, first: int = 1) -> str:
    """The status text of a cell that stopped early (``code`` one of EARLY_STOP_STATUSES) at tau
    ``t_stopped``: at rest for good, or on the period-``period`` orbit Newton confirmed after
    ``newton_steps`` steps with ``residual``, its Floquet multipliers ``mu_1`` (the largest in
    modulus) and ``mu_2``, their moduli named in the order the eigenvalue solver gave them
    (``first``: 1, mu_1 first; 2, mu_2 first). The classifier makes the text with it, a reader of
    an atlas remakes it from the stored fields: the same words."""
    if code == STATUS_REST_FOR_GOOD:
        return f"stopped early at tau {t_stopped:.6g}: at rest for good (no uplift over a forcing period)"
    if code not in PERIODIC_STOP_STATUSES:
        raise ValueError(f"status code {code!r} is not an early stop; those are {EARLY_STOP_STATUSES}")
    moduli = (abs(complex(mu_1)), abs(complex(mu_2)))
    if first == 2:
        moduli = moduli[::-1]
    text = (f"stopped early at tau {t_stopped:.6g}: periodic orbit confirmed by Newton: period {int(period)}, "
            f"residual {residual:.1e} after {int(newton_steps)} Newton step(s), "
            f"|mu| = {', '.join(f'{m:.4g}' for m in moduli)}")
    return text + ("; through rest" if code == STATUS_PERIODIC_THROUGH_REST else "")


def cell_status(record: Mapping[str, Any]) -> str:
    """The status text of a computed cell that did not fail, from its record (the fields of
    ``STATUS_FIELDS``; only an early stop reads more than ``status_code``)."""
    code = int(record["status_code"])
    if code in EARLY_STOP_STATUSES:
        return early_stop_message(
            code, float(record["t_stopped"]), int(record.get("period", 0)),
            float(record.get("repeat_distance", math.nan)), int(record.get("newton_steps", 0)),
            complex(float(record.get("floquet_1_re", 0.0)), float(record.get("floquet_1_im", 0.0))),
            complex(float(record.get("floquet_2_re", 0.0)), float(record.get("floquet_2_im", 0.0))),
            int(record.get("floquet_first", 1)))
    return status_message(code)
