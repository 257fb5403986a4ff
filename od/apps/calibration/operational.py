"""The operational calibration (seed 001 section 3.2, ODEM style): per burn, sequential least squares on
the receiver's navigation solutions over an arc centred on the burn, updated every ``update_h`` with
an operational gravity field, the burns inside the arc estimated as constant RTN accelerations."""
from __future__ import annotations

import time

import numpy as np

from measurements.container import Measurements
from measurements.gps import rotate_to_gcrf
from measurements.registry import NAV_KINDS
from models.frames import make_rotation

from od.estimation import Problem, SequentialLeastSquares, Unobservable

from .fitting import capped_field, estimation_burns, estimation_model
from .results import MethodResult, burn_entry, data_gap_reason, not_calibrated, orbit_error
from .telemetry import telemetry_values

__all__ = ["operational", "state_from_fixes"]


def state_from_fixes(arc: Measurements, rotation):
    """An a-priori GCRF state at t = 0 from the first ten minutes of navigation fixes (a cubic per axis)."""
    t = np.unique(arc.t)[:21]
    pos = np.empty((t.size, 3))
    for j, kind in enumerate(("nav_x", "nav_y", "nav_z")):
        for i, ti in enumerate(t):
            pos[i, j] = arc.value[(arc.t == ti) & (arc.kind == kind)][0]
    r = rotate_to_gcrf(rotation, t, pos)
    c = np.polynomial.polynomial.polyfit(t, r, 3)           # the arc starts on its first fix: t[0] = 0
    return np.concatenate([c[0], c[1]])


def _one_burn(scen, plan, truth, dvt, nav, dv_tel, half):
    """(entry, orbit figures or None, converged, message) of one burn's operational calibration."""
    case, op = scen.case, scen.case.operational
    mid = 0.5 * (plan.start + plan.end)
    k = (nav.t >= mid - half) & (nav.t <= mid + half)
    if k.sum() < 30:
        return not_calibrated(plan, truth, "fewer than 10 navigation fixes in the arc"), None, False, \
            f"{plan.name}: no navigation data in the arc"
    ta, tb = float(nav.t[k].min()), float(nav.t[k].max())      # the arc starts on its first fix
    if not (ta < plan.start and plan.end < tb):
        return not_calibrated(plan, truth, "no navigation fixes on both sides of the burn"), None, True, \
            f"{plan.name}: no navigation data on both sides of the burn"
    sub = nav.subset(k)
    arc = sub.rebased(ta, np.full(len(sub), float(op.get("sigma_position", sub.sigma[0]))))
    rot = make_rotation("iau2006", arc.epoch)
    x0 = state_from_fixes(arc, rot)
    inside = [b.name for b in case.burns if b.end > ta and b.start < tb]
    burns = estimation_burns(scen, dv_tel, float(op.get("dv_sigma", 0.01)), inside, offset=ta)
    # an operational field: ODEM-class, not the POD's
    model = estimation_model(scen, x0, extra=burns, table=capped_field(scen, int(op.get("degree", 40))),
                             estimate_cr=False, epoch=arc.epoch, rotation=rot)
    problem = Problem(model, x0, arc, kinds=NAV_KINDS, sigma_x0=(1e3,) * 3 + (1.0,) * 3, t_end=tb - ta)
    try:
        sol = SequentialLeastSquares(problem, update_interval=float(op.get("update_h", 2.0)) * 3600.0,
                                     max_iterations=10).solve()
    except Unobservable as exc:
        return None, None, False, f"{plan.name}: unobservable: {exc}"
    burn = next(b for b in burns if b.name == plan.name)
    entry = burn_entry(plan.name, sol.values_of(burn.parameters), sol.covariance_of(burn.parameters), truth, dvt,
                       data_gap_reason(scen, plan, NAV_KINDS))
    orbit, _ = orbit_error(sol.trajectory, scen, ta, tb, offset=ta)
    return entry, {"name": plan.name, "arc_s": [ta, tb], **orbit}, sol.converged, \
        "" if sol.converged else f"{plan.name}: {sol.message}"


def operational(scen, x0=None, progress=lambda *a: None) -> MethodResult:
    """Every burn of the case calibrated on its own arc of navigation fixes."""
    half = 0.5 * float(scen.case.operational.get("arc_h", 6.0)) * 3600.0
    dv_tel = telemetry_values(scen)
    t_start = time.perf_counter()
    nav = scen.measurements.select(kind=[k for k in NAV_KINDS if k in set(scen.measurements.kind)])
    if not len(nav):
        return MethodResult("operational", False, "no GPS navigation solutions in the data (tracking.gps_nav)")
    entries, orbits, converged, messages = [], [], True, []
    for plan, truth, (dvt, _) in zip(scen.case.burns, scen.burns, dv_tel):
        entry, orbit, ok, message = _one_burn(scen, plan, truth, dvt, nav, dv_tel, half)
        converged &= ok
        if message:
            messages.append(message)
        if entry is not None:
            entries.append(entry)
        if orbit is not None:
            orbits.append(orbit)
    res = MethodResult("operational", converged, "; ".join(messages), time.perf_counter() - t_start, entries,
                       {"arcs": orbits}, details={"arc_h": 2 * half / 3600.0})
    progress("operational: " + "; ".join(f"{e['name']} {e['dv_cm_s']:.4f} cm/s ({e['error_percent']:+.2f} %)"
                                         for e in entries) + f" in {res.wall_s:.1f} s")
    return res
