"""Block geometry, scaling and the model's closed-form limits (docs/model.md §1, §3-5, §8).

Plain Python: these are the numbers a user (or a job file) gives, checked and turned into the
normalised parameters the kernel uses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

GRAVITY = 9.80665  # m/s^2


# --- distances between states on the strobe map ---------------------------------------------------
# Theta' is measured in Theta per forcing period's radian, Theta'/Omega, so that both coordinates of
# a strobe point are angles of one scale; distances are max norms of (Theta, Theta'/Omega). Every
# tolerance on strobe points (period_tol, candidate_tol, NEWTON_TOL, SAME_CYCLE_TOL) is in this norm.
# The kernel's online test keeps a compiled twin (``rocksweep.kernel.candidates.strobe_distance``).

def strobe_coordinates(theta: Any, dtheta: Any, Omega: float) -> np.ndarray:
    """Strobe points as rows (Theta, Theta'/Omega), the coordinates every strobe distance uses."""
    return np.column_stack([theta, np.asarray(dtheta) / Omega])


def strobe_distance(a: Any, b: Any, Omega: float) -> float:
    """max(|Theta_a - Theta_b|, |Theta'_a - Theta'_b| / Omega) between two states (Theta, Theta')."""
    return float(max(abs(a[0] - b[0]), abs(a[1] - b[1]) / Omega))


@dataclass(frozen=True)
class Block:
    """A rigid rectangular block of full width ``B`` and full height ``H`` (metres)."""

    B: float
    H: float

    def __post_init__(self) -> None:
        for name in ("B", "H"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"`{name}` must be a finite length > 0 (got {value!r})")

    @property
    def psi(self) -> float:
        """Slenderness atan(B/H), rad."""
        return math.atan2(self.B, self.H)

    @property
    def R(self) -> float:
        """Half-diagonal, m."""
        return 0.5 * math.hypot(self.B, self.H)

    @property
    def p(self) -> float:
        """Frequency parameter sqrt(3 g / (4 R)), rad/s."""
        return math.sqrt(3.0 * GRAVITY / (4.0 * self.R))


PAPER_BLOCK = Block(B=1.0, H=4.0)


# Housner's e = 1 - 1.5 sin^2 psi is negative past sin^2 psi = 2/3 (B/H > sqrt 2): there a block
# would leave every impact faster than it came, which no restitution coefficient means
HOUSNER_PSI_LIMIT = math.asin(math.sqrt(2.0 / 3.0))   # 0.9553 rad


def housner_restitution(psi: float) -> float:
    """Housner's coefficient e = 1 - 1.5 sin^2(psi) (0.912 for B/H = 1/4). A ValueError past
    ``HOUSNER_PSI_LIMIT``, where the formula gives e < 0: such a block needs its e given."""
    e = 1.0 - 1.5 * math.sin(psi) ** 2
    if e < 0.0:
        raise ValueError(f"e: Housner's 1 - 1.5 sin^2 psi is {e:.4g} < 0 at psi = {psi!r} (above "
                         f"{HOUSNER_PSI_LIMIT:.4f} rad, B/H > sqrt 2): give e explicitly, a number in [0, 1]")
    return e


def uplift_threshold(psi: float, A_v: float = 0.0) -> float:
    """Smallest A_h that lifts the block from rest: tan(psi)/psi, lowered to (1 - psi A_v) tan(psi)/psi
    when vertical forcing at the same frequency and phase is present (docs/model.md §4)."""
    return (1.0 - psi * A_v) * math.tan(psi) / psi


def free_rocking_period(theta0: float, psi: float) -> float:
    """Exact period (in tau) of free undamped rocking (e = 1) from rest at tilt Theta0 (0 < Theta0 < 1).

    Four quarter-periods, each the time to fall from Theta0 to 0: the quadrature of
    dtau = dTheta / sqrt(2 (cos(psi(1 - Theta0)) - cos(psi(1 - Theta))) / psi^2) (docs/model.md §8),
    written with the sine product so that nothing cancels near the turning point, and with the
    substitution Theta = Theta0 (1 - u^2) that removes the inverse-square-root singularity.
    """
    from scipy.integrate import quad

    if not 0.0 < theta0 < 1.0:
        raise ValueError(f"`theta0` must lie in (0, 1) for a bounded free rocking (got {theta0!r})")

    def integrand(u: float) -> float:
        half_sum = psi * (1.0 - theta0 + 0.5 * theta0 * u * u)   # (a + b)/2, a = psi(1 - Theta0)
        half_diff = 0.5 * psi * theta0 * u * u                  # (b - a)/2, b = psi(1 - Theta)
        if u == 0.0:  # limit of u / sqrt(sin(half_diff))
            return 2.0 * theta0 * psi / math.sqrt(4.0 * math.sin(half_sum) * 0.5 * psi * theta0)
        cos_diff = 2.0 * math.sin(half_sum) * math.sin(half_diff)  # cos a - cos b
        return 2.0 * theta0 * psi * u / math.sqrt(2.0 * cos_diff)

    quarter, _ = quad(integrand, 0.0, 1.0, epsabs=0.0, epsrel=1e-13, limit=200)
    return 4.0 * quarter


def linearized_min_amplitude(Omega: float, e: float, n: int = 1) -> float:
    """A_min of the linearised model's symmetric (1, n) orbits under horizontal forcing (docs/model.md §8)."""
    t = math.tanh(n * math.pi / (2.0 * Omega))
    return (1.0 + Omega ** 2) * (1.0 - e) * t ** 2 / math.sqrt((1.0 + e) ** 2 + Omega ** 2 * (1.0 - e) ** 2 * t ** 2)
