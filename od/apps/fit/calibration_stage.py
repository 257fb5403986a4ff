"""The calibration stage of ``od fit`` (a job with ``[calibration]``): the groups' arcs as tasks,
``solution.json`` (per burn its RTN dv, sigmas scaled by the residuals and correlations, m/s),
``report.md`` (the burns table, the net velocity change three ways, the SLR RMS per arc and station,
the held-out passes), and per group ``burn_<names>_residuals.png`` (the ranges across the burns with
and without calibration) and ``burn_<names>_along_track.png`` (the along-track orbit change)."""
from __future__ import annotations

import time

import numpy as np

from models.atmosphere import gridded_version
from models.atmosphere.msis import warm_days
from models.files import write_json
from models.spaceweather import celestrak_space_weather

from ..study.figures import pyplot, save_figure
from ..study.report import Report
from .calibration import ROLES, calibrate
from .detection import detect, window_tasks
from .readers import read_stations, read_tracking

__all__ = ["calibration_stage"]

ROLE_LABEL = {"across": "across the burns (calibrated)", "baseline": "same arc, no burn modelled",
              "pre": "before the burns alone", "post": "after the burns alone"}


def _cm(v):
    return "-" if v is None else f"{v * 100:.2f}"


def _mm(v):
    return f"{v * 1e3:+.3f}"


def calibration_report(job, out) -> Report:
    rep = Report(f"od fit: {job.name} (burn calibration)")
    cal = job.calibration
    rep.para(f"Job `{job.path}`: {len(job.burns)} planned burns in {len(out['groups']) + len(out['undetermined'])} "
             f"groups (burns within {cal['group_hours']:g} h share an arc); each group fitted across its burns from "
             f"{cal['before_days']:g} d before to {cal['after_days']:g} d after, with no burn modelled on the same arc "
             f"(the baseline), and before and after the burns alone.  {out['seconds']:.0f} s in all.")
    rep.heading("Burns", 2)
    rows = []
    for name, b in out["burns"].items():
        if not b["determined"]:
            rows.append([name, b["time"], f"{b['duration_s']:g}", "not determined: " + b["reason"], "", "", ""])
            continue
        dv, sd = b["dv_rtn_m_s"], b["sigma_m_s"]
        rows.append([name, b["time"], f"{b['duration_s']:g}"] + [f"{_mm(v)} ± {s * 1e3:.3f}" for v, s in zip(dv, sd)]
                    + [f"{np.linalg.norm(dv) * 1e3:.3f}"])
    rep.table(["burn", "median time (UTC)", "duration [s]", "dv R [mm/s]", "dv T [mm/s]", "dv N [mm/s]", "|dv| [mm/s]"],
              rows)
    rep.para("Sigmas are the formal ones scaled by the across arc's residuals (the root of its chi-square per "
             "degree of freedom).")
    if "detection" in out:
        _detection_section(rep, out["detection"], job)
    if out["groups"]:
        rep.heading("The calibration against itself", 2)
        rep.para("The net velocity change of each group at the end of its last burn (t*): from the across arc (the "
                 "burns' effect on its orbit), and from the after-arc's orbit minus the before-arc's (carried to t* "
                 "without burns).  Differences in units of their combined sigma.")
        rep.table(["burns", "t* (UTC)", "across R/T/N [mm/s]", "after - before R/T/N [mm/s]", "difference [sigma]",
                   "position gap R/T/N [m]"],
                  [["+".join(g["burns"]), g["t_star"], " / ".join(_mm(v) for v in g["net_dv_across_m_s"]),
                    " / ".join(f"{_mm(v)} ± {s * 1e3:.3f}" for v, s in zip(g["net_dv_pre_post_m_s"],
                                                                           g["net_dv_pre_post_sigma_m_s"])),
                    " / ".join(f"{d:.1f}" for d in g["difference_sigmas"]),
                    " / ".join(f"{d:+.2f}" for d in g["position_gap_pre_post_m"])] for g in out["groups"]])
        rep.heading("The element set against the fitted orbits", 2)
        rep.para("The only element set (June 2022) carried back by SGP4 to each arc's epoch, minus the fitted "
                 "orbit, and the along-track time shift the phase search found for it.")
        rows = []
        for names, arcs in out["arcs"].items():
            for role in ROLES:
                ap = arcs[role].get("apriori", {})
                if "element_set_minus_fit_rtn_m" in ap:
                    d = ap["element_set_minus_fit_rtn_m"]
                    rows.append([names, role, arcs[role]["from"], f"{ap.get('shift_s', 0.0):+.2f}"]
                                + [f"{v / 1e3:+.2f}" for v in d])
        rep.table(["burns", "arc", "epoch (UTC)", "phase shift [s]", "R [km]", "T [km]", "N [km]"], rows)
        rep.heading("Laser-range residuals per arc", 2)
        rows = []
        for names, arcs in out["arcs"].items():
            for role in ROLES:
                a = arcs[role]
                rows.append([names, ROLE_LABEL[role], f"{a['from']} to {a['until']}", a["ranges"], a["passes"],
                             a.get("edited", ""), _cm(a["rms_m"]), _cm(a.get("rms_all_m")),
                             "yes" if a["converged"] else "NO: " + a["message"]])
        rep.table(["burns", "arc", "span (UTC)", "ranges", "passes", "edited", "RMS [cm]", "RMS all rows [cm]",
                   "converged"], rows)
        rep.para("RMS: the rows the fit kept (5-sigma editing); with no burn modelled the editing removes the "
                 "ranges the burn moves most, so the RMS of all rows is the baseline's fairer figure.")
        stations = sorted({s for arcs in out["arcs"].values() for s in arcs["across"]["stations"]})
        rep.para("Per station, across arcs [cm]:")
        rep.table(["burns"] + stations,
                  [[names] + [_cm(arcs["across"]["stations"].get(s, {}).get("rms_m")) for s in stations]
                   for names, arcs in out["arcs"].items()])
        rep.heading("Held-out passes", 2)
        every = {0: "No", 1: "Every", 2: "Every second", 3: "Every third", 4: "Every fourth"}.get(
            cal["holdout_every"], f"One pass in {cal['holdout_every']}")
        rep.para(f"{every} pass after the burns (the last excepted) is left out of the across fit and predicted "
                 f"from it (its burns, parameters and station biases); so are the ranges of the "
                 f"{cal['holdout_hours']:g} h after the arc, a prediction beyond the data (the empirical "
                 "accelerations end with the arc).")
        rep.table(["burns", "held-out ranges", "passes", "RMS [cm]", "max [cm]", f"next {cal['holdout_hours']:g} h: ranges",
                   "RMS [cm]"],
                  [["+".join(g["burns"]), g["held_out"]["count"], g["held_out"]["passes"], _cm(g["held_out"]["rms_m"]),
                    _cm(g["held_out"].get("max_abs_m")), g["beyond"]["count"], _cm(g["beyond"]["rms_m"])]
                   for g in out["groups"]])
        for names in out["arcs"]:
            rep.figure(f"burn_{names}_residuals.png", f"residuals across {names}")
            rep.figure(f"burn_{names}_along_track.png", f"along-track change of {names}")
    return rep


