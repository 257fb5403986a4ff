"""The figures of the shipped study runs (``data/results/``), for the docs' tables.

Each is read from the run's own outputs (its ``solution.json``, ``results.json``, stage files and
CSV tables), with the seed's value beside it where the seed gives one, and the commit the run's report
footer names.  ``tools/render_figures.py`` renders a ``<!-- figures: results/NAME [keys] -->`` block
from :func:`shipped_figures`; the figures have the benchmarks' form (value, unit, label, target),
with ``text`` where one value does not say it (a range, a pair).

>>> sorted(SHIPPED)[:3]
['calibrate', 'calibration-budget', 'dragfree']
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from models.files import DATA_DIR

from .provenance import read_footer

__all__ = ["SHIPPED", "shipped_figures", "figure"]

RESULTS = DATA_DIR / "results"


def figure(value, unit="", label="", target=None, better="lower", text=None) -> dict:
    """One figure, as the benchmarks record it and the docs render it: its value and unit, what it is,
    the target it is held to (text, e.g. "<= 50 ms"), which way is better ("lower", "higher" or "" for
    neither), and ``text``: how the docs show it where one value does not say it (several values, a
    range), made from the numbers."""
    out = {"value": float(value), "unit": unit, "label": label, "target": target, "better": better}
    if text is not None:
        out["text"] = text
    return out


def _fig(value, unit, label, target="", text=None) -> dict:
    """A shipped run's figure: against the seed, so neither way is better."""
    return figure(value, unit, label, target, "", text)


def _json(folder, name):
    return json.loads((folder / name).read_text())


def _rows(folder, name):
    with open(folder / name, newline="") as f:
        return list(csv.DictReader(f))


def _num(x):
    return float(x) if x not in ("", None) else float("nan")


# ----------------------------------------------------------------------------- od fit
def _gps(folder) -> dict:
    out = _json(folder, "solution.json")
    ref = out["reference"]["reduced_dynamic"]
    figs = {"rd_3d_cm": _fig(ref["rms_3d_m"] * 100, "cm", "reduced-dynamic orbit against CODE's, 3D RMS", "<= 5 cm"),
            "rd_rtn_cm": _fig(ref["rms_3d_m"] * 100, "cm", "... R / T / N RMS", "R <= 2 cm",
                              " / ".join(f"{v * 100:.2f}" for v in ref["rms_m"]) + " cm")}
    for row in out.get("ablation", []):
        r = row["reference"]
        key = "without_" + "".join(c if c.isalnum() else "_" for c in row["without"].split(" (")[0].lower())
        figs[key] = _fig(r["rms_3d_m"] * 100, "cm", f"without {row['without']}: 3D / R against CODE, phase RMS", "",
                         f"{r['rms_3d_m'] * 100:.2f} / {r['rms_m'][0] * 100:.2f} / {row['phase_rms_m'] * 100:.2f} cm")
    return figs


def _lageos(folder) -> dict:
    out = _json(folder, "solution.json")
    r = out["residuals"]
    cr = out["parameters"]["srp.Cr"]
    figs = {"rms_cm": _fig(r["rms_m"] * 100, "cm", f"LAGEOS-2, {r['count']} ILRS normal points: post-fit RMS "
                           f"({r['edited']} edited)", "<= 2 cm (Orekit careful 2.3 cm)"),
            "stations_cm": _fig(r["rms_m"] * 100, "cm", "... per station", "",
                                ", ".join(f"{s} {v['rms_m'] * 100:.2f}" for s, v in r["stations"].items()) + " cm"),
            "cr": _fig(cr["value"], "", "... Cr", "", f"{cr['value']:.3f} +- {cr['sigma']:.3f}"),
            "cpf_3d_m": _fig(out["cpf"]["rms_3d_m"], "m", "... the orbit against the CPF prediction over its day, 3D RMS",
                             "the CPF: about 1 m")}
    for row in out.get("ablation", []):
        key = "without_" + "".join(c if c.isalnum() else "_" for c in row["without"].split(" (")[0].lower())
        figs[key] = _fig(row["rms_m"] * 100, "cm", f"... without {row['without']}: RMS", "",
                         f"{row['rms_m'] * 100:.2f} cm" + (f" ({row['edited']} edited; {row['rms_all_m'] * 100:.2f} cm "
                                                          "with them)" if row["edited"] else ""))
    val = folder / "report_fit_until_validate.md"
    if val.exists():
        import re
        m = re.search(r"^(\d+) ranges, RMS ([0-9.]+) cm\.", val.read_text(), re.M)
        if m:
            figs["held_out_cm"] = _fig(float(m.group(2)), "cm", f"... {m.group(1)} held-out ranges predicted "
                                       "(`--fit-until 2016-02-14T03:00 --validate`), RMS", "<= 5 cm (Orekit careful 6.1 cm)")
    return figs


