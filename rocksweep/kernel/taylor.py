"""Taylor-series steps of one pivot's equation, and of its tangent dynamics (docs/model.md §2, §6).

Pure numba. On pivot s the state obeys Theta'' = -H(tau) cos(phi) - s G(tau) sin(phi) / psi with
phi = psi (1 - s Theta), H = A_h sin(Omega_h tau + Phi_h) and G = 1 + A_v psi sin(Omega_v tau +
Phi_v). The series of Theta about tau0, Theta(tau0 + t) = sum_k theta_k t^k, follows from:

- the forcing's coefficients in closed form: A sin(w tau0 + P + k pi/2) w^k / k!;
- sin(phi) and cos(phi) by their joint recurrences (phi_k = -s psi theta_k for k >= 1):
  k S_k = sum_{j=1..k} j phi_j C_(k-j),  k C_k = -sum_{j=1..k} j phi_j S_(k-j);
- Cauchy products H.C and G.S, and theta_(k+2) = [Theta'']_k / ((k+1)(k+2)).

The tangent dx'' = q(tau) dx, q = G cos(phi) - s psi H sin(phi), is the series of q (two more
Cauchy products of series already at hand) times dx. A cell without vertical (horizontal)
forcing skips the G (H) products: it pays only for the terms it has.

Order and step follow Jorba & Zou (Exp. Math. 14, 2005) as heyoka uses them: for a tolerance eps
the order is p = ceil(1 - ln(eps)/2); the radius of convergence is estimated from the last two
orders, rho = min_(k = p-1, p) (m / |x_k|)^(1/k) with |x_k| the largest k-th coefficient of
(Theta, Theta') and m = max(1, |x_0|) (an absolute tolerance for states of order one, relative
above), and the step is h = rho exp(-2 - 0.7/(p-1)). The truncation error of a step is then about
eps m: there is no rejected step. The series is the step's dense output: events are roots of it
(``rocksweep.kernel.polynomial``).
"""
import math

import numpy as np
from numba import njit

from rocksweep.kernel.dynamics import I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI
from rocksweep.kernel.lane_sums import fma, lane_sum, lane_sum_pair

# The state's series keeps the rounding it had when it was compiled with reassociation and FMA
# contraction (fastmath={"reassoc", "contract"}, up to 046ab8b): its sums in the order LLVM's
# vectorised reduction gave them on AVX2 (``lane_sums``), by explicit fused multiply-adds, and its
# other products as that compile fused or reordered them (noted in ``series``). It is compiled
# without fastmath flags, so that the order is written down rather than chosen by the compiler, the
# bits are the same whether it was compiled in the process or loaded from numba's cache, and the
# vector loops, slower on these short sums than scalar code, are gone
# (tests/kernel/test_series_bits.py: every row to the bit against the flagged series;
# BENCHMARKS.md, "The Taylor step's arithmetic"). Its rounding could not simply change: without
# flags and summed left to right it moved the labels of 4 of the 260 transient-sensitive cells of
# jobs/early_stop_check.toml. The forces' series (``force_series``, ``_cauchy``) are compiled
# without fastmath flags and summed as written: with them, reassociation or FMA contraction alone,
# their last bits followed the compile path; they move no trajectory.
MIN_ORDER = 6
MAX_ORDER = 30
# Rows of the workspace ``series_rows`` (see ``workspace``); the last three (Theta', Theta'', Theta'^2)
# serve ``force_series``
ROW_THETA, ROW_TANGENT, ROW_SIN, ROW_COS, ROW_H, ROW_G, ROW_JPHI, ROW_SLOPE, ROW_DTHETA, ROW_DDTHETA, ROW_W = range(11)
# constant rows (``prepare``): 1/k (and, at k = 0, the step's factor exp(-2 - 0.7/(p-1))) and 1/((k+1)(k+2))
ROW_INVERSE, ROW_INVERSE_PAIR = 11, 12
# A row of sines and cosines a caller already has (``offer_trigonometry``), each with the argument it
# is of: ``series`` takes them instead of computing them where its own arguments are those
ROW_TRIG = 13
TRIG_TAU, TRIG_SIN_H, TRIG_COS_H, TRIG_THETA, TRIG_SIDE, TRIG_SIN_PHI, TRIG_COS_PHI = range(7)
N_ROWS = 14
# The widening of ``force_series_low``'s bounds, relative to their size, for the rounding of the
# series' sums and of their own
TAIL_SLACK = 1e-12


