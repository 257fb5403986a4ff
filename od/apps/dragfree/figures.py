"""The PNG figures of ``od dragfree`` (seed 003 Figs. 4.8-4.28 and the adaptive switch and mission)."""
from __future__ import annotations

import math

import numpy as np

from models.atmosphere.jacchia import density_of
from models.files import save_figure

from ..study.figures import pyplot
from . import dynamics as D

COL = {c: i for i, c in enumerate(D.REC_COLUMNS)}


def density_band(job, heights_km=(150.0, 160.0, 170.0), n=181) -> dict:
    """Density against latitude on the proof mass's orbit plane at fixed heights (Figs. 4.8-4.9): at
    each latitude the plane's two crossings (ascending and descending, i.e. day and night), with
    each activity's space weather at its epoch.  Returns per activity the min and max at each height
    and the curves."""
    from .simulation import sun_table, weather_table
    out = {}
    node = math.atan2(job.r0[1], job.r0[0])             # the orbit plane holds r0 and the pole (polar orbit)
    for act in job.activities:
        u = sun_table(act, 0.0)[0, 1:]
        w = weather_table(act, 0.0)[0]
        dec = math.atan2(u[2], math.hypot(u[0], u[1]))
        j1, j2 = act.epoch.jd("UTC")
        lats = np.radians(np.linspace(-90.0, 90.0, n))
        curves = {}
        for h in heights_km:
            rows = []
            for ra in (node, node + math.pi):
                ha = ra - math.atan2(u[1], u[0])
                rows.append([density_of(j1 + j2, lat, h, dec, ha, w[1], w[2], w[3]) for lat in lats])
            curves[f"{h:g}"] = np.array(rows)
        c160 = curves.get("160", next(iter(curves.values())))
        out[act.name] = {"min_160km": float(c160.min()), "max_160km": float(c160.max()),
                         "f107": float(w[1]), "f107a": float(w[2]), "kp": float(w[3]),
                         "latitudes_deg": np.degrees(lats).tolist(),
                         "curves": {k: v.tolist() for k, v in curves.items()}}
    return out


def _cases_of(cases, activity, variant):
    return [(k, r) for k, r in cases.items() if r["results"]["activity"] == activity and r["results"]["variant"] == variant]


def all_figures(job, summary, cases, folder):
    """Every figure of ``od dragfree`` into ``folder``."""
    plt = pyplot()
    P = next(iter(cases.values()))["results"]["revolution_s"] if cases else 1.0
    _density_figure(plt, job, summary["density_band"], folder)
    for act in job.activities:
        sel = _cases_of(cases, act.name, "constant")
        if sel:
            for draw in (_along_figure, _radial_cross_figure, _phase_plane_figure, _drag_figure):
                draw(plt, job, act, sel, folder, P)
    _attitude_figure(plt, job, cases, folder)
    _adaptive_figure(plt, job, cases, folder, P)
    _law_off_figure(plt, cases, folder)
    if "mission" in summary:
        _mission_figure(plt, job, summary, folder)


def _along_figure(plt, job, act, sel, folder, P):
    """Along-track excursions over one orbit (Figs. 4.18-4.19)."""
    fig, axes = plt.subplots(len(sel), 1, figsize=(10, 2.4 * len(sel)), sharex=True, squeeze=False)
    for ax, (k, r) in zip(axes[:, 0], sel):
        st = r["steps"]
        one = st[:, 0] <= P
        ax.plot(st[one, 0] / 60.0, st[one, COL["x_t"]] * 1e3, lw=0.4, label="proof mass")
        ax.axhline(job.physical.x_max * 1e3, color="C3", lw=0.6, ls="--", label="x_max (deadband edge)")
        ax.axhline(job.physical.x_min * 1e3, color="C2", lw=0.6, ls="--", label="x_min (designed coast apex)")
        ax.set_ylabel("along [mm]")
        ax.legend(fontsize=6, loc="upper right")
        ax.set_title(f"{act.label}, {r['results']['fuel']} fuel ({r['results']['mass_kg']:.0f} kg)", fontsize=9)
    axes[-1, 0].set_xlabel("time [min]")
    fig.suptitle("Along-track proof mass excursions (Figs. 4.18/4.19)")
    fig.tight_layout()
    save_figure(fig, folder / f"along_excursions_{act.name}.png")
    plt.close(fig)


