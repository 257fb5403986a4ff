"""One calibration case end to end: the scenario, every method of the job, the report and figures.

``run_case(job, seed)`` computes (no files); ``run_calibration(job)`` also writes the run folder:
``report.json``, ``calibration.csv`` (one row per burn and method), residual reports of the precise
and no-calibration fits (seed 001 Fig. 3), the along-track empirical accelerations without and with
calibration (Fig. 4), the RTN orbit error around the burns (Figs. 5-6), SLR residuals (Table 1) and
the dv error of each method.
"""
from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor

from models.files import atomic_write_text
from od.estimation import write_residual_report

from ..output import RunFolder, pyplot, save_figure, write_json
from .detection import detection
from .job import BOOTSTRAP_METHODS
from .methods import (MethodResult, bootstrap_state, no_calibration, operational, precise, precise_ekf,
                      telemetry)
from .scenario import Scenario, make_scenario

#: every calibration method by its job name
RUNNERS = {"telemetry": telemetry, "operational": operational, "precise": precise, "no-calibration": no_calibration,
           "precise-ekf": precise_ekf, "detection": detection}


def run_method(name: str, sc: Scenario, x0=None, progress=lambda *a: None) -> MethodResult:
    """Run the calibration method ``name`` on a scenario (``x0``: a bootstrap state to share)."""
    if name not in RUNNERS:
        raise ValueError(f"unknown calibration method {name!r}; known: {', '.join(RUNNERS)}")
    if name in ("telemetry", "operational"):
        return RUNNERS[name](sc, progress=progress)
    return RUNNERS[name](sc, x0=x0, progress=progress)


#: what a forked helper process works on (set just before the fork; the child inherits it)
_FORKED = {}


def _run_forked(name):
    """In the child: run one method on the inherited scenario; return it without the unpicklable
    trajectory (the report needs only the solution's residual arrays)."""
    sc, x0 = _FORKED["scenario"], _FORKED["x0"]
    res = run_method(name, sc, x0)
    sol = res.extra.get("solution")
    if sol is not None:
        res.extra["solution"] = dataclasses.replace(sol, trajectory=None, measurements=None)
    return res


def _parallel_ok():
    return ((os.cpu_count() or 1) >= 2 and "fork" in mp.get_all_start_methods()
            and os.environ.get("ODKIT_SERIAL") is None)


def run_case(job: dict, seed: int | None = None, methods=None, progress=lambda *a: None, parallel=True):
    """(scenario, {method: MethodResult}) of one case and seed; the methods share one bootstrap state.

    With two or more cores, the no-calibration baseline runs in a forked helper process while the
    precise calibration runs here (``parallel=False`` or ``ODKIT_SERIAL=1``: one after the other);
    the results are the same either way."""
    case = job["_case"]
    t0 = time.perf_counter()
    sc = make_scenario(job, seed, progress)
    results = {}
    x0 = None
    names = list(methods or case.methods)
    if any(n in BOOTSTRAP_METHODS for n in names):
        x0 = bootstrap_state(sc, progress)
    future, pool = None, None
    if parallel and "no-calibration" in names and "precise" in names and _parallel_ok():
        _FORKED.update(scenario=sc, x0=x0)
        pool = ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("fork"))
        future = pool.submit(_run_forked, "no-calibration")
    try:
        for name in names:
            if future is not None and name == "no-calibration":
                continue
            results[name] = run_method(name, sc, x0, progress)
        if future is not None:
            try:
                results["no-calibration"] = future.result()
                r = results["no-calibration"]
                progress(f"no-calibration (helper process): {'converged' if r.converged else r.message} in "
                         f"{r.wall_s:.1f} s")
            except Exception as exc:           # the helper failed: run it here instead
                progress(f"no-calibration: helper process failed ({type(exc).__name__}: {exc}); running it here")
                results["no-calibration"] = run_method("no-calibration", sc, x0, progress)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        _FORKED.clear()
    results = {n: results[n] for n in names}
    sc.timing["total_s"] = time.perf_counter() - t0
    return sc, results