@njit(cache=True)
def order_for(tol):
    """Jorba & Zou's order for tolerance ``tol``: ceil(1 - ln(tol)/2), within [MIN_ORDER, MAX_ORDER]."""
    p = int(math.ceil(1.0 - 0.5 * math.log(tol)))
    return min(MAX_ORDER, max(MIN_ORDER, p))


@njit(cache=True)
def prepare(R, order):
    """Fill the constant rows of a workspace for ``order``."""
    R[ROW_INVERSE, 0] = math.exp(-2.0 - 0.7 / (order - 1.0))
    for k in range(1, R.shape[1]):
        R[ROW_INVERSE, k] = 1.0 / k
    for k in range(R.shape[1]):
        R[ROW_INVERSE_PAIR, k] = 1.0 / ((k + 1.0) * (k + 2.0))
    R[ROW_TRIG, TRIG_TAU] = math.nan  # nothing offered: every argument differs from NaN
    R[ROW_TRIG, TRIG_THETA] = math.nan


@njit(cache=True)
def offer_trigonometry(R, tau, sin_h, cos_h, theta, side, sin_phi, cos_phi):
    """Offer ``series`` the sine and cosine of the horizontal forcing's angle Omega_h tau (``tau``: NaN
    for none) and of phi = psi (1 - side theta) (``theta`` NaN: none), computed elsewhere as series
    computes them: it takes them where its own tau0, Theta(tau0) and side are these.

    Only an angle with no phase may be offered: series forms Omega_h tau0 + Phi_h with one rounding
    (a fused multiply-add), which is the rounding of Omega_h tau0 alone where Phi_h = 0; and side
    theta is exact (side = +-1), so 1 - side theta rounds the same fused or not."""
    R[ROW_TRIG, TRIG_TAU] = tau
    R[ROW_TRIG, TRIG_SIN_H] = sin_h
    R[ROW_TRIG, TRIG_COS_H] = cos_h
    R[ROW_TRIG, TRIG_THETA] = theta
    R[ROW_TRIG, TRIG_SIDE] = side
    R[ROW_TRIG, TRIG_SIN_PHI] = sin_phi
    R[ROW_TRIG, TRIG_COS_PHI] = cos_phi


def workspace(order):
    """The rows the series are built in: two more columns than the order (Theta to order p + 1)."""
    R = np.zeros((N_ROWS, order + 2))
    prepare(R, order)
    return R


@njit(cache=True)
def _forcing_series(amplitude, omega, s, c, m, rows, row):
    """rows[row, k] = k-th Taylor coefficient of amplitude * sin(omega tau + phase) about tau0, k < m,
    from s and c, the sine and cosine of omega tau0 + phase."""
    factor = amplitude
    for k in range(m):
        r = k % 4
        if r == 0:
            rows[row, k] = factor * s
        elif r == 1:
            rows[row, k] = factor * c
        elif r == 2:
            rows[row, k] = -factor * s
        else:
            rows[row, k] = -factor * c
        factor *= omega * rows[ROW_INVERSE, k + 1]


