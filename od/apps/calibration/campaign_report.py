"""The campaign report, rebuilt from the task files: ``campaign.csv`` (every case, burn, method and
seed), ``table1.csv`` (seed 001 Table 1 beside the paper), ``report.md`` (the tables, which method
wins where, the run's wall time) and the figures: calibration error against burn duration, against
the truth and relative to the telemetry (Fig. 2); residual RMS without and with calibration (Fig. 3);
along-track empirical accelerations (Fig. 4); RTN orbit error around the burns (Figs. 5-6).

The telemetry method's scale factor f is applied here, as operations do: for each burn, the running
mean of the efficiencies the precise method found on the burns before it in time (1 for the first),
whatever order the job lists its cases in.  A task that failed, did not converge or is flagged degraded is listed, never averaged in.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from models.files import atomic_write_text, save_figure
from models.time import Epoch

from ..study import Records
from ..study.figures import pyplot
from ..study.report import Report
from .run import csv_text

COLUMNS = ("case", "burn", "method", "seed", "duration_s", "converged", "degraded", "dv_cm_s", "sigma_cm_s",
           "true_dv_cm_s", "error_percent", "relative_to_telemetry_percent", "degraded_reason")


def _load(camp, folder: Path):
    """The finished and the failed task records of the campaign's current cases."""
    records = [r for r in Records(folder / "tasks").all() if "case" in r and r.get("stage") is None]
    current = {(c, m, s) for c in camp.order for m in camp.methods for s in camp.seeds}
    tasks = [r for r in records if r.get("status") == "done" and (r["case"], r["method"], r["seed"]) in current]
    failed = [r for r in records if r.get("status") != "done" and (r["case"], r["method"], r["seed"]) in current]
    return tasks, failed


def chronological(camp) -> list:
    """The campaign's cases in the time order of their first burns (the order f accumulates in)."""
    origin = Epoch("2000-01-01T12:00:00", "UTC")

    def first_burn(case):
        c = camp.jobs[case].case
        return min(float((c.epoch + b.start) - origin) for b in c.burns) if c.burns else math.inf
    return sorted(camp.order, key=first_burn)


def campaign_rows(camp, tasks):
    """One row per case, burn, method and seed, in time order; the telemetry rows with the running-mean
    f of the earlier burns applied."""
    by = {(t["case"], t["method"], t["seed"]): t for t in tasks}
    rows = []
    for seed in camp.seeds:
        history = []                                     # precise efficiencies of earlier burns (this seed)
        for case in chronological(camp):
            job = camp.jobs[case]
            durations = {b.name: b.duration for b in job.case.burns}
            tel = by.get((case, "telemetry", seed))
            pre = by.get((case, "precise", seed))
            for method in camp.methods:
                t = by.get((case, method, seed))
                if t is None:
                    continue
                r = t["result"]
                for k, b in enumerate(r["burns"]):
                    row = {"case": case, "burn": b["name"], "method": method, "seed": seed,
                           "duration_s": durations.get(b["name"]), "converged": r["converged"],
                           "degraded": bool(b.get("degraded")) or not r["converged"],
                           **{c: b.get(c) for c in ("dv_cm_s", "sigma_cm_s", "true_dv_cm_s", "error_percent",
                                                    "degraded_reason")}}
                    if method == "telemetry":
                        # operations: f is the running mean of the earlier precise calibrations; the
                        # variants of an error budget are not a sequence, so they keep the job's f
                        f = job.case.telemetry_scale if camp.variants else \
                            (float(np.mean(history)) if history else 1.0)
                        row["dv_cm_s"] = b["dv_cm_s"] * f / job.case.telemetry_scale
                        row["sigma_cm_s"] = b["sigma_cm_s"] * f / job.case.telemetry_scale
                        row["error_percent"] = 100 * (row["dv_cm_s"] - b["true_dv_cm_s"]) / b["true_dv_cm_s"]
                        row["scale_factor"] = f
                    rows.append(row)
            # relative to the telemetry value, as the paper must (it has no truth)
            tel_dv = {r["burn"]: r["dv_cm_s"] for r in rows if r["case"] == case and r["method"] == "telemetry"
                      and r["seed"] == seed}
            for r in rows:
                if r["case"] == case and r["seed"] == seed and r["burn"] in tel_dv and r["method"] != "telemetry" \
                        and r["dv_cm_s"] is not None and math.isfinite(r["dv_cm_s"]):
                    r["relative_to_telemetry_percent"] = 100 * (r["dv_cm_s"] - tel_dv[r["burn"]]) / tel_dv[r["burn"]]
            if pre is not None and pre["result"]["converged"] and tel is not None:
                for bp, bt in zip(pre["result"]["burns"], tel["result"]["burns"]):
                    if not bp.get("degraded"):
                        # efficiency = calibrated dv / Tsiolkovsky dv at f = 1
                        history.append(bp["dv_cm_s"] / (bt["dv_cm_s"] / job.case.telemetry_scale))
    return rows


