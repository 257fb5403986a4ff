"""Drag-free control of GRM (seed 003, chapter 4): ``od dragfree [JOB]``, on the study skeleton.

:mod:`.job` (the cases), :mod:`.simulation` (one case as a resumable simulation), :mod:`.dynamics`
(the compiled loop: eq. 4.6, the force model's drag term, the toolkit's RKF4(5) tableau, the DISCOS
controller), :mod:`.run` (the stage), :mod:`.figures`, :mod:`.report`, :mod:`.tables` (the study's
published figures).
"""
from __future__ import annotations

from ..study import Option, StageSpec, Study
from .job import DEFAULT_DRAGFREE, DragFreeJob, load_dragfree_job

__all__ = ["STUDY", "DEFAULT_DRAGFREE", "DragFreeJob", "load_dragfree_job"]


def _stage(job, ctx):
    from .run import dragfree_stage
    return dragfree_stage(job, ctx)


def _summary(job, folder) -> int:
    from .run import dragfree_summary
    return dragfree_summary(job, folder)


STUDY = Study(
    "dragfree", "GRM drag-free control: the DISCOS thruster algorithm, the attitude law, the fuel budget, the "
                "adaptive switch, the mission integrated directly", load_dragfree_job,
    (StageSpec("dragfree", _stage),), default_job=DEFAULT_DRAGFREE, summary=_summary,
    options=(Option(("--mission",), "mission.enabled", "also integrate the six-month mission directly (~15 min per "
                                                       "activity level, the levels in parallel)", action="store_true"),))
