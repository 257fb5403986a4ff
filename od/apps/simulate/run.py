"""The simulate stage: every satellite propagated over the arc, the tracking simulated, ephemerides
(CSV and CCSDS OEM), measurements (CSV and Parquet), figures and ``summary.json`` written."""
from __future__ import annotations

import time

import numpy as np

from models.files import write_json

from ..study.ephemeris_files import write_ephemeris_csv, write_oem
from .figures import plot_pair, plot_single, plot_tracking

__all__ = ["simulate_stage", "propagate_all", "separation_summary"]


def propagate_all(job, progress=None):
    """{name: trajectory} and {name: timings} of every satellite of the job over its arc."""
    trajectories, timings = {}, {}
    for sat in job.satellites:
        model = job.force_model(sat)
        prop = job.propagator(model)
        bar = progress.bar(job.duration, "s", f"{sat.name:>10}") if progress is not None else None
        t0 = time.perf_counter()
        try:
            traj = prop.propagate(sat.x0, job.duration, progress=(lambda t: bar.update_to(abs(t))) if bar else None)
        finally:
            if bar is not None:
                bar.close()
        timings[sat.name] = {"wall_s": time.perf_counter() - t0, "evaluations": traj.evaluations,
                             "steps": len(traj.steps), "events": prop.stats.get("events", 0)}
        trajectories[sat.name] = (traj, model)
    return trajectories, timings


def separation_summary(t_grid, a, b) -> dict:
    """Along-track (arc) and straight-line separation of the first two satellites [km], and the drift."""
    d = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
    ua = a[:, :3] / np.linalg.norm(a[:, :3], axis=1)[:, None]
    ub = b[:, :3] / np.linalg.norm(b[:, :3], axis=1)[:, None]
    arc = np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)) * np.linalg.norm(a[:, :3], axis=1)
    return {"along_track_separation_km": {"first": arc[0] / 1e3, "last": arc[-1] / 1e3,
                                          "mean_drift_m_per_day": float(np.polyfit(t_grid, arc, 1)[0] * 86400.0)},
            "separation_km": {"first": d[0] / 1e3, "min": d.min() / 1e3, "max": d.max() / 1e3, "last": d[-1] / 1e3}}


def simulate_stage(job, ctx) -> dict:
    """Propagate, simulate the tracking, write the files into the stage folder; returns the summary."""
    t_grid = np.arange(0.0, job.duration + 1e-9, job.output_step)
    propagated, timings = propagate_all(job, ctx.progress)
    results = {name: traj.state(t_grid) for name, (traj, _) in propagated.items()}
    summary = {"job": str(job.path), "name": job.name, "epoch_utc": job.epoch.iso("UTC"), "duration_s": job.duration,
               "output_step_s": job.output_step, "satellites": timings,
               "force_model": dict(job.raw.get("force_model", {}))}
    names = list(results)
    if len(names) >= 2:
        summary.update(separation_summary(t_grid, results[names[0]], results[names[1]]))
    folder = ctx.path
    if "tracking" in job.raw:
        from measurements.simulator import simulate
        tr = dict(job.raw["tracking"])
        seed = int(tr.pop("seed", 1))
        t0 = time.perf_counter()
        rotation = propagated[names[-1]][1].rotation
        meas, report = simulate({n: traj for n, (traj, _) in propagated.items()}, rotation, tr, seed=seed,
                                epoch=job.epoch)
        summary["tracking"] = dict(report.as_dict(), wall_s=time.perf_counter() - t0, seed=seed, rows=len(meas))
        meas.to_csv(folder / "measurements.csv")
        meas.to_parquet(folder / "measurements.parquet")
        plot_tracking(folder / "tracking.png", meas, job.duration)
    for name, states in results.items():
        write_ephemeris_csv(ctx.stage.file(name, ".csv", "satellite name"), job.epoch, t_grid, states, name)
        write_oem(ctx.stage.file(name, ".oem", "satellite name"), job.epoch, t_grid, states, name)
    if len(names) >= 2:
        plot_pair(folder / "separation.png", t_grid, results[names[0]], results[names[1]], names[:2])
    else:
        plot_single(folder / "orbit.png", t_grid, results[names[0]], names[0])
    write_json(folder / "summary.json", summary)
    return summary
