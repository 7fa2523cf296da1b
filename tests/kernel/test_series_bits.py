"""``taylor.series`` against the same series compiled with reassociation and FMA contraction, to the bit.

The kernel's series was compiled with fastmath={"reassoc", "contract"}, under which LLVM vectorised
its sums and chose their rounding; it is now compiled without flags and computes each sum in that
order explicitly (``rocksweep.kernel.lane_sums``). The reference below is that flagged series as it
was written (``flagged_series``, the kernel's ``series`` before the change, word for word but for its
name and cache=False), compiled here. Every row of the workspace (and the step) must agree to the
bit: on random states and parameters (both sides, with and without each forcing, two frequencies or
one, n = 2 and 4, every order MIN_ORDER..MAX_ORDER, tau0 from 0 to 1e5) and on the steps of a few
rocking runs (the state carried from step to step, impacts by the restitution coefficient).

The flagged order is LLVM's on an x86 processor with AVX2 and FMA and no AVX-512 (4 doubles to a
vector; ``lane_sums``): elsewhere the reference itself rounds differently, and the test is skipped.
"""
import math

import llvmlite.binding as llvm
import numpy as np
import pytest
from numba import njit

from rocksweep.cell import parameter_vector
from rocksweep.kernel import taylor
from rocksweep.kernel.dynamics import I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI
from rocksweep.kernel.taylor import (MAX_ORDER, MIN_ORDER, ROW_COS, ROW_G, ROW_H, ROW_INVERSE, ROW_INVERSE_PAIR,
                                     ROW_JPHI, ROW_SIN, ROW_SLOPE, ROW_TANGENT, ROW_THETA, _forcing_series)

llvm.initialize_native_target()
_FEATURES = llvm.get_host_cpu_features()
pytestmark = pytest.mark.skipif(
    not (_FEATURES.get("avx2") and _FEATURES.get("fma")) or _FEATURES.get("avx512f"),
    reason="the flagged series' order is LLVM's for 4-double vectors (AVX2 + FMA, no AVX-512)")


