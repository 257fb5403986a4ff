"""`od simulate`: propagate every satellite of a job and write ephemerides and plots."""
from __future__ import annotations

import time

import numpy as np

from models.frames import to_rtn

from od.apps.jobs import Job, load_job
from od.apps.output import RunFolder, save_figure, write_ephemeris_csv, write_json, write_oem


def run_simulation(job: Job, progress: bool = True, out_base=None):
    """Propagate, write the run folder, return (folder path, summary dict)."""
    results = {}
    trajectories = {}
    t_grid = np.arange(0.0, job.duration + 1e-9, job.output_step)
    timings = {}
    for sat in job.satellites:
        model = job.force_model(sat)
        prop = job.propagator(model)
        bar = _bar(job.duration, f"{sat.name:>10}") if progress else None
        t0 = time.perf_counter()
        try:
            traj = prop.propagate(sat.x0, job.duration, progress=(lambda t: bar.update_to(t)) if bar else None)
        finally:
            if bar:
                bar.close()
        timings[sat.name] = {"wall_s": time.perf_counter() - t0, "evaluations": traj.evaluations,
                             "steps": len(traj.steps), "events": prop.stats.get("events", 0)}
        results[sat.name] = traj.state(t_grid)
        trajectories[sat.name] = traj
    summary = {"job": job.path, "name": job.name, "epoch_utc": job.epoch.iso("UTC"), "duration_s": job.duration,
               "output_step_s": job.output_step, "satellites": timings,
               "force_model": {k: v for k, v in job.raw.get("force_model", {}).items()}}
    names = list(results)
    if len(names) >= 2:
        a, b = results[names[0]], results[names[1]]
        d = np.linalg.norm(b[:, :3] - a[:, :3], axis=1)
        ua = a[:, :3] / np.linalg.norm(a[:, :3], axis=1)[:, None]
        ub = b[:, :3] / np.linalg.norm(b[:, :3], axis=1)[:, None]
        arc = np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)) * np.linalg.norm(a[:, :3], axis=1)
        summary["along_track_separation_km"] = {"first": arc[0] / 1e3, "last": arc[-1] / 1e3,
                                                "mean_drift_m_per_day": float(np.polyfit(t_grid, arc, 1)[0] * 86400.0)}
        summary["separation_km"] = {"first": d[0] / 1e3, "min": d.min() / 1e3, "max": d.max() / 1e3, "last": d[-1] / 1e3}
    meas = None
    if "tracking" in job.raw:
        from measurements.simulator import simulate
        tr = dict(job.raw["tracking"])
        seed = int(tr.pop("seed", 1))
        t0 = time.perf_counter()
        meas, report = simulate(trajectories, model.rotation, tr, seed=seed, epoch=job.epoch)
        summary["tracking"] = dict(report.as_dict(), wall_s=time.perf_counter() - t0, seed=seed, rows=len(meas))
    with RunFolder(out_base or job.output_dir, job.name) as run:
        if meas is not None:
            meas.to_csv(run.path / "measurements.csv")
            meas.to_parquet(run.path / "measurements.parquet")
            plot_tracking(run.path / "tracking.png", meas, job.duration)
        for name, states in results.items():
            write_ephemeris_csv(run.file(name, ".csv", "satellite name"), job.epoch, t_grid, states, name)
            write_oem(run.file(name, ".oem", "satellite name"), job.epoch, t_grid, states, name)
        if len(names) >= 2:
            plot_pair(run.path / "separation.png", t_grid, results[names[0]], results[names[1]], names[:2])
        else:
            plot_single(run.path / "orbit.png", t_grid, results[names[0]], names[0])
        write_json(run.path / "summary.json", summary)
    return run.final, summary