# ----------------------------------------------------------------------------- od calibrate
def _calibrate(folder) -> dict:
    out = _json(folder, "report.json")
    m = out["methods"]
    figs = {}
    paper = {"precise": "GHOST 0.96 % (real data, relative to telemetry)",
             "operational": "ODEM 3.81 % (real data, relative to telemetry)",
             "telemetry": "constrained: its budget set from GHOST's 0.96 %"}
    for name in ("precise", "operational", "telemetry"):
        b = m[name]["burns"][0]
        rel = b.get("relative_to_telemetry_percent") if name != "telemetry" else None
        figs[f"dv_{name}"] = _fig(b["error_percent"], "%", f"{b['name']} dv error, {name} (sigma "
                                  f"{100 * b['sigma_cm_s'] / b['true_dv_cm_s']:.2f} %)", paper.get(name, ""),
                                  f"{b['error_percent']:+.2f} %" + (f" ({rel:+.2f} % relative to telemetry)"
                                                                    if rel is not None else ""))
    p = m["precise"]
    o, r, slr = p["orbit"], p["residuals"], p["slr"]
    figs["precise_orbit"] = _fig(o["rms_3d_m"] * 100, "cm", "precise orbit against the truth: 3D (R / T / N) RMS", "",
                                 f"{o['rms_3d_m'] * 100:.1f} cm ({' / '.join(f'{v * 100:.1f}' for v in o['rms_rtn_m'])})")
    figs["precise_residuals"] = _fig(r["gps_phase"]["rms"] * 100, "cm", "precise fit residuals: code / phase / SLR RMS",
                                     "paper 35 cm / 1 cm (code / phase)",
                                     f"{r['gps_code']['rms'] * 100:.0f} cm / {r['gps_phase']['rms'] * 100:.2f} cm / "
                                     f"{slr['rms_all_m'] * 100:.1f} cm")
    nc = m["no-calibration"]
    ratio = nc["residuals"]["gps_phase"]["rms"] / r["gps_phase"]["rms"]
    figs["no_calibration"] = _fig(nc["slr"]["rms_window_m"] * 100, "cm",
                                  f"no-calibration baseline ({nc['empirical_sigma'] * 1e9:g} nm/s^2 empirical "
                                  f"accelerations): SLR within 2 h of the burn ({nc['slr']['window_n']} points), and its "
                                  "phase RMS over the calibrated fit's", "Table 1 \"No calib.\" 47 cm",
                                  f"{nc['slr']['rms_window_m'] * 100:.1f} cm; phase {ratio:.1f}x")
    figs["wall"] = _fig(out["timing_s"]["total_s"], "s", "the whole run (truth, tracking, four methods)", "<= 60 s")
    return figs


def _event_label(e) -> str:
    """A detected event against the plan: its burn and time offset, or a false alarm with its nearest."""
    if e["planned"]:
        return f"{e['planned']} {e['offset_s'] / 60:+.1f} min"
    if e.get("nearest") and e.get("nearest_offset_s") is not None:
        return f"false alarm ({e['nearest']} {e['nearest_offset_s'] / 60:+.1f} min)"
    return "false alarm"


