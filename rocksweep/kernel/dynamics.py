"""Right-hand side, tangent slope, contact forces and the uplift condition (docs/model.md §2, §4-6).

Pure numba. Every quantity is nondimensional: ``theta`` is Theta = theta/psi, time is tau = p t,
accelerations are in units of psi p^2 (the scaling of docs/model.md §1).

The parameter vector ``par`` (float64, length ``N_PAR``) is laid out by the ``I_*`` indices below;
``rocksweep.simulate`` builds it. ``side`` is the pivot: +1.0 on the right corner (Theta > 0),
-1.0 on the left. Within one rocking segment the side is held fixed, so that a Runge-Kutta step
that overshoots Theta = 0 evaluates the smooth continuation of that side's equation and the
impact can be located on its dense output.
"""
import math

from numba import njit

I_A_H, I_A_V, I_OMEGA_H, I_OMEGA_V, I_PHI_H, I_PHI_V, I_PSI, I_E, I_IN_PHASE = range(9)
N_PAR = 9  # I_IN_PHASE: 1.0 when Omega_v = Omega_h and Phi_v = Phi_h (one sine serves both)
# auxiliary outputs of ``rhs`` after the n derivatives
AUX_SIN_PHI, AUX_COS_PHI, AUX_HORIZONTAL, AUX_GRAVITY = range(4)
N_AUX = 4


@njit(cache=True)
def excitation(tau, par):
    """Return (A_h sin(Omega_h tau + Phi_h), 1 + A_v psi sin(Omega_v tau + Phi_v)).

    The first is the horizontal base acceleration in units of psi g, the second the effective
    gravity (1 + a_v/g). A zero amplitude costs no sine, and in-phase excitation at one frequency
    (the paper's) costs one: a cell pays only for the terms it has.
    """
    a_h = par[I_A_H]
    a_v = par[I_A_V]
    if par[I_IN_PHASE] != 0.0:
        wave = math.sin(par[I_OMEGA_H] * tau + par[I_PHI_H])
        return a_h * wave, 1.0 + a_v * par[I_PSI] * wave
    horizontal = a_h * math.sin(par[I_OMEGA_H] * tau + par[I_PHI_H]) if a_h != 0.0 else 0.0
    if a_v != 0.0:
        gravity = 1.0 + a_v * par[I_PSI] * math.sin(par[I_OMEGA_V] * tau + par[I_PHI_V])
    else:
        gravity = 1.0
    return horizontal, gravity


@njit(cache=True)
def acceleration(tau, theta, side, par):
    """Theta'' on pivot ``side`` (docs/model.md §2), the exact nonlinear equation."""
    horizontal, gravity = excitation(tau, par)
    psi = par[I_PSI]
    phi = psi * (1.0 - side * theta)
    return -horizontal * math.cos(phi) - side * gravity * math.sin(phi) / psi


@njit(cache=True)
def rhs(tau, y, side, par, n, out, row):
    """First-order system: y = (Theta, Theta'[, dTheta, dTheta']) -> out[row].

    With ``n == 4`` the tangent dynamics dx' = J dx is appended, J = [[0, 1], [dTheta''/dTheta, 0]].
    The slope reuses the sine and cosine of the state equation, so the exponent costs a few
    multiplications per stage. Writing into a row of a 2-D array (not a view of it) spares a
    reference count per stage. If ``out`` has N_AUX more columns, sin(phi), cos(phi) and the two
    excitation terms are stored there (see ``forces_from_terms``).
    """
    horizontal, gravity = excitation(tau, par)
    psi = par[I_PSI]
    phi = psi * (1.0 - side * y[0])
    sin_phi = math.sin(phi)
    cos_phi = math.cos(phi)
    out[row, 0] = y[1]
    out[row, 1] = -horizontal * cos_phi - side * gravity * sin_phi / psi
    if n == 4:
        out[row, 2] = y[3]
        out[row, 3] = (gravity * cos_phi - side * psi * horizontal * sin_phi) * y[2]
    if out.shape[1] >= n + N_AUX:
        # kept for the contact forces at the step's end, which then cost no trigonometry
        out[row, n + AUX_SIN_PHI] = sin_phi
        out[row, n + AUX_COS_PHI] = cos_phi
        out[row, n + AUX_HORIZONTAL] = horizontal
        out[row, n + AUX_GRAVITY] = gravity


