"""What the estimating methods share: the weighted GPS data, the estimation force model with the job's
a-priori Cd and Cr, the burns as estimated constant RTN accelerations, the empirical-acceleration
intervals reorganised around the burns, and the bootstrap epoch state.

The 100 s left between the 900 s mark and the burn join the interval before it:

>>> intervals_around(0.0, 3600.0, 900.0, [(1000.0, 1064.3)])[:3]
[(0.0, 1000.0), (1000.0, 1064.3), (1064.3, 1800.0)]
"""
from __future__ import annotations

import time

import numpy as np

from models.forces import FiniteBurn

from od.estimation import BatchLeastSquares, Problem

from ..study.forces import build_force_model

__all__ = ["intervals_around", "empirical_intervals", "weighted", "capped_field", "estimation_burns",
           "estimation_model", "bootstrap_state", "GPS_KINDS"]

GPS_KINDS = ("gps_code", "gps_phase")


def intervals_around(t0, t1, step, windows, min_len=None):
    """Uniform intervals of ``step`` s over [t0, t1], reorganised so that none straddles the start or
    end of a window (a burn): each window gets an interval of its own and leftovers shorter than
    ``min_len`` (half a step) join a neighbour that is not a window."""
    min_len = 0.5 * step if min_len is None else min_len
    marks = {float(x) for w in windows for x in w}
    edges = sorted(set(np.arange(t0, t1, step).tolist() + [t1]) | marks)
    inside = [lambda a, b, w=w: a >= w[0] - 1e-9 and b <= w[1] + 1e-9 for w in windows]
    keep = [edges[0]]
    for e in edges[1:]:
        if e in marks or keep[-1] in marks or e - keep[-1] >= min_len or e == edges[-1]:
            keep.append(e)
    out = []
    for a, b in zip(keep[:-1], keep[1:]):
        is_window = any(f(a, b) for f in inside)
        prev_window = bool(out) and any(f(*out[-1]) for f in inside)
        if out and b - a < min_len and not is_window and not prev_window and a not in marks:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def empirical_intervals(t0, t1, step, burn_start, burn_end, min_len=None):
    """:func:`intervals_around` one burn."""
    return intervals_around(t0, t1, step, [(burn_start, burn_end)], min_len)


def weighted(scen, kinds=GPS_KINDS):
    """The GPS data with the weights the estimation table gives (``sigma_code``, ``sigma_phase``: an
    analyst's allowance for the product and antenna errors), else the data's own sigmas."""
    est = scen.case.est
    m = scen.measurements.subset(np.isin(scen.measurements.kind, kinds))
    sig = m.sigma.copy()
    for kind, key in (("gps_code", "sigma_code"), ("gps_phase", "sigma_phase")):
        if key in est:
            sig[m.kind == kind] = float(est[key])
    return m.rebased(0.0, sig)


def capped_field(scen, degree: int) -> dict:
    """The estimation force-model table with its gravity field cut to ``degree`` (an operational or
    short-arc field)."""
    fm = dict(scen.force_table)
    fm["degree"], fm["order"] = min(degree, fm.get("degree", degree)), min(degree, fm.get("order", degree))
    return fm


def estimation_burns(scen, dv_tel, sigma, names=None, offset=0.0):
    """The estimators' burns: constant RTN accelerations over the commanded times, a-priori telemetry
    (``offset``: the time origin of an arc that starts later than the case epoch)."""
    comps = []
    for plan, (dv, _) in zip(scen.case.burns, dv_tel):
        if names is not None and plan.name not in names:
            continue
        comps.append(FiniteBurn(plan.start - offset, plan.end - offset, mode="dv", dv=tuple(plan.direction * dv),
                                frame="RTN", name=plan.name, estimated=True, sigma=sigma))
    return comps


def estimation_model(scen, x0, *, extra=(), table=None, estimate=True, estimate_cr=True, epoch=None, rotation=None):
    """The estimation force model from x0 (the job's [estimation] table, or ``table``), with the
    a-priori mass and the job's Cd and Cr (fixed when not ``estimate``; Cr fixed when not
    ``estimate_cr``), and the ``extra`` components (burns, empirical accelerations)."""
    case = scen.case
    sat = case.satellite(x0, scen.mass0_apriori, estimate_cr=estimate_cr, estimate=estimate)
    return build_force_model(scen.force_table if table is None else table,
                             epoch=case.epoch if epoch is None else epoch, satellite=sat, extra=extra,
                             rotation=scen.rotation if rotation is None else rotation, path=case.path,
                             where="estimation")


def bootstrap_state(scen, progress=lambda *a: None):
    """The epoch state from a fit of up to 3 hours of GPS data before the first burn (the a-priori
    state may be kilometres off along track after a day; Gauss-Newton over the day would not
    converge from it).  Returns the a-priori itself when there is too little data before the burn."""
    case, est = scen.case, scen.case.est
    x0_apriori = case.truth_sat.x0 + np.asarray(est.get("x0_error", [20, -15, 10, 0.02, -0.015, 0.01]), float)
    t0 = time.perf_counter()
    t_cut = min(3 * 3600.0, case.burns[0].start) if case.burns else 3 * 3600.0
    gps = weighted(scen)
    short = gps.subset(gps.t <= t_cut)
    if len(short) < 200:
        progress("bootstrap: too little GPS data before the first burn; starting from the a-priori state")
        return x0_apriori
    model = estimation_model(scen, x0_apriori, estimate=False)
    problem = Problem(model, x0_apriori, short, gps=scen.gps, kinds=GPS_KINDS,
                      sigma_x0=est.get("sigma_x0", [100, 100, 100, 0.1, 0.1, 0.1]), t_end=float(short.t.max()) + 1.0)
    x0 = BatchLeastSquares(problem).solve().values[:6]
    scen.timing["bootstrap_s"] = time.perf_counter() - t0
    progress(f"bootstrap: {t_cut / 3600:.1f} h state fit in {scen.timing['bootstrap_s']:.1f} s, "
             f"{np.linalg.norm(x0[:3] - case.truth_sat.x0[:3]):.2f} m from the truth epoch position")
    return x0