def _detection_section(rep, det, job):
    st = det["settings"]
    rep.heading("Detection without the plan", 2)
    n = len(det["windows"])
    rep.para(f"The span cut into {n} windows of {st['window_days']:g} d, each fitted alone (no empirical "
             f"accelerations, gravity to degree {st['degree']}); a window fitting worse than "
             f"{st['rms_threshold_m'] * 100:g} cm, or two clean neighbours whose semi-major axes differ by more than "
             f"{st['da_threshold_m']:g} m at their boundary, is scanned for an impulsive burn (linearised, "
             f"{st['scan_step_s']:g} s then {st['fine_step_s']:g} s steps).  {len(det['flags'])} flags, "
             f"{len(det['events'])} events, {det['false_alarms']} false alarms; planned burns not found: "
             f"{', '.join(det['missed']) or 'none'}.")
    plan = {b["name"]: b for b in job.burns}
    rows = []
    for e in det["events"]:
        p = plan.get(e["planned"])
        near = e.get("nearest")
        unmatched = (f"none (false alarm; nearest {near} at {e['nearest_offset_s'] / 60:+.1f} min)"
                     if near and e.get("nearest_offset_s") is not None else "none (false alarm)")
        gap = e.get("gap") or [None, None]
        rows.append([e["time"], f"{e['window'][0]} to {e['window'][1]}",
                     f"{gap[0] or 'start'} to {gap[1] or 'end'}"] + [_mm(v) for v in e["dv_rtn_m_s"]]
                    + [e["planned"] or unmatched, p["time"].iso("UTC", 0) if p else "",
                       f"{e['offset_s'] / 60:+.1f}" if e["offset_s"] is not None else ""])
    rep.table(["event (UTC)", "time window (UTC)", "between the ranges (UTC)", "dv R [mm/s]", "dv T [mm/s]",
               "dv N [mm/s]", "planned burn", "planned time (UTC)", "offset [min]"], rows)
    if any(e.get("linearised") for e in det["events"]):
        rep.para("Events found together about one orbit (the arc fitted with the first alone went nowhere: a "
                 "pair of large opposite burns) were placed by a joint linearised scan, then fitted together; "
                 "between two ranges hours apart, the dynamics alone time them, and other times may fit as "
                 "well.")
    rep.table(["window (UTC)", "ranges", "RMS [cm]", "semi-major axis step to the next [m]"],
              [[f"{w['from'][:16]} to {w['until'][:16]}", w.get("ranges", 0),
                _cm(w.get("rms_m")) if "rms_m" in w else w.get("error", "-"),
                f"{w['da_next_m']:+.2f}" if "da_next_m" in w else ""] for w in det["windows"]])


