"""The one table of regimes (docs/model.md §7): codes as stored in atlases, names as users say them.

The codes are the ``flag_values`` of the atlas variable ``regime`` (int8); 0 marks a cell not yet
computed, so that a partial atlas says which cells are still to do.
"""
from __future__ import annotations

REGIMES: dict[str, int] = {
    "not_computed": 0,
    "rest": 1,
    "periodic": 2,
    "quasi_periodic": 3,
    "chaotic": 4,
    "overturned": 5,
    "invalid": 6,
    "undecided": 7,
    "failed": 8,
}
REGIME_NAMES: dict[int, str] = {code: name for name, code in REGIMES.items()}
# the names as printed for a reader (the names above stay the keys: atlases, job files, the accessor)
REGIME_WORDS: dict[str, str] = {name: name.replace("quasi_", "quasi-").replace("_", " ") for name in REGIMES}
REGIME_DESCRIPTIONS: dict[str, str] = {
    "not_computed": "cell not computed yet",
    "rest": "at rest through the sampling window",
    "periodic": "strobe points repeat with a period of n forcing cycles",
    "quasi_periodic": "not periodic, largest Lyapunov exponent indistinguishable from 0",
    "chaotic": "largest Lyapunov exponent positive beyond its uncertainty, confirmed by a second indicator",
    "overturned": "|theta| reached the overturn angle",
    "invalid": "left the no-sliding, no-lift-off model (normal force reached zero)",
    "undecided": "the indicators disagree or a budget was exhausted; the values are kept",
    "failed": "the cell raised an error; its message is kept",
}


def regime_words(name: str) -> str:
    """A regime name as a reader writes it: "quasi-periodic", "not computed" (unknown names as given)."""
    return REGIME_WORDS.get(name, name)


def regime_code(name: str) -> int:
    """Code of a regime name; a ValueError names the unknown one and lists the known ones."""
    try:
        return REGIMES[name]
    except KeyError:
        raise ValueError(f"unknown regime {name!r}; known: {', '.join(REGIMES)}") from None