@njit(cache=True)
def series(tau0, y, side, par, n, order, R):
    """Build the Taylor series of the state (and with n == 4 of the tangent) about tau0 in the
    workspace ``R`` (``workspace``) and return the step rho exp(-2 - 0.7/(p-1)) that Jorba & Zou's
    rule allows (inf when the series terminates: nothing moves).

    Written on the 2-D workspace by index, with the reciprocals 1/k and 1/((k+1)(k+2)) from its
    rows: row views would cost a reference count each, divisions a long latency each. Each sum is
    rounded in the reassociated compile's order (``lane_sums``), the products outside them as that
    compile fused them: the angles, 1 - s Theta_0 and the slope by FMAs, s G S / psi divided."""
    p = order
    psi = par[I_PSI]
    a_h = par[I_A_H]
    a_v = par[I_A_V]
    has_h = a_h != 0.0
    has_g = a_v != 0.0
    angle_h = fma(par[I_OMEGA_H], tau0, par[I_PHI_H])
    angle_v = fma(par[I_OMEGA_V], tau0, par[I_PHI_V])
    if has_h:
        if R[ROW_TRIG, TRIG_TAU] == tau0:
            s_h = R[ROW_TRIG, TRIG_SIN_H]  # offered (``offer_trigonometry``): the same numbers
            c_h = R[ROW_TRIG, TRIG_COS_H]
        else:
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
    if R[ROW_TRIG, TRIG_THETA] == y[0] and R[ROW_TRIG, TRIG_SIDE] == side:
        R[ROW_SIN, 0] = R[ROW_TRIG, TRIG_SIN_PHI]
        R[ROW_COS, 0] = R[ROW_TRIG, TRIG_COS_PHI]
    else:
        phi0 = psi * fma(-side, y[0], 1.0)
        R[ROW_SIN, 0] = math.sin(phi0)
        R[ROW_COS, 0] = math.cos(phi0)
    tangent = n == 4
    if tangent:
        R[ROW_TANGENT, 0] = y[2]
        R[ROW_TANGENT, 1] = y[3]
    minus_s_psi = -side * psi
    for k in range(p + 1):
        if k >= 1:
            # sin and cos of phi (the last order, k = p, serves ``force_series``)
            R[ROW_JPHI, k] = k * minus_s_psi * R[ROW_THETA, k]
            ss, cc = lane_sum_pair(R, ROW_JPHI, ROW_COS, ROW_JPHI, ROW_SIN, 1, k - 1, k)
            R[ROW_SIN, k] = ss * R[ROW_INVERSE, k]
            R[ROW_COS, k] = -cc * R[ROW_INVERSE, k]
        if k == p:
            break
        hc = 0.0
        hs = 0.0
        gc = 0.0
        if has_h and has_g:
            hc, gs = lane_sum_pair(R, ROW_H, ROW_COS, ROW_G, ROW_SIN, 0, k, k + 1)
            if tangent:
                hs, gc = lane_sum_pair(R, ROW_H, ROW_SIN, ROW_G, ROW_COS, 0, k, k + 1)
        elif has_h:
            gs = R[ROW_SIN, k]
            gc = R[ROW_COS, k]
            if tangent:
                hc, hs = lane_sum_pair(R, ROW_H, ROW_COS, ROW_H, ROW_SIN, 0, k, k + 1)
            else:
                hc = lane_sum(R, ROW_H, 0, ROW_COS, k, k + 1)
        elif has_g:
            if tangent:
                gs, gc = lane_sum_pair(R, ROW_G, ROW_SIN, ROW_G, ROW_COS, 0, k, k + 1)
            else:
                gs = lane_sum(R, ROW_G, 0, ROW_SIN, k, k + 1)
        else:
            gs = R[ROW_SIN, k]
            gc = R[ROW_COS, k]
        # s G S / psi as (s G S) / psi, a division as the reassociated compile wrote it, not s/psi times G S
        R[ROW_THETA, k + 2] = -(hc + side * gs / psi) * R[ROW_INVERSE_PAIR, k]
        if tangent:
            R[ROW_SLOPE, k] = fma(minus_s_psi, hs, gc)
            acc = lane_sum(R, ROW_SLOPE, 0, ROW_TANGENT, k, k + 1)
            R[ROW_TANGENT, k + 2] = acc * R[ROW_INVERSE_PAIR, k]
    # the largest coefficients of (Theta, Theta') at orders p - 1 and p, and of order 0
    size0 = max(1.0, abs(y[0]), abs(y[1]))
    rho = math.inf
    for k in (p - 1, p):
        size = max(abs(R[ROW_THETA, k]), (k + 1.0) * abs(R[ROW_THETA, k + 1]))
        if size > 0.0:
            rho = min(rho, (size0 / size) ** R[ROW_INVERSE, k])
    return rho * R[ROW_INVERSE, 0]


