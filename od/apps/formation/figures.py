"""Figures of ``od formation``: relative motion after the separation (paper Fig. 2), the L-Da phase
plane of one cycle (Fig. 4, analytical and numerical), the TLE-based pointing errors (Fig. 5)."""
from __future__ import annotations

import math

import numpy as np

from ..study.figures import pyplot, save_figure
from .analytics import phase_plane

__all__ = ["formation_figures"]


def formation_figures(folder, sep, point, cycles=()):
    plt = pyplot()

    t = sep["t"]
    k = t <= 3 * sep["period"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    ax[0].plot(sep["rel_rtn"][k, 1] / 1e3, sep["rel_rtn"][k, 0] / 1e3)
    ax[0].set_xlabel("along-track [km]")
    ax[0].set_ylabel("radial [km]")
    ax[0].set_title("spacecraft 1 relative to 2, first three orbits")
    ax[0].grid(alpha=0.3)
    ax[1].plot(t / 86400.0, sep["arc"] / 1e3, label="separation after the upper stage")
    ax[1].axhline(220, color="r", lw=0.8, label="220 km target (where the drift is stopped)")
    ax[1].set_xlabel("time after separation [days]")
    ax[1].set_ylabel("along-track separation [km]")
    ax[1].set_title("drift to the nominal separation")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "separation.png")
    da, L, _ = phase_plane(1.56e-5, 2.35e-12, 6878e3, 0.0011, 100e3, 170e3)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(L / 1e3, da, label="analytical (eqs. 4-6, Table 2 inputs)")
    for case, cycle in cycles:
        Lc = np.interp(cycle["fit_t"], cycle["t"], cycle["L"])
        k = np.ones(Lc.size, bool)
        if math.isfinite(cycle["t_cyc_days"]):                    # one cycle, as in the paper's figure
            k = cycle["fit_t"] <= (cycle["t_cyc_days"] + 3.0) * 86400.0
        closed = "" if math.isfinite(cycle["t_cyc_days"]) else f", not closed in {cycle['t'][-1] / 86400:.0f} d"
        ax.plot(Lc[k] / 1e3, cycle["da"][k], ".", ms=3, label=f"numerical, 2002: {case['label']}{closed}")
    ax.legend(fontsize=8)
    ax.set_xlabel("separation L [km]")
    ax.set_ylabel("mean semi-major axis difference [m]")
    ax.set_title("L - Da phase plane of one cycle (Fig. 4)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "phase_plane.png")
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(point["t"] / 86400.0, point["pitch_error"] * 1e3, lw=0.6, label="pitch")
    ax.plot(point["t"] / 86400.0, point["yaw_error"] * 1e3, lw=0.6, label="yaw")
    ax.axhline(0.5, color="r", lw=0.8, label="+-0.5 mrad K-band pointing requirement")
    ax.axhline(-0.5, color="r", lw=0.8)
    ax.set_xlabel("time after the TLE epoch [days]")
    ax.set_ylabel("pointing error [mrad]")
    ax.set_title("TLE-based line-of-sight error, 300 km, 170 km apart")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, folder / "pointing_errors.png")
