"""``od simulate [JOB]``: propagate every satellite of a job, simulate its tracking, write ephemerides,
measurements and figures (one stage, written atomically; a rerun with the same settings is skipped)."""
from __future__ import annotations

from ..study import StageSpec, Study
from .job import DEFAULT_SIMULATE, SimulateJob, load_simulate_job

__all__ = ["STUDY", "DEFAULT_SIMULATE", "SimulateJob", "load_simulate_job"]


def _stage(job, ctx):
    from .run import simulate_stage
    return simulate_stage(job, ctx)


def _summary(job, folder) -> int:
    s = folder.results("simulate")
    print(f"od simulate: {job.name} ({job.path})")
    for name, t in s["satellites"].items():
        print(f"  {name}: {t['steps']} steps, {t['evaluations']} force evaluations, {t['wall_s']:.2f} s")
    if "tracking" in s:
        tr = s["tracking"]
        print(f"  tracking: {tr['rows']} measurements in {tr['wall_s']:.2f} s (seed {tr['seed']}); "
              + ", ".join(f"{k} {v}" for k, v in tr["counts"].items()))
        dropped = {k: v for k, v in tr["dropped"].items() if v}
        if dropped:
            print("  dropped: " + ", ".join(f"{k} {v}" for k, v in dropped.items()))
    if "separation_km" in s:
        sep = s["separation_km"]
        print(f"  separation: {sep['first']:.3f} km at start, {sep['last']:.3f} km after {job.duration / 3600:.1f} h "
              f"(min {sep['min']:.3f}, max {sep['max']:.3f})")
    print(f"wrote {folder.path}/")
    for p in sorted(folder.path.iterdir()):
        print(f"  {p.name}")
    return 0


STUDY = Study("simulate", "propagate the satellites of a job, simulate their tracking, write ephemerides and plots",
              load_simulate_job, (StageSpec("simulate", _stage),), default_job=DEFAULT_SIMULATE, summary=_summary,
              tasks=False)
