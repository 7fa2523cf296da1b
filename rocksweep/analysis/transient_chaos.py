"""Chaos that is a transient: how many cells labelled chaotic over their window are still chaotic
much later.

A damped rocking block can wander chaotically for thousands of forcing cycles before it settles on
a periodic orbit (transient chaos): at A_h = 3, A_v = 2.4, e = 0.912 the window 600-800 is chaotic
and the window that ends at tau 10^4 repeats with period 8. A label taken over the paper's window
calls such a cell chaotic. ``persistence`` runs each cell twice, as an atlas labels it and over
the window of the same length that ends at ``until``, and ``summarise`` counts the chaotic labels
that did not persist, with the CPU time each protocol took, so that the fraction and the price of
``ClassifySettings(confirm_chaos_until=...)`` (which does the second run for chaotic cells only)
are measured, not guessed. ``scripts/transient_chaos.py`` prints them for the cells of the paper's
Fig. 18 and a sample of the e = 0.912 atlas's chaotic tongue.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Iterable, Mapping

from rocksweep.analysis.classify import Classification, classify_cell, late_settings
from rocksweep.settings import ClassifySettings
from rocksweep.vocabulary import PAPER_OMEGA


@dataclass(frozen=True)
class ChaosCheck:
    """One cell under the atlas's protocol and over the window that ends at ``until`` (tau)."""

    cell: dict[str, Any]
    label: Classification          # the atlas's label (its window, extension included)
    late: Classification | None    # the label over [until - window, until]; None unless label is chaotic
    until: float
    cpu_seconds: float             # process time of the atlas's protocol
    late_cpu_seconds: float        # process time of the run to ``until`` (0 unless chaotic)

    @property
    def transient(self) -> bool:
        """Chaotic over the atlas's window, decided as something else later (an orbit, rest, a fall
        or a lift-off); a later window whose indicators disagree does not count."""
        return self.late is not None and self.late.regime not in ("chaotic", "undecided")

    @property
    def undecided_later(self) -> bool:
        return self.late is not None and self.late.regime == "undecided"


def persistence(cells: Iterable[Mapping[str, Any]], until: float = 10_000.0,
                settings: ClassifySettings | None = None, all_cells: bool = False) -> list[ChaosCheck]:
    """Label every cell as an atlas does (``settings``) and, when it is chaotic (or always, with
    ``all_cells``), again over the window of the same length that ends at ``until``."""
    settings = ClassifySettings() if settings is None else replace(settings, confirm_chaos_until=0.0)
    checks = []
    for cell in cells:
        cell = dict(cell)
        started = time.process_time()
        label = classify_cell(settings, **cell)
        cost = time.process_time() - started
        late, late_cost = None, 0.0
        if all_cells or label.regime == "chaotic":
            started = time.process_time()
            late = classify_cell(late_settings(settings, until, cell.get("Omega", PAPER_OMEGA)), **cell)
            late_cost = time.process_time() - started
        checks.append(ChaosCheck(cell, label, late, until, cost, late_cost))
    return checks


@dataclass(frozen=True)
class ChaosSummary:
    cells: int
    chaotic: int                   # labelled chaotic by the atlas's protocol
    transient: int                 # of those, decided as something else over the late window
    undecided_later: int           # of those, undecided over the late window (neither)
    later: dict[str, int]          # the late labels of the chaotic cells ("P8", "chaotic", ...), counted
    cpu_seconds: float             # the atlas's protocol, all cells
    check_cpu_seconds: float       # the late runs of the chaotic cells (what confirm_chaos_until adds)

    @property
    def transient_fraction(self) -> float:
        return self.transient / self.chaotic if self.chaotic else float("nan")

    @property
    def cost_ratio(self) -> float:
        """(protocol + check) / protocol over all the cells: the price of the check."""
        return (self.cpu_seconds + self.check_cpu_seconds) / self.cpu_seconds if self.cpu_seconds else float("nan")


def summarise(checks: Iterable[ChaosCheck]) -> ChaosSummary:
    checks = list(checks)
    chaotic = [c for c in checks if c.label.regime == "chaotic"]
    later: dict[str, int] = {}
    for check in chaotic:
        late = check.late
        key = f"P{late.period}" if late.regime == "periodic" else late.regime
        later[key] = later.get(key, 0) + 1
    return ChaosSummary(cells=len(checks), chaotic=len(chaotic), transient=sum(c.transient for c in chaotic),
                        undecided_later=sum(c.undecided_later for c in chaotic), later=later,
                        cpu_seconds=sum(c.cpu_seconds for c in checks),
                        check_cpu_seconds=sum(c.late_cpu_seconds for c in chaotic))


__all__ = ["ChaosCheck", "ChaosSummary", "persistence", "summarise"]
