"""``od dragfree [JOB]``: the drag-free cases of seed 003 chapter 4, the adaptive switch, the
attitude law switched off, and (``--mission``) the six months integrated directly.

Everything is written into one run folder (``runs/<name>-<stamp>/``), renamed into place only
when the run has finished: ``results.json`` (every figure), ``report.md``, the PNG figures and
``cases/<case>.npz`` (the per-step, per-firing and lateral-firing records of each case).
"""
from __future__ import annotations

import functools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from models.files import write_json
from models.gravity import load_field

from ..study import Task
from . import dynamics as D
from .simulation import CaseInputs, DragFreeSimulation, orbit_results, orbit_period, sun_table, weather_table
from .tables import STUDY

@functools.lru_cache(maxsize=4)
def _field(name, degree, gm, radius):
    # Table 4.2's constants with the file's coefficients (the study states its own constants)
    return load_field(name, degree).with_constants(gm, radius)


def case_inputs(job, act, span_s: float) -> CaseInputs:
    import erfa
    f = _field(job.gravity, job.degree, job.gm, job.radius)
    j1, j2 = act.epoch.jd("UTC")
    return CaseInputs(act.epoch, f.gm, f.radius, f.degree, f.order, f.tables, float(erfa.gmst82(j1, j2)), job.omega,
                       sun_table(act, span_s), weather_table(act, span_s))


def simulation(job, case, span_s: float, compiled: bool = True) -> DragFreeSimulation:
    return DragFreeSimulation(case_inputs(job, case.activity, span_s), case.physical, job.r0, job.v0, compiled)


def simulate_case(job, case, progress=None) -> dict:
    """One case over ``case.orbits`` revolutions: the Table 4.6/4.7 figures of its first ``job.orbits``,
    its excursion and attitude ranges, and the records for the figures."""
    P = orbit_period(job.gm, job.r0, job.v0)
    span = case.orbits * P
    sim = simulation(job, case, span)
    t0 = time.perf_counter()
    out = sim.run(span, progress=progress)
    seconds = time.perf_counter() - t0
    st = out["steps"]
    res = orbit_results(out["cycles"], out["lateral"], 0.0, job.orbits * P, sim.mdot)
    one = st[:, 0] < job.orbits * P
    s1 = st[one]
    cols = {c: i for i, c in enumerate(D.REC_COLUMNS)}

    def rng(name, scale):
        v = s1[:, cols[name]] * scale
        return [float(v.min()), float(v.max())] if v.size else [math.nan, math.nan]

    # the attitude after the start-up transient (the study's figures settle within the first minutes)
    settled = s1[s1[:, 0] > 600.0] if s1.shape[0] else s1
    res.update({
        "case": case.key, "activity": case.activity.name, "fuel": case.fuel, "variant": case.variant,
        "mass_kg": case.physical.mass, "revolution_s": P, "seconds": seconds,
        "seconds_per_orbit": seconds / case.orbits,
        "status": out["status"], "message": sim.status_message(),
        "x_r_mm": rng("x_r", 1e3), "x_t_mm": rng("x_t", 1e3), "x_n_mm": rng("x_n", 1e3),
        "xd_r_um_s": rng("xd_r", 1e6), "xd_n_um_s": rng("xd_n", 1e6),
        "pitch_deg": [float(np.degrees(settled[:, cols["alpha"]]).min()), float(np.degrees(settled[:, cols["alpha"]]).max())]
        if settled.size else [math.nan, math.nan],
        "yaw_deg": [float(np.degrees(settled[:, cols["beta"]]).min()), float(np.degrees(settled[:, cols["beta"]]).max())]
        if settled.size else [math.nan, math.nan],
        "density": rng("density", 1.0), "drag_t_um_s2": rng("drag_t", 1e6),
        "drag_r_um_s2": rng("drag_r", 1e6), "drag_n_um_s2": rng("drag_n", 1e6),
        "mean_x_t_mm": float(_time_mean(s1[:, 0], s1[:, cols["x_t"]]) * 1e3) if s1.shape[0] > 1 else math.nan,
        "totals": sim.totals(),
    })
    res["six_month_kg"] = res.get("fuel_kg", math.nan) * job.revolutions_six_months
    lat = out["lateral"]
    for ax, name in ((0, "radial"), (2, "cross")):
        t = lat[lat[:, 1] == ax, 0] if lat.size else np.empty(0)
        res[f"{name}_interval_s"] = ([float(np.median(np.diff(t))), float(np.percentile(np.diff(t), 10)),
                                      float(np.percentile(np.diff(t), 90))] if t.size > 2 else None)
    return {"results": res, "steps": st, "cycles": out["cycles"], "lateral": out["lateral"]}