@njit(cache=False, fastmath={"reassoc", "contract"})
def flagged_series(tau0, y, side, par, n, order, R):
    """Build the Taylor series of the state (and with n == 4 of the tangent) about tau0 in the
    workspace ``R`` (``workspace``) and return the step rho exp(-2 - 0.7/(p-1)) that Jorba & Zou's
    rule allows (inf when the series terminates: nothing moves).

    Written on the 2-D workspace by index, with the reciprocals 1/k and 1/((k+1)(k+2)) from its
    rows: row views would cost a reference count each, divisions a long latency each."""
    p = order
    psi = par[I_PSI]
    a_h = par[I_A_H]
    a_v = par[I_A_V]
    has_h = a_h != 0.0
    has_g = a_v != 0.0
    angle_h = par[I_OMEGA_H] * tau0 + par[I_PHI_H]
    angle_v = par[I_OMEGA_V] * tau0 + par[I_PHI_V]
    if has_h:
        s_h = math.sin(angle_h)
        c_h = math.cos(angle_h)
        _forcing_series(a_h, par[I_OMEGA_H], s_h, c_h, p + 1, R, ROW_H)
    if has_g:
        if has_h and angle_v == angle_h:
            # one frequency and one phase (the paper's cells): the same sine and cosine, to the bit
            s_v = s_h
            c_v = c_h
        else:
            s_v = math.sin(angle_v)
            c_v = math.cos(angle_v)
        _forcing_series(a_v * psi, par[I_OMEGA_V], s_v, c_v, p + 1, R, ROW_G)
        R[ROW_G, 0] += 1.0
    R[ROW_THETA, 0] = y[0]
    R[ROW_THETA, 1] = y[1]
    phi0 = psi * (1.0 - side * y[0])
    R[ROW_SIN, 0] = math.sin(phi0)
    R[ROW_COS, 0] = math.cos(phi0)
    tangent = n == 4
    if tangent:
        R[ROW_TANGENT, 0] = y[2]
        R[ROW_TANGENT, 1] = y[3]
    s_over_psi = side / psi
    minus_s_psi = -side * psi
    for k in range(p + 1):
        if k >= 1:
            # sin and cos of phi (the last order, k = p, serves ``force_series``)
            R[ROW_JPHI, k] = k * minus_s_psi * R[ROW_THETA, k]
            ss = 0.0
            cc = 0.0
            for j in range(1, k + 1):
                ss += R[ROW_JPHI, j] * R[ROW_COS, k - j]
                cc += R[ROW_JPHI, j] * R[ROW_SIN, k - j]
            R[ROW_SIN, k] = ss * R[ROW_INVERSE, k]
            R[ROW_COS, k] = -cc * R[ROW_INVERSE, k]
        if k == p:
            break
        hc = 0.0
        hs = 0.0
        if has_h:
            for j in range(k + 1):
                hc += R[ROW_H, j] * R[ROW_COS, k - j]
            if tangent:
                for j in range(k + 1):
                    hs += R[ROW_H, j] * R[ROW_SIN, k - j]
        if has_g:
            gs = 0.0
            gc = 0.0
            for j in range(k + 1):
                gs += R[ROW_G, j] * R[ROW_SIN, k - j]
            if tangent:
                for j in range(k + 1):
                    gc += R[ROW_G, j] * R[ROW_COS, k - j]
        else:
            gs = R[ROW_SIN, k]
            gc = R[ROW_COS, k]
        R[ROW_THETA, k + 2] = -(hc + s_over_psi * gs) * R[ROW_INVERSE_PAIR, k]
        if tangent:
            R[ROW_SLOPE, k] = gc + minus_s_psi * hs
            acc = 0.0
            for j in range(k + 1):
                acc += R[ROW_SLOPE, j] * R[ROW_TANGENT, k - j]
            R[ROW_TANGENT, k + 2] = acc * R[ROW_INVERSE_PAIR, k]
    # the largest coefficients of (Theta, Theta') at orders p - 1 and p, and of order 0
    size0 = max(1.0, abs(y[0]), abs(y[1]))
    rho = math.inf
    for k in (p - 1, p):
        size = max(abs(R[ROW_THETA, k]), (k + 1.0) * abs(R[ROW_THETA, k + 1]))
        if size > 0.0:
            rho = min(rho, (size0 / size) ** R[ROW_INVERSE, k])
    return rho * R[ROW_INVERSE, 0]


ORDERS = list(range(MIN_ORDER, MAX_ORDER + 1))


def _bits(a):
    return np.ascontiguousarray(a).view(np.uint64)


def _same_series(tau0, y, side, par, n, order, stale=None):
    """Run both series from one workspace (``stale``: its previous contents) and compare every
    row and the step to the bit; returns the step."""
    R_new = taylor.workspace(order) if stale is None else stale.copy()
    R_old = R_new.copy()
    h_new = taylor.series(tau0, y, side, par, n, order, R_new)
    h_old = flagged_series(tau0, y, side, par, n, order, R_old)
    differ = np.nonzero(_bits(R_new) != _bits(R_old))
    assert differ[0].size == 0, (f"rows {sorted(set(differ[0].tolist()))} differ at columns "
                                 f"{differ[1].tolist()[:8]} (order {order}, n {n}, side {side}, tau0 {tau0!r})")
    assert _bits(np.array([h_new]))[0] == _bits(np.array([h_old]))[0], (h_new, h_old)
    return h_new, R_new


