"""One calibration case end to end: the scenario, every method of the job as a task, the outputs.

``calibrate_case(job, seed, runner)`` computes (no files): the scenario is built (and the bootstrap
state fitted) once in this process; each method is a task of the study's runner, so that with two
cores the precise calibration and the no-calibration baseline run side by side in forked workers
that inherit the scenario (a Dask worker rebuilds it from the seed: the same truth and data).
``write_case(folder, ...)`` writes ``report.json``, ``calibration.csv`` (one row per burn and
method), the residual reports of the precise and no-calibration fits (seed 001 Fig. 3), the figures
and ``report.md``.
"""
from __future__ import annotations

import math
import time

from models.files import atomic_write_text, write_json
from od.estimation import write_residual_report

from ..study import Progress, Report, Task
from .detection import detection
from .figures import plot_dv_errors, plot_empirical, plot_orbit_error, plot_slr
from .fitting import bootstrap_state
from .job import BOOTSTRAP_METHODS, CalibrationJob
from .operational import operational
from .precise import no_calibration, precise, precise_ekf
from .results import MethodResult
from .scenario import Scenario, make_scenario
from .telemetry import telemetry

__all__ = ["METHOD_FUNCTIONS", "run_method", "calibrate_case", "method_task", "scenario_for", "summary",
           "write_case", "print_summary", "csv_text", "calibration_rows"]

#: every calibration method by its job name
METHOD_FUNCTIONS = {"telemetry": telemetry, "operational": operational, "precise": precise,
                    "no-calibration": no_calibration, "precise-ekf": precise_ekf, "detection": detection}
#: heavier methods start first
WEIGHT = {"precise": 3, "no-calibration": 3, "precise-ekf": 3, "detection": 3, "operational": 1, "telemetry": 0}

#: the scenarios (and bootstrap states) this process built, by (job digest, seed): the tasks of a
#: case share them, and forked workers inherit them
_MEMO: dict = {}


