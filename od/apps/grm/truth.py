"""The truth stage: both satellites over the whole arc at full field degree (GRM §3.2, Tables 3.2-3.3).

Each satellite is integrated by the compiled fixed-step Adams PECE loop
(:meth:`od.apps.grm.job.GrmJob.orbit`) about its Table 2.3 Encke reference, in its
own process, and written as a Parquet ephemeris (t, state, acceleration every step) and,
when asked, a CCSDS OEM.  The report compares the state at 32 sidereal days with Table 3.2
and the ground-track repeat with Table 3.3.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from models.frames import geodetic_from_itrf
from models.propagation import UniformTrajectory

from ..study import Task
from ..study.ephemeris_files import read_ephemeris_parquet, write_ephemeris_parquet, write_oem

#: Table 3.2: the study's final states at T = 2,757,250.896 s (OSU86F 360x360)
STUDY_FINAL = {
    0: np.array([263.71581564293, -151910.59425710, 6514322.4662864, 0.03922369100238, -7817.5481419523,
                 -182.13650075972]),
    1: np.array([262.52773651901, 147270.45322817, 6514410.8338560, -0.03050865454835, -7817.7162425634,
                 175.89261824692]),
}
#: Table 3.3: initial and final latitude [deg], latitude and longitude errors [deg], ground-track error [km], time [s]
STUDY_REPEAT = {0: (88.68881, 88.67285, 0.015960, 0.000600, 1.780, 0.233),
                1: (88.69073, 88.71340, 0.022400, 0.001640, 2.5240, 0.33072)}


#: the rows of Table 3.3: (label, the repeat result's key, the column of STUDY_REPEAT, format)
REPEAT_ROWS = (("initial latitude [deg]", "initial_latitude_deg", 0, "{:.5f}"),
               ("final latitude [deg]", "final_latitude_deg", 1, "{:.5f}"),
               ("latitude error [deg]", "latitude_error_deg", 2, "{:.6f}"),
               ("longitude error [deg]", "longitude_error_deg", 3, "{:.6f}"),
               ("ground-track error [km]", "groundtrack_error_km", 4, "{:.3f}"),
               ("time error [s]", "time_error_s", 5, "{:.3f}"))


def repeat_table_rows(res, names) -> list:
    """Table 3.3's rows for the satellites ``names`` of the repeat results ``res``, the study's values in
    brackets (Markdown)."""
    return [f"| {label} | " + " | ".join(f"{fmt.format(res[n][key])} ({STUDY_REPEAT[k][i]})"
                                        for k, n in enumerate(names)) + " |" for label, key, i, fmt in REPEAT_ROWS]


def ephemeris_path(folder: Path, name: str) -> Path:
    return Path(folder) / f"{name}.parquet"


def propagate_satellite(job, k, progress=None, x0=None):
    """(UniformTrajectory, run results) of satellite k over the job's arc with the truth field, from its
    Table 2.1 state or from ``x0`` (``progress(t)``: the time reached [s])."""
    field_ = job.truth.load()
    t0 = time.perf_counter()
    traj, stats = job.orbit(k, field_, x0=x0, progress=progress)
    wall = time.perf_counter() - t0
    results = {"evaluations": stats["evaluations"], "rectifications": stats["rectifications"],
               "max_encke_deviation_km": stats["max_deviation_m"] / 1e3, "seconds": wall,
               "us_per_evaluation": wall / max(stats["evaluations"], 1) * 1e6,
               "field": field_.name, "degree": field_.degree}
    return traj, results


def _satellite_task(job, k, folder, progress=None):
    """One satellite (a task): propagate and write its files; returns its results."""
    traj, results = propagate_satellite(job, k, (lambda t: progress(t / 86400.0)) if progress else None)
    write_satellite(job, k, traj, results, folder)
    return results


def write_satellite(job, k, traj, results, folder):
    sat = job.satellites[k]
    meta = {"object": sat.name, "epoch_utc": job.epoch.iso("UTC"), "frame": "GCRF (Table 2.4 constant-rate Earth rotation)",
            "field": results["field"], "degree": results["degree"], "step_s": job.step,
            "synthetic": "yes: degrees above the field file are seeded Kaula-rule coefficients" if job.truth.synthetic
            else "no"}
    write_ephemeris_parquet(ephemeris_path(folder, sat.name), traj.t, traj.x, traj.a, meta)
    if job.oem:
        write_oem(Path(folder) / f"{sat.name}.oem", job.epoch, traj.t, traj.x, sat.name,
                  comments=[f"GRM truth orbit, field {results['field']} {results['degree']}x{results['degree']}",
                            "gravity only; Earth rotation: constant rate from GHA 100.3399460 deg (GRM Table 2.4)"])


def truth_stage(job, ctx) -> dict:
    """Both satellites as tasks of the study's runner (side by side on two cores), then the repeat
    results of Tables 3.2-3.3 and the truth figures; returns the results per satellite."""
    names = [s.name for s in job.satellites]
    tasks = [Task(f"truth {n}", _satellite_task, (job, k, ctx.path), size=job.duration / 86400.0)
             for k, n in enumerate(names)]
    results = dict(zip(names, ctx.runner.run(tasks, ctx.progress, unit="day", desc="grm truth")))
    trajs = load_truth(job, ctx.path)
    for k, (name, tr) in enumerate(zip(names, trajs)):
        results[name].update(repeat_results(job, tr, k))
    from .figures import truth_figures
    truth_figures(job, trajs, [reference_deviation(job, k, tr) for k, tr in enumerate(trajs)], ctx.path)
    return results


def load_truth(job, folder: Path):
    """The two truth trajectories from the truth stage's folder."""
    out = []
    for s in job.satellites:
        t, x, a, _ = read_ephemeris_parquet(ephemeris_path(folder, s.name))
        out.append(UniformTrajectory(t, x, a, job.epoch))
    return out