def _time_mean(t, x):
    dt = np.diff(t)
    return float(np.sum(0.5 * (x[1:] + x[:-1]) * dt) / np.sum(dt))


def run_mission(job, act, progress=None) -> dict:
    """The six months integrated directly: one activity's real space-weather history from its epoch,
    the mass falling with the fuel, the turn-off velocity scheduled by mass (Table 4.4) or adaptive;
    per-segment totals."""
    P = orbit_period(job.gm, job.r0, job.v0)
    span = job.mission["revolutions"] * P
    from dataclasses import replace
    phys = replace(job.physical, mass=job.mission["start_mass"], xdot_off=job.turn_off_schedule(act, job.mission["start_mass"]),
                   adaptive=job.mission["switch"] == "adaptive")
    sim = DragFreeSimulation(case_inputs(job, act, span), phys, job.r0, job.v0)
    seg = job.mission["segment_days"] * 86400.0
    rows = []
    t0 = time.perf_counter()
    last = sim.totals()
    while sim.t < span - 1e-6 and sim.ctl[D.C_STATUS] == D.STATUS_OK:
        if job.mission["switch"] == "scheduled":
            sim.par[D.P_XDOT_OFF] = job.turn_off_schedule(act, sim.ctl[D.C_MASS])
        a = sim.t
        out = sim.run(min(seg, span - sim.t), record=False, chunk=seg)
        now = sim.totals()
        c = out["cycles"]
        rows.append([a, sim.t, now["mass_kg"], now["fuel_kg"] - last["fuel_kg"], now["firings"] - last["firings"],
                     now["thrust_time_s"] - last["thrust_time_s"],
                     float(c[1:, 1].min()) if c.shape[0] > 1 else math.nan,
                     float(c[1:, 1].max()) if c.shape[0] > 1 else math.nan,
                     float(np.mean(c[:, 3])) if c.shape[0] else math.nan, sim.par[D.P_XDOT_OFF],
                     (now["radial_firings"] + now["cross_firings"]) - (last["radial_firings"] + last["cross_firings"]),
                     now["fore_firings"] - last["fore_firings"]])
        last = now
        if progress is not None:
            progress(sim.t)
    seconds = time.perf_counter() - t0
    rows = np.array(rows)
    totals = sim.totals()
    return {"activity": act.name, "epoch": act.epoch.iso("UTC") if hasattr(act.epoch, "iso") else str(act.epoch),
            "revolutions": job.mission["revolutions"], "switch": job.mission["switch"], "seconds": seconds,
            "seconds_per_orbit": seconds / max(sim.t / P, 1e-9), "status": int(sim.ctl[D.C_STATUS]),
            "message": sim.status_message(), "fuel_kg": totals["fuel_kg"], "final_mass_kg": totals["mass_kg"],
            "firings": totals["firings"], "thrust_time_s": totals["thrust_time_s"],
            "lateral_firings": totals["radial_firings"] + totals["cross_firings"], "fore_firings": totals["fore_firings"],
            "simulated_s": sim.t, "segments": rows.tolist(),
            "segment_columns": ["t0", "t1", "mass_kg", "fuel_kg", "firings", "thrust_time_s", "min_coast_s",
                                "max_coast_s", "mean_drag_estimate", "xdot_off", "lateral_firings", "fore_firings"]}