def _sentinel(folder) -> dict:
    out = _json(folder, "solution.json")
    figs = {}
    for g in out["groups"]:
        name = "+".join(g["burns"])
        arcs = out["arcs"][name]
        r = g["rms_m"]
        figs[f"rms_{name}"] = _fig(r["across"] * 100, "cm", f"{name}: SLR RMS of the arc across the burn(s) "
                                   f"({arcs['across']['ranges']} ranges); the no-burn baseline; before / after alone",
                                   "<= 3 cm", f"{r['across'] * 100:.2f} cm; {r['baseline'] * 100:.0f} cm; "
                                   f"{r['pre'] * 100:.1f} / {r['post'] * 100:.1f} cm")
        for b in g["burns"]:
            e = out["burns"][b]
            figs[f"dv_{b}"] = _fig(e["dv_rtn_m_s"][1] * 1e3, "mm/s", f"{b} ({e['time'][:16]}, {e['duration_s']:g} s): "
                                   "dv R / T / N", "1 % or 0.1 mm/s", " / ".join(
                                       f"{v * 1e3:+.3f} +- {sg * 1e3:.3f}" for v, sg in zip(e["dv_rtn_m_s"], e["sigma_m_s"]))
                                   + " mm/s")
        figs[f"check_{name}"] = _fig(max(g["difference_sigmas"]), "sigma", f"{name}: across-arc net dv minus "
                                     "after-minus-before, R / T / N", "within the scaled sigmas (<= 3)",
                                     " / ".join(f"{x:.1f}" for x in g["difference_sigmas"]) + " sigma")
        h = g["held_out"]
        figs[f"held_out_{name}"] = _fig(h["rms_m"] * 100, "cm", f"{name}: every {h['every']}rd pass after it held out "
                                        f"({h['count']} ranges, {h['passes']} passes), RMS", "<= 5 cm")
    det = out["detection"]
    ev = det["events"]
    figs["detected"] = _fig(len(ev), "", "detection over the whole span without the plan: events, each against its "
                            "planned burn", "all four within 15 min, none false",
                            "; ".join(f"{_event_label(e)}, dv T {e['dv_rtn_m_s'][1] * 1e3:+.2f} mm/s" for e in ev)
                            + (f"; missed {', '.join(det['missed'])}" if det["missed"] else "")
                            + f"; {det['false_alarms']} false alarms")
    figs["wall_s"] = _fig(out["seconds"], "s", "the whole case", "<= 300 s")
    return figs


# ----------------------------------------------------------------------------- od campaign
def _table1(folder) -> dict:
    figs = {}
    for row in _rows(folder, "table1.csv"):
        case, pts = row["case"], int(row["points"] or 0)
        target = (f"paper {row['paper_no_calibration_cm']} / {row['paper_calibrated_cm']} cm "
                  f"({row['paper_points']} points)" if row["paper_points"] else "not in the paper's Table 1")
        label = f"{case} ({row['duration_s']} s): SLR RMS no calibration / calibrated"
        if pts:
            figs[f"slr_{case}"] = _fig(_num(row["calibrated_cm"]), "cm", label, target,
                                       f"{_num(row['no_calibration_cm']):.1f} / {_num(row['calibrated_cm']):.2f} cm "
                                       f"({pts} points)")
        else:
            figs[f"slr_{case}"] = _fig(0, "", label, target, "no SLR point within 2 h of the burn")
    rows = [r for r in _rows(folder, "campaign.csv") if r["converged"] == "True"]
    for method in ("precise", "operational", "telemetry"):
        e = [abs(_num(r["error_percent"])) for r in rows if r["method"] == method and r["degraded"] == "False"]
        rel = [abs(_num(r["relative_to_telemetry_percent"])) for r in rows
               if r["method"] == method and r["degraded"] == "False" and r["relative_to_telemetry_percent"]]
        if e:
            text = f"{np.mean(e):.2f} %" + (f" ({np.mean(rel):.2f} % relative to telemetry)" if rel else "")
            figs[f"dv_error_{method}"] = _fig(np.mean(e), "%", f"mean abs dv error, {method} ({len(e)} burns, "
                                              "degraded ones left out)",
                                              {"precise": "GHOST 0.96 % relative to telemetry",
                                               "operational": "ODEM 3.81 % relative to telemetry",
                                               "telemetry": "constrained: the telemetry's error budget is set "
                                                            "from GHOST's 0.96 %"}.get(method, ""), text)
    deg = sorted({f"{r['case']} {r['method']}" for r in rows if r["degraded"] == "True"})
    figs["degraded"] = _fig(len(deg), "", "estimates flagged degraded", "", ", ".join(deg) or "none")
    return figs


