"""How a cell's integration ended: the kernel's status codes and their messages, in one place.

Numba-free, so that the classifier, the atlas and the MPI master read the codes without loading
the kernel. The kernel (``rocksweep.kernel.loop``) imports the same constants; the classifier decides
on these codes, never on the message text, so that rewording a message changes no label.
"""
from __future__ import annotations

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
STATUS_PERIODIC_CONFIRMED = 10  # (set by the classifier) the cell stopped early on a confirmed attractor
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
    "stopped early: the attractor is known (a periodic orbit confirmed by Newton, or rest for good)",
)
# A status code stored for a cell that raised (no kernel status exists).
STATUS_NONE = -1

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
