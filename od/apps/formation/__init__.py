"""``od formation``: the GRACE formation flight-dynamics study (Kirschner, Montenbruck, Bettadpur), on the
study skeleton: :mod:`.analytics` (the paper's equations, the separation and drift stop, station
keeping, the numerical drift cycle), :mod:`.job`, :mod:`.run` (the stage), :mod:`.figures`."""
from __future__ import annotations

from ..study import Option, StageSpec, Study
from .job import DEFAULT_FORMATION, FormationJob, load_formation_job

__all__ = ["STUDY", "DEFAULT_FORMATION", "FormationJob", "load_formation_job"]


def _stage(job, ctx):
    from .run import formation_stage
    return formation_stage(job, ctx)


def _summary(job, folder) -> int:
    print(f"od formation: wrote {folder.path}/")
    for p in sorted(folder.path.iterdir()):
        print(f"  {p.name}")
    return 0


STUDY = Study(
    "formation", "the GRACE formation flight-dynamics study (tables, figures, report)", load_formation_job,
    (StageSpec("formation", _stage),), default_job=DEFAULT_FORMATION, summary=_summary,
    options=(Option(("--cycle-days",), "formation.cycle_days", "days of the full-force-model drift cycles (0: skip "
                                                                "them; ~1.1 s per simulated day)", float),
             Option(("--density-scale",), "formation.density_scale",
                    "run one drift cycle with this factor on the NRLMSISE-00 density (2.49: the paper's 2.35e-12 "
                    "kg/m3 at 500 km; 1: MSIS with the real 2002 flux); default: the job's cycles", float),
             Option(("--db-model",), "formation.db_model",
                    "run one drift cycle with this differential ballistic coefficient: held at its 260 km value or "
                    "following the pitch angle as c*pitch^2; default: the job's cycles", choices=("constant", "pitch2"))))
