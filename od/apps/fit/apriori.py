"""The a-priori state of a fit: from a CPF prediction, a TLE (optionally shifted along its track to the
ranges), or the job's explicit state."""
from __future__ import annotations

import numpy as np

from measurements.ilrs import read_cpf
from models.constants import OMEGA_ERA

from ..study.schema import JobError

__all__ = ["apriori_state", "along_track_shift", "SEARCH_SPAN_S"]

#: the ranges the along-track search compares with: the first two days of the fit
SEARCH_SPAN_S = 2 * 86400.0


def along_track_shift(tle, meas, stations, epoch, window_s, eop="iers"):
    """The time shift dt for which the element set's orbit r(t + dt) best fits the first
    :data:`SEARCH_SPAN_S` of laser ranges, within +-``window_s``: (dt [s], median |range residual| [m] at dt
    and at 0).  An element set months from the data is wrong mostly along its track, by a time
    shift: SGP4 is evaluated at the shifted times on a 1 s grid, then refined to 0.01 s around the
    best.  The comparison is in TEME (stations turned there once, at the ranges' times; the
    geometric range, no light time: a 20 m effect against the kilometres searched)."""
    from models.frames import IAU2006Rotation, gcrf_to_teme
    from models.tle import SGP4
    sel = np.nonzero(np.char.startswith(meas.kind.astype(str), "slr"))[0]
    sel = sel[meas.t[sel] <= meas.t[sel].min() + SEARCH_SPAN_S]
    t, z = meas.t[sel], meas.value[sel]
    rot = IAU2006Rotation(epoch, eop=eop)           # TEME is defined against the IAU 2006 chain
    r_itrf = np.stack([stations[s].r_itrf for s in meas.other[sel]])
    M = rot.matrix(t).reshape(-1, 3, 3)
    r_gcrf = np.einsum("nji,nj->ni", M, r_itrf)
    sta, _ = gcrf_to_teme(epoch, t, r_gcrf, np.zeros_like(r_gcrf), rotation=rot)
    sgp = SGP4(tle)

    def score(dts):
        dts = np.atleast_1d(dts)
        tt = (t[None, :] + dts[:, None]).ravel()
        r, _ = sgp.teme(epoch + tt)
        rho = np.linalg.norm(r[0].reshape(dts.size, t.size, 3) - sta[None], axis=2)
        return np.median(np.abs(z[None, :] - rho), axis=1)

    grid = np.arange(-np.floor(window_s), np.floor(window_s) + 1.0)
    s = np.concatenate([score(grid[i:i + 50]) for i in range(0, grid.size, 50)])
    best = float(grid[int(np.argmin(s))])
    fine = best + np.arange(-1.0, 1.0 + 1e-9, 0.01)
    sf = score(fine)
    dt = float(fine[int(np.argmin(sf))])
    return dt, float(sf.min()), float(score(0.0)[0])


#: the span and spacing of the SGP4 positions a TLE's numerical a-priori state is fitted to [s]
SGP4_FIT_SPAN_S, SGP4_FIT_STEP_S = 86400.0, 120.0


def numerical_state(model, sgp, epoch, shift, x, iterations=10, tol_m=1.0):
    """The epoch state whose numerical orbit (``model``) best follows the element set's SGP4 positions
    (shifted ``shift`` s along the track) over :data:`SGP4_FIT_SPAN_S`: SGP4's state at one instant
    holds its short-period terms, and started from it the numerical orbit's period is off by
    kilometres of semi-major axis, some hundreds of kilometres a day along the track; fitted to a
    day of positions it keeps the element set's mean motion.  Gauss-Newton on the state alone."""
    from models.propagation import Propagator
    t = np.arange(0.0, SGP4_FIT_SPAN_S + 1.0, SGP4_FIT_STEP_S)
    r_ref, _ = sgp.gcrf(epoch + (shift + t))
    r_ref = np.asarray(r_ref).reshape(-1, 3)
    eye = np.eye(6)
    for _ in range(iterations):
        traj = Propagator(model, method="dop853").propagate(x, float(t[-1]), variational=True)
        r = traj.state(t)[:, :3]
        A = np.concatenate([traj.measurement_partials(t, np.repeat(eye[i][None], t.size, 0))[:, :6] for i in range(3)])
        b = (r_ref - r).T.ravel()
        scale = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])
        dx = np.linalg.lstsq(A * scale, b, rcond=None)[0] * scale
        x = x + dx
        if np.max(np.abs(dx[:3])) < tol_m:
            break
    return x


