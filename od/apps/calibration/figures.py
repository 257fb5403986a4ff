"""Figures of one calibration case: the along-track empirical accelerations without and with calibration
(seed 001 Fig. 4), the RTN orbit error around the burns (Figs. 5-6, against the truth), the SLR
residuals and the dv error of each method."""
from __future__ import annotations

import math

import numpy as np

from ..study.figures import pyplot, save_figure
from .results import MethodResult

__all__ = ["plot_empirical", "plot_orbit_error", "plot_slr", "plot_dv_errors"]


def plot_empirical(path, fits, marks):
    """Seed 001 Fig. 4: along-track empirical accelerations without (top) and with calibration."""
    plt = pyplot()
    fig, ax = plt.subplots(len(fits), 1, figsize=(9, 3 * len(fits)), sharex=True, squeeze=False)
    for a, (label, r) in zip(ax[:, 0], fits.items()):
        # the piecewise-constant accelerations as one line, broken between intervals
        xs, ys = [], []
        for (t0, t1), v in zip(r.extra["intervals"], r.extra["emp_T"]):
            xs += [t0 / 3600.0, t1 / 3600.0, np.nan]
            ys += [v * 1e9, v * 1e9, np.nan]
        a.plot(xs, ys, "b-", label="estimated empirical acceleration, per interval")
        for k, m in enumerate(marks):
            a.axvline(m / 3600.0, color="r", lw=0.8, label="burn" if k == 0 else None)
        a.legend(loc="upper right", fontsize=8)
        a.set_ylabel("along-track [nm/s^2]")
        a.set_title(label)
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def plot_orbit_error(path, fits, marks):
    """Seed 001 Figs. 5-6 (against the truth here): RTN orbit error of each fit, burns marked."""
    plt = pyplot()
    fig, ax = plt.subplots(len(fits), 1, figsize=(9, 3 * len(fits)), sharex=True, squeeze=False)
    for a, (label, r) in zip(ax[:, 0], fits.items()):
        for j, (lab, col) in enumerate((("radial", "tab:red"), ("along-track", "tab:blue"),
                                        ("cross-track", "tab:green"))):
            a.plot(r.extra["t"] / 3600.0, r.extra["d_rtn"][:, j] * 100, color=col, lw=0.8, label=lab)
        for m in marks:
            a.axvline(m / 3600.0, color="r", lw=0.8)
        a.set_ylabel("estimate - truth [cm]")
        a.set_title(label)
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="best")
    ax[-1, 0].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def plot_slr(path, fits, marks):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4))
    for (label, r), mk in zip(fits.items(), ("x", "o")):
        if "slr_t" in r.extra:
            ax.plot(r.extra["slr_t"] / 3600.0, r.extra["slr_res"] * 100, mk, ms=3,
                    label=f"{label} (RMS {r.slr['rms_all_m'] * 100:.1f} cm)")
    for m in marks:
        ax.axvline(m / 3600.0, color="r", lw=0.8)
    ax.set_yscale("symlog", linthresh=5)
    ax.set_ylabel("SLR residual [cm]")
    ax.set_xlabel("time since epoch [h]")
    ax.legend(loc="best")
    ax.set_title("SLR residuals of the calibrated and uncalibrated orbits (burns in red)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_dv_errors(path, results: dict):
    """The dv error of each method and burn, with its 1-sigma."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    names = [n for n, r in results.items() if r.burns]
    for k, name in enumerate(names):
        r: MethodResult = results[name]
        for j, b in enumerate(r.burns):
            if not math.isfinite(b.get("dv_cm_s", float("nan"))):
                continue
            sig = 100 * b["sigma_cm_s"] / b["true_dv_cm_s"]
            ax.errorbar(k + 0.1 * j, b["error_percent"], yerr=sig, fmt="o" if not b["degraded"] else "x",
                        color=f"C{j}", capsize=3, label=b["name"] if k == 0 else None)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(range(len(names)), names)
    ax.set_xlabel("calibration method")
    ax.set_ylabel("dv error against the truth [%]")
    ax.set_title("Calibrated dv minus the true dv, with 1-sigma")
    ax.grid(alpha=0.3)
    if names:
        ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, path)
