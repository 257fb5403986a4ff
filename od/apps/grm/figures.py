"""The GRM study's figures (PNG): truth orbits, RTN differences (Figs. 3.1-3.3), SST (Figs. 3.4-3.11),
degree-error variances of the gravity recovery.

The study plots five points per orbit (its §3.5 warns that the sinusoids in its graphs come
from that sampling); each figure here shows the full-rate series in light grey beneath the
five-per-orbit samples.
"""
from __future__ import annotations

import re

import numpy as np

from ..study.figures import pyplot, save_figure

DAY = 86400.0


def five_per_orbit(job, t):
    """Indices of the samples five times per revolution (the study's plotting rate)."""
    period = 2 * np.pi / job.satellites[0].reference[8]
    step = period / 5.0
    k = np.round(np.arange(0.0, t[-1] + 1e-9, step) / (t[1] - t[0])).astype(int)
    return k[k < t.size]


FULL_RATE = "every integration step (full rate)"


def series(ax, job, t, y, label=None, color="C0"):
    """Full rate (grey, thinned to at most 200,000 points) and five per orbit (colour), both labelled
    (the grey once per axis) so that a legend tells the two apart."""
    thin = max(1, t.size // 200_000)
    grey = None if any(ln.get_label() == FULL_RATE for ln in ax.get_lines()) else FULL_RATE
    ax.plot(t[::thin] / DAY, y[::thin], color="0.8", lw=0.3, label=grey)
    k = five_per_orbit(job, t)
    ax.plot(t[k] / DAY, y[k], color=color, lw=0.8,
            label=f"{label}, five samples per orbit (the study's sampling)" if label else
            "five samples per orbit (the study's sampling)")


def truth_figures(job, trajs, deviations, folder):
    """The deviation of each truth orbit from its Table 2.3 Encke reference (``deviations``: radial,
    along-track, cross-track in the reference's frame [m], one array per satellite) and the separation
    of the pair."""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t = trajs[0].t
    for k, dev in enumerate(deviations):
        d = dev / 1e3
        series(axes[0], job, t, d[:, 0], job.satellites[k].name, f"C{k}")
        series(axes[1], job, t, d[:, 1], job.satellites[k].name, f"C{k}")
    axes[0].set_ylabel("radial from reference [km]")
    axes[1].set_ylabel("along-track from reference [km]")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].legend(loc="upper left", fontsize=8)
    d = np.linalg.norm(trajs[0].x[:, :3] - trajs[1].x[:, :3], axis=1) / 1e3
    series(axes[2], job, t, d)
    axes[2].legend(loc="upper left", fontsize=8)
    axes[2].set_ylabel("separation [km]")
    axes[2].set_xlabel("time [days]")
    fig.suptitle(f"GRM truth orbits, {job.truth.gravity} {job.truth.degree}x{job.truth.degree}"
                 f"{' (synthetic above the file)' if job.truth.synthetic else ''}, from the Table 2.3 references")
    save_figure(fig, folder / "truth_orbits.png")
    plt.close(fig)


def rtn_plots(job, folder):
    """Figs. 3.1-3.3: radial, along-track and cross-track true minus nominal for both satellites, with
    the mission requirement; and satellite 1's fit without the resonant terms."""
    from .job import MISSION
    plt = pyplot()
    names = [s.name for s in job.satellites]
    d = [np.load(folder / f"{n}_rtn.npy") for n in names]
    t = np.arange(d[0].shape[0]) * job.step
    for i, (comp, fname) in enumerate((("radial", "fig3_1_radial"), ("along", "fig3_2_along"), ("cross", "fig3_3_cross"))):
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for k, ax in enumerate(axes):
            series(ax, job, t, d[k][:, i], names[k], f"C{k}")
            for s in (-1, 1):
                ax.axhline(s * MISSION[comp], color="r", ls="--", lw=0.7)
            ax.set_ylabel(f"{comp} difference [m]")
            ax.legend(loc="upper right")
        axes[1].set_xlabel("time [days]")
        fig.suptitle(f"True minus nominal orbit, {comp} (Fig. 3.{i + 1}); dashed: mission requirement")
        save_figure(fig, folder / f"{fname}.png")
        plt.close(fig)
    p = folder / f"{names[0]}_no_resonant_rtn.npy"
    if p.exists():
        dn = np.load(p)
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for i, comp in enumerate(("radial", "along", "cross")):
            series(axes[i], job, t, dn[:, i], "without resonant terms", "C3")
            series(axes[i], job, t, d[0][:, i], "with resonant terms", "C0")
            for s in (-1, 1):
                axes[i].axhline(s * MISSION[comp], color="r", ls="--", lw=0.7)
            axes[i].set_ylabel(f"{comp} [m]")
        axes[0].legend(loc="upper right")
        axes[2].set_xlabel("time [days]")
        fig.suptitle(f"{names[0]}: true minus nominal with and without the resonant coefficients")
        save_figure(fig, folder / "rtn_without_resonant.png")
        plt.close(fig)


