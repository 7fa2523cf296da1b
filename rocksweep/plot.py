"""Figures of one cell, as the paper draws them: time history, power spectral density, Poincare map.

matplotlib is imported here only, with the Agg backend, so that nothing else needs a display.
"""
from __future__ import annotations

import numpy as np

from rocksweep.cell import Response
from rocksweep.indicators import theta_psd


def plot_cell(response: Response, path: str, transient: float) -> None:
    """Three panels: (a) time history, (b) power spectral density, (c) Poincare map after ``transient``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = response.parameters
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ax = axes[0]
    ax.plot(response.t_eval, response.theta, lw=0.5, color="k")
    ax.set_xlabel(r"$\tau$")
    ax.set_ylabel(r"$\Theta$")
    ax.set_title("(a) time history")
    ax = axes[1]
    finite = np.isfinite(response.theta) & (response.t_eval >= transient)
    if finite.sum() >= 16:
        omega, psd = theta_psd(response.t_eval, response.theta, t_from=transient)
        positive = psd > 0
        ax.semilogy(omega[positive], psd[positive], lw=0.7, color="k")
        ax.axvline(p["Omega"], color="tab:red", lw=0.6, ls=":", label=r"$\Omega$")
        ax.legend(loc="upper right")
    ax.set_xlabel(r"$\omega / p$")
    ax.set_ylabel("PSD of $\\Theta$")
    ax.set_title(f"(b) power spectrum, $\\tau \\geq {transient:g}$")
    ax = axes[2]
    ax.plot(response.strobe_theta, response.strobe_dtheta, ".", ms=2.5, color="k")
    ax.set_xlabel(r"$\Theta$")
    ax.set_ylabel(r"$\Theta'$")
    ax.set_title(f"(c) Poincare map, {np.isfinite(response.strobe_theta).sum()} points")
    fig.suptitle(f"$A_h$={p['A_h']:g}, $A_v$={p['A_v']:g}, e={p['e']:.4g}, $\\Omega_h$={p['Omega']:g}, "
                 f"$\\Omega_v$={p['Omega_v']:g}, $\\Theta_0$={p['theta0']:g}  —  {response.state}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