@njit(cache=True)
def contact_forces(tau, theta, dtheta, side, par):
    """Normal and friction force on the pivot per unit weight, N/(M g) and F/(M g) (docs/model.md §5)."""
    horizontal, gravity = excitation(tau, par)
    psi = par[I_PSI]
    phi = psi * (1.0 - side * theta)
    return forces_from_terms(math.sin(phi), math.cos(phi), horizontal, gravity, dtheta, side, psi)


@njit(cache=True)
def contact_forces_and_trig(tau, theta, dtheta, side, par):
    """``contact_forces``, to the bit, with the sines and cosines it is made of: (N, F, sin and cos of
    Omega_h tau + Phi_h, sin and cos of phi). The forcing's pair is NaN when A_h = 0 and the
    excitation is not in phase (its sine is then not computed). A Taylor step's end is the next
    step's start: ``taylor.offer_trigonometry`` hands these to its series."""
    a_h = par[I_A_H]
    a_v = par[I_A_V]
    psi = par[I_PSI]
    sin_h = math.nan
    cos_h = math.nan
    # the terms as ``excitation`` forms them
    if par[I_IN_PHASE] != 0.0:
        angle = par[I_OMEGA_H] * tau + par[I_PHI_H]
        sin_h = math.sin(angle)
        cos_h = math.cos(angle)
        horizontal = a_h * sin_h
        gravity = 1.0 + a_v * psi * sin_h
    else:
        if a_h != 0.0:
            angle = par[I_OMEGA_H] * tau + par[I_PHI_H]
            sin_h = math.sin(angle)
            cos_h = math.cos(angle)
            horizontal = a_h * sin_h
        else:
            horizontal = 0.0
        if a_v != 0.0:
            gravity = 1.0 + a_v * psi * math.sin(par[I_OMEGA_V] * tau + par[I_PHI_V])
        else:
            gravity = 1.0
    phi = psi * (1.0 - side * theta)
    sin_phi = math.sin(phi)
    cos_phi = math.cos(phi)
    normal, friction = forces_from_terms(sin_phi, cos_phi, horizontal, gravity, dtheta, side, psi)
    return normal, friction, sin_h, cos_h, sin_phi, cos_phi


@njit(cache=True)
def forces_from_terms(sin_phi, cos_phi, horizontal, gravity, dtheta, side, psi):
    """``contact_forces`` from the terms ``rhs`` already computed at the same state."""
    w2 = psi * psi * dtheta * dtheta
    normal = (gravity * (1.0 - 0.75 * sin_phi * sin_phi)
              - 0.75 * side * psi * horizontal * sin_phi * cos_phi
              - 0.75 * w2 * cos_phi)
    friction = (psi * horizontal * (1.0 - 0.75 * cos_phi * cos_phi)
                - 0.75 * side * gravity * sin_phi * cos_phi
                + 0.75 * side * w2 * sin_phi)
    return normal, friction


@njit(cache=True)
def rest_forces(tau, par):
    """N/(M g) and F/(M g) of the block at rest: 1 + a_v/g and a_h/g."""
    horizontal, gravity = excitation(tau, par)
    return gravity, par[I_PSI] * horizontal


@njit(cache=True)
def uplift_drive(tau, side, par):
    """side * Theta''(Theta = 0) on ``side``: the block at rest starts rocking there when > 0."""
    return side * acceleration(tau, 0.0, side, par)


@njit(cache=True)
def uplift_drive_rate(tau, side, par):
    """d/dtau of ``uplift_drive`` (analytic), used to find its maxima between grid points."""
    psi = par[I_PSI]
    rate = 0.0
    a_h = par[I_A_H]
    if a_h != 0.0:
        rate -= side * a_h * par[I_OMEGA_H] * math.cos(par[I_OMEGA_H] * tau + par[I_PHI_H]) * math.cos(psi)
    a_v = par[I_A_V]
    if a_v != 0.0:
        rate -= a_v * psi * par[I_OMEGA_V] * math.cos(par[I_OMEGA_V] * tau + par[I_PHI_V]) * math.sin(psi) / psi
    return rate