@njit(cache=True)
def to_polynomial(R, n, order, h, poly, y_new):
    """Write the series over a step of h as polynomials in x = t/h (rows Theta, Theta'[, dTheta,
    dTheta'] of ``poly``, order + 1 columns) and their values at x = 1 into ``y_new``."""
    power = 1.0
    for k in range(order + 1):
        poly[0, k] = R[ROW_THETA, k] * power
        poly[1, k] = (k + 1.0) * R[ROW_THETA, k + 1] * power
        if n == 4:
            poly[2, k] = R[ROW_TANGENT, k] * power
            poly[3, k] = (k + 1.0) * R[ROW_TANGENT, k + 1] * power
        power *= h
    for i in range(n):
        v = 0.0
        for k in range(order, -1, -1):
            v += poly[i, k]
        y_new[i] = v


@njit(cache=True)
def _cauchy(R, a, b, k):
    """k-th coefficient of the product of the series in rows a and b of R."""
    acc = 0.0
    for j in range(k + 1):
        acc += R[a, j] * R[b, k - j]
    return acc


@njit(cache=True)
def _ddtheta_at_order(R, side, par, p):
    """Theta''s coefficient of order p from the equation, -[H C + s G S / psi]_p, as ``series`` would
    have computed it one order further (the forces' series need it; the step's series stops short)."""
    psi = par[I_PSI]
    hc = 0.0
    if par[I_A_H] != 0.0:
        for j in range(p + 1):
            hc += R[ROW_H, j] * R[ROW_COS, p - j]
    if par[I_A_V] != 0.0:
        gs = 0.0
        for j in range(p + 1):
            gs += R[ROW_G, j] * R[ROW_SIN, p - j]
    else:
        gs = R[ROW_SIN, p]
    return -(hc + side / psi * gs)


@njit(cache=True)
def _force_rows(R, side, par, order, w_orders):
    """The factor rows of the forces' series (``force_series``): Theta'' (orders 0..p), Theta' (0..p)
    and Theta'^2 to order ``w_orders`` - 1. Theta'' is known from Theta's series to order p - 1; its
    order p comes from the equation, as ``series`` would have computed it one order further."""
    p = order
    for k in range(p):
        R[ROW_DDTHETA, k] = (k + 1.0) * (k + 2.0) * R[ROW_THETA, k + 2]
    R[ROW_DDTHETA, p] = _ddtheta_at_order(R, side, par, p)
    for k in range(p + 1):
        R[ROW_DTHETA, k] = (k + 1.0) * R[ROW_THETA, k + 1]
    for k in range(w_orders):
        R[ROW_W, k] = _cauchy(R, ROW_DTHETA, ROW_DTHETA, k)


@njit(cache=True)
def _forces_of_order(g_k, h_k, side, psi, sd, wc, cd, ws):
    """(N_k, F_k) from the order-k forcing terms and the four products' order-k sums (``_force_order``)."""
    q = 0.75 * psi * psi
    normal = g_k + 0.75 * side * psi * sd - q * wc
    friction = psi * (h_k + 0.75 * cd) + side * q * ws
    return normal, friction


@njit(cache=True)
def _force_order(R, side, par, k):
    """(N_k, F_k): the k-th coefficients of the forces' series in tau (``force_series``), from the
    factor rows ``_force_rows`` wrote."""
    psi = par[I_PSI]
    g_k = R[ROW_G, k] if par[I_A_V] != 0.0 else (1.0 if k == 0 else 0.0)
    h_k = R[ROW_H, k] if par[I_A_H] != 0.0 else 0.0
    # the four products of order k in one loop: four independent sums the processor overlaps,
    # each summed in the order of ``_cauchy`` (j = 0..k), so the bits are those of four calls
    sd = 0.0
    wc = 0.0
    cd = 0.0
    ws = 0.0
    for j in range(k + 1):
        sd += R[ROW_SIN, j] * R[ROW_DDTHETA, k - j]
        wc += R[ROW_W, j] * R[ROW_COS, k - j]
        cd += R[ROW_COS, j] * R[ROW_DDTHETA, k - j]
        ws += R[ROW_W, j] * R[ROW_SIN, k - j]
    return _forces_of_order(g_k, h_k, side, psi, sd, wc, cd, ws)