def write_campaign_report(camp, folder: Path, run_info: dict):
    tasks, failed = _load(camp, folder)
    rows = campaign_rows(camp, tasks)
    atomic_write_text(folder / "campaign.csv", csv_text(rows, COLUMNS + ("scale_factor",)))
    table1 = _table1(camp, tasks)
    atomic_write_text(folder / "table1.csv", csv_text(table1, ("case", "duration_s", "paper_points",
                                                                "paper_no_calibration_cm", "paper_calibrated_cm",
                                                                "points", "no_calibration_cm", "calibrated_cm")))
    stats = _method_stats(rows)
    budget = _budget(camp, rows) if camp.variants else None
    md = _markdown(camp, rows, table1, stats, failed, run_info)
    if "detection" in camp.methods:
        md += _detection_markdown(camp, tasks)
    if budget:
        atomic_write_text(folder / "budget.csv", csv_text(budget, ("case", "method", "source", "seeds",
                                                                   "rms_error_percent", "mean_error_percent",
                                                                   "effect_rms_percent", "share_percent")))
        md += _budget_markdown(budget)
        _budget_figure(folder / "error_budget.png", budget)
    report = Report()
    report.lines(md.splitlines())
    report.write(folder / "report.md")
    if rows:
        _fig2(folder / "fig2_calibration_vs_duration.png", rows, camp)
    _fig3(folder / "fig3_residuals.png", camp, tasks)
    _fig4(folder / "fig4_empirical_along_track.png", camp, tasks)
    _fig56(folder / "fig5_6_orbit_error_rtn.png", camp, tasks)
    return {"rows": rows, "table1": table1, "stats": stats, "failed": failed, "budget": budget}