def _radial_cross_figure(plt, job, act, sel, folder, P):
    """Radial and cross-track excursions (Figs. 4.20-4.21)."""
    fig, axes = plt.subplots(len(sel), 1, figsize=(10, 2.4 * len(sel)), sharex=True, squeeze=False)
    for ax, (k, r) in zip(axes[:, 0], sel):
        st = r["steps"]
        ax.plot(st[:, 0] / 60.0, st[:, COL["x_r"]] * 1e3, lw=0.6, label="radial")
        ax.plot(st[:, 0] / 60.0, st[:, COL["x_n"]] * 1e3, lw=0.6, label="cross-track")
        ax.set_ylabel("[mm]")
        ax.set_title(f"{act.label}, {r['results']['fuel']} fuel", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time [min]")
    fig.suptitle("Radial and cross-track proof mass excursions (Figs. 4.20/4.21)")
    fig.tight_layout()
    save_figure(fig, folder / f"radial_cross_excursions_{act.name}.png")
    plt.close(fig)


def _phase_plane_figure(plt, job, act, sel, folder, P):
    """Along-track phase planes (Figs. 4.22-4.23)."""
    fig, axes = plt.subplots(1, len(sel), figsize=(4.2 * len(sel), 4), squeeze=False)
    for ax, (k, r) in zip(axes[0], sel):
        st = r["steps"]
        one = st[:, 0] <= P
        ax.plot(st[one, COL["x_t"]] * 1e3, st[one, COL["xd_t"]] * 1e3, lw=0.2, label="one orbit")
        ax.legend(fontsize=7)
        ax.set_xlabel("along-track x [mm]")
        ax.set_ylabel("x' [mm/s]")
        ax.set_title(f"{act.label}, {r['results']['fuel']}", fontsize=9)
    fig.suptitle("Along-track phase plane limit cycles (Figs. 4.22/4.23)")
    fig.tight_layout()
    save_figure(fig, folder / f"along_phase_plane_{act.name}.png")
    plt.close(fig)


def _drag_figure(plt, job, act, sel, folder, P):
    """Drag per unit mass along the trajectory (Figs. 4.10-4.15)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for k, r in sel:
        st = r["steps"]
        one = st[:, 0] <= P
        for ax, c in zip(axes, ("drag_r", "drag_t", "drag_n")):
            ax.plot(st[one, 0] / 60.0, st[one, COL[c]] * 1e6, lw=0.6, label=f"{r['results']['fuel']}")
    for ax, lab in zip(axes, ("radial", "along-track", "cross-track")):
        ax.set_ylabel(f"{lab} [um/s^2]")
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("time [min]")
    fig.suptitle(f"Drag per unit mass along the drag-free orbit, {act.label} (Figs. 4.10-4.15)")
    fig.tight_layout()
    save_figure(fig, folder / f"drag_{act.name}.png")
    plt.close(fig)


def _attitude_figure(plt, job, cases, folder):
    """The attitude-law figures of one case (high activity, 50 % fuel: Figs. 4.24-4.28)."""
    const = [k for k, r in cases.items() if r["results"]["variant"] == "constant"]
    key = next((k for k in const if cases[k]["results"]["activity"] == job.law_off["activity"]
                and cases[k]["results"]["fuel"] == job.law_off["fuel"]), const[0] if const else None)
    if key is None:
        return
    st = cases[key]["steps"]
    tm = st[:, 0] / 60.0
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    axes[0, 0].plot(tm, st[:, COL["xd_r"]] * 1e6, lw=0.5, label="radial")
    axes[0, 0].plot(tm, st[:, COL["xd_n"]] * 1e6, lw=0.5, label="cross-track")
    axes[0, 0].set_ylabel("relative velocity [um/s]")
    axes[0, 0].set_title("Radial and cross-track relative velocities (Fig. 4.24)", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].plot(tm, np.degrees(st[:, COL["alpha"]]), lw=0.5, label="pitch")
    ax2 = axes[0, 1].twinx()
    ax2.plot(tm, np.degrees(st[:, COL["beta"]]), lw=0.5, color="C1", label="yaw")
    axes[0, 1].set_ylabel("pitch [deg]")
    ax2.set_ylabel("yaw [deg]")
    axes[0, 1].set_title("Ball-centring pitch and yaw (Figs. 4.25-4.26)", fontsize=9)
    axes[0, 1].legend(axes[0, 1].get_lines() + ax2.get_lines(), ["pitch", "yaw"], fontsize=7)
    for ax in axes[0]:
        ax.set_xlabel("time [min]")
    axes[1, 0].plot(st[:, COL["x_r"]] * 1e3, st[:, COL["xd_r"]] * 1e6, lw=0.4)
    axes[1, 0].set_xlabel("radial x [mm]")
    axes[1, 0].set_ylabel("x' [um/s]")
    axes[1, 0].set_title("Radial phase plane (Fig. 4.27)", fontsize=9)
    axes[1, 1].plot(st[:, COL["x_n"]] * 1e3, st[:, COL["xd_n"]] * 1e6, lw=0.4)
    axes[1, 1].set_xlabel("cross-track x [mm]")
    axes[1, 1].set_ylabel("x' [um/s]")
    axes[1, 1].set_title("Cross-track phase plane (Fig. 4.28)", fontsize=9)
    fig.suptitle(f"Ball-centring attitude law: {key}")
    fig.tight_layout()
    save_figure(fig, folder / "attitude_law.png")
    plt.close(fig)


def _density_figure(plt, job, band, folder):
    fig, axes = plt.subplots(1, len(band), figsize=(6 * len(band), 5.0), squeeze=False)
    for ax, (name, b) in zip(axes[0], band.items()):
        lat = np.array(b["latitudes_deg"])
        for k, (h, c) in enumerate(b["curves"].items()):
            c = np.array(c) * 1e10
            ax.plot(lat, c[0], color=f"C{k}", lw=1, label=f"{h} km, orbit plane (one side)")
            ax.plot(lat, c[1], color=f"C{k}", lw=1, ls="--", label=f"{h} km, the other side")
        ax.set_xlabel("latitude [deg]")
        ax.set_ylabel("density [1e-10 kg/m^3]")
        ax.set_title(f"{name}: F10.7 {b['f107']:.0f}, 81-day {b['f107a']:.0f}, Kp {b['kp']:.1f} (Figs. 4.8/4.9)",
                     fontsize=9)
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)   # below: no curve hidden
    fig.tight_layout()
    save_figure(fig, folder / "density_latitude.png")
    plt.close(fig)


def _adaptive_figure(plt, job, cases, folder, P):
    pairs = []
    for k, r in cases.items():
        f = r["results"]
        if f["variant"] == "adaptive":
            base = k.replace("-adaptive", "-constant")
            if base in cases:
                pairs.append((cases[base], r))
    if not pairs:
        return
    fig, axes = plt.subplots(len(pairs), 2, figsize=(12, 2.3 * len(pairs)), squeeze=False)
    for row, (c, a) in zip(axes, pairs):
        for r, lab in ((c, "constant switch"), (a, "adaptive switch")):
            cy = r["cycles"]
            cy = cy[cy[:, 0] <= P]
            row[0].plot(cy[1:, 0] / 60.0, cy[1:, 1], ".", ms=2, label=lab)
            row[1].plot(cy[:, 0] / 60.0, cy[:, 7] * 1e3, ".", ms=2, label=lab)
        f = c["results"]
        row[0].set_ylabel("coast [s]")
        row[1].set_ylabel("coast apex [mm]")
        row[0].set_title(f"{f['activity']} {f['fuel']}: coast times", fontsize=8)
        row[1].set_title(f"{f['activity']} {f['fuel']}: coast apex (designed -0.5 mm)", fontsize=8)
        row[1].axhline(job.physical.x_min * 1e3, color="k", lw=0.5, ls="--")
        row[0].legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("time [min]")
    fig.suptitle("Adaptive turn-off switch against the constant one")
    fig.tight_layout()
    save_figure(fig, folder / "adaptive_switch.png")
    plt.close(fig)


def _law_off_figure(plt, cases, folder):
    off = [r for r in cases.values() if r["results"]["variant"] == "law-off"]
    if not off:
        return
    r = off[0]
    st = r["steps"]
    fig, ax = plt.subplots(figsize=(10, 3.5))
    ax.plot(st[:, 0] / 60.0, st[:, COL["x_r"]] * 1e3, lw=0.5, label="radial")
    ax.plot(st[:, 0] / 60.0, st[:, COL["x_n"]] * 1e3, lw=0.5, label="cross-track")
    lat = r["lateral"]
    if lat.size:
        for axis, mk, lab in ((0, "v", "radial firing"), (2, "^", "cross-track firing")):
            s = lat[lat[:, 1] == axis]
            ax.plot(s[:, 0] / 60.0, s[:, 3] * 1e3, mk, ms=3, label=lab)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("[mm]")
    ax.set_title(f"Attitude law off ({r['results']['case']}): the lateral thrusters hold the +-1 mm deadband")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, folder / "law_off.png")
    plt.close(fig)


def _mission_figure(plt, job, summary, folder):
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for k, (name, m) in enumerate(summary["mission"].items()):
        seg = np.array(m["segments"])
        if seg.size == 0:
            continue
        days = seg[:, 1] / 86400.0
        axes[0].plot(days, np.cumsum(seg[:, 3]), color=f"C{k}", label=f"{name}: integrated")
        per_orbit = summary["cases"].get(f"{name}-95pct-constant", {}).get("fuel_kg")
        if per_orbit:
            P = summary["cases"][f"{name}-95pct-constant"]["revolution_s"]
            axes[0].plot(days, per_orbit * seg[:, 1] / P, color=f"C{k}", ls="--", label=f"{name}: one orbit extrapolated")
        axes[1].plot(days, seg[:, 3] / ((seg[:, 1] - seg[:, 0]) / summary["cases"][next(iter(summary["cases"]))]["revolution_s"]),
                     color=f"C{k}", label=name)
        axes[2].plot(days, seg[:, 2], color=f"C{k}", label=name)
    axes[0].set_ylabel("fuel used [kg]")
    axes[1].set_ylabel("fuel per orbit [kg]")
    axes[2].set_ylabel("mass [kg]")
    axes[2].set_xlabel("time from the mission start [days]")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.suptitle("Six months integrated directly, with the real solar-activity history")
    fig.tight_layout()
    save_figure(fig, folder / "mission.png")
    plt.close(fig)