@njit(cache=True)
def force_series(R, side, par, order, h, force_poly):
    """The normal and friction forces per unit weight (docs/model.md §5) over the last step, as
    polynomials in x = t/h (rows 0 and 1 of ``force_poly``, to order ``order``), from the
    series ``series`` built.

    The forces of §5 hold the products H C and G S that make up the equation of motion,
    Theta'' = -H C - s G S / psi; with Theta'' substituted they read
    N = G + 3/4 s psi S Theta'' - 3/4 psi^2 Theta'^2 C and F = psi H + 3/4 psi C Theta'' + 3/4 s psi^2 Theta'^2 S,
    in which the forcing enters linearly: five Cauchy products (Theta'^2, then S Theta'', C Theta'',
    Theta'^2 C, Theta'^2 S) whatever the forcing, where the forces as written take seven with one
    forcing component and nine with both (BENCHMARKS.md, "The contact scan"). In exact arithmetic both
    are the same polynomial (the series satisfies the equation order by order); in floating point they
    differ by a few units of 2^-52. Where the forces are read this way: ``contact.scan_step`` with
    ``FROM_FORCE_SERIES``, instead of a force evaluation, with its sine and cosine, at every point a
    scan of the step reads; ``force_series_low`` computes its low orders, to the same bits, without
    the rest."""
    m = order + 1  # S, C and Theta' are known to the order of the step
    _force_rows(R, side, par, order, m)
    power = 1.0
    for k in range(m):
        normal, friction = _force_order(R, side, par, k)
        force_poly[0, k] = normal * power
        force_poly[1, k] = friction * power
        power *= h


