"""Maneuver calibration (seed 001): ``od calibrate`` (one case, every method) and ``od campaign``
(cases x methods x seeds as tasks), on the study skeleton.

* :mod:`.job` -- the calibration job: schema, checks, the case it describes;
* :mod:`.scenario` -- the simulated world of a case and seed: errors, truth orbit, tracking;
* :mod:`.telemetry`, :mod:`.operational`, :mod:`.precise`, :mod:`.detection` -- the methods;
* :mod:`.fitting`, :mod:`.results` -- what the methods share, and how they are judged;
* :mod:`.run`, :mod:`.figures` -- one case end to end and its outputs;
* :mod:`.campaign`, :mod:`.campaign_report` -- the campaign and its report.
"""
from __future__ import annotations

from ..study import Option, StageSpec, Study
from .job import DEFAULT_CALIBRATE, ERROR_SOURCES, METHODS, CalibrationCase, CalibrationJob, load_calibration_job

__all__ = ["CALIBRATE", "CAMPAIGN", "DEFAULT_CALIBRATE", "ERROR_SOURCES", "METHODS", "CalibrationCase",
           "CalibrationJob", "load_calibration_job"]


def _calibrate_stage(job, ctx):
    from .run import calibrate_case, write_case
    scen, results = calibrate_case(job, None, ctx.runner, ctx.progress)
    return write_case(ctx.path, scen, results)


def _calibrate_summary(job, folder) -> int:
    from .run import print_summary
    rep = folder.results("calibrate")
    print_summary(rep, folder.path)
    for p in sorted(folder.path.iterdir()):
        print(f"  {p.name}")
    return 0


def _campaign_stage(job, ctx):
    from .campaign import campaign_stage
    return campaign_stage(job, ctx)


def _campaign_report(job, folder, root):
    from .campaign_report import write_campaign_report
    info = folder.results("tasks") or {}
    write_campaign_report(job, root, info)


def _campaign_summary(job, folder) -> int:
    out = folder.results("tasks")
    print(f"od campaign: {job.name}: {out['ran']} tasks run ({out['failed']} failed), {out['skipped']} skipped, "
          f"in {out['wall_s']:.1f} s on {out['workers']} worker(s)")
    for r in out["failures"]:
        print(f"  FAILED {r.get('case')} {r.get('method', '')} seed {r.get('seed', '')}: {r.get('error')}")
    print(f"wrote {folder.path}/report.md")
    return 1 if out["failed"] else 0


def _load_campaign(path, overrides=None):
    from .campaign import load_campaign
    return load_campaign(path, overrides)


CALIBRATE = Study(
    "calibrate", "maneuver calibration: truth, tracking, and the telemetry, operational and precise methods",
    load_calibration_job, (StageSpec("calibrate", _calibrate_stage),), default_job=DEFAULT_CALIBRATE,
    summary=_calibrate_summary, folder_name=lambda job: f"{job.name}-seed{job.case.seed}",
    options=(Option(("--seed",), "scenario.seed", "the seed of the errors and tracking noise (default: scenario.seed)",
                    int),))

CAMPAIGN = Study(
    "campaign", "a maneuver-calibration campaign (cases x methods x seeds) as resumable tasks",
    _load_campaign, (StageSpec("tasks", _campaign_stage, in_place=True),), report=_campaign_report,
    summary=_campaign_summary, job_required=True,
    options=(Option(("--quick",), "", "a quick look: one case (the first with one burn) on a 6 h arc around its burn, "
                                      "one seed, every method (runs/<name>-quick/)", action="store_true",
                    preset={"campaign.quick": True}),))