def run_method(name: str, scen: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    """Run the calibration method ``name`` on a scenario (``x0``: a bootstrap state to share)."""
    if name not in METHOD_FUNCTIONS:
        raise ValueError(f"unknown calibration method {name!r}; known: {', '.join(METHOD_FUNCTIONS)}")
    return METHOD_FUNCTIONS[name](scen, x0=x0, progress=progress)


def scenario_for(job: CalibrationJob, seed: int, progress=lambda *a: None) -> tuple:
    """(scenario, bootstrap state or None) of ``job`` and ``seed``, built once per process."""
    key = (job.digest, int(seed))
    if key not in _MEMO:
        scen = make_scenario(job, seed, progress)
        x0 = bootstrap_state(scen, progress) if any(m in BOOTSTRAP_METHODS for m in job.case.methods) else None
        _MEMO.clear()                      # one case at a time: a campaign's worker does not hoard them
        _MEMO[key] = (scen, x0)
    return _MEMO[key]


def _portable(res: MethodResult) -> MethodResult:
    """The result without what cannot travel back from a worker (the solution's trajectory and data)."""
    sol = res.extra.get("solution")
    if sol is not None:
        res.extra["solution"] = sol.without_data()
    return res


def method_task(job: CalibrationJob, seed: int, method: str, quiet: bool = True, progress=None) -> MethodResult:
    """One method on the scenario of (job, seed): the task of ``od calibrate``."""
    say = Progress(quiet).say
    scen, x0 = scenario_for(job, seed, say)
    return _portable(run_method(method, scen, x0 if method in BOOTSTRAP_METHODS else None, say))


def calibrate_case(job: CalibrationJob, seed: int | None = None, runner=None, progress: Progress | None = None):
    """(scenario, {method: MethodResult}) of one case and seed, the methods as tasks of ``runner``."""
    from ..study import Runner
    progress = progress or Progress(quiet=True)
    runner = runner or Runner(serial=True)
    seed = job.case.seed if seed is None else int(seed)
    t0 = time.perf_counter()
    scen, _ = scenario_for(job, seed, progress.say)
    names = list(job.case.methods)
    tasks = [Task(m, method_task, (job, seed, m, progress.quiet), weight=WEIGHT.get(m, 1)) for m in names]
    results = runner.run(tasks)
    scen.timing["total_s"] = time.perf_counter() - t0
    return scen, dict(zip(names, results))


def summary(scen: Scenario, results: dict) -> dict:
    case = scen.case
    return {"job": case.path, "name": case.name, "epoch_utc": case.epoch.iso("UTC"), "seed": scen.seed,
            "burns": [{"name": b.name, "commanded_start_s": p.start, "commanded_duration_s": p.duration,
                       "true_start_s": b.start, "true_end_s": b.end, "true_dv_cm_s": 100 * b.dv,
                       "true_dv_rtn_cm_s": (100 * b.dv_rtn).tolist(), "efficiency": b.efficiency,
                       "fuel_kg": b.fuel, "telemetry_fuel_kg": b.fuel_telemetry}
                      for b, p in zip(scen.burns, case.burns)],
            "errors": {"settings": case.errors, "drawn": scen.draw.as_dict()},
            "tracking": scen.tracking_report.as_dict(), "timing_s": scen.timing,
            "methods": {k: v.as_dict() for k, v in results.items()}}


CSV_COLUMNS = ("method", "burn", "converged", "degraded", "dv_cm_s", "sigma_cm_s", "true_dv_cm_s", "error_percent",
               "relative_to_telemetry_percent", "vector_error_cm_s", "degraded_reason")


def calibration_rows(results: dict, seed=None):
    rows = []
    for name, r in results.items():
        for b in r.burns:
            rows.append({"method": name, "burn": b["name"], "converged": r.converged,
                         "degraded": bool(b.get("degraded")) or not r.converged,
                         **{k: b.get(k) for k in CSV_COLUMNS[4:]}, **({"seed": seed} if seed is not None else {})})
    return rows


def csv_text(rows, columns):
    def cell(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return "nan" if not math.isfinite(v) else f"{v:.6g}"
        return str(v).replace(",", ";")
    return "\n".join([",".join(columns)] + [",".join(cell(r.get(c)) for c in columns) for r in rows]) + "\n"


def write_case(folder, scen: Scenario, results: dict) -> dict:
    """Write the case's outputs into ``folder``; returns the report dictionary."""
    rep = summary(scen, results)
    marks = [b.start for b in scen.case.burns]
    mark = marks[0] if marks else None
    for name, tag, title in (("precise", "precise", "ionosphere-free residuals, precise"),
                             ("no-calibration", "no_calibration", "ionosphere-free residuals, no-calibration"),
                             ("precise-ekf", "precise_ekf", "residuals, EKF + RTS smoother")):
        r = results.get(name)
        if r is not None and "solution" in r.extra:
            rep["methods"][name]["statistics"] = write_residual_report(r.extra["solution"], folder, tag, title, mark=mark)
    write_json(folder / "report.json", rep)
    atomic_write_text(folder / "calibration.csv", csv_text(calibration_rows(results), CSV_COLUMNS))
    scen.measurements.to_csv(folder / "measurements.csv")
    fits = {k: results[k] for k in ("no-calibration", "precise") if k in results and "emp_T" in results[k].extra}
    if fits:
        plot_empirical(folder / "empirical_along_track.png", fits, marks)
        plot_orbit_error(folder / "orbit_error_rtn.png", fits, marks)
        plot_slr(folder / "slr_residuals.png", fits, marks)
    plot_dv_errors(folder / "dv_error_by_method.png", results)
    report_markdown(rep, folder).write(folder / "report.md")
    return rep


def print_summary(rep: dict, folder=None, out=print):
    out(f"od calibrate: {rep['job']} (seed {rep['seed']})")
    for name, m in rep["methods"].items():
        state = "" if m["converged"] else f"  NOT CONVERGED: {m['message']}"
        for b in m["burns"]:
            flag = f"  DEGRADED: {b['degraded_reason']}" if b.get("degraded") else ""
            out(f"  {name:>14s} {b['name']}: dv {b['dv_cm_s']:.4f} +- {b.get('sigma_cm_s', float('nan')):.4f} cm/s, "
                f"truth {b['true_dv_cm_s']:.4f}: error {b['error_percent']:+.3f} %{flag}")
        o = m.get("orbit")
        if o and "rms_rtn_m" in o:
            r = o["rms_rtn_m"]
            slr = m.get("slr") or {}
            out(f"  {name:>14s} orbit RMS R/T/N {r[0] * 100:.2f}/{r[1] * 100:.2f}/{r[2] * 100:.2f} cm "
                f"(3D {o['rms_3d_m'] * 100:.2f} cm)"
                + (f"; SLR {slr['rms_all_m'] * 100:.2f} cm, burn window >35 deg {slr['rms_window_m'] * 100:.2f} cm "
                   f"({slr['window_n']} points)" if slr.get("n") else "") + f"; {m['wall_s']:.1f} s{state}")
        elif state:
            out(f"  {name:>14s}{state}")
    if folder is not None:
        out(f"wrote {folder}/")


def report_markdown(rep: dict, folder) -> Report:
    """``report.md`` of a case: per method and burn the dv against the truth, the orbit, the SLR."""
    r = Report(f"Maneuver calibration: {rep['name']} (seed {rep['seed']})")
    r.para(f"Job `{rep['job']}`; epoch {rep['epoch_utc']} UTC.  True dv per burn: " + "; ".join(
        f"{b['name']} {b['true_dv_cm_s']:.4f} cm/s (efficiency {b['efficiency']:.3f})" for b in rep["burns"]) + ".")
    rows = []
    for name, m in rep["methods"].items():
        for b in m["burns"]:
            rows.append([name, b["name"], f"{b['dv_cm_s']:.4f}", f"{b.get('sigma_cm_s', math.nan):.4f}",
                         f"{b['error_percent']:+.3f}", "yes" if m["converged"] else "no",
                         b.get("degraded_reason") or ("" if m["converged"] else m["message"])])
    r.table(["method", "burn", "dv [cm/s]", "sigma [cm/s]", "error [%]", "converged", "degraded because"], rows)
    base = rep["methods"].get("no-calibration") or {}
    if "empirical_sigma" in base:
        r.para(f"The no-calibration baseline is the precise batch with no burn modelled, its empirical "
               f"accelerations held to an a-priori of {base['empirical_sigma'] * 1e9:g} nm/s^2: the tightest that still "
               "fits a day without a burn (what a POD analyst runs on a normal day), so the unmodelled burn shows "
               "in its residuals and orbit instead of being absorbed.")
    orbits = [[name, *(f"{x * 100:.2f}" for x in m["orbit"]["rms_rtn_m"]), f"{m['orbit']['rms_3d_m'] * 100:.2f}",
               f"{m['slr']['rms_all_m'] * 100:.2f}" if (m.get("slr") or {}).get("n") else "-"]
              for name, m in rep["methods"].items() if (m.get("orbit") or {}).get("rms_rtn_m")]
    if orbits:
        r.para("Orbit minus the truth over the day, and the SLR residuals (not fitted):")
        r.table(["method", "radial [cm]", "along [cm]", "cross [cm]", "3D [cm]", "SLR RMS [cm]"], orbits)
    for png, alt in (("dv_error_by_method.png", "dv error by method"), ("empirical_along_track.png", "empirical"),
                     ("orbit_error_rtn.png", "orbit error"), ("slr_residuals.png", "SLR residuals")):
        if (folder / png).exists():
            r.figure(png, alt)
    return r