def _unit(label: str) -> str:
    """The unit of a panel titled "quantity [unit] (figure)", as its axis label."""
    m = re.search(r"\[([^\]]+)\]", label)
    return f"[{m.group(1)}]" if m else label


def sst_plots(job, s, folder):
    """Figs. 3.4-3.8 (range-rate, one-way rates, time of flight, average, difference) and 3.9-3.11
    (one-way minus instantaneous, instantaneous minus average, nominal minus true)."""
    plt = pyplot()
    t = s["t"]
    fig, axes = plt.subplots(4, 2, figsize=(12, 10), sharex=True)
    panels = [(s["inst"], "instantaneous range-rate [m/s] (3.4)"), (s["rate_A"], "one-way, received by 1 [m/s] (3.5a)"),
              (s["rate_B"], "one-way, received by 2 [m/s] (3.5b)"), ((s["tof_A"] - 1e-3) * 1e6, "TOF - 1 ms, by 1 [us] (3.6a)"),
              ((s["tof_B"] - 1e-3) * 1e6, "TOF - 1 ms, by 2 [us] (3.6b)"), (s["rate"], "average of both [m/s] (3.7)"),
              ((s["rate_A"] - s["rate_B"]) * 1e6, "rate 1 - rate 2 [um/s] (3.8)"), (s["range"] / 1e3, "range [km]")]
    for ax, (y, lab) in zip(axes.ravel(), panels):
        series(ax, job, t, y)
        ax.set_title(lab, fontsize=9)
        ax.set_ylabel(_unit(lab))
    for ax in axes[-1]:
        ax.set_xlabel("time [days]")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    save_figure(fig, folder / "fig3_4_to_3_8.png")
    plt.close(fig)
    n = 5 if "nominal_rate_A" in s else 3
    fig, axes = plt.subplots(n, 1, figsize=(10, 2.2 * n), sharex=True)
    panels = [((s["rate_A"] - s["inst"]) * 1e3, "one-way 1 - instantaneous [mm/s] (3.9a)"),
              ((s["rate_B"] - s["inst"]) * 1e3, "one-way 2 - instantaneous [mm/s] (3.9b)"),
              ((s["inst"] - s["rate"]) * 1e3, "instantaneous - average [mm/s] (3.10)")]
    if n == 5:
        panels += [((s["nominal_rate_A"] - s["rate_A"]) * 1e3, "nominal - true, received by 1 [mm/s] (3.11a)"),
                   ((s["nominal_rate_B"] - s["rate_B"]) * 1e3, "nominal - true, received by 2 [mm/s] (3.11b)")]
    for ax, (y, lab) in zip(np.atleast_1d(axes), panels):
        series(ax, job, t, y)
        ax.set_title(lab, fontsize=9)
        ax.set_ylabel(_unit(lab))
    np.atleast_1d(axes)[-1].set_xlabel("time [days]")
    fig.legend(*np.atleast_1d(axes)[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=8)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    save_figure(fig, folder / "fig3_9_to_3_11.png")
    plt.close(fig)


def degree_plot(job, rec, nom, path, label=""):
    plt = pyplot()
    n = np.array(sorted(int(k) for k in rec))
    keys = {int(k): k for k in rec}
    # lines only within runs of consecutive estimated degrees: none is drawn across degrees not estimated
    runs = np.split(n, np.nonzero(np.diff(n) > 1)[0] + 1)
    fig, ax = plt.subplots(figsize=(8, 5))
    curves = [("signal", rec, "k-", "truth signal"), ("error", nom, "C3o-", "nominal field error"),
              ("error", rec, "C0o-", "recovered field error")]
    if "formal" in rec[keys[n[0]]]:
        curves.append(("formal", rec, "C0--", "formal sigma"))
    for field, table, style, lab in curves:
        for j, run in enumerate(runs):
            ax.semilogy(run, [table[keys[k]][field] for k in run], style, ms=3, label=lab if j == 0 else None)
    ax.set_xlabel("degree n (estimated degrees only) [-]")
    ax.set_ylabel("sqrt(sum_m dC^2 + dS^2) of the normalised coefficients [-]")
    ax.set_title(f"Gravity recovery from SST range-rates: degree errors ({label} truth)")
    ax.legend()
    save_figure(fig, path)
    plt.close(fig)
