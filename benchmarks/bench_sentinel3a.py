"""Sentinel-3A's four burns of January-February 2022 from real laser ranges: the figures of the case.

Targets: SLR residuals <= 3 cm RMS in every calibrated arc (the no-burn baseline beside them); each
burn's dv from the across arc against the after-minus-before check within its scaled sigmas; the
held-out passes after each burn <= 5 cm RMS; detection of all four burns within 15 min of the plan,
no false alarm; the whole case in <= 5 min on this 2-core machine.  Prints each figure with its target.
Run: python benchmarks/bench_sentinel3a.py [--no-detection]
"""
import argparse
import tempfile
import os
import time
from pathlib import Path

from models.files import DATA_DIR
from od.apps.fit import STUDY, load_fit_job
from od.apps.study import Runner, run_study
from results import figure, record

JOB = DATA_DIR / "jobs" / "sentinel3a_maneuvers.toml"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-detection", action="store_true")
    args = ap.parse_args()
    job = load_fit_job(JOB)
    if args.no_detection:
        from dataclasses import replace
        job = replace(job, detection=None)
    t0 = time.perf_counter()
    # as `od fit` runs it: one worker process per core
    folder = run_study(STUDY, job, Path(tempfile.mkdtemp(prefix="odbench-")), runner=Runner(), log=lambda *a: None)
    wall = time.perf_counter() - t0
    out = folder.results("fit")
    print(f"whole case: {wall:.0f} s (target 300 s)")
    figs = {"case_s": figure(wall, "s", "the whole case (calibration arcs, baselines, held-out passes, detection), "
                             f"as `od fit` runs it ({os.cpu_count()} worker processes)",
                             "<= 300 s")}
    for g in out["groups"]:
        names = "+".join(g["burns"])
        r = g["rms_m"]
        print(f"{names}: SLR RMS across {r['across'] * 100:.2f} cm (target 3), no burn {r['baseline'] * 100:.1f} cm, "
              f"before {r['pre'] * 100:.2f}, after {r['post'] * 100:.2f} cm; held-out passes "
              f"{g['held_out']['rms_m'] * 100:.1f} cm RMS over {g['held_out']['count']} ranges (target 5)")
        key = names.replace("+", "_")
        figs[f"{key}_across_cm"] = figure(r["across"] * 100, "cm", f"{names}: SLR RMS of the arc across the burn(s)",
                                          "<= 3 cm")
        figs[f"{key}_held_out_cm"] = figure(g["held_out"]["rms_m"] * 100, "cm", f"{names}: held-out passes after it, "
                                            "RMS", "<= 5 cm")
        figs[f"{key}_check_sigmas"] = figure(max(abs(d) for d in g["difference_sigmas"]), "sigma",
                                             f"{names}: across-arc dv minus after-minus-before, largest component",
                                             "within the scaled sigmas (<= 3)")
        print("  net dv at t* across / after-before [mm/s]: "
              + ", ".join(f"{a * 1e3:+.3f}/{b * 1e3:+.3f} ({d:.1f} sigma)" for a, b, d in
                          zip(g["net_dv_across_m_s"], g["net_dv_pre_post_m_s"], g["difference_sigmas"])))
    for name, b in out["burns"].items():
        if b["determined"]:
            print(f"{name}: dv R/T/N " + " / ".join(f"{v * 1e3:+.3f} +- {s * 1e3:.3f}" for v, s in
                                                   zip(b["dv_rtn_m_s"], b["sigma_m_s"])) + " mm/s")
        else:
            print(f"{name}: not determined ({b['reason']})")
    det = out.get("detection")
    if det:
        print(f"detection: {len(det['events'])} events, {det['false_alarms']} false alarms (target 0), missed "
              f"{', '.join(det['missed']) or 'none'} (target none)")
        for e in det["events"]:
            off = f"{e['offset_s'] / 60:+.1f} min from {e['planned']}" if e["planned"] else "false alarm"
            print(f"  {e['time']} ({off}; target 15 min), dv T {e['dv_rtn_m_s'][1] * 1e3:+.3f} mm/s")
        figs.update(detected=figure(len([e for e in det["events"] if e["planned"]]), "", "burns detected (of four)",
                                    "4", better="higher"),
                    missed=figure(len(det["missed"]), "", "burns missed", "0"),
                    false_alarms=figure(det["false_alarms"], "", "false alarms", "0"))
    print(f"wrote {record('bench_sentinel3a', figs)}")


if __name__ == "__main__":
    main()