def _detection(folder) -> dict:
    rows = _rows(folder, "campaign.csv")
    det = [r for r in rows if r["method"] == "detection"]
    found = [r for r in det if r["converged"] == "True" and r["dv_cm_s"]]
    e = [abs(_num(r["error_percent"])) for r in found if r["error_percent"]]
    return {"found": _fig(len(found), "", "burns detected and calibrated with their epochs withheld", "",
                          f"{len(found)} of {len(det)}"),
            "dv_error": _fig(np.median(e) if e else float("nan"), "%", "... their dv error, median", "")}


def _budget(folder) -> dict:
    figs = {}
    rows = _rows(folder, "budget.csv")
    for method in dict.fromkeys(r["method"] for r in rows):
        share = sorted(((_num(r["share_percent"]), r["source"]) for r in rows
                        if r["method"] == method and r["source"] != "none" and _num(r["share_percent"]) > 0),
                       reverse=True)[:3]
        if share:
            figs[f"share_{method}"] = _fig(share[0][0], "%", f"{method}: the largest shares of the dv error variance", "",
                                           ", ".join(f"{s.replace('_', ' ')} {v:.1f} %" for v, s in share))
    return figs


# ----------------------------------------------------------------------------- od dragfree
def _dragfree(folder) -> dict:
    out = _json(folder, "results.json")
    st = out["study"]
    figs = {}
    for act in ("high", "low"):
        cases = [out["cases"][f"{act}-{f}-constant"] for f in ("95pct", "50pct", "5pct")]
        s = st[act]
        figs[f"fuel_{act}"] = _fig(cases[0]["fuel_kg"], "kg", f"{act} activity: fuel per orbit (95 % fuel)",
                                   f"study {s['fuel_kg'][0]:.3f} kg")
        figs[f"firings_{act}"] = _fig(cases[0]["firings"], "", "... firings per orbit (95 / 50 / 5 % fuel)",
                                      "study " + " / ".join(str(x) for x in s["firings"]),
                                      " / ".join(str(c["firings"]) for c in cases))
        figs[f"thrust_{act}"] = _fig(cases[0]["max_thrust_ms"], "ms", "... thrust per firing (95 / 50 / 5 % fuel)",
                                     "study " + " / ".join(f"{a:.1f}-{b:.1f}" for a, b in
                                                           zip(s["min_thrust_ms"], s["max_thrust_ms"])) + " ms",
                                     " / ".join(f"{c['min_thrust_ms']:.1f}-{c['max_thrust_ms']:.1f}" for c in cases)
                                     + " ms")
        ad = out["cases"].get(f"{act}-95pct-adaptive")
        if ad:
            c = cases[0]
            figs[f"adaptive_{act}"] = _fig(ad["coast_apex_mean_mm"], "mm", "... the adaptive turn-off switch against the "
                                           "constant one (95 % fuel): coast apex mean, time-mean along-track position, "
                                           "firings, shortest coast, fuel", "the study: mean excursion near zero",
                                           f"{ad['coast_apex_mean_mm']:+.3f} mm (constant {c['coast_apex_mean_mm']:+.3f}), "
                                           f"{ad['mean_x_t_mm']:+.3f} mm (constant {c.get('mean_x_t_mm', float('nan')):+.3f}), "
                                           f"{ad['firings']} firings (constant {c['firings']}), {ad['min_coast_s']:.1f} s "
                                           f"(constant {c['min_coast_s']:.1f}), {ad['fuel_kg']:.3f} kg "
                                           f"(constant {c['fuel_kg']:.3f})")
        mission = (out.get("mission") or {}).get(act)
        revs = mission["revolutions"] if mission else 182.5 * 86400.0 / cases[0]["revolution_s"]
        figs[f"six_months_{act}"] = _fig(cases[0]["fuel_kg"] * revs, "kg",
                                         f"... six months ({revs:.0f} revolutions) extrapolated from one orbit",
                                         f"study {s['six_month_kg'][0]:.0f} kg")
        if mission and mission.get("status") == 0:
            figs[f"mission_{act}"] = _fig(mission["fuel_kg"], "kg", f"... six months integrated directly "
                                          f"({mission['revolutions']:.0f} revolutions from {mission['epoch'][:10]}, "
                                          "real space weather, falling mass, the switch scheduled by mass): fuel, "
                                          "fore firings, wall time", f"study {s['six_month_kg'][0]:.0f} kg (extrapolated)",
                                          f"{mission['fuel_kg']:.0f} kg, {mission['fore_firings']:,} fore firings, "
                                          f"{mission['seconds'] / 60:.1f} min")
    figs["cases_s"] = _fig(out["seconds_cases"], "s", f"all {len(out['cases'])} cases, {out['workers']} processes", "")
    return figs


