"""``report.md`` of a GRM study folder: each finished stage's results beside the study's tables."""
from __future__ import annotations

from ..study.report import Report
from .truth import repeat_table_rows


def _truth_section(job, res):
    out = ["## Truth orbits (§3.2, Tables 3.2-3.3)", ""]
    names = [s.name for s in job.satellites]
    f0 = res[names[0]]
    out += [f"Field: {f0['field']} to degree {f0['degree']}; order-{job.order} Adams {job.corrector.upper()} at {job.step:g} s, "
            f"{job.n_steps:,} steps ({job.n_steps + 1:,} epochs) per satellite, Encke about the Table 2.3 references.", ""]
    out += ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    rows = [("force evaluations", "evaluations", "{:,}"), ("rectifications", "rectifications", "{}"),
            ("largest Encke deviation [km]", "max_encke_deviation_km", "{:.2f}"),
            ("wall time [s]", "seconds", "{:.0f}"), ("per evaluation [us]", "us_per_evaluation", "{:.0f}")]
    for label, key, fmt in rows:
        out.append(f"| {label} | " + " | ".join(fmt.format(res[n][key]) for n in names) + " |")
    out += [f"Ground-track repeat at T = {job.repeat:,.3f} s (32 sidereal days in the study; Table 3.3, the study's values in brackets):", "",
            "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    out += repeat_table_rows(res, names)
    if "final_position_difference_m" in f0:
        out += ["", "State at T = 2,757,250.896 s against Table 3.2 (this run minus the study):", ""]
        for k, n in enumerate(names):
            d = res[n]["final_minus_study_m"]
            dv = res[n]["final_minus_study_mm_s"]
            out.append(f"- {n}: position {d[0]:+.1f}, {d[1]:+.1f}, {d[2]:+.1f} m (|d| = "
                       f"{res[n]['final_position_difference_m']:.1f} m); velocity {dv[0]:+.1f}, {dv[1]:+.1f}, "
                       f"{dv[2]:+.1f} mm/s")
    if "along_track_drift_km" in f0:
        out += ["", "Mean along-track drift from the Table 2.3 references (designed for the study's field) over the "
                "repeat period: " + "; ".join(
                    f"{n} {res[n]['along_track_drift_km']:+.1f} km (mean motion {res[n]['mean_motion_offset_rad_s']:+.2e} "
                    f"rad/s, i.e. a mean semi-major axis {res[n]['equivalent_mean_sma_offset_m']:+.1f} m off the one the "
                    f"reference implies)" for n in names) + "."]
    out += ["", "![truth](truth/truth_orbits.png)", ""]
    return out


def write_report(job, folder, root):
    """``report.md`` in ``root`` from the stage records of the study folder."""
    lines = [f"# GRM orbit simulation study: {job.name}", ""]
    if job.truth.synthetic:
        lines += [f"The truth field above the file's degree is synthetic (seeded Kaula rule, seed {job.truth.seed}).", ""]
    res = folder.results("truth")
    if res:
        try:
            lines += _truth_section(job, res)
        except (KeyError, TypeError, IndexError):
            lines += ["## truth", "", f"The truth stage's record is in an older form: run 'od grm {job.path} "
                      "--stage truth --redo' to refresh them.", ""]
    for stage in ("design", "nominal", "sst", "recovery"):
        f = folder.results(stage)
        if f:
            from importlib import import_module
            try:
                lines += import_module(f".{stage}", __package__).report_section(job, f)
            except (KeyError, TypeError, IndexError):
                lines += [f"## {stage}", "", f"The {stage} stage's record is in an older form: run "
                          f"'od grm {job.path} --stage {stage} --redo' to refresh them.", ""]
    report = Report()
    report.lines(lines)
    rows = []
    for stage in ("truth", "design", "nominal", "sst", "recovery"):
        d = folder.record(stage)
        if d is not None:
            mem = d.get("peak_memory_mb")
            rows.append([stage, f"{d['seconds']:.0f}", f"{mem:.0f}" if mem is not None else "-"])
    if rows:
        report.heading("Cost")
        report.table(["stage", "wall [s]", "peak memory [MB]"], rows)
        report.para("The study's truth run took 19.2 CPU hours on the Cray X-MP/24 (1.38 million evaluations).")
    report.write(root / "report.md")
