"""``report.md`` of a GPS fit: the data and their arcs, the reference comparison of the
reduced-dynamic orbit beside both kinematic solutions, the residuals per satellite and arc, the
parameters and the ablation."""
from __future__ import annotations

from ...study.report import Report
from .model import clock_knots

__all__ = ["gps_report"]


def _cm(x):
    return "-" if x is None else f"{x * 100:.2f}"


def _rtn_row(label, s):
    return [label, s["count"], *[f"{v * 100:.1f}" for v in s["rms_m"]], f"{s['rms_3d_m'] * 100:.1f}",
            *[f"{v * 100:.1f}" for v in s["max_m"]], f"{s['max_3d_m'] * 100:.1f}"]


def gps_report(job, out) -> Report:
    o, r = out["observations"], out["residuals"]
    rep = Report(f"od fit: {job.name}")
    rep.para(f"Job `{out['job']}`; first observation {out['epoch_gps']} GPS time; `{o['file']}`: {o['epochs']} "
             f"epochs, {o['satellites']} satellites, {o['dual_frequency']} dual-frequency observations, "
             f"{o['in_arcs']} in {o['arcs']} arcs ({o['short_arcs_dropped']} arcs shorter than 10 min dropped; "
             + ", ".join(f"{v} {k}" for k, v in o["events"].items()) + ").")
    rep.para(f"{out['rows']['code']} code and {out['rows']['phase']} phase rows fitted ({job.sampling:g} s); "
             f"{out['estimator']}, {'converged' if out['converged'] else 'NOT converged: ' + out['message']} in "
             f"{out['iterations']} iterations; " + ", ".join(f"{k} {v:.1f} s" for k, v in out["seconds"].items()) + ".")
    if "reference" in out:
        ref = out["reference"]
        rep.heading("Against the reference orbit")
        rep.para(f"`{ref['file']}` (CODE, reduced-dynamic), centre of mass; differences in cm.")
        rep.table(["orbit", "epochs", "R rms", "T rms", "N rms", "3D rms", "R max", "T max", "N max", "3D max"],
                  [_rtn_row("reduced-dynamic (this fit)", ref["reduced_dynamic"]),
                   _rtn_row("kinematic, ionosphere-free code", ref["kinematic_code"]),
                   _rtn_row("kinematic, phase-levelled code", ref["kinematic_levelled"])])
        kin = out.get("kinematic")
        if kin:
            rep.para(f"The kinematic code solution weights each link by {kin['code_sigma_zenith_m']:g} m / sin(elevation) "
                     f"and leaves out the epochs whose formal 3D sigma exceeds {kin['max_sigma_3d_m']:g} m (too few or "
                     f"too clustered satellites): {kin['positioned']} of {kin['epochs']} epochs positioned.")
        rep.figure("reference_rtn.png", "reference")
    k = r["kinds"]
    near = out["phase_near_clock_records"]
    rep.heading("Residuals")
    clocks = ("The GPS clocks come every 15 minutes; between records their linear interpolation errs by 2-12 cm "
              "at mid-interval depending on the satellite's clock.")
    if clock_knots(job):
        clocks += (f"  The fit estimates each satellite's clock between its records ({clock_knots(job)} knots per "
                   "interval, a Brownian bridge a-priori from the clock's own record-to-record wander; the error "
                   "left between knots is in each row's sigma): phase against the interpolated clocks alone, with "
                   f"the same orbit, {_cm(k['gps_phase'].get('rms_interpolated_clocks_m'))} cm.")
    else:
        clocks += "  Each row's sigma carries that error."
    rep.para(f"Ionosphere-free code {_cm(k['gps_code']['rms_m'])} cm RMS ({k['gps_code']['edited']} edited), phase "
             f"{_cm(k['gps_phase']['rms_m'])} cm ({k['gps_phase']['edited']} edited); phase within "
             f"{near['window_s']:.0f} s of a GPS clock record (where the interpolated clock is the record): "
             f"{_cm(near['rms_m'])} cm over {near['count']} rows.  " + clocks)
    if out.get("kinematic_excluded"):
        rep.para("Excluded from the kinematic solution as inconsistent (code residual RMS): "
                 + ", ".join(f"{s} {v:.2f} m" for s, v in out["kinematic_excluded"].items()) + ".")
    rep.para("Per satellite, with its clock's expected interpolation error at mid-interval (from the wander of its "
             "own 15-minute records): the satellites whose phase fits worst are those whose clocks wander most.")
    rep.table(["satellite", "code rows", "code RMS [cm]", "phase rows", "phase RMS [cm]", "edited",
               "clock at mid-interval [cm]"],
              [[s, v["code_count"], _cm(v["code_rms_m"]), v["phase_count"], _cm(v["phase_rms_m"]), v["edited"],
                _cm(v.get("clock_mid_interval_m"))] for s, v in r["satellites"].items()])
    rep.figure("residuals.png", "residuals")
    rep.heading("Arcs")
    ex = r.get("arcs_explained")
    if ex:
        rep.para(f"Each arc's phase residuals against their sigmas (the phase noise and the clock's expected error "
                 f"left between its knots): normalised RMS median {ex['median_normalised_rms']:.2f}, largest "
                 f"{ex['worst']:.2f} (arc {ex['worst_arc']}, {ex['worst_sat']}); {ex['above_2']} of {ex['arcs']} arcs "
                 "above 2, the ones the model does not explain.")
    rep.table(["arc", "satellite", "from [h]", "to [h]", "phase rows", "edited", "RMS [cm]", "RMS / sigma", "started by"],
              [[a["arc"], a["sat"], f"{a['start_s'] / 3600:.2f}", f"{a['end_s'] / 3600:.2f}", a["count"], a["edited"],
                _cm(a["rms_m"]), "-" if a.get("normalised_rms") is None else f"{a['normalised_rms']:.2f}",
                a["started_by"]] for a in r["arcs"]])
    rep.heading("Parameters")
    rep.table(["parameter", "value", "sigma"],
              [[n, f"{p['value']:.6g}", f"{p['sigma']:.2g}"] for n, p in out["parameters"].items()
               if not n.startswith("emp[")])
    if out["estimator"] == "batch":
        rep.figure("empirical.png", "empirical accelerations")
    if "ablation" in out:
        rep.heading("Each correction switched off in turn")
        base = out["reference"]["reduced_dynamic"]
        rep.table(["without", "3D RMS [cm]", "R RMS [cm]", "phase RMS [cm]", "converged"],
                  [["(nothing: the fit above)", f"{base['rms_3d_m'] * 100:.2f}", f"{base['rms_m'][0] * 100:.2f}",
                    _cm(k["gps_phase"]["rms_m"]), out["converged"]]]
                  + [[a["without"], f"{a['reference']['rms_3d_m'] * 100:.2f}",
                      f"{a['reference']['rms_m'][0] * 100:.2f}", _cm(a["phase_rms_m"]), a["converged"]]
                     for a in out["ablation"]])
    return rep
