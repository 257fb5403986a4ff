"""``od fit [JOB]``: orbit determination from tracking files, on the study skeleton.

The job names the tracking files (ILRS CRD normal points, or the toolkit's own measurement files),
the station coordinates (SINEX positions, velocities and eccentricities), the a-priori state (a CPF
prediction, a TLE or an explicit GCRF state), the force model and its estimated parameters, the
measurement corrections and the estimator (batch least squares; ``fit.estimator = "ekf"`` runs the
iterated EKF+RTS).  One module per part: :mod:`.job`, :mod:`.readers`, :mod:`.model` (forces and the
real-range corrections), :mod:`.apriori`, :mod:`.fitting`, :mod:`.validation` (residuals, held-out
predictions, the CPF, the ablation), :mod:`.run` (the stage), :mod:`.report`, :mod:`.figures`.

The study folder ``runs/<name>/`` holds ``solution.json``, ``residuals.csv`` (every range with its
station, pass, observed, computed, residual and edit flag), ``orbit.oem``, ``residuals.png``,
``cpf_rtn.png`` and ``report.md``.  ``--fit-until T`` fits the ranges before T; ``--validate FILE``
predicts the ranges of FILE from the fitted orbit without fitting them; ``--ablation`` refits with
each correction switched off in turn.
"""
from __future__ import annotations

import sys

from ..study import Option, StageSpec, Study
from .job import DEFAULT_FIT, FitJob, load_fit_job

__all__ = ["STUDY", "DEFAULT_FIT", "FitJob", "load_fit_job"]


def _stage(job, ctx):
    from .run import fit_stage
    return fit_stage(job, ctx)


def _summary(job, folder) -> int:
    out = folder.results("fit")
    r = out["residuals"]
    per = ", ".join(f"{k} {v['rms_m'] * 100:.2f}" for k, v in r["stations"].items())
    print(f"od fit {job.name}: {out['ranges_fitted']} ranges, RMS {r['rms_m'] * 100:.2f} cm ({per}), "
          f"{'converged' if out['converged'] else 'NOT converged: ' + out['message']}"
          + (f"; prediction of {out['validation']['count']} ranges: RMS {out['validation']['rms_m'] * 100:.2f} cm"
             if "validation" in out else "") + f" -> {folder.path}")
    if not out["converged"]:
        print(f"od fit: the fit did not converge: {out['message']}", file=sys.stderr)
        return 1
    return 0


STUDY = Study(
    "fit", "orbit determination from tracking files (ILRS CRD, SINEX stations, CPF a-priori)", load_fit_job,
    (StageSpec("fit", _stage),), default_job=DEFAULT_FIT, summary=_summary, inputs=lambda job: job.inputs(),
    options=(Option(("--validate",), "fit.validate", "a tracking file whose ranges are predicted from the fitted orbit, "
                                                     "not fitted"),
             Option(("--fit-until",), "fit.fit_until", "fit only the ranges before this UTC time (ISO); with --validate "
                                                        "on the same file the rest are predicted"),
             Option(("--ablation",), "fit.ablation", "fit again with each correction switched off in turn",
                    action="store_true")))