def subsatellite(job, t, r_gcrf):
    """Geodetic latitude and longitude [deg] of the sub-satellite point (WGS-84 ellipsoid, Table 2.4 Earth
    rotation); the study's initial latitudes (88.68881, 88.69073 deg) are geodetic."""
    M = job.rotation().matrix(np.atleast_1d(t))
    r = np.einsum("nij,nj->ni", M, np.atleast_2d(r_gcrf))
    lat, lon, _ = geodetic_from_itrf(r)
    return np.degrees(lat), np.degrees(lon)


def reference_deviation(job, k, traj):
    """Satellite k's deviation from its Table 2.3 Encke reference at the trajectory's nodes, in the
    reference's radial, along-track, cross-track frame, (n, 3) [m]."""
    from models.frames import rtn_matrix
    from models.propagation.references import REF_ELEMENTS, reference_states
    ref = np.empty((traj.t.size, 9))
    reference_states(REF_ELEMENTS, job.satellites[k].reference, 0.0, traj.t, ref)
    return np.einsum("nij,nj->ni", rtn_matrix(ref[:, :3], ref[:, 3:6]), traj.x[:, :3] - ref[:, :3])


def repeat_results(job, traj, k, against_study=True):
    """Table 3.2 and 3.3 results of one satellite: the state at the repeat epoch against the study's
    (``against_study``: for the study's own initial states), and the ground-track repeat (great-circle
    distance on the a_e sphere between the initial and final sub-satellite points; time error = that
    distance over the ground speed)."""
    x0 = traj.state(0.0)
    xf = traj.state(job.repeat)
    lat, lon = subsatellite(job, np.array([0.0, job.repeat]), np.array([x0[:3], xf[:3]]))
    p1, p2 = np.radians(lat)
    dl = np.radians(lon[1] - lon[0])
    dsig = 2 * math.asin(math.sqrt(math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2))
    ae = 6378137.0
    dist = ae * dsig
    ground_speed = np.linalg.norm(xf[3:]) * ae / np.linalg.norm(xf[:3])
    # mean along-track drift from the Table 2.3 reference (designed for the study's field)
    el = job.satellites[k].reference
    slope = np.polyfit(traj.t, reference_deviation(job, k, traj)[:, 1], 1)[0]     # m/s
    dn = slope / el[0]
    study = STUDY_FINAL.get(k)
    fig = {"along_track_drift_km": slope * job.repeat / 1e3, "mean_motion_offset_rad_s": dn,
           "equivalent_mean_sma_offset_m": -2.0 / 3.0 * el[0] * dn / el[8], "final_state": xf.tolist(), "initial_latitude_deg": float(lat[0]), "final_latitude_deg": float(lat[1]),
           "latitude_error_deg": float(abs(lat[1] - lat[0])),
           "longitude_error_deg": float(abs((lon[1] - lon[0] + 180) % 360 - 180)),
           "groundtrack_error_km": dist / 1e3, "time_error_s": dist / ground_speed}
    if against_study and study is not None and abs(job.repeat - 2757250.896) < 1e-3:
        fig["final_minus_study_m"] = (xf[:3] - study[:3]).tolist()
        fig["final_minus_study_mm_s"] = ((xf[3:] - study[3:]) * 1e3).tolist()
        fig["final_position_difference_m"] = float(np.linalg.norm(xf[:3] - study[:3]))
    return fig
