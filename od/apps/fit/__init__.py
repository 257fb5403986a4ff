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

A job with a ``[gnss]`` table is the GPS case (:mod:`.gps`): a low satellite's reduced-dynamic orbit
from its own GPS code and phase (RINEX), with the GPS orbits and clocks (SP3) and antennas (ANTEX),
compared with a reference orbit; its folder holds ``solution.json``, ``residuals.csv`` (every row
with its satellite and arc), ``orbit.oem``, ``residuals.png``, ``reference_rtn.png``,
``empirical.png`` and ``report.md``.
"""
from __future__ import annotations

import sys

from ..study import Option, StageSpec, Study
from .gps.job import GpsFitJob, is_gps_job, load_gps_fit_job
from .job import DEFAULT_FIT, FitJob, load_fit_job

__all__ = ["STUDY", "DEFAULT_FIT", "FitJob", "GpsFitJob", "load_fit_job", "load_any_fit_job"]


def load_any_fit_job(path=None, overrides=None):
    """A laser-ranging fit job, or a GPS fit job when the file has a ``[gnss]`` table."""
    if path is not None and is_gps_job(path):
        return load_gps_fit_job(path, overrides)
    return load_fit_job(path, overrides)


def _stage(job, ctx):
    if isinstance(job, GpsFitJob):
        from .gps.run import gps_fit_stage
        return gps_fit_stage(job, ctx)
    if job.calibration is not None:
        from .calibration_stage import calibration_stage
        return calibration_stage(job, ctx)
    from .run import fit_stage
    return fit_stage(job, ctx)


def _gps_summary(job, folder) -> int:
    out = folder.results("fit")
    r = out["residuals"]["kinds"]
    ref = out.get("reference", {}).get("reduced_dynamic")
    print(f"od fit {job.name}: {out['rows']['code']} code and {out['rows']['phase']} phase rows, residual RMS code "
          f"{r['gps_code']['rms_m']:.3f} m, phase {r['gps_phase']['rms_m'] * 100:.2f} cm, "
          f"{'converged' if out['converged'] else 'NOT converged: ' + out['message']}"
          + (f"; against the reference: 3D RMS {ref['rms_3d_m'] * 100:.1f} cm (R {ref['rms_m'][0] * 100:.1f}, "
             f"T {ref['rms_m'][1] * 100:.1f}, N {ref['rms_m'][2] * 100:.1f})" if ref else "") + f" -> {folder.path}")
    if not out["converged"]:
        print(f"od fit: the fit did not converge: {out['message']}", file=sys.stderr)
        return 1
    return 0


def _calibration_summary(job, folder) -> int:
    out = folder.results("fit")
    parts = []
    for name, b in out["burns"].items():
        if b["determined"]:
            dv = b["dv_rtn_m_s"]
            parts.append(f"{name} dv R/T/N {dv[0] * 1e3:+.2f}/{dv[1] * 1e3:+.2f}/{dv[2] * 1e3:+.2f} mm/s")
        else:
            parts.append(f"{name} not determined ({b['reason']})")
    rms = ", ".join(f"{n} {a['across']['rms_m'] * 100:.2f} cm (no burn: {a['baseline']['rms_m'] * 100:.1f} cm)"
                    for n, a in out["arcs"].items())
    det = out.get("detection")
    found = (f"; detection: {len(det['events'])} events, {det['false_alarms']} false alarms, missed "
             f"{', '.join(det['missed']) or 'none'}") if det else ""
    unsettled = out.get("baselines_unsettled") or []
    note = f" (the no-burn baseline of {', '.join(unsettled)} did not settle)" if unsettled else ""
    print(f"od fit {job.name}: {'; '.join(parts)}; across-arc RMS {rms}{note}{found} -> {folder.path}")
    if not out["converged"]:
        print(f"od fit: a calibration arc did not converge: {out['message']}", file=sys.stderr)
        return 1
    return 0


def _summary(job, folder) -> int:
    if isinstance(job, GpsFitJob):
        return _gps_summary(job, folder)
    if job.calibration is not None:
        return _calibration_summary(job, folder)
    out = folder.results("fit")
    r = out["residuals"]
    per = ", ".join(f"{k} {v['rms_m'] * 100:.2f}" if v['rms_m'] is not None else f"{k} all edited"
                    for k, v in r["stations"].items())
    print(f"od fit {job.name}: {out['ranges_fitted']} ranges, RMS {r['rms_m'] * 100:.2f} cm ({per}), "
          f"{'converged' if out['converged'] else 'NOT converged: ' + out['message']}"
          + (f"; prediction of {out['validation']['count']} ranges: RMS {out['validation']['rms_m'] * 100:.2f} cm"
             if "validation" in out else "") + f" -> {folder.path}")
    if not out["converged"]:
        print(f"od fit: the fit did not converge: {out['message']}", file=sys.stderr)
        return 1
    return 0


STUDY = Study(
    "fit", "orbit determination from tracking files (ILRS CRD with SINEX stations; or GPS RINEX with SP3 and ANTEX)",
    load_any_fit_job,
    (StageSpec("fit", _stage),), default_job=DEFAULT_FIT, summary=_summary, inputs=lambda job: job.inputs(),
    options=(Option(("--validate",), "fit.validate", "a tracking file whose ranges are predicted from the fitted orbit, "
                                                     "not fitted"),
             Option(("--fit-until",), "fit.fit_until", "fit only the ranges before this UTC time (ISO); with --validate "
                                                        "on the same file the rest are predicted"),
             Option(("--estimator",), "fit.estimator", "the estimator, over the job's: the batch, or the EKF+RTS",
                    choices=("batch", "ekf")),
             Option(("--ablation",), "fit.ablation", "fit again with each correction switched off in turn",
                    action="store_true")))