def calibration_figures(folder, out):
    plt = pyplot()
    for names, arcs in out["arcs"].items():
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for ax, role, unit, scale in ((axes[0], "baseline", "m", 1.0), (axes[1], "across", "cm", 100.0)):
            r = arcs[role]["residuals"]
            h, v, ed = np.array(r["hours"]), np.array(r["m"]) * scale, np.array(r["edited"], bool)
            st = np.array(r["station"])
            for code in sorted(set(st)):
                j = (st == code) & ~ed
                ax.plot(h[j], v[j], "o", ms=3, label=code)
            if ed.any():
                ax.plot(h[ed], v[ed], "kx", ms=4, label="edited")
            ax.axvline(0.0, color="r", lw=0.8, label="end of the last burn")
            ax.set_ylabel(f"residual [{unit}]")
            ax.set_title(f"{ROLE_LABEL[role]}: RMS {arcs[role]['rms_m'] * 100:.2f} cm")
            ax.legend(fontsize=6, ncol=6)
        axes[1].set_xlabel("time from the end of the last burn [h]")
        fig.suptitle(f"Laser-range residuals across {names}, without and with the calibration")
        fig.tight_layout()
        save_figure(fig, folder / f"burn_{names}_residuals.png")
        plt.close(fig)
        a = arcs["across"]["along_track_change"]
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(a["hours"], np.array(a["m"]) / 1e3, label="calibrated burns' along-track effect")
        ax.axvline(0.0, color="r", lw=0.8, label="end of the last burn")
        ax.set_xlabel("time from the end of the last burn [h]")
        ax.set_ylabel("along-track change [km]")
        ax.set_title(f"Along-track orbit change made by {names}")
        ax.legend(fontsize=8)
        fig.tight_layout()
        save_figure(fig, folder / f"burn_{names}_along_track.png")
        plt.close(fig)


def _warm_shared_inputs(job, tracking):
    """The space weather table and the gridded atmosphere's days over the whole span, built here once:
    the arcs' worker processes, forked from this one, share them instead of each building its own."""
    fm = job.forces
    if isinstance(fm.get("space_weather", "celestrak"), dict):
        return
    celestrak_space_weather()
    version = gridded_version(fm.get("atmosphere", ""))
    if version is not None:
        margin = 86400.0 * max(job.calibration["before_days"], job.calibration["after_days"])
        warm_days(tracking.epoch_at(tracking.seconds.min()) - margin, tracking.epoch_at(tracking.seconds.max()) + margin,
                  version=version)


def verdict(arcs: dict) -> tuple[bool, str, list]:
    """(converged, message, the burn groups whose baseline did not settle) of the calibration's arcs
    ({burns: {role: arc}}).  The verdict is the calibrated arcs' (across, pre, post): a no-burn
    baseline cannot fit -- that is its figure -- and may iterate out without settling; its row in the
    report says so, the verdict does not."""
    unsettled = [(names, role, a) for names, group in arcs.items() for role, a in group.items() if not a["converged"]]
    failed = [(names, role, a) for names, role, a in unsettled if role != "baseline"]
    message = "; ".join(f"{names} {role}: {a['message']}" for names, role, a in failed)
    return (not failed, message, [names for names, role, _ in unsettled if role == "baseline"])


def calibration_stage(job, ctx) -> dict:
    folder = ctx.path
    ctx.progress.say(f"od fit {job.name}: calibrating {len(job.burns)} burns")
    t0 = time.perf_counter()
    tracking = read_tracking(job.files, read_stations(job), job.sat["name"])
    _warm_shared_inputs(job, tracking)
    # the detection's windows run in the same batch as the calibration arcs (no worker waits for the
    # last arc); its scans follow, on the windows' flags
    windows = window_tasks(job, tracking) if job.detection is not None else []
    out = calibrate(job, tracking, ctx.runner, ctx.progress, extra=windows)
    done = out.pop("extra")
    if job.detection is not None:
        ctx.progress.say(f"od fit {job.name}: maneuver detection over the whole span, without the plan")
        out["detection"] = detect(job, tracking, ctx.runner, ctx.progress, windows=done)
    out["seconds"] = time.perf_counter() - t0
    out["job"] = str(job.path)
    out["calibration"] = dict(job.calibration)
    out["converged"], out["message"], out["baselines_unsettled"] = verdict(out["arcs"])
    calibration_figures(folder, out)
    slim = {**out, "arcs": {n: {r: {k: v for k, v in a.items() if k not in ("residuals", "along_track_change",
                                                                               "state_at_t_star", "net_dv_cov")}
                                    for r, a in arcs.items()} for n, arcs in out["arcs"].items()}}
    write_json(folder / "solution.json", slim)
    calibration_report(job, out).write(folder / "report.md")
    return slim