def _case_task(job, case, progress=None):
    """One case (a task): its results and records."""
    return simulate_case(job, case)


def _mission_task(job, act, progress=None):
    """One activity's six-month mission (a task); ``progress`` in simulated days."""
    return run_mission(job, act, (lambda t: progress(t / 86400.0)) if progress is not None else None)


def _cases(job):
    cases = job.cases("constant")
    if job.adaptive:
        cases += job.cases("adaptive")
    if job.law_off["enabled"]:
        cases.append(job.law_off_case())
    return cases


def dragfree_stage(job, ctx) -> dict:
    """Every case of the job (constant switch, adaptive switch, the law-off case), the mission when
    asked, as tasks of the study's runner; the figures, ``results.json`` and ``report.md``."""
    from . import figures, report
    cases = _cases(job)
    t0 = time.perf_counter()
    results = ctx.runner.run([Task(c.key, _case_task, (job, c)) for c in cases], ctx.progress, unit="case",
                             desc="dragfree cases")
    wall_cases = time.perf_counter() - t0
    folder = ctx.path
    (folder / "cases").mkdir(exist_ok=True)
    for c, r in zip(cases, results):
        np.savez_compressed(folder / "cases" / f"{c.key}.npz", steps=r["steps"], cycles=r["cycles"], lateral=r["lateral"],
                            step_columns=np.array(D.REC_COLUMNS), cycle_columns=np.array(D.CYCLE_COLUMNS),
                            lateral_columns=np.array(D.LATERAL_COLUMNS))
    summary = {"job": str(job.path), "cases": {c.key: r["results"] for c, r in zip(cases, results)},
               "seconds_cases": wall_cases, "workers": ctx.runner.used_workers, "study": STUDY,
               "density_band": figures.density_band(job)}
    if job.mission["enabled"]:
        t1 = time.perf_counter()
        days = job.mission["revolutions"] * orbit_period(job.gm, job.r0, job.v0) / 86400.0
        res = ctx.runner.run([Task(f"mission {a.name}", _mission_task, (job, a), size=days) for a in job.activities],
                             ctx.progress, unit="day", desc="dragfree mission")
        summary["mission"] = {r["activity"]: r for r in res}
        summary["seconds_mission"] = time.perf_counter() - t1
    figures.all_figures(job, summary, {c.key: r for c, r in zip(cases, results)}, folder)
    write_json(folder / "results.json", summary)
    report.write_report(job, summary, folder)
    return {"cases": {k: {kk: f.get(kk) for kk in ("fuel_kg", "firings", "message", "status")}
                      for k, f in summary["cases"].items()}, "seconds_cases": wall_cases,
            "mission": {k: {kk: m.get(kk) for kk in ("fuel_kg", "message", "status")}
                        for k, m in summary.get("mission", {}).items()}, "seconds_mission": summary.get("seconds_mission")}


def dragfree_summary(job, folder) -> int:
    r = folder.results("dragfree")
    failed = {k: f["message"] for k, f in r["cases"].items() if f.get("message")}
    for k, m in failed.items():
        print(f"od dragfree: case {k}: {m}", file=sys.stderr)
    for k, m in r["mission"].items():
        if m.get("message"):
            print(f"od dragfree: mission {k}: {m['message']}", file=sys.stderr)
    print(f"od dragfree: {len(r['cases'])} cases in {r['seconds_cases']:.1f} s"
          + (f", mission in {r['seconds_mission']:.0f} s" if r["mission"] else "") + f" -> {folder.path}")
    print(f"report: {folder.path / 'report.md'}")
    return 1 if failed or any(m.get("message") for m in r["mission"].values()) else 0


def load_results(folder) -> dict:
    return json.loads((Path(folder) / "results.json").read_text())