def _random_parameters(rng, forcing):
    psi = rng.uniform(0.05, 0.6)
    omega_h = rng.uniform(1.0, 30.0)
    phase_h = rng.uniform(0.0, 2 * math.pi)
    a_h = rng.uniform(0.5, 8.0) if forcing != "vertical" else 0.0
    a_v = rng.uniform(0.5, 5.0) if forcing != "horizontal" else 0.0
    if forcing == "one frequency":
        omega_v, phase_v = omega_h, phase_h
    else:
        omega_v, phase_v = rng.uniform(1.0, 30.0), rng.uniform(0.0, 2 * math.pi)
    return parameter_vector(a_h, a_v, 0.9, omega_h, omega_v, phase_h, phase_v, psi)


@pytest.mark.parametrize("forcing", ["horizontal", "vertical", "one frequency", "two frequencies"])
@pytest.mark.parametrize("n", [2, 4])
def test_series_matches_the_flagged_series_bit_for_bit_on_random_states(forcing, n):
    rng = np.random.default_rng(hash((forcing, n)) % 2**32)
    for order in ORDERS:
        for trial in range(12):
            par = _random_parameters(rng, forcing)
            side = 1.0 if trial % 2 == 0 else -1.0
            tau0 = rng.uniform(0.0, 2.0) if trial % 3 == 0 else 10.0 ** rng.uniform(1.0, 5.0)
            # states near rest, rocking and far out; a tangent of any size
            scale = 10.0 ** rng.uniform(-6.0, 0.5)
            y = np.array([rng.uniform(-1.0, 1.0) * scale, rng.uniform(-3.0, 3.0) * scale,
                          rng.normal(), rng.normal() * 10.0 ** rng.uniform(-3.0, 3.0)])
            # a workspace with stale columns, as the kernel's is after a step of another state
            stale = taylor.workspace(order)
            stale[:ROW_INVERSE] = rng.normal(size=(ROW_INVERSE, order + 2))
            _same_series(tau0, y[:n] if n == 2 else y, side, par, n, order, stale)


def _rocking_run(par, order, n, tau_end, theta0=0.0, dtheta0=0.1):
    """Steps of one rocking run with both series compared at each: the state of the last step's
    end, the side flipped and Theta' scaled by e at each impact (Theta through zero)."""
    e = 0.9
    side = 1.0 if dtheta0 > 0.0 else -1.0
    y = np.array([theta0, dtheta0, 1.0, 0.0][:n])
    poly = np.zeros((n, order + 1))
    y_new = np.zeros(n)
    tau = 0.0
    R = taylor.workspace(order)
    steps = 0
    while tau < tau_end and steps < 4000:
        h, R = _same_series(tau, y, side, par, n, order, R)
        h = min(h, 0.05)
        taylor.to_polynomial(R, n, order, h, poly, y_new)
        if side * y_new[0] < 0.0:
            # an impact inside: take the end of a step to just short of it by bisection on the
            # polynomial, then restart on the other side
            lo, hi = 0.0, 1.0
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                value = sum(poly[0, k] * mid ** k for k in range(order + 1))
                lo, hi = (mid, hi) if side * value > 0.0 else (lo, mid)
            h *= lo
            taylor.to_polynomial(R, n, order, h, poly, y_new)
            y = y_new.copy()
            y[0] = 0.0
            y[1] *= e
            side = -side
        else:
            y = y_new.copy()
        tau += h
        steps += 1
        if abs(y[0]) > 1.0 / par[I_PSI]:
            break
    return steps


@pytest.mark.parametrize("A_h, A_v, same_phase", [(3.0, 0.0, True), (3.0, 2.3, True), (4.0, 2.8, False),
                                                  (0.0, 3.0, True)])
@pytest.mark.parametrize("tol", [1e-8, 1e-10, 1e-14])
def test_series_matches_the_flagged_series_on_rocking_steps(A_h, A_v, same_phase, tol):
    psi = math.atan(0.25)
    par = parameter_vector(A_h, A_v, 0.9, 15.708, 15.708 if same_phase else 9.0, 0.0, 0.0 if same_phase else 1.1, psi)
    order = taylor.order_for(tol)
    for n in (2, 4):
        assert _rocking_run(par, order, n, 8.0) > 50
