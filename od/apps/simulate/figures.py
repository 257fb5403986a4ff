"""Figures of ``od simulate``: the pair's separation, the tracking geometry, a single orbit's height."""
from __future__ import annotations

import numpy as np

from models.frames import to_rtn

from ..study.figures import pyplot, save_figure

__all__ = ["plot_pair", "plot_tracking", "plot_single"]


def plot_pair(path, t, a, b, names):
    """Along-track (arc) separation, and B's RTN position relative to A minus its initial value."""
    plt = pyplot()
    h = t / 3600.0
    ua = a[:, :3] / np.linalg.norm(a[:, :3], axis=1)[:, None]
    ub = b[:, :3] / np.linalg.norm(b[:, :3], axis=1)[:, None]
    arc = np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)) * np.linalg.norm(a[:, :3], axis=1) / 1e3
    rtn = to_rtn(a[:, :3], a[:, 3:6], b[:, :3] - a[:, :3])
    d_rtn = (rtn - rtn[0]) / 1e3
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(h, arc, color="k")
    ax[0].set_ylabel("along-track separation [km]")
    ax[0].set_title(f"{names[1]} relative to {names[0]}")
    ax[0].grid(alpha=0.3)
    for k, (lab, col) in enumerate((("radial", "tab:red"), ("along-track", "tab:blue"), ("cross-track", "tab:green"))):
        ax[1].plot(h, d_rtn[:, k], color=col, label=f"{lab} (initial {rtn[0, k] / 1e3:+.2f} km)")
    ax[1].set_ylabel("RTN difference - initial [km]")
    ax[1].set_xlabel("time since epoch [h]")
    ax[1].legend(loc="best")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_tracking(path, meas, duration):
    """GPS satellites tracked per epoch (one offset row of dots per satellite of the pair, so that
    neither hides the other) and SLR passes per station, coloured by satellite."""
    plt = pyplot()
    sats = list(dict.fromkeys(meas.sat))
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    offsets = np.linspace(-0.2, 0.2, len(sats)) if len(sats) > 1 else [0.0]
    stations = sorted(set(meas.select(kind="slr_range").other))
    for j, name in enumerate(sats):
        c = colours[j % len(colours)]
        code = meas.select(kind="gps_code", sat=name)
        if len(code):
            tt, cnt = np.unique(code.t, return_counts=True)
            ax[0].plot(tt / 3600.0, cnt + offsets[j], ".", ms=2, color=c, label=f"{name} (row offset {offsets[j]:+.1f})"
                       if len(sats) > 1 else name)
        slr = meas.select(kind="slr_range", sat=name)
        for k, st in enumerate(stations):
            ts = slr.select(other=st).t
            ax[1].plot(ts / 3600.0, np.full(ts.size, k + offsets[j]), "|", ms=6, color=c,
                       label=name if k == 0 else None)
    ax[1].set_yticks(range(len(stations)), stations)
    ax[0].set_ylabel("GPS satellites tracked [number]")
    ax[0].set_title("Tracking: GPS satellites in view and laser-ranging passes")
    ax[0].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, markerscale=4)
    ax[0].grid(alpha=0.3)
    ax[1].set_ylabel("SLR station")
    ax[1].set_xlabel("time since epoch [h]")
    ax[1].set_xlim(0, duration / 3600.0)
    if len(sats) > 1 and ax[1].get_legend_handles_labels()[0]:
        ax[1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_single(path, t, x, name):
    plt = pyplot()
    r = np.linalg.norm(x[:, :3], axis=1)
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t / 3600.0, (r - 6378137.0) / 1e3)
    ax.set_xlabel("time since epoch [h]")
    ax.set_ylabel("radius - 6378.137 km [km]")
    ax.set_title(name)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