# ----------------------------------------------------------------------------- od grm
def _grm_design(folder, study_track, truth) -> dict:
    """The repeat of the reference orbits designed for the substitute field (the design stage), if run:
    Table 3.3, and Table 3.2 (the state at T against the study's, which the truth record carries as its
    own final state minus the study's)."""
    if not (folder / "design" / "stage.json").exists():
        return {}
    design = _json(folder / "design", "stage.json")["results"]
    figs = {}
    for sat, (km, s) in study_track.items():
        d = design[sat]
        figs[f"designed_repeat_{sat}"] = _fig(
            d["groundtrack_error_km"], "km", f"{sat}: the same, with reference orbits designed for the substitute "
            f"field (initial velocity {d['velocity_change_mm_s']:+.2f} mm/s along itself)",
            f"study {km} km / {s} s (OSU86F)", f"{d['groundtrack_error_km']:.2f} km / {d['time_error_s']:.2f} s")
    for sat in study_track:
        t = truth[sat]
        if "final_minus_study_m" not in t:
            continue
        study = [a - b for a, b in zip(t["final_state"][:3], t["final_minus_study_m"])]
        diff = [a - b for a, b in zip(design[sat]["final_state"][:3], study)]
        dist = sum(v * v for v in diff) ** 0.5
        figs[f"table_3_2_{sat}"] = _fig(
            dist, "m", f"{sat}: position at T against the study's Table 3.2, the study's references / the designed ones",
            "the study's own run: 0", f"{t['final_position_difference_m'] / 1e3:.1f} km / {dist / 1e3:.2f} km "
            f"(designed: {', '.join(f'{v:+.0f}' for v in diff)} m)")
    return figs