@njit(cache=True)
def force_series_low(R, side, par, order, h, x_bound, low):
    """The forces' series to order K = ``low.shape[1]`` - 1 alone, and a bound on the rest, so that a
    step can be screened without building the series (``contact.low_orders_clear_step``).

    Writes into rows 0 and 1 of ``low`` the coefficients 0..K of N and F in x = t/h that
    ``force_series`` writes, to the bit (the factor rows as ``_force_rows`` writes them, the sums of
    ``_force_order`` in its order, the same powers of h). Returns (tail_n, tail_f, size_n, size_f): for
    every |x| <= ``x_bound``, the sum over the orders k > K of |c_k| |x|^k of ``force_series``'
    coefficients of N (F), as rounded, is at most tail_n (tail_f), and sum_k |c_k| |x|^k over all
    orders at most size_n (size_f).

    Each force is a sum of multiples of a forcing row (G, H) and of Cauchy products u v of the
    factor rows (S Theta'', W C for N; C Theta'', W S for F; W = Theta'^2 itself the product
    Theta' Theta'). With r = h x_bound and U = sum_i |u_i| r^i, V = sum_j |v_j| r^j, the orders above
    K of a product weigh at most sum_{i+j>K} |u_i||v_j| r^(i+j) = U V - sum_{i+j<=K} |u_i||v_j| r^(i+j);
    for W C and W S, U is W's own low orders plus the same bound of W's rest. The rounding of the
    series' sums makes |c_k| exceed these sums by a relative (2 order + 10) 2^-53 at most, and these
    sums are rounded themselves (relative 4 (order + 2) 2^-53, the subtraction an absolute 2^-53 U V):
    each bound is widened by TAIL_SLACK (1e-12) of its size, over 50 times what that needs at order 30.

    Written as two passes over the rows: the factor rows and their absolute sums over all orders,
    then the low orders with their low pairs, each product's order k in one loop over j."""
    K = low.shape[1] - 1
    psi = par[I_PSI]
    has_h = par[I_A_H] != 0.0
    has_g = par[I_A_V] != 0.0
    p = order
    r = h * x_bound
    # Theta'' at order p from the equation (``_force_rows``), then the factor rows Theta'' and Theta'
    # with the absolute sums over the step of every row the products multiply, the forcing's split at K
    R[ROW_DDTHETA, p] = _ddtheta_at_order(R, side, par, p)
    a_s = 0.0
    a_c = 0.0
    a_dd = 0.0
    a_d = 0.0
    g_low = 0.0
    h_low = 0.0
    g_rest = 0.0
    h_rest = 0.0
    r_power = 1.0
    for k in range(p + 1):
        if k < p:
            R[ROW_DDTHETA, k] = (k + 1.0) * (k + 2.0) * R[ROW_THETA, k + 2]
        R[ROW_DTHETA, k] = (k + 1.0) * R[ROW_THETA, k + 1]
        a_s += abs(R[ROW_SIN, k]) * r_power
        a_c += abs(R[ROW_COS, k]) * r_power
        a_dd += abs(R[ROW_DDTHETA, k]) * r_power
        a_d += abs(R[ROW_DTHETA, k]) * r_power
        if k <= K:
            g_low += abs(R[ROW_G, k]) * r_power
            h_low += abs(R[ROW_H, k]) * r_power
        else:
            g_rest += abs(R[ROW_G, k]) * r_power
            h_rest += abs(R[ROW_H, k]) * r_power
        r_power *= r
    if not has_g:
        g_low, g_rest = 1.0, 0.0
    if not has_h:
        h_low, h_rest = 0.0, 0.0
    # the low orders, exactly as force_series computes them, and the low pairs of each product
    low_sd = 0.0
    low_wc = 0.0
    low_cd = 0.0
    low_ws = 0.0
    low_dd = 0.0
    w_low = 0.0
    power = 1.0
    r_power = 1.0
    for k in range(K + 1):
        w = 0.0          # W's order k, summed as ``_cauchy`` sums it
        pairs_dd = 0.0
        for j in range(k + 1):
            u = R[ROW_DTHETA, j] * R[ROW_DTHETA, k - j]
            w += u
            pairs_dd += abs(u)
        R[ROW_W, k] = w
        sd = 0.0
        wc = 0.0
        cd = 0.0
        ws = 0.0
        pairs_sd = 0.0
        pairs_wc = 0.0
        pairs_cd = 0.0
        pairs_ws = 0.0
        for j in range(k + 1):
            u_sd = R[ROW_SIN, j] * R[ROW_DDTHETA, k - j]
            u_wc = R[ROW_W, j] * R[ROW_COS, k - j]
            u_cd = R[ROW_COS, j] * R[ROW_DDTHETA, k - j]
            u_ws = R[ROW_W, j] * R[ROW_SIN, k - j]
            sd += u_sd
            wc += u_wc
            cd += u_cd
            ws += u_ws
            pairs_sd += abs(u_sd)
            pairs_wc += abs(u_wc)
            pairs_cd += abs(u_cd)
            pairs_ws += abs(u_ws)
        g_k = R[ROW_G, k] if has_g else (1.0 if k == 0 else 0.0)
        h_k = R[ROW_H, k] if has_h else 0.0
        normal, friction = _forces_of_order(g_k, h_k, side, psi, sd, wc, cd, ws)
        low[0, k] = normal * power
        low[1, k] = friction * power
        power *= h
        low_sd += pairs_sd * r_power
        low_wc += pairs_wc * r_power
        low_cd += pairs_cd * r_power
        low_ws += pairs_ws * r_power
        low_dd += pairs_dd * r_power
        w_low += abs(w) * r_power
        r_power *= r
    g_all = g_low + g_rest
    h_all = h_low + h_rest
    a_w = w_low + max(0.0, a_d * a_d - low_dd)
    q = 0.75 * psi * psi
    all_sd = a_s * a_dd
    all_wc = a_w * a_c
    all_cd = a_c * a_dd
    all_ws = a_w * a_s
    size_n = g_all + 0.75 * psi * all_sd + q * all_wc
    size_f = psi * (h_all + 0.75 * all_cd) + q * all_ws
    tail_n = g_rest + 0.75 * psi * max(0.0, all_sd - low_sd) + q * max(0.0, all_wc - low_wc)
    tail_f = psi * (h_rest + 0.75 * max(0.0, all_cd - low_cd)) + q * max(0.0, all_ws - low_ws)
    slack = 1.0 + TAIL_SLACK
    return (tail_n + TAIL_SLACK * size_n, tail_f + TAIL_SLACK * size_f, size_n * slack, size_f * slack)
