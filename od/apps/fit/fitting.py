"""The fit of a job's tracking: the measurements before ``fit_until``, the stations, the force model, the
a-priori state and the corrections in one Problem, solved by batch least squares or by the iterated
EKF+RTS (:class:`od.estimation.IteratedFilterSmoother`)."""
from __future__ import annotations

import math
import time


from models.time import Epoch
from od.estimation import BatchLeastSquares, FilterDiverged, IteratedFilterSmoother, Problem
from od.estimation.normal import Unobservable
from od.estimation.solution import MAX_WEIGHTED_RMS

from ..study.progress import iteration_line
from ..study.schema import JobError
from .apriori import apriori_state
from .model import force_model, modifiers
from .readers import measurements_of, read_stations, read_tracking, station_objects

__all__ = ["fit", "solve"]


#: how long before the first fitted range the fit epoch may be (an orbit without data before it)
MAX_LEAD_DAYS = 2.0


#: the job keys that decide whether a fit estimates a parameter (by its name's prefix), and its a-priori
ESTIMATE_KEYS = {"srp.Cr": "satellite.estimate_cr = false, or an a-priori satellite.cr_sigma",
                 "drag.Cd": "satellite.estimate_cd = false, or an a-priori satellite.cd_sigma",
                 "bias": "measurement.bias = \"none\", or a tighter measurement.bias_sigma_m",
                 "empirical": "force_model.empirical = \"none\", or a tighter force_model.empirical_sigma",
                 "reflector": "satellite.estimate_reflector_offset = false, or a tighter satellite.reflector_sigma_m"}


def unobservable_advice(names) -> str:
    """Which job keys to change for parameters the data cannot determine."""
    keys = sorted({v for n in names for k, v in ESTIMATE_KEYS.items() if n.startswith(k)})
    burns = sorted({n.split(".")[0] for n in names if ".dv" in n})
    if burns:
        keys.append(f"an a-priori dv_sigma_m_s for [[burns]] {', '.join(burns)} (or fit ranges on both sides of it)")
    if any(n in ("x", "y", "z", "vx", "vy", "vz") or n.startswith("state") for n in names):
        keys.append("more ranges (the fit's span: fit.fit_from / fit.fit_until), or a tighter apriori.sigma_*")
    return ("these data do not determine them: change " + "; or ".join(keys)) if keys else \
        "these data do not determine them: fix them in the job or give them an a-priori sigma"


def solve(problem, job, when_diverged: str, say=None, judge=True):
    """The job's estimator on ``problem``: batch least squares, or the iterated EKF+RTS, whose
    divergence becomes a RuntimeError ending in ``when_diverged`` (what may fit the data instead).
    ``say``: a progress line per batch iteration; ``judge=False``: a settled batch is converged whatever
    its residuals (a screening fit, or a baseline meant to show what its model leaves)."""
    if job.estimator == "batch":
        try:
            return BatchLeastSquares(problem, edit_sigma=job.edit_sigma, max_iterations=job.max_iterations,
                                     progress=iteration_line(say, job.name),
                                     max_weighted_rms=MAX_WEIGHTED_RMS if judge else None).solve()
        except Unobservable as exc:
            raise JobError(f"{job.path}: {exc}; {unobservable_advice(exc.names)}") from None
    try:
        return IteratedFilterSmoother(problem, job.max_iterations, q_acc=job.process_noise,
                                      max_weighted_rms=MAX_WEIGHTED_RMS if judge else None).solve()
    except FilterDiverged as exc:
        raise RuntimeError(f"{exc}; {when_diverged}") from None


def fit(job, tracking=None, forces=None, corrections=None, solve_it=True, exclude=None, say=None, judge=True):
    """The fit of the job's tracking (optionally with other forces or corrections, for the ablation):
    (problem, solution, context).  ``tracking`` (read with its stations) is read from the job when None.
    ``solve_it=False``: the problem at the a-priori state, unsolved (solution None); ``exclude``: ranges
    (a mask over the tracking) left out, to be predicted instead; ``say``: progress lines; ``judge``:
    see :func:`solve`."""
    tr = tracking or read_tracking(job.files, read_stations(job), job.sat["name"])
    stations = tr.stations
    use = tr.between(job.fit_from, job.fit_until)
    if exclude is not None:
        use &= ~exclude
    if not use.any():
        span = ", ".join(f"{w} fit.{k} = {getattr(job, k).iso('UTC', 0)}" for k, w in
                         (("fit_from", "from"), ("fit_until", "before")) if getattr(job, k) is not None)
        raise JobError(f"{job.path}: no ranges {span}")
    first = tr.epoch_at(tr.seconds[use].min())
    epoch = job.epoch if job.epoch is not None else \
        Epoch.from_mjd(math.floor(float(first.mjd("UTC")) * 24.0) / 24.0 - 1.0 / 24.0)
    if first < epoch:
        raise JobError(f"{job.path}: 'fit.epoch' {epoch.iso('UTC', 0)} is after the first range "
                       f"({first.iso('UTC', 0)})")
    if (first - epoch) / 86400.0 > MAX_LEAD_DAYS:
        raise JobError(f"{job.path}: 'fit.epoch' {epoch.iso('UTC', 0)} is {(first - epoch) / 86400.0:.1f} days before "
                       f"the first range ({first.iso('UTC', 0)}); at most {MAX_LEAD_DAYS:g} days")
    meas = measurements_of(tr, epoch, job.sigma_m, job.sat["name"], use)
    last = tr.epoch_at(tr.seconds[use].max())
    for b in job.burns:
        if not (first < b["time"] and b["time"] < last):
            raise JobError(f"{job.path}: burn '{b['name']}' at {b['time'].iso('UTC', 0)} is outside the fitted ranges "
                           f"({first.iso('UTC', 0)} to {last.iso('UTC', 0)})")
    mid = tr.epoch_at(0.5 * (tr.seconds[use].min() + tr.seconds.max()))
    sta = station_objects(stations, tr.station, mid)
    # the model's span: the ranges fitted and a day beyond them (held-out ranges, the written orbit)
    model, rot, eph = force_model(job, epoch, forces, days=(last - epoch) / 86400.0 + 1.0)
    apriori_info = {}
    x0 = apriori_state(job, model, rot, epoch, meas, sta, apriori_info)
    c = corrections or job.corrections
    sig = (job.apriori["sigma_position_m"],) * 3 + (job.apriori["sigma_velocity_m_s"],) * 3

    t0 = time.perf_counter()

    def problem_of(m, start):
        return Problem(model, start, m, stations=sta, sigma_x0=sig,
                       slr_bias_sigma=c["bias_sigma_m"] if c["bias"] == "station" else None,
                       slr_modifiers=modifiers(job, tr, epoch, eph, corrections))
    ctx = {"epoch": epoch, "tracking": tr, "stations": sta, "rotation": rot, "ephemeris": eph,
           "used": use, "model": model, "apriori": apriori_info}
    if not solve_it:
        return problem_of(meas, x0), None, ctx
    problem = problem_of(meas, x0)
    sol = solve(problem, job, "a tighter a-priori (apriori.sigma_position_m) or the batch estimator "
                              "(fit.estimator = \"batch\", the default) may fit these data", say, judge)
    ctx["seconds"] = time.perf_counter() - t0
    return problem, sol, ctx