def _grm(folder) -> dict:
    figs = {}
    truth = _json(folder / "truth", "stage.json")["results"]
    study_track = {"GRM-1": (1.78, 0.233), "GRM-2": (2.52, 0.331)}
    for sat, (km, s) in study_track.items():
        t = truth[sat]
        figs[f"repeat_{sat}"] = _fig(t["groundtrack_error_km"], "km", f"{sat}: ground-track / time error of the 32-day "
                                     "repeat (the study's Table 2.3 references, substitute field)",
                                     f"study {km} km / {s} s (OSU86F)",
                                     f"{t['groundtrack_error_km']:.1f} km / {t['time_error_s']:.2f} s")
    figs.update(_grm_design(folder, study_track, truth))
    cray_s = 19.2 * 3600.0
    for stage, label in (("stage.json", "the study's order-10 PECE at 4 s, Encke"), ("stage_pec.json", "order-8 PEC")):
        if not (folder / "truth" / stage).exists():
            continue
        st = _json(folder / "truth", stage)
        g = st["results"]["GRM-1"]
        figs[f"truth_{stage.split('.')[0]}"] = _fig(st["seconds"], "s", f"the 32-day truth, both satellites, "
                                                    f"{g['degree']}x{g['degree']}, {label} (2 processes)",
                                                    "<= 10 min, >= 115x the Cray X-MP/24's 19.2 h",
                                                    f"{st['seconds']:.0f} s ({cray_s / st['seconds']:.0f}x the Cray); "
                                                    f"{g['evaluations']:,} evaluations per satellite, "
                                                    f"{g['us_per_evaluation']:.0f} us each; {g['rectifications']} "
                                                    f"rectifications, largest Encke deviation {g['max_encke_deviation_km']:.0f} km")
    nom_all = _json(folder / "nominal", "stage.json")
    nominal = {k: v for k, v in nom_all["results"]["rtn"].items() if k.startswith("GRM")}
    study_rtn = {"radial": "+-55 m", "along": "+-200-250 m", "cross": "+-55 m"}
    for comp, want in study_rtn.items():
        text = "; ".join(f"{sat} {v[comp]['min_m']:+.0f} / {v[comp]['max_m']:+.0f} m" for sat, v in nominal.items())
        figs[f"nominal_{comp}"] = _fig(max(abs(v[comp]["min_m"]) for v in nominal.values()), "m",
                                       f"true minus nominal orbit, {comp} (32 days)", f"study {want}", text)
    wr = nom_all["results"]["rtn"].get("without_resonant")
    if wr:
        figs["nominal_without_resonant"] = _fig(wr["along"]["max_m"], "m", "... the nominal without the resonant terms, "
                                                "along-track", "", f"{wr['along']['min_m'] / 1e3:+.1f} / "
                                                f"{wr['along']['max_m'] / 1e3:+.1f} km")
    figs["nominal_s"] = _fig(nom_all["seconds"], "s", "the nominal fit (JGM3 36x36 + resonant terms, 32 days)", "<= 10 min")
    sst = _json(folder / "sst", "stage.json")["results"]
    a = sst["one_way_minus_instantaneous_mm_s"]["average"]
    figs["one_way_minus_instantaneous"] = _fig(a[1], "mm/s", "integrated one-way Doppler minus instantaneous "
                                               "range-rate (32 days)", "study +2.5 / -3.5 mm/s",
                                               f"{a[0]:+.2f} / {a[1]:+.2f} mm/s")
    rr0, rr1 = sst["range_rate_first_2_days_m_s"], sst["range_rate_last_2_days_m_s"]
    figs["range_rate"] = _fig(rr1[1], "m/s", "SST range-rate, first / last two days", "study +-0.8 -> +-0.9 m/s",
                              f"{rr0[0]:+.2f}/{rr0[1]:+.2f} -> {rr1[0]:+.2f}/{rr1[1]:+.2f} m/s")
    nm = sst["nominal_minus_true_mm_s"]["A"]
    figs["nominal_minus_true"] = _fig(nm[1], "mm/s", "SST nominal minus true", "study < +-35 mm/s",
                                      f"{nm[0]:+.1f} / {nm[1]:+.1f} mm/s")
    nc = sst["nonconverged"]
    figs["light_time"] = _fig(sum(nc.values()), "", f"light-time solutions not converged of {sst['epochs']:,} per link",
                              "study lost 15", f"{sum(nc.values())} (worst residual {sst['worst_light_time_residual_m']:.0e} m)")
    d = sst["one_way_difference_um_s"]
    figs["one_way_difference"] = _fig(max(abs(x) for x in d), "um/s", "the two one-way rates' difference",
                                      "study +-100 um/s", f"{d[0]:+.0f} / {d[1]:+.0f} um/s")
    rec_all = _json(folder / "recovery", "stage.json")
    rec = rec_all["results"]
    for case in ("control", "full"):
        c = rec[case]
        figs[f"recovery_{case}"] = _fig(c["achieved_rms_um_s"], "um/s", f"gravity recovery ({rec['coefficients']} "
                                        f"coefficients, {rec['arcs']} daily arcs), {case} truth: range-rate residual RMS",
                                        "", f"{c['start_rms_um_s']:,.0f} -> {c['achieved_rms_um_s']:,.2f} um/s in "
                                        f"{len(c['iterations'])} iterations")
        rad = [v["radial"][2] for v in c["rtn_after"].values()]
        figs[f"recovery_{case}_orbit"] = _fig(max(rad), "m", f"... {case}: orbit error after the recovery, radial / "
                                              "along / cross RMS (GRM-1)", "",
                                              " / ".join(f"{c['rtn_after']['GRM-1'][k][2]:.1f}"
                                                         for k in ("radial", "along", "cross")) + " m")
        de = c["degree_errors_recovered"]
        dn = c["degree_errors_nominal"]
        better = sum(1 for n in de if n in dn and de[n]["error"] < dn[n]["error"])
        figs[f"recovery_{case}_degrees"] = _fig(better, "", f"... {case}: degrees recovered closer to the truth than the "
                                                "nominal field", "", f"{better} of {len(de)}")
    figs["recovery_s"] = _fig(rec_all["seconds"], "s", "the recovery, both truths", "")
    return figs