def _detection_markdown(camp, tasks):
    """Hit rate, start-time and dv errors, false alarms of the detection tasks."""
    det = [t for t in tasks if t["method"] == "detection"]
    if not det:
        return ""
    L = ["", "## Maneuver detection (burn epochs withheld)", "",
         "| case | seed | burns | found | false alarms | rejected candidates | gaps with a possible maneuver | "
         "start error [s] | start sigma [s] | duration error [s] | dv error [%] |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    hits = total = fa = in_gap = 0
    start_err = []
    for t in sorted(det, key=lambda t: (camp.order.index(t["case"]) if t["case"] in camp.order else 0, t["seed"])):
        r = t["result"]
        hits += r["hits"]
        total += r["burns_count"]
        fa += r["false_alarms"]
        in_gap += sum(1 for b in t["burns_truth"] if b["name"] in r.get("missed", [])
                      and any(a <= b["true_start_s"] <= e for a, e in r.get("in_data_gaps", [])))
        for b in r["burns"] if isinstance(r["burns"], list) else []:
            start_err.append(b["start_error_s"])
        se = "; ".join(f"{b['start_error_s']:+.1f}" for b in r["burns"]) or "-"
        ss = "; ".join(_fmt(b["start_sigma_s"], ".1f") for b in r["burns"]) or "-"
        de = "; ".join(f"{b['duration_error_s']:+.1f}" for b in r["burns"]) or "-"
        ve = "; ".join(f"{b['error_percent']:+.2f}" for b in r["burns"]) or "-"
        L.append(f"| {t['case']} | {t['seed']} | {r['burns_count']} | "
                 f"{r['hits']} | {r['false_alarms']} | {r['rejected_candidates']} | "
                 f"{'; '.join(f'{a / 3600:.1f}-{b / 3600:.1f} h' for a, b in r.get('in_data_gaps', [])) or '-'} | "
                 f"{se} | {ss} | {de} | {ve} |")
    e = np.abs(np.array(start_err)) if start_err else np.array([np.nan])
    seen = total - in_gap
    L += ["", f"Found {hits} of the {seen} burns with tracking around them"
          + (f" ({100 * hits / seen:.0f} %)" if seen else "")
          + (f"; the {in_gap} burn(s) inside data gaps are reported as possible maneuvers in their gap, "
             "not localisable" if in_gap else "")
          + f"; false alarms {fa}; start error median {np.nanmedian(e):.1f} s, max {np.nanmax(e):.1f} s."]
    return "\n".join(L) + "\n"


def _budget(camp, rows):
    """Per base case, method and error source: the effect of the source alone on the dv error, seed
    by seed against the 'none' variant of the same seed (same tracking noise: the difference is the
    source's), its RMS over the seeds, and its share of the sum of the single-source variances."""
    out = []
    err = {}
    for r in rows:
        if r["case"] not in camp.variants or r["degraded"] or r["error_percent"] is None \
                or not math.isfinite(r["error_percent"]):
            continue
        base, source = camp.variants[r["case"]]
        err[(base, r["method"], source, r["seed"])] = r["error_percent"]
    for base in dict.fromkeys(b for b, _ in camp.variants.values()):
        for method in camp.methods:
            sources = list(dict.fromkeys(src for (b, m, src, _) in err if b == base and m == method))
            if not sources:
                continue
            effect, raw = {}, {}
            for src in sources:
                seeds = [s for s in camp.seeds if (base, method, src, s) in err]
                raw[src] = np.array([err[(base, method, src, s)] for s in seeds])
                paired = [err[(base, method, src, s)] - err[(base, method, "none", s)] for s in seeds
                          if (base, method, "none", s) in err]
                effect[src] = np.array(paired) if src not in ("none",) and paired else raw[src]
            # the shares: each source's effect, and the floor that remains without any source (the
            # tracking noise and the truth-versus-estimation model differences), of their sum
            singles = {k: float(np.mean(v ** 2)) for k, v in effect.items() if k != "all"}
            total = sum(singles.values()) or 1.0
            for src in sources:
                v = raw[src]
                out.append({"case": base, "method": method, "source": src, "seeds": int(v.size),
                            "rms_error_percent": float(np.sqrt(np.mean(v ** 2))),
                            "mean_error_percent": float(np.mean(v)),
                            "effect_rms_percent": float(np.sqrt(np.mean(effect[src] ** 2))),
                            "share_percent": 100 * singles[src] / total if src in singles else None})
    return out


def _budget_markdown(budget):
    L = ["", "## Error budget (Monte Carlo, each source alone)", "",
         "RMS dv error over the seeds with one error source on; its effect is the difference from the "
         "'none' run of the same seed (same tracking noise), and the share is the effect's variance over "
         "the sum of the single-source effect variances and the 'none' variance. 'none' is the floor that "
         "remains without any error source (the tracking noise, and the truth and estimation models still "
         "differ); 'all' has every source at once.", "",
         "| case | method | source | seeds | RMS error [%] | mean error [%] | effect RMS [%] | share [%] |",
         "|---|---|---|---|---|---|---|---|"]
    for b in sorted(budget, key=lambda r: (r["case"], r["method"], -(r["share_percent"] or -1))):
        L.append(f"| {b['case']} | {b['method']} | {b['source']} | {b['seeds']} | {b['rms_error_percent']:.3f} | "
                 f"{b['mean_error_percent']:+.3f} | {b['effect_rms_percent']:.3f} | {_fmt(b['share_percent'], '.1f')} |")
    doms = {}
    for b in budget:
        if b["share_percent"] is not None:
            key = (b["case"], b["method"])
            if key not in doms or b["share_percent"] > doms[key]["share_percent"]:
                doms[key] = b
    L += ["", "Dominant source per method: " + "; ".join(
        f"{m} ({c}): {_source_label(b['source'])} ({b['share_percent']:.0f} %)"
        for (c, m), b in sorted(doms.items())) + ".",
        "Beside the paper: precise 0.96 %, operational 3.81 % mean calibration error (real data, relative to "
        "the telemetry); 'all' above is this simulation's figure for the same methods."]
    return "\n".join(L) + "\n"


def _source_label(source):
    return "the floor without any error source (tracking noise, model differences)" if source == "none" else source


def _budget_figure(path, budget):
    plt = pyplot()
    methods = list(dict.fromkeys(b["method"] for b in budget))
    fig, ax = plt.subplots(1, len(methods), figsize=(4.5 * len(methods), 4), squeeze=False)
    for a, m in zip(ax[0], methods):
        sel = [b for b in budget if b["method"] == m]
        sel.sort(key=lambda b: b["rms_error_percent"])
        a.barh([b["source"] for b in sel], [b["rms_error_percent"] for b in sel],
               color=["grey" if b["source"] in ("all", "none") else "tab:blue" for b in sel])
        a.set_xscale("log")
        a.set_title(m)
        a.set_xlabel("RMS dv error [%]")
    fig.tight_layout()
    save_figure(fig, path)


def _table1(camp, tasks):
    by = _first_seed(camp, tasks)
    out = []
    for case in camp.order:
        paper = camp.paper.get(case, {})
        nc, pr = by.get((case, "no-calibration")), by.get((case, "precise"))
        slr = lambda t: (t["result"].get("slr") or {}) if t else {}
        out.append({"case": case, "duration_s": "+".join(f"{b.duration:g}" for b in camp.jobs[case].case.burns),
                    "paper_points": paper.get("slr_points"), "paper_no_calibration_cm": paper.get("slr_no_calibration_cm"),
                    "paper_calibrated_cm": paper.get("slr_calibrated_cm"),
                    "points": slr(pr).get("window_n"),
                    "no_calibration_cm": 100 * slr(nc)["rms_window_m"] if slr(nc).get("window_n") else None,
                    "calibrated_cm": 100 * slr(pr)["rms_window_m"] if slr(pr).get("window_n") else None})
    return out


def _method_stats(rows):
    stats = {}
    for m in dict.fromkeys(r["method"] for r in rows):
        good = [r for r in rows if r["method"] == m and not r["degraded"] and r["error_percent"] is not None
                and math.isfinite(r["error_percent"])]
        bad = [r for r in rows if r["method"] == m and r not in good]
        e = np.array([abs(r["error_percent"]) for r in good])
        rel = np.array([abs(r["relative_to_telemetry_percent"]) for r in good
                        if r.get("relative_to_telemetry_percent") is not None])
        stats[m] = {"n": len(good), "excluded": len(bad),
                    "mean_abs_error_percent": float(e.mean()) if e.size else None,
                    "max_abs_error_percent": float(e.max()) if e.size else None,
                    "mean_abs_relative_to_telemetry_percent": float(rel.mean()) if rel.size else None}
    return stats


PAPER_MEAN = {"precise": 0.96, "operational": 3.81}


def _fmt(v, spec=".2f"):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


def _markdown(camp, rows, table1, stats, failed, info):
    L = [f"# Campaign {camp.name}", "",
         f"{info['ran']} tasks run ({info['failed']} failed), {info['skipped']} skipped (done earlier), in "
         f"{info['wall_s']:.1f} s on {info['workers']} worker(s){' (serial)' if info.get('serial') else ''}.", "",
         "## Calibration error per method", "",
         "| method | burns | excluded | mean abs error [%] | max abs error [%] | mean abs vs telemetry [%] | paper [%] |",
         "|---|---|---|---|---|---|---|"]
    for m, s in stats.items():
        L.append(f"| {m} | {s['n']} | {s['excluded']} | {_fmt(s['mean_abs_error_percent'], '.3f')} | "
                 f"{_fmt(s['max_abs_error_percent'], '.3f')} | {_fmt(s['mean_abs_relative_to_telemetry_percent'], '.3f')} "
                 f"| {_fmt(PAPER_MEAN.get(m))} |")
    L += ["", "The paper's figures are relative to the telemetry (it has no truth); ours are against the "
              "simulated truth, and relative to our telemetry in the column before.", "",
          "## Per burn", "", "| case | burn | duration [s] | " + " | ".join(camp.methods) + " |",
          "|---|---|---|" + "---|" * len(camp.methods)]
    seed = camp.seeds[0]
    keyed = {(r["case"], r["burn"], r["method"]): r for r in rows if r["seed"] == seed}
    for case in camp.order:
        for b in camp.jobs[case].case.burns:
            cells = []
            for m in camp.methods:
                r = keyed.get((case, b.name, m))
                if r is None:
                    cells.append("-" if m != "no-calibration" else "(no burn)")
                else:
                    e = r["error_percent"]
                    cells.append(("-" if e is None or not math.isfinite(e) else f"{e:+.3f} %")
                                 + (" (degraded)" if r["degraded"] else ""))
            L.append(f"| {case} | {b.name} | {b.duration:g} | " + " | ".join(cells) + " |")
    L += ["", "## Table 1: SLR residual RMS within 2 h of the burn, above 35 deg", "",
          "| case | dt [s] | paper points | paper no calib. [cm] | paper with calib. [cm] | points | no calib. [cm] | with calib. [cm] |",
          "|---|---|---|---|---|---|---|---|"]
    for t in table1:
        L.append(f"| {t['case']} | {t['duration_s']} | {_fmt(t['paper_points'], 'd')} | "
                 f"{_fmt(t['paper_no_calibration_cm'], '.1f')} | {_fmt(t['paper_calibrated_cm'], '.1f')} | "
                 f"{_fmt(t['points'], 'd')} | {_fmt(t['no_calibration_cm'], '.1f')} | {_fmt(t['calibrated_cm'], '.1f')} |")
    L += ["", "## Which method wins where", ""]
    L += _winners(rows, camp)
    if failed or any(r["degraded"] for r in rows):
        L += ["", "## Not averaged in", ""]
        for r in rows:
            if r["degraded"]:
                L.append(f"- {r['case']} {r['burn']} {r['method']} (seed {r['seed']}): "
                         f"{r.get('degraded_reason') or 'not converged'}")
        for f in failed:
            L.append(f"- {f['case']} {f['method']} (seed {f['seed']}): FAILED: {f['error']}")
    return "\n".join(L) + "\n"


def _winners(rows, camp):
    out = []
    classes = (("short (< 100 s)", 0, 100), ("medium (100-300 s)", 100, 300), ("long (>= 300 s)", 300, 1e9))
    for label, a, b in classes:
        best = []
        for m in camp.methods:
            e = [abs(r["error_percent"]) for r in rows if r["method"] == m and a <= r["duration_s"] < b
                 and not r["degraded"] and r["error_percent"] is not None and math.isfinite(r["error_percent"])]
            if e:
                best.append((float(np.mean(e)), m, len(e)))
        if best:
            best.sort()
            out.append(f"- {label}: {best[0][1]} ({best[0][0]:.3f} % mean abs error over {best[0][2]} burn(s))"
                       + "".join(f"; then {m} {v:.3f} %" for v, m, _ in best[1:]))
    degraded = sorted({(r["case"], r["method"]) for r in rows if r["degraded"]})
    if degraded:
        out.append("- flagged degraded (excluded above): " + ", ".join(f"{c} {m}" for c, m in degraded))
    return out or ["- no converged calibrations"]




def _fig2(path, rows, camp):
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for j, (m, mk) in enumerate(zip(camp.methods, "osd^v")):
        colour = f"C{j}"                                 # one colour per method in both panels
        sel = [r for r in rows if r["method"] == m and r["error_percent"] is not None
               and math.isfinite(r["error_percent"])]
        if not sel:
            continue
        for a, key in zip(ax, ("error_percent", "relative_to_telemetry_percent")):
            pts = [(r["duration_s"], r[key], r["degraded"]) for r in sel if r.get(key) is not None]
            if pts:
                good = [(d, e) for d, e, g in pts if not g]
                bad = [(d, e) for d, e, g in pts if g]
                if good:
                    a.plot(*zip(*good), mk, label=m, ms=6, color=colour)
                if bad:
                    a.plot(*zip(*bad), mk, mfc="none", ms=9, color="grey", label=f"{m} (degraded)")
    ax[0].set_title("dv error against the truth")
    ax[1].set_title("dv relative to the telemetry value (as the paper)")
    for a in ax:
        a.axhline(0, color="k", lw=0.6)
        a.set_xlabel("burn duration [s]")
        a.set_ylabel("[%]")
        a.set_xscale("log")
        a.set_xticks([25, 50, 100, 200, 500], ["25", "50", "100", "200", "500"])
        a.minorticks_off()
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def _first_seed(camp, tasks):
    """{(case, method): task} of the campaign's first seed (the figures show one realisation)."""
    return {(t["case"], t["method"]): t for t in tasks if t["seed"] == camp.seeds[0]}


def _fig3(path, camp, tasks):
    plt = pyplot()
    by = _first_seed(camp, tasks)
    cases = [c for c in camp.order if (c, "precise") in by or (c, "no-calibration") in by]
    if not cases:
        return
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    x = np.arange(len(cases))
    for j, (m, off) in enumerate((("no-calibration", -0.2), ("precise", 0.2))):
        for a, kind, scale, unit in ((ax[0], "gps_code", 1.0, "m"), (ax[1], "gps_phase", 100.0, "cm")):
            v = [((by.get((c, m)) or {}).get("series", {}).get("residual_rms") or {}).get(kind) for c in cases]
            v = [np.nan if q is None else q * scale for q in v]
            a.bar(x + off, v, width=0.4, label=m)
            a.set_ylabel(f"{kind} RMS [{unit}]")
            a.set_yscale("log")
    ax[0].legend()
    ax[1].set_xticks(x, cases, rotation=30, ha="right")
    ax[1].set_xlabel("case")
    ax[0].set_title("ionosphere-free residual RMS without and with calibration")
    fig.tight_layout()
    save_figure(fig, path)


def _fig4(path, camp, tasks):
    plt = pyplot()
    by = _first_seed(camp, tasks)
    cases = [c for c in camp.order if (c, "precise") in by and (c, "no-calibration") in by]
    if not cases:
        return
    fig, ax = plt.subplots(len(cases), 2, figsize=(12, 2.2 * len(cases)), squeeze=False, sharex=True)
    for i, c in enumerate(cases):
        marks = [b.start for b in camp.jobs[c].case.burns]
        for j, m in enumerate(("no-calibration", "precise")):
            s = by[(c, m)].get("series", {})
            xs, ys = [], []
            for (t0, t1), v in zip(s.get("intervals", []), s.get("emp_T", [])):
                xs += [t0 / 3600, t1 / 3600, np.nan]
                ys += [v * 1e9, v * 1e9, np.nan]
            ax[i, j].plot(xs, ys, "b-", label="along-track empirical acceleration")
            for n, t in enumerate(marks):
                ax[i, j].axvline(t / 3600, color="r", lw=0.8, label="burn" if n == 0 else "_burn")
            ax[i, j].set_title(f"{c}: {m}", fontsize=9)
            ax[i, j].set_ylabel("T [nm/s^2]", fontsize=8)
    for a in ax[-1]:
        a.set_xlabel("time [h]")
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def _fig56(path, camp, tasks):
    plt = pyplot()
    by = _first_seed(camp, tasks)
    cases = [c for c in camp.order if (c, "precise") in by]
    if not cases:
        return
    fig, ax = plt.subplots(len(cases), 1, figsize=(10, 2.2 * len(cases)), squeeze=False, sharex=False)
    for i, c in enumerate(cases):
        s = by[(c, "precise")].get("series", {})
        if "t" not in s:
            continue
        t = np.asarray(s["t"]) / 3600
        d = np.asarray(s["d_rtn"]) * 100
        for j, (lab, col) in enumerate((("R", "tab:red"), ("T", "tab:blue"), ("N", "tab:green"))):
            ax[i, 0].plot(t, d[:, j], color=col, lw=0.7, label=lab)
        for b in camp.jobs[c].case.burns:
            ax[i, 0].axvline(b.start / 3600, color="r", lw=0.8)
        ax[i, 0].set_title(f"{c}: precise orbit - truth", fontsize=9)
        ax[i, 0].set_ylabel("[cm]")
    ax[0, 0].legend(loc="upper right", fontsize=8)
    ax[-1, 0].set_xlabel("time since the case epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)
