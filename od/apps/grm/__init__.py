"""The GRM orbit simulation study (seed 003, chapters 2-3): truth orbits, nominal fit, SST, gravity recovery.

``od grm [JOB]`` runs its five stages on the study skeleton, each a module:
:mod:`~od.apps.grm.truth`, :mod:`~od.apps.grm.design` (reference orbits designed for the truth
field), :mod:`~od.apps.grm.nominal`, :mod:`~od.apps.grm.sst`,
:mod:`~od.apps.grm.recovery`; the job file is read by :mod:`~od.apps.grm.job`, the report is
:mod:`~od.apps.grm.report` and the figures :mod:`~od.apps.grm.figures`.
"""
from __future__ import annotations

from ..study import Option, StageSpec, Study
from .job import DEFAULT_GRM, GrmJob, load_grm_job

__all__ = ["STUDY", "DEFAULT_GRM", "GrmJob", "load_grm_job"]


def _truth(job, ctx):
    from .truth import truth_stage
    return truth_stage(job, ctx)


def _design(job, ctx):
    from .design import design_stage
    return design_stage(job, ctx)


def _nominal(job, ctx):
    from .nominal import nominal_stage
    return nominal_stage(job, ctx)


def _sst(job, ctx):
    from .sst import sst_stage
    return sst_stage(job, ctx)


def _recovery(job, ctx):
    from .recovery import recovery_stage
    return recovery_stage(job, ctx)


def _report(job, folder, root):
    from .report import write_report
    write_report(job, folder, root)


QUICK = {"study.duration_days": 0.25, "study.name": "grm-quick", "truth.degree": 90, "truth.synthetic": False,
         "nominal.arc_days": [0.1], "nominal.max_iterations": 5, "nominal.observation_step": 48.0,
         "recovery.degree": 6}


def _summary(job, folder) -> int:
    print(f"report: {folder.path / 'report.md'}")
    return 0


STUDY = Study(
    "grm", "the GRM orbit simulation study: truth orbits, nominal fit, SST, gravity recovery", load_grm_job,
    (StageSpec("truth", _truth, tables=("study", "truth", "satellites")),
     StageSpec("design", _design, tables=("study", "truth", "satellites"), needs=("truth",)),
     StageSpec("nominal", _nominal, tables=("nominal",), needs=("truth",)),
     StageSpec("sst", _sst, tables=("sst",), needs=("truth",), uses=("nominal",)),
     StageSpec("recovery", _recovery, tables=("recovery",), needs=("truth", "nominal", "sst"))),
    default_job=DEFAULT_GRM, report=_report, summary=_summary,
    options=(Option(("--quick",), "", "a quick look: a quarter of a day, the truth to degree 90, a 0.1-day nominal "
                                      "fit and a recovery to degree 6, in about a minute (runs/grm-quick/)",
                    action="store_true", preset=QUICK),))
