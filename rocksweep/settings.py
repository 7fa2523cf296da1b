"""How a cell is labelled: the classifier's settings, numba-free, so that the job parser, the
sizing of an atlas and the MPI master read them without importing the analysis.

The decision these thresholds steer is described in ``rocksweep.analysis.classify``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterator


@dataclass(frozen=True)
class ClassifySettings:
    """How a cell is labelled. Times in tau, exponents per unit tau, strobe distances in Theta units
    (max norm over (Theta, Theta'/Omega)). The measurements each threshold rests on, and the command
    that prints them (``scripts/calibration.py``), are in docs/calibration.md.

    transient, window   strobes, impacts and the exponent are taken over [transient, transient +
                        window]; the paper's 600 and 200 give 500 strobe points at Omega = 15.708
    max_period          the longest period sought, in forcing cycles
    period_tol          a period n is accepted when every strobe point of the window repeats n
                        cycles later within this (Theta units): above the integration error of a
                        converged orbit, below the closest return of an elliptic island chain at
                        e = 1. Raise it with rtol.
    converging_tol, converging_ratio
                        e < 1 only: a period whose residuals are all <= converging_tol (Theta
                        units) and whose largest residual over the last quarter of the window is
                        <= converging_ratio times that over the first quarter: a slowly
                        contracting orbit
    lyapunov            integrate the tangent dynamics
    lyapunov_sigmas     the exponent's uncertainty multiplier (the kernel's stderr is that of
                        the mean of 10 batch rates)
    lyapunov_floor      per tau: below it no exponent counts as nonzero (a neutral direction's
                        linear tangent growth reads as ln(t_end/transient)/window)
    lyapunov_zero_max   per tau: above it no exponent counts as zero, however noisy
    zero_one_chaotic, zero_one_regular
                        K of the 0-1 test on the strobe Theta^2 (1: nondimensional): K >=
                        zero_one_chaotic confirms chaos, K <= zero_one_regular regular motion
    rest_periods        forcing periods at rest after the last impact that count as rest for good
    early_stop          stop a cell once its attractor is known (``classify_cell``): the kernel's
                        online test finds a candidate period-n cycle (n <= max_period) in the strobe
                        points, Newton on the n-th return map finds the periodic orbit and its Floquet
                        multipliers (``rocksweep.analysis.periodic``), and a confirmed orbit ends the cell as
                        periodic with its exact exponent; False runs the paper's full protocol
    candidate_tol       the online test's threshold: |x_k - x_(k-n)| <= candidate_tol and not
                        growing, in Theta units; Newton converges from there in a few steps
    max_window          an undecided cell is run again with its window doubled until it is decided
                        or the window would exceed this (tau; 3200 = 16 default windows, 8000
                        strobe points; <= window: never). On the e = 0.912 A_h x A_v atlas it
                        decides the banded-chaos strip at A_h 4.3 (REPRODUCTION.md)
    max_period_extended the longest period sought over an extended window (forcing cycles), as far
                        as the window holds three of them
    confirm_chaos_until 0 (off), or a tau beyond transient + window: a cell labelled chaotic is run
                        again to this tau and labelled over the window that ends there, so that
                        chaos that is a transient is not called chaotic (the Fig. 18 cell's chaos
                        of the 600-800 window ends on a period-8 orbit; ``rocksweep.analysis.
                        transient_chaos``). It costs the chaotic cells' run to this tau again.
    """

    transient: float = 600.0
    window: float = 200.0
    max_period: int = 64
    period_tol: float = 1e-8
    converging_tol: float = 1e-3
    converging_ratio: float = 0.5
    lyapunov: bool = True
    lyapunov_sigmas: float = 3.0
    lyapunov_floor: float = 0.01
    lyapunov_zero_max: float = 0.04
    zero_one_chaotic: float = 0.5
    zero_one_regular: float = 0.3
    rest_periods: float = 2.0
    early_stop: bool = True
    candidate_tol: float = 1e-5
    max_window: float = 3200.0
    max_period_extended: int = 256
    confirm_chaos_until: float = 0.0

    def __post_init__(self) -> None:
        for name in ("transient", "period_tol", "converging_tol", "lyapunov_sigmas", "lyapunov_floor",
                     "lyapunov_zero_max", "rest_periods", "candidate_tol", "max_window"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"`{name}` must be a finite number >= 0 (got {value!r})")
        if not (isinstance(self.window, (int, float)) and math.isfinite(self.window) and self.window > 0.0):
            raise ValueError(f"`window` must be a finite number > 0 (got {self.window!r})")
        if not (isinstance(self.max_period, int) and 1 <= self.max_period <= 32767):
            raise ValueError(f"`max_period` must be an integer in [1, 32767] (got {self.max_period!r})")
        if not (isinstance(self.max_period_extended, int) and 1 <= self.max_period_extended <= 32767):
            raise ValueError("`max_period_extended` must be an integer in [1, 32767] (got "
                             f"{self.max_period_extended!r})")
        until = self.confirm_chaos_until
        if not (isinstance(until, (int, float)) and math.isfinite(until) and (until == 0.0 or until > self.t_end)):
            raise ValueError("`confirm_chaos_until` must be 0 (off) or a tau after transient + window = "
                             f"{self.t_end:g} (got {until!r})")
        if not 0.0 < self.converging_ratio < 1.0:
            raise ValueError(f"`converging_ratio` must lie in (0, 1) (got {self.converging_ratio!r})")
        if not 0.0 <= self.zero_one_regular < self.zero_one_chaotic <= 1.0:
            raise ValueError("need 0 <= `zero_one_regular` < `zero_one_chaotic` <= 1 (got "
                             f"{self.zero_one_regular!r}, {self.zero_one_chaotic!r})")

    @property
    def t_end(self) -> float:
        return self.transient + self.window

    def extended_windows(self) -> Iterator[tuple[float, float]]:
        """(transient, window) of each run an undecided cell is extended to, in order: the window
        doubled and started where the last one ended, while it stays within ``max_window``."""
        transient, window = self.transient, self.window
        while 2.0 * window <= self.max_window:
            transient, window = transient + window, 2.0 * window
            yield transient, window

    def as_attributes(self) -> dict[str, Any]:
        """The settings as flat attributes (prefixed ``classify_``), for an atlas's metadata."""
        return {f"classify_{key}": (int(value) if isinstance(value, bool) else value)
                for key, value in asdict(self).items()}