#: how far the a-priori's own epoch may lie from the fit epoch [days]: a CPF or a state is propagated
#: numerically across it; a TLE is run by SGP4 (its along-track error then searched, with
#: ``apriori.phase_search_s``), good for an a-priori over months
APRIORI_MAX_DAYS = {"cpf": 10.0, "state": 10.0, "tle": 366.0}


def _near_epoch(job, kind, what, when, epoch):
    days, limit = abs(when - epoch) / 86400.0, APRIORI_MAX_DAYS[kind]
    if days > limit:
        raise JobError(f"{job.path}: the a-priori ({what}, {when.iso('UTC', 0)}) is {days:.1f} days from the fit "
                       f"epoch {epoch.iso('UTC', 0)}; at most {limit:g} days for a {kind} (is it the satellite's "
                       "prediction for these data?)")


def apriori_state(job, model, rot, epoch, meas=None, stations=None, info=None):
    """The a-priori GCRF state at the fit epoch: from the CPF (its middle, velocity from its
    interpolant, turned into the GCRF and propagated to the epoch), from the TLE (SGP4 at the fit
    epoch, TEME turned into the GCRF: kilometre-level, enough to start the fit; with
    ``apriori.phase_search_s`` at the epoch shifted by :func:`along_track_shift`, recorded in
    ``info["phase_search"]``) or the job's explicit state."""
    from models.propagation import Propagator
    if "cpf" in job.apriori:
        cpf = read_cpf(job.apriori["cpf"])
        tc = float(cpf.t[cpf.t.size // 2])
        p = cpf.position_at([tc - 1.0, tc, tc + 1.0])
        r_itrf, v_itrf = p[1], (p[2] - p[0]) / 2.0
        t_s = (cpf.epoch - epoch) + tc
        _near_epoch(job, "cpf", "the CPF's middle", epoch + t_s, epoch)
        M = rot.matrix(t_s)
        w = np.array([0.0, 0.0, OMEGA_ERA])
        x = np.concatenate([M.T @ r_itrf, M.T @ (v_itrf + np.cross(w, r_itrf))])
    elif "tle" in job.apriori:
        from models.omm import read_element_sets
        from models.tle import SGP4
        tles = read_element_sets(job.apriori["tle"])
        if not tles:
            raise JobError(f"{job.apriori['tle']}: no TLE in the file")
        _near_epoch(job, "tle", "the TLE's epoch", tles[-1].epoch, epoch)
        shift = 0.0
        if job.apriori.get("phase_search_s", 0.0) > 0.0 and meas is not None:
            shift, at_best, at_zero = along_track_shift(tles[-1], meas, stations, epoch, job.apriori["phase_search_s"])
            if info is not None:
                info["phase_search"] = {"shift_s": shift, "median_residual_m": at_best,
                                        "median_residual_unshifted_m": at_zero}
        sgp = SGP4(tles[-1])
        r, v = sgp.gcrf(epoch + shift)
        x = np.concatenate([r[0, 0], v[0, 0]])
        return numerical_state(model, sgp, epoch, shift, x)
    else:
        x = job.apriori["state"]
        t_s = job.apriori["state_epoch"] - epoch
        _near_epoch(job, "state", "'apriori.state_epoch'", job.apriori["state_epoch"], epoch)
    if abs(t_s) < 1e-6:
        return x
    traj = Propagator(model, method="dop853").propagate(x, 0.0, t_start=t_s)
    return traj.state(np.array([0.0]))[0]