# ----------------------------------------------------------------------------- od formation
def _formation(folder) -> dict:
    out = _json(folder, "report.json")
    t1 = out["table1_pitch_deg"]
    figs = {}
    for alt, comp in t1["computed"].items():
        figs[f"pitch_{alt}"] = _fig(comp[-1], "deg", f"Table 1: pitch at {alt} km for 100 / 170 / 270 / 500 km apart",
                                    "paper " + ", ".join(f"{x:.2f}" for x in t1["paper"][alt]),
                                    ", ".join(f"{x:.2f}" for x in comp))
    pr = out["table2_prediction"]
    figs["prediction"] = _fig(pr["t_cyc_days"], "d", "Table 2 prediction: Da_max / t_cyc",
                              f"paper {pr['paper']['da_max_m']} m / {pr['paper']['t_cyc_days']} d",
                              f"{pr['da_max_m']:.1f} m / {pr['t_cyc_days']:.0f} d")
    for row in out["table2_simulation"]:
        p = row["paper"]
        key = "cycle_constrained" if row["fill_box"] else "cycle_free"
        tc = f"{row['t_cyc_days']:.0f} d" if row["cycle_closed"] else f"not closed in {row['days_simulated']:.0f} d"
        figs[key] = _fig(row["dL_max_km"], "km", f"Table 2 simulation, {row['label']} (outputs: {row['outputs']}): "
                         "DL_max / Da_max / t_cyc", f"paper {p['dL_max_km']} km / {p['da_max_m']} m / {p['t_cyc_days']} d",
                         f"{row['dL_max_km']:.1f} km / {row['da_max_m']:.1f} m / {tc}")
    cb = out["correction_burn"]
    figs["correction_burn"] = _fig(cb["dv_cm_s"], "cm/s", f"correcting burn: dv / fuel at Isp {cb['isp_s']:g} s / duration",
                                   f"paper {cb['paper']['dv_cm_s']} cm/s / {cb['paper']['fuel_g']} g / "
                                   f"{cb['paper']['duration_s']} s (its fuel implies Isp {cb['paper_fuel_implies_isp_s']:.0f} s)",
                                   f"{cb['dv_cm_s']:.2f} cm/s / {cb['fuel_g']:.1f} g / {cb['duration_s']:.0f} s")
    sep = out["separation"]
    figs["separation"] = _fig(sep["drift_per_orbit_m"] / 1e3, "km", "separation: drift per orbit / days to 220 km",
                              "paper ~5 km per orbit / 3-4 d",
                              f"{sep['drift_per_orbit_m'] / 1e3:.2f} km / {sep['time_to_target_days']:.2f} d")
    stop = out["drift_stop"]["iterations"][-1]
    dv = sum(b[1] for b in stop["plan"])
    figs["drift_stop"] = _fig(dv, "m/s", "drift stop: dv / residual drift per orbit",
                              f"paper {out['drift_stop']['paper']['dv_m_s']} m/s",
                              f"{dv:.3f} m/s / {stop['drift_per_orbit_m']:+.1f} m")
    figs["mean_sma"] = _fig(out["mean_sma_difference"]["scatter_m"], "m", "mean semi-major-axis difference of the pair "
                            "from TLE fits over a day, scatter", "paper < 1 m")
    rp = out["relative_pointing"]
    figs["pointing"] = _fig(rp["pitch_max"] * 1e3, "mrad", "TLE-based line of sight over a week: pitch / yaw, largest",
                            f"budget {rp['paper']['budget_mrad']} mrad (paper typical {rp['paper']['typical_mrad']})",
                            f"{rp['pitch_max'] * 1e3:.3f} / {rp['yaw_max'] * 1e3:.3f} mrad")
    return figs


#: shipped folder -> the extractor of its figures
SHIPPED = {"calibrate": _calibrate, "formation": _formation, "sentinel3a": _sentinel, "grace-b-gps": _gps, "lageos2-fit": _lageos, "grace-table1": _table1, "grace-detection": _detection,
           "calibration-budget": _budget, "dragfree": _dragfree, "grm-study": _grm}


def shipped_figures(name: str, root: Path | None = None) -> dict:
    """{"figures", "commit", "command", "folder"} of the shipped run ``name``; the commit is None where
    the run predates reports naming it."""
    if name not in SHIPPED:
        raise KeyError(f"no shipped run {name!r} (known: {', '.join(sorted(SHIPPED))})")
    folder = (root or RESULTS) / name
    foot = read_footer(folder / "report.md")
    return {"figures": SHIPPED[name](folder), "commit": foot["commit"] if foot else None,
            "command": f"od {foot['command']} {foot['job']}".strip() if foot else None,
            "folder": f"data/results/{name}/"}
