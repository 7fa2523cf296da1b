"""The largest Lyapunov exponent with an error bar that covers the spread between trajectories.

Why the kernel's error is not enough. The kernel states the exponent of a window with the standard
error of the mean of 10 batch rates. That is right when the local stretching rate decorrelates
within a tenth of the window. On the undamped (e = 1) cells it does not: the strobe map preserves
area, the chaotic orbit sticks to the islands of its sea for stretches of every length (regular
phases, exponent near 0, between chaotic ones), and the batch rates are correlated over the whole
window. A_h = 3, A_v = 0, e = 1 over tau 2500-60000 from rest gave 0.333 +- 0.025 at rtol 1e-10 and
0.428 +- 0.014 at 1e-12 (``scripts/exponent_coverage.py``): four to seven of their stated errors apart.

What this module does instead (Python over the kernel; the kernel is not changed):

1. ``stretching_series`` runs the window in pieces of ``piece`` tau, each a kernel call that starts
   from the state and the unit tangent where the last one ended, and keeps the log growth of the
   tangent over each piece. The sum over the pieces divided by the window is the exponent (equal to
   the kernel's single-run exponent within its error on damped cells: restarting the step-size
   control at a piece boundary moves the trajectory at the integration-error level, like another
   tolerance).
2. ``blocking_curve``: the standard error of the window's mean computed from blocks of b pieces,
   b = 1, 2, 4, ... while at least ``MIN_BLOCKS`` blocks remain (Flyvbjerg & Petersen, J. Chem.
   Phys. 91 (1989) 461). Short correlations: the curve rises and levels off once the blocks are
   longer than the correlation time, and the plateau is the answer (batch means whose batches have
   grown until they decorrelate).
3. ``long_range_stderr``: when it does not level off (sticky chaos: the stretching rate has
   power-law correlations, and the variance of a block's mean falls slower than 1/b), the curve
   is a power law sigma_b ~ b^s, s = H - 1/2 with H the Hurst exponent of the cumulated growth;
   the error of the whole window is that power law carried on from the largest block with
   ``MIN_BLOCKS`` blocks to one block (the window). The slope is fitted over the top ``FIT_LEVELS``
   levels and clipped to [0, 1/2]: 0 is the plateau (the extrapolation changes nothing), 1/2
   means that one block is as uncertain as the window (the error is then the standard deviation of
   the ``MIN_BLOCKS`` block rates, the largest a stationary series can have).
4. ``honest_exponent``: a single run cannot see a sticky stretch longer than its window (a run
   stuck near an island for most of it has uniformly low piece rates and a small blocking error).
   ``REPLICAS`` trajectories from initial conditions kicked by ``REPLICA_KICK`` sample independent
   stretches; the per-trajectory uncertainty is the larger of their spread and the rms of their
   long-range errors, and the stated error is that of the exponent another trajectory would give
   about the stated mean, sigma_run sqrt(1 + 1/R).

On series of known answer (tests/analysis/test_lyapunov_error.py): white noise levels off at the textbook
error; an AR(1) series at 0.8-2 times its error (the top levels' slope is noisy, and carried to
the whole window it errs on the high side); a series sticking to two rates for Pareto(1.2) times
is covered at 2 sigma in >= 90 % of realisations where the 10-batch error covers <= 85 %. On the
Fig. 3 and Fig. 4 cells (A_h = 2 and 3, e = 1) over tau 2500-60000 the blocking curve has no
plateau (slope 0.18-0.45 over its top levels, blocks of 410-3280 tau), the long-range error is 1.6-3.5 times the 10-batch one, and the three-replica estimate's 2 sigma
covers all nine exponents of three tolerances and three initial conditions, where the runs' own
10-batch errors cover 7 and 5 of 9 (``scripts/exponent_coverage.py``). On damped cells the curve
levels off (``scripts/exponent_coverage.py --damped``), within a factor 2 of the batch error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The piece: 32 forcing periods at Omega = 15.708 (12.8 tau). Shorter pieces resolve nothing the
# error needs (the finest blocks never decide it) and cost a kernel call each.
PIECE_PERIODS = 32
# Blocks needed for a level of the blocking curve to count: the standard error of a standard
# deviation from 16 values is about 18 %.
MIN_BLOCKS = 16
# Levels of the blocking curve the power law is fitted on (the largest ones).
FIT_LEVELS = 4
MAX_SLOPE = 0.5
# The kernel's batches (rocksweep.kernel.tangent.LYAPUNOV_BATCHES), to compare with on the same series.
KERNEL_BATCHES = 10
# Replicas of ``honest_exponent``: trajectories from theta0 + k REPLICA_KICK. A chaotic cell
# forgets a 1e-6 kick within a few tens of tau, so the replicas sample independent stretches of
# the sea (including sticky ones longer than the window, which no single run can see).
REPLICAS = 3
REPLICA_KICK = 1e-6


@dataclass(frozen=True, eq=False)
class RunExponent:
    """The largest exponent of one trajectory over [t_from, t_to] (per unit tau) and its errors."""

    lyapunov: float              # sum of the pieces' log growth / (t_to - t_from); NaN if it stopped
    stderr: float                # the long-range error (module doc, 3.)
    batch_stderr: float          # the kernel's rule (10 batch rates) on the same series
    blocking_stderr: float       # the blocking curve at its largest level (>= MIN_BLOCKS blocks)
    slope: float                 # fitted d ln sigma_b / d ln b over the top levels (before clipping)
    t_from: float
    t_to: float
    piece: float                 # tau per piece
    state: str = "rocking"       # "rocking" through the window, else the state where it stopped
    t_stopped: float = math.nan  # tau at which it left the model or came to rest (NaN: it did not)
    block_sizes: np.ndarray = field(default_factory=lambda: np.empty(0))    # tau per block
    block_stderrs: np.ndarray = field(default_factory=lambda: np.empty(0))


@dataclass(frozen=True, eq=False)
class ExponentEstimate:
    """The exponent of a cell over [t_from, t_to] from ``replicas`` trajectories (module doc, 4.).

    ``stderr`` is the one to quote: the standard deviation, about ``lyapunov``, of the exponent
    that another trajectory of the cell (another initial condition or tolerance) gives over the
    same window, sigma_run sqrt(1 + 1/R), sigma_run = max(spread between the replicas, rms of
    their long-range errors). ``stderr_mean`` = sigma_run / sqrt(R) is the error of the mean.
    """

    lyapunov: float
    stderr: float
    stderr_mean: float
    spread: float                # standard deviation of the replicas' exponents (NaN for one)
    within: float                # rms of the replicas' long-range errors
    runs: tuple[RunExponent, ...]
    state: str = "rocking"       # "rocking" if every replica rocked through the window

    def covers(self, value: float, sigmas: float = 2.0) -> bool:
        """Whether ``value`` lies within ``sigmas`` stated errors of this exponent."""
        return abs(value - self.lyapunov) <= sigmas * self.stderr


def default_piece(simulate_kwargs: dict[str, Any]) -> float:
    """``PIECE_PERIODS`` periods of the horizontal forcing, in tau."""
    from rocksweep.vocabulary import PAPER_OMEGA

    return PIECE_PERIODS * 2.0 * math.pi / float(simulate_kwargs.get("Omega", PAPER_OMEGA))


def stretching_series(t_from: float, t_to: float, piece: float | None = None,
                      **simulate_kwargs: Any) -> tuple[np.ndarray, str, float]:
    """Log growth of the tangent vector over consecutive pieces of [t_from, t_to].

    ``simulate_kwargs`` are those of ``rocksweep.simulate`` (A_h, A_v, e, Omega, theta0, rtol, ...);
    the run reaches ``t_from`` in one call, then goes on piece by piece (``piece`` tau, default
    ``PIECE_PERIODS`` forcing periods; the last one may be shorter). Returns (growth per piece,
    state, t_stopped): state "rocking" if the block rocked through the window, else the kernel's
    state where it stopped (overturned, invalid, rest) and the series up to there.
    """
    from rocksweep.cell import simulate
    from rocksweep.status import STATE_NAMES, STATUS_FINISHED

    if not t_to > t_from >= 0.0:
        raise ValueError(f"need 0 <= `t_from` < `t_to` (got {t_from!r}, {t_to!r})")
    piece = default_piece(simulate_kwargs) if piece is None else piece
    if not piece > 0.0:
        raise ValueError(f"`piece` must be > 0 (got {piece!r})")
    start = simulate(t_end=t_from, **simulate_kwargs)
    if start.state != "rocking":
        return np.empty(0), start.state, start.t_final
    t, theta, dtheta = t_from, start.theta_final, start.dtheta_final
    tangent = np.array([math.sqrt(0.5), math.sqrt(0.5)])
    growth: list[float] = []
    while t < t_to - 1e-9 * t_to:
        t_next = min(t + piece, t_to)
        _, r = start.run.from_state(t, (theta, dtheta), t_next, lyapunov=True, tangent0=tangent)
        state = STATE_NAMES[r["state"]]
        if r["status"] != STATUS_FINISHED or state != "rocking" or r["n_rest"] > 0:
            return np.array(growth), ("rest" if state == "rocking" else state), float(r["tau_final"])
        image = np.array([r["tangent_theta"], r["tangent_dtheta"]])
        norm = math.hypot(image[0], image[1])
        growth.append(float(r["log_growth"]) + math.log(norm))
        tangent = image / norm
        t, theta, dtheta = t_next, float(r["theta_final"]), float(r["dtheta_final"])
    return np.array(growth), "rocking", math.nan


def blocking_curve(growth: np.ndarray, piece: float, min_blocks: int = MIN_BLOCKS) -> tuple[np.ndarray, np.ndarray]:
    """(block length in tau, standard error of the mean rate from blocks of that length), for
    blocks of 1, 2, 4, ... pieces while at least ``min_blocks`` blocks remain (a tail that does not
    fill a block is left out at that level)."""
    growth = np.asarray(growth, dtype=np.float64)
    sizes, errors = [], []
    b = 1
    while growth.size // b >= min_blocks:
        m = growth.size // b
        rates = growth[:m * b].reshape(m, b).sum(axis=1) / (b * piece)
        sizes.append(b * piece)
        errors.append(float(np.std(rates, ddof=1) / math.sqrt(m)))
        b *= 2
    return np.array(sizes), np.array(errors)


def long_range_stderr(growth: np.ndarray, piece: float) -> tuple[float, float, float, np.ndarray, np.ndarray]:
    """The error of the mean rate of ``growth`` (module doc, 3.): (stderr, fitted slope, blocking
    error at the largest level, block sizes, block errors). NaN when fewer than ``MIN_BLOCKS``
    pieces are given."""
    sizes, errors = blocking_curve(growth, piece)
    if sizes.size == 0:
        return math.nan, math.nan, math.nan, sizes, errors
    top = float(errors[-1])
    levels = min(FIT_LEVELS, sizes.size)
    if levels < 2 or not np.all(errors[-levels:] > 0.0):
        return top, math.nan, top, sizes, errors
    slope = float(np.polyfit(np.log(sizes[-levels:]), np.log(errors[-levels:]), 1)[0])
    window = growth.size * piece
    stderr = top * (window / sizes[-1]) ** min(max(slope, 0.0), MAX_SLOPE)
    return stderr, slope, top, sizes, errors


def batch_stderr(growth: np.ndarray, piece: float, batches: int = KERNEL_BATCHES) -> float:
    """The kernel's error rule on a piece series: the standard error of ``batches`` batch rates."""
    growth = np.asarray(growth, dtype=np.float64)
    if growth.size < batches:
        return math.nan
    parts = np.array_split(growth, batches)
    rates = np.array([part.sum() / (part.size * piece) for part in parts])
    return float(np.std(rates, ddof=1) / math.sqrt(batches))