def plot_pair(path, t, a, b, names):
    """Along-track (arc) separation, and B's RTN position relative to A minus its initial value."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h = t / 3600.0
    ua = a[:, :3] / np.linalg.norm(a[:, :3], axis=1)[:, None]
    ub = b[:, :3] / np.linalg.norm(b[:, :3], axis=1)[:, None]
    arc = np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)) * np.linalg.norm(a[:, :3], axis=1) / 1e3
    rtn = to_rtn(a[:, :3], a[:, 3:6], b[:, :3] - a[:, :3])
    d_rtn = (rtn - rtn[0]) / 1e3
    fig, ax = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    ax[0].plot(h, arc, color="k")
    ax[0].set_ylabel("along-track separation [km]")
    ax[0].set_title(f"{names[1]} relative to {names[0]}")
    ax[0].grid(alpha=0.3)
    for k, (lab, col) in enumerate((("radial", "tab:red"), ("along-track", "tab:blue"), ("cross-track", "tab:green"))):
        ax[1].plot(h, d_rtn[:, k], color=col, label=f"{lab} (initial {rtn[0, k] / 1e3:+.2f} km)")
    ax[1].set_ylabel("RTN difference - initial [km]")
    ax[1].set_xlabel("time since epoch [h]")
    ax[1].legend(loc="best")
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_tracking(path, meas, duration):
    """GPS satellites tracked per epoch and SLR passes per station, per satellite."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    sats = list(dict.fromkeys(meas.sat))
    fig, ax = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for name in sats:
        code = meas.select(kind="gps_code", sat=name)
        if len(code):
            tt, cnt = np.unique(code.t, return_counts=True)
            ax[0].plot(tt / 3600.0, cnt, ".", ms=2, label=name)
        slr = meas.select(kind="slr_range", sat=name)
        stations = sorted(set(slr.other))
        for k, st in enumerate(stations):
            ts = slr.select(other=st).t
            ax[1].plot(ts / 3600.0, np.full(ts.size, k), "|", ms=8)
        ax[1].set_yticks(range(len(stations)), stations)
    ax[0].set_ylabel("GPS satellites tracked")
    ax[0].legend(loc="lower right")
    ax[0].grid(alpha=0.3)
    ax[1].set_ylabel("SLR station")
    ax[1].set_xlabel("time since epoch [h]")
    ax[1].set_xlim(0, duration / 3600.0)
    ax[1].grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def plot_single(path, t, x, name):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = np.linalg.norm(x[:, :3], axis=1)
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t / 3600.0, (r - 6378137.0) / 1e3)
    ax.set_xlabel("time since epoch [h]")
    ax.set_ylabel("radius - 6378.137 km [km]")
    ax.set_title(name)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def _bar(total, desc):
    from tqdm import tqdm

    class _B(tqdm):
        def update_to(self, t):
            self.update(abs(t) - self.n)
    return _B(total=total, desc=desc, unit="s", unit_scale=True, leave=False, mininterval=0.5,
              bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]")


def main(args) -> int:
    job = load_job(args.job)
    folder, summary = run_simulation(job, progress=not args.quiet, out_base=args.output)
    print(f"od simulate: {job.name} ({job.path})")
    for name, s in summary["satellites"].items():
        print(f"  {name}: {s['steps']} steps, {s['evaluations']} force evaluations, {s['wall_s']:.2f} s")
    if "tracking" in summary:
        tr = summary["tracking"]
        print(f"  tracking: {tr['rows']} measurements in {tr['wall_s']:.2f} s (seed {tr['seed']}); "
              + ", ".join(f"{k} {v}" for k, v in tr["counts"].items()))
        dropped = {k: v for k, v in tr["dropped"].items() if v}
        if dropped:
            print("  dropped: " + ", ".join(f"{k} {v}" for k, v in dropped.items()))
    if "separation_km" in summary:
        sep = summary["separation_km"]
        print(f"  separation: {sep['first']:.3f} km at start, {sep['last']:.3f} km after {job.duration / 3600:.1f} h "
              f"(min {sep['min']:.3f}, max {sep['max']:.3f})")
    print(f"wrote {folder}/")
    for p in sorted(folder.iterdir()):
        print(f"  {p.name}")
    return 0
