"""``report.md`` of a GRM study folder: each finished stage's figures beside the study's tables."""
from __future__ import annotations

from models.files import atomic_write_text

from .truth import STUDY_REPEAT


def _truth_section(job, fig):
    out = ["## Truth orbits (§3.2, Tables 3.2-3.3)", ""]
    names = [s.name for s in job.satellites]
    f0 = fig[names[0]]
    out += [f"Field: {f0['field']} to degree {f0['degree']}; order-{job.order} Adams {job.corrector.upper()} at {job.step:g} s, "
            f"{job.n_steps:,} steps ({job.n_steps + 1:,} epochs) per satellite, Encke about the Table 2.3 references.", ""]
    out += ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    rows = [("force evaluations", "evaluations", "{:,}"), ("rectifications", "rectifications", "{}"),
            ("largest Encke deviation [km]", "max_encke_deviation_km", "{:.2f}"),
            ("wall time [s]", "seconds", "{:.0f}"), ("per evaluation [us]", "us_per_evaluation", "{:.0f}")]
    for label, key, fmt in rows:
        out.append(f"| {label} | " + " | ".join(fmt.format(fig[n][key]) for n in names) + " |")
    out += [f"Ground-track repeat at T = {job.repeat:,.3f} s (32 sidereal days in the study; Table 3.3, the study's values in brackets):", "",
            "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    rows = [("initial latitude [deg]", "initial_latitude_deg", 0, "{:.5f}"),
            ("final latitude [deg]", "final_latitude_deg", 1, "{:.5f}"),
            ("latitude error [deg]", "latitude_error_deg", 2, "{:.6f}"),
            ("longitude error [deg]", "longitude_error_deg", 3, "{:.6f}"),
            ("ground-track error [km]", "groundtrack_error_km", 4, "{:.3f}"),
            ("time error [s]", "time_error_s", 5, "{:.3f}")]
    for label, key, i, fmt in rows:
        out.append(f"| {label} | " + " | ".join(
            f"{fmt.format(fig[n][key])} ({STUDY_REPEAT[k][i]})" for k, n in enumerate(names)) + " |")
    if "final_position_difference_m" in f0:
        out += ["", "State at T = 2,757,250.896 s against Table 3.2 (this run minus the study):", ""]
        for k, n in enumerate(names):
            d = fig[n]["final_minus_study_m"]
            dv = fig[n]["final_minus_study_mm_s"]
            out.append(f"- {n}: position {d[0]:+.1f}, {d[1]:+.1f}, {d[2]:+.1f} m (|d| = "
                       f"{fig[n]['final_position_difference_m']:.1f} m); velocity {dv[0]:+.1f}, {dv[1]:+.1f}, "
                       f"{dv[2]:+.1f} mm/s")
    if "along_track_drift_km" in f0:
        out += ["", "Mean along-track drift from the Table 2.3 references (designed for the study's field) over the "
                "repeat period: " + "; ".join(
                    f"{n} {fig[n]['along_track_drift_km']:+.1f} km (mean motion {fig[n]['mean_motion_offset_rad_s']:+.2e} "
                    f"rad/s, i.e. a mean semi-major axis {fig[n]['equivalent_mean_sma_offset_m']:+.1f} m off the one the "
                    f"reference implies)" for n in names) + "."]
    out += ["", "![truth](truth/truth_orbits.png)", ""]
    return out


def write_report(job, folder):
    lines = [f"# GRM orbit simulation study: {job.name}", ""]
    if job.truth.synthetic:
        lines += [f"The truth field above the file's degree is synthetic (seeded Kaula rule, seed {job.truth.seed}).", ""]
    fig = folder.figures("truth")
    if fig:
        try:
            lines += _truth_section(job, fig)
        except (KeyError, TypeError, IndexError):
            lines += ["## truth", "", f"The truth stage's figures are in an older form: run 'od grm {job.path} "
                      "--stage truth --redo' to refresh them.", ""]
    for stage in ("nominal", "sst", "recovery"):
        f = folder.figures(stage)
        if f:
            from importlib import import_module
            try:
                lines += import_module(f".{stage}", __package__).report_section(job, f)
            except (KeyError, TypeError, IndexError):
                lines += [f"## {stage}", "", f"The {stage} stage's figures are in an older form: run "
                          f"'od grm {job.path} --stage {stage} --redo' to refresh them.", ""]
    import json
    rows = []
    for stage in ("truth", "nominal", "sst", "recovery"):
        info = folder.stage(stage) / "stage.json"
        if info.exists():
            d = json.loads(info.read_text())
            mem = d["figures"].get("peak_memory_mb")
            rows.append(f"| {stage} | {d['seconds']:.0f} | {mem:.0f} |" if mem is not None else
                        f"| {stage} | {d['seconds']:.0f} | - |")
    if rows:
        lines += ["## Cost", "", "| stage | wall [s] | peak memory [MB] |", "|---|---|---|"] + rows + [
            "", "The study's truth run took 19.2 CPU hours on the Cray X-MP/24 (1.38 million evaluations).", ""]
    atomic_write_text(folder.path / "report.md", "\n".join(lines) + "\n")
