"""Reference orbits designed for the truth field: the initial states that close the repeat.

The study's Table 2.1 states and Table 2.3 Encke references were designed for OSU86F: in that field
the ground track repeats after 32 sidereal days to 1.78 and 2.52 km.  In another field the same states
drift along track, because the field's mean motion differs.  The truth stage measures that drift as
a mean-motion offset dn from the reference (the slope of the along-track deviation), which a mean
semi-major axis da = -2/3 a dn / n away from the one the reference implies explains.  This stage
designs the states the way the study designed its own: the initial velocity changed along itself by
dv = -n da / 2 (for a near-circular orbit da = 2 dv / n), the same position, and the orbit run again
through the repeat in the truth field, with the repeat of Tables 3.2-3.3 for the designed states
beside the study's.  One step suffices where the drift is linear in da (a few metres here).
"""
from __future__ import annotations

import numpy as np

from ..study import Task
from .truth import propagate_satellite, repeat_results, repeat_table_rows

__all__ = ["designed_state", "design_stage"]


def designed_state(job, k, truth_result) -> tuple:
    """(designed initial state, the velocity change [m/s]) of satellite k from its truth-stage result."""
    sat = job.satellites[k]
    n = sat.reference[8]                                   # the reference's mean motion [rad/s]
    da = truth_result["equivalent_mean_sma_offset_m"]
    dv = -0.5 * n * da
    x = np.asarray(sat.x0, float).copy()
    x[3:] += dv * x[3:] / np.linalg.norm(x[3:])
    return x, float(dv)


def _design_task(job, k, x0, dv, progress=None):
    """Satellite k from its designed state through the repeat, in the truth field: the repeat results."""
    traj, run = propagate_satellite(job, k, (lambda t: progress(t / 86400.0)) if progress else None, x0=x0)
    out = repeat_results(job, traj, k, against_study=False)
    out.update({"velocity_change_mm_s": dv * 1e3, "initial_state": list(map(float, x0)),
                "evaluations": run["evaluations"]})
    return out


def design_stage(job, ctx) -> dict:
    """Both satellites' designed states, run through the repeat as tasks of the study's runner."""
    truth = ctx.results("truth")
    names = [s.name for s in job.satellites]
    tasks = []
    for k, name in enumerate(names):
        x0, dv = designed_state(job, k, truth[name])
        tasks.append(Task(f"designed {name}", _design_task, (job, k, x0, dv), size=job.duration / 86400.0))
    return dict(zip(names, ctx.runner.run(tasks, ctx.progress, unit="day", desc="grm designed references")))


def report_section(job, res) -> list:
    """The designed states' repeat beside the study's (Table 3.3) and the Table 2.1 states' in this field."""
    names = [s.name for s in job.satellites]
    out = ["## Reference orbits designed for this field (Table 3.3 again)", "",
           "The Table 2.1 states were designed for OSU86F.  Designed for this field the same way (the initial "
           "velocity changed along itself to take out the mean along-track drift the truth stage measured), "
           f"their ground track at T = {job.repeat:,.3f} s (the study's values in brackets):", "",
           "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    out.append("| velocity change [mm/s] | " + " | ".join(f"{res[n]['velocity_change_mm_s']:+.3f}" for n in names) + " |")
    out += repeat_table_rows(res, names)
    out += ["", "Mean along-track drift left from the Table 2.3 references: " + "; ".join(
        f"{n} {res[n]['along_track_drift_km']:+.2f} km" for n in names) + ".", ""]
    return out
