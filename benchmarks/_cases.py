"""The cells the benchmarks measure, shared by ``work_precision.py`` and ``kernel_throughput.py``.

Every quantity is normalised as in docs/model.md §1: Theta = theta/psi, tau = p t, Omega = omega/p,
accelerations A psi g; psi = atan(1/4) (the paper's block) throughout. The labels below were
checked with the kernel's own exponent (``simulate(..., lyapunov=True)``, window tau 200-800);
``work_precision.py --check-labels`` prints that evidence again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rocksweep.model import free_rocking_period

PAPER_PSI = math.atan(0.25)
PAPER_OMEGA = 15.708
FORCING_PERIOD = 2.0 * math.pi / PAPER_OMEGA  # 0.4 tau


@dataclass(frozen=True)
class Case:
    """One cell and where its error is measured.

    name        short key used in file names and tables
    label       what the cell is, in words
    kind        "periodic" | "chaotic" | "grazing" | "exact"
    params      keyword arguments of ``rocksweep.simulate`` (A_h, A_v, e, Omega)
    theta0, dtheta0  initial Theta and dTheta/dtau (both 0: the block starts at rest)
    horizon     tau at which the state is compared (and up to which impact times are)
    quick_horizon  a shorter horizon for ``--quick``
    why         why the horizon is where it is
    """

    name: str
    label: str
    kind: str
    params: dict[str, Any]
    theta0: float
    dtheta0: float
    horizon: float
    quick_horizon: float
    why: str
    extra: dict[str, Any] = field(default_factory=dict)

    def simulate_kwargs(self) -> dict[str, Any]:
        return dict(self.params, psi=PAPER_PSI, theta0=self.theta0, dtheta0=self.dtheta0)


FREE_THETA0 = 0.5
FREE_PERIOD = free_rocking_period(FREE_THETA0, PAPER_PSI)
FREE_PERIODS = 20

CASES: tuple[Case, ...] = (
    Case(
        name="periodic",
        label="damped (1,1) orbit: A_h=3, A_v=0, e=0.912",
        kind="periodic",
        params=dict(A_h=3.0, A_v=0.0, e=0.912, Omega=PAPER_OMEGA),
        theta0=0.0, dtheta0=0.1,
        horizon=100.0, quick_horizon=20.0,
        why="an attracting orbit (exponent -0.46 per tau): errors do not grow, so a long horizon "
            "(250 forcing periods, ~500 impacts) tests the accumulated cost of every impact",
    ),
    Case(
        name="damped_chaotic",
        label="damped chaotic: A_h=4, A_v=2.8, e=0.912",
        kind="chaotic",
        params=dict(A_h=4.0, A_v=2.8, e=0.912, Omega=PAPER_OMEGA),
        theta0=0.0, dtheta0=0.1,
        horizon=8.0, quick_horizon=6.0,
        why="largest exponent ~+0.65 per tau: errors grow ~e^(0.65 tau); at tau=8 (20 forcing periods, "
            "24 impacts) the reference's own uncertainty is still below 1e-11, later it rises steeply "
            "(--horizon-scan prints it) and would swamp the errors measured",
    ),
    Case(
        name="undamped_chaotic",
        label="undamped chaotic sea: A_h=3, A_v=0, e=1",
        kind="chaotic",
        params=dict(A_h=3.0, A_v=0.0, e=1.0, Omega=PAPER_OMEGA),
        theta0=0.1, dtheta0=0.5,
        horizon=20.0, quick_horizon=10.0,
        why="largest exponent ~+0.1 per tau in this chaotic sea: at tau=20 (50 forcing periods) the "
            "reference's own uncertainty is still below 1e-11 (--horizon-scan prints it)",
    ),
    Case(
        name="grazing",
        label="grazing uplift and chattering: A_h=1.03 (just above 1.0205), A_v=0, e=0.912, from rest",
        kind="grazing",
        params=dict(A_h=1.03, A_v=0.0, e=0.912, Omega=PAPER_OMEGA),
        theta0=0.0, dtheta0=0.0,
        horizon=2.0 * FORCING_PERIOD, quick_horizon=FORCING_PERIOD,
        why="every cycle the block lifts with a grazing excursion (max |Theta| ~ 1e-6, excursions "
            "shorter than the paper's step 0.004) and chatters back to rest through ~190 impacts a cycle: the "
            "impact times and the time at rest are the error; two forcing cycles",
    ),
    Case(
        name="free_rocking",
        label="free rocking: A_h=A_v=0, e=1, Theta0=0.5 (exact period by quadrature)",
        kind="exact",
        params=dict(A_h=0.0, A_v=0.0, e=1.0, Omega=PAPER_OMEGA),
        theta0=FREE_THETA0, dtheta0=0.0,
        horizon=FREE_PERIODS * FREE_PERIOD, quick_horizon=4 * FREE_PERIOD,
        why="exact answer: impacts at (k + 1/2) T/2 and the state (Theta0, 0) after whole periods; "
            "phase errors grow linearly, so 20 periods",
        extra=dict(period=FREE_PERIOD),
    ),
)

CASES_BY_NAME = {case.name: case for case in CASES}


def exact_free_rocking(case: Case, horizon: float) -> tuple[float, float, list[float], list[float]]:
    """Exact (Theta, Theta') at ``horizon`` (a whole number of periods) and the impact times/velocities.

    From rest at Theta0 > 0 the block first falls to Theta = 0 at T/4 and then crosses it every T/2;
    with e = 1 the crossing speed is the same each time, |Theta'| = sqrt(2 (cos(psi (1 - Theta0)) -
    cos(psi))) / psi from the energy integral (docs/model.md §8), alternating in sign.
    """
    period = case.extra["period"]
    n_periods = round(horizon / period)
    if abs(n_periods * period - horizon) > 1e-9 * horizon:
        raise ValueError(f"`horizon` must be a whole number of free rocking periods (got {horizon!r})")
    psi = PAPER_PSI
    # Theta'^2/2 = (cos(psi(1-Theta0)) - cos(psi))/psi^2 at Theta = 0 (sine-product form).
    a, b = psi * (1.0 - case.theta0), psi
    speed = math.sqrt(2.0 * 2.0 * math.sin(0.5 * (a + b)) * math.sin(0.5 * (b - a))) / psi
    times, velocities = [], []
    k = 0
    while (t := (0.25 + 0.5 * k) * period) < horizon:
        times.append(t)
        velocities.append(-speed if k % 2 == 0 else speed)
        k += 1
    return case.theta0, 0.0, times, velocities