def trajectory_exponent(t_from: float, t_to: float, piece: float | None = None,
                        **simulate_kwargs: Any) -> RunExponent:
    """The exponent of one trajectory over [t_from, t_to] with its long-range error (module doc).

    ``simulate_kwargs`` as for ``rocksweep.simulate``. A run that stops inside the window (falls,
    lifts off, comes to rest) gives NaN, with its state and stop time.
    """
    piece = default_piece(simulate_kwargs) if piece is None else piece
    growth, state, t_stopped = stretching_series(t_from, t_to, piece, **simulate_kwargs)
    if state != "rocking":
        nan = math.nan
        return RunExponent(nan, nan, nan, nan, nan, t_from, t_to, piece, state, t_stopped)
    # the errors from the full pieces only (a shorter last piece would read as a rate of its own)
    full = growth[:int((t_to - t_from) / piece + 1e-9)]
    stderr, slope, top, sizes, errors = long_range_stderr(full, piece)
    return RunExponent(
        lyapunov=float(growth.sum() / (t_to - t_from)), stderr=stderr, batch_stderr=batch_stderr(full, piece),
        blocking_stderr=top, slope=slope, t_from=t_from, t_to=t_to, piece=piece, block_sizes=sizes,
        block_stderrs=errors)


def honest_exponent(t_from: float, t_to: float, replicas: int = REPLICAS, piece: float | None = None,
                    **simulate_kwargs: Any) -> ExponentEstimate:
    """The exponent of a cell over [t_from, t_to] with an error that covers other trajectories.

    Replica k (k = 0 .. replicas - 1) starts at theta0 + k ``REPLICA_KICK`` (the first one is the
    trajectory asked for); each gets its long-range error, and the estimate combines them
    (``ExponentEstimate``). Replicas that do not rock through the window are left out (and
    ``state`` says so); NaN if none does.
    """
    if not (isinstance(replicas, int) and replicas >= 1):
        raise ValueError(f"`replicas` must be an integer >= 1 (got {replicas!r})")
    theta0 = float(simulate_kwargs.pop("theta0", 0.0))
    runs = tuple(trajectory_exponent(t_from, t_to, piece, theta0=theta0 + k * REPLICA_KICK, **simulate_kwargs)
                 for k in range(replicas))
    rocked = [run for run in runs if run.state == "rocking"]
    state = "rocking" if len(rocked) == len(runs) else next(run.state for run in runs if run.state != "rocking")
    if not rocked:
        nan = math.nan
        return ExponentEstimate(nan, nan, nan, nan, nan, runs, state)
    values = np.array([run.lyapunov for run in rocked])
    within = float(np.sqrt(np.mean(np.array([run.stderr for run in rocked]) ** 2)))
    spread = float(np.std(values, ddof=1)) if values.size > 1 else math.nan
    sigma_run = within if values.size == 1 else max(spread, within)
    return ExponentEstimate(lyapunov=float(values.mean()), stderr=sigma_run * math.sqrt(1.0 + 1.0 / values.size),
                            stderr_mean=sigma_run / math.sqrt(values.size), spread=spread, within=within,
                            runs=runs, state=state)


__all__ = ["ExponentEstimate", "RunExponent", "batch_stderr", "trajectory_exponent", "blocking_curve", "honest_exponent", "long_range_stderr",
           "stretching_series"]
