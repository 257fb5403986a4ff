"""Figures of a GPS fit: the code and phase residuals, the orbits minus the reference in R, T, N,
and the estimated empirical accelerations."""
from __future__ import annotations

import numpy as np

from models.forces import EmpiricalAcceleration

from ...study.figures import pyplot, save_figure

__all__ = ["gps_figures"]


def _residuals(plt, folder, fit):
    m = fit.problem.measurements
    res = np.asarray(fit.solution.postfit)
    ed = np.asarray(fit.solution.edited, bool) if fit.solution.edited is not None else np.zeros(len(m), bool)
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for ax, kind, unit, scale in ((axes[0], "gps_code", "m", 1.0), (axes[1], "gps_phase", "cm", 100.0)):
        k = (m.kind == kind) & ~ed
        ax.plot(m.t[k] / 3600.0, res[k] * scale, ".", ms=1.5, label=f"{kind.replace('gps_', '')} (used)")
        ke = (m.kind == kind) & ed
        if ke.any():
            ax.plot(m.t[ke] / 3600.0, res[ke] * scale, "x", color="0.5", ms=2, label="edited")
        ax.set_ylabel(f"residual [{unit}]")
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_title("Ionosphere-free code and phase post-fit residuals (all satellites)")
    axes[1].set_xlabel(f"time from {m.epoch.iso('GPS', 0)} GPS [h]")
    lim = np.nanpercentile(np.abs(res[(m.kind == 'gps_phase') & ~ed]), 99.5) * 100 * 1.5 if np.any(~ed) else 10
    axes[1].set_ylim(-lim, lim)
    fig.tight_layout()
    save_figure(fig, folder / "residuals.png")
    plt.close(fig)


def _reference(plt, folder, cmp_, epoch):
    fig, axes = plt.subplots(3, 1, figsize=(11, 7), sharex=True)
    for label, (t, rtn) in cmp_.items():
        for i, ax in enumerate(axes):
            ax.plot(t / 3600.0, rtn[:, i] * 100, lw=0.8 if label == "reduced-dynamic" else 0.4,
                    alpha=1.0 if label == "reduced-dynamic" else 0.6, label=label)
    for ax, name in zip(axes, ("radial", "along-track", "cross-track")):
        ax.set_ylabel(f"{name} [cm]")
    t, rtn = cmp_["reduced-dynamic"]
    lim = max(5.0, 4.0 * float(np.max(np.sqrt(np.mean(rtn ** 2, axis=0)))) * 100)
    for ax in axes:
        ax.set_ylim(-lim, lim)
    axes[0].legend(fontsize=8, loc="upper right")
    axes[0].set_title("Orbit minus the CODE reference orbit")
    axes[2].set_xlabel(f"time from {epoch.iso('GPS', 0)} GPS [h]")
    fig.tight_layout()
    save_figure(fig, folder / "reference_rtn.png")
    plt.close(fig)


def _empirical(plt, folder, fit):
    """The piecewise empirical accelerations the batch estimated (the EKF+RTS carries none: its process
    noise stands for them, so it draws no such figure)."""
    emp = next((c for c in fit.problem.model.components if isinstance(c, EmpiricalAcceleration)), None)
    if emp is None:
        return
    fig, ax = plt.subplots(figsize=(11, 4))
    vals = {p.name: p.value for p in emp.parameters}
    t = np.array([a for a, _ in emp.intervals] + [emp.intervals[-1][1]]) / 3600.0
    for axis in "RTN":
        v = np.array([vals[f"emp[{k}].{axis}"] for k in range(len(emp.intervals))]) * 1e9
        ax.step(t, np.append(v, v[-1]), where="post", label=axis)
    ax.set_xlim(0, float(fit.problem.t_end) / 3600.0)
    ax.set_xlabel(f"time from {fit.inputs.obs.epoch.iso('GPS', 0)} GPS [h]")
    ax.set_ylabel("acceleration [nm/s^2]")
    ax.set_title("Estimated piecewise-constant empirical accelerations (RTN)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, folder / "empirical.png")
    plt.close(fig)


def gps_figures(folder, fit, cmp_):
    plt = pyplot()
    _residuals(plt, folder, fit)
    if cmp_ is not None:
        _reference(plt, folder, cmp_, fit.inputs.obs.epoch)
    _empirical(plt, folder, fit)