def summary(sc: Scenario, results: dict) -> dict:
    case = sc.case
    return {"job": case.path, "name": case.name, "epoch_utc": case.epoch.iso("UTC"), "seed": sc.seed,
            "burns": [{"name": b.name, "commanded_start_s": p.start, "commanded_duration_s": p.duration,
                       "true_start_s": b.start, "true_end_s": b.end, "true_dv_cm_s": 100 * b.dv,
                       "true_dv_rtn_cm_s": (100 * b.dv_rtn).tolist(), "efficiency": b.efficiency,
                       "fuel_kg": b.fuel, "telemetry_fuel_kg": b.fuel_telemetry}
                      for b, p in zip(sc.burns, case.burns)],
            "errors": {"settings": case.errors, "drawn": sc.draw.as_dict()},
            "tracking": sc.tracking_report.as_dict(), "timing_s": sc.timing,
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


def run_calibration(job: dict, progress=print, out_base=None, seed=None):
    """Run the case and write its run folder; returns (folder, summary dict, results)."""
    case = job["_case"]
    sc, results = run_case(job, seed, progress=progress)
    rep = summary(sc, results)
    scn = job["scenario"]
    with RunFolder(out_base or scn.get("output_dir", "runs"), case.name) as run:
        marks = [b.start for b in case.burns]
        for name, tag in (("precise", "precise"), ("no-calibration", "no_calibration")):
            r = results.get(name)
            if r is not None and "solution" in r.extra:
                rep["methods"][name]["statistics"] = write_residual_report(
                    r.extra["solution"], run.path, tag, f"ionosphere-free residuals, {name}", mark=marks[0] if marks else None)
        r = results.get("precise-ekf")
        if r is not None and "solution" in r.extra:
            rep["methods"]["precise-ekf"]["statistics"] = write_residual_report(
                r.extra["solution"], run.path, "precise_ekf", "residuals, EKF + RTS smoother", mark=marks[0] if marks else None)
        write_json(run.path / "report.json", rep)
        atomic_write_text(run.path / "calibration.csv", csv_text(calibration_rows(results), CSV_COLUMNS))
        sc.measurements.to_csv(run.path / "measurements.csv")
        fits = {k: results[k] for k in ("no-calibration", "precise") if k in results and "emp_T" in results[k].extra}
        if fits:
            plot_empirical(run.path / "empirical_along_track.png", fits, marks)
            plot_orbit_error(run.path / "orbit_error_rtn.png", fits, marks)
            plot_slr(run.path / "slr_residuals.png", fits, marks)
        plot_dv_errors(run.path / "dv_error_by_method.png", results)
    return run.final, rep, results


# ------------------------------------------------------------------------------------------- figures



def plot_empirical(path, fits, marks):
    """Seed 001 Fig. 4: along-track empirical accelerations without (top) and with calibration."""
    plt = pyplot()
    fig, ax = plt.subplots(len(fits), 1, figsize=(9, 3 * len(fits)), sharex=True, squeeze=False)
    for a, (label, r) in zip(ax[:, 0], fits.items()):
        for (t0, t1), v in zip(r.extra["intervals"], r.extra["emp_T"]):
            a.plot([t0 / 3600.0, t1 / 3600.0], [v * 1e9, v * 1e9], "b-")
        for m in marks:
            a.axvline(m / 3600.0, color="r", lw=0.8)
        a.set_ylabel("along-track [nm/s^2]")
        a.set_title(label)
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def plot_orbit_error(path, fits, marks):
    """Seed 001 Figs. 5-6 (against the truth here): RTN orbit error of each fit, burns marked."""
    plt = pyplot()
    fig, ax = plt.subplots(len(fits), 1, figsize=(9, 3 * len(fits)), sharex=True, squeeze=False)
    for a, (label, r) in zip(ax[:, 0], fits.items()):
        for j, (lab, col) in enumerate((("radial", "tab:red"), ("along-track", "tab:blue"),
                                        ("cross-track", "tab:green"))):
            a.plot(r.extra["t"] / 3600.0, r.extra["d_rtn"][:, j] * 100, color=col, lw=0.8, label=lab)
        for m in marks:
            a.axvline(m / 3600.0, color="r", lw=0.8)
        a.set_ylabel("estimate - truth [cm]")
        a.set_title(label)
        a.grid(alpha=0.3)
    ax[0, 0].legend(loc="best")
    ax[-1, 0].set_xlabel("time since epoch [h]")
    fig.tight_layout()
    save_figure(fig, path)


def plot_slr(path, fits, marks):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4))
    for (label, r), mk in zip(fits.items(), ("x", "o")):
        if "slr_t" in r.extra:
            ax.plot(r.extra["slr_t"] / 3600.0, r.extra["slr_res"] * 100, mk, ms=3,
                    label=f"{label} (RMS {r.slr['rms_all_m'] * 100:.1f} cm)")
    for m in marks:
        ax.axvline(m / 3600.0, color="r", lw=0.8)
    ax.set_yscale("symlog", linthresh=5)
    ax.set_ylabel("SLR residual [cm]")
    ax.set_xlabel("time since epoch [h]")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_dv_errors(path, results: dict):
    """The dv error of each method and burn, with its 1-sigma."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    names = [n for n, r in results.items() if r.burns]
    for k, name in enumerate(names):
        r: MethodResult = results[name]
        for j, b in enumerate(r.burns):
            if not math.isfinite(b.get("dv_cm_s", float("nan"))):
                continue
            sig = 100 * b["sigma_cm_s"] / b["true_dv_cm_s"]
            ax.errorbar(k + 0.1 * j, b["error_percent"], yerr=sig, fmt="o" if not b["degraded"] else "x",
                        color=f"C{j}", capsize=3, label=b["name"] if k == 0 else None)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xticks(range(len(names)), names)
    ax.set_ylabel("dv error against the truth [%]")
    ax.grid(alpha=0.3)
    if names:
        ax.legend(loc="best")
    fig.tight_layout()
    save_figure(fig, path)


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
