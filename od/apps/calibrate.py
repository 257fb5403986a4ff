"""`od calibrate`: one maneuver-calibration case end to end (the toolkit's main job).

The truth orbit with its burns as they really fired, the simulated tracking, then each method of
the job -- telemetry, operational, precise, the no-calibration baseline (and the filter) -- and
the report.  The work is in :mod:`od.apps.calibration`.
"""
from __future__ import annotations

from .calibration import (DEFAULT_CALIBRATE, empirical_intervals, load_calibration_job, print_summary,
                          run_calibration, tsiolkovsky_dv)

__all__ = ["DEFAULT_CALIBRATE", "empirical_intervals", "load_calibration_job", "run_calibration",
           "tsiolkovsky_dv", "main"]


def main(args) -> int:
    job = load_calibration_job(args.job)
    quiet = getattr(args, "quiet", False)
    folder, rep, _ = run_calibration(job, progress=(lambda *a: None) if quiet else print, out_base=args.output,
                                     seed=getattr(args, "seed", None))
    print_summary(rep, folder)
    for p in sorted(folder.iterdir()):
        print(f"  {p.name}")
    return 0
