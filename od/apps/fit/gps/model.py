"""The GPS fit's models: the force model through the toolkit's one builder, the receiver antenna in
the nominal attitude, and the observations reduced to the toolkit's GPS measurement model.

The estimator's GPS model (:class:`measurements.registry.GPSRange` with the receiver-clock,
ambiguity and antenna-offset modifiers) is the light-time range between the GPS satellite's centre
of mass and the receiver's antenna.  Everything else the real signal carries is a correction
computed here once, at the a-priori receiver positions, and taken off the observation:

    PC' = PC + c dt_s - 2 r.v / c - shapiro - (|r_s + d_s - r| - |r_s - r|) - pcv(nadir)
    LC' = LC + (the same) - lambda_NL * wind-up

Each is a function of the transmitter's state and of the line of sight, which a decimetre change of
the receiver position moves by far less than a millimetre (a 1 m antenna offset seen 20,000 km away
turns by 5e-8 rad), so computing them at the a-priori geometry costs nothing in accuracy.
"""
from __future__ import annotations

import numpy as np

from measurements.container import Measurements
from measurements.gnss import (LAMBDA_NL, Transmitters, elevation, receiver_axes, relativistic_clock, shapiro,
                               wind_up)
from models.constants import C_LIGHT
from models.forces import Spacecraft
from models.parameters import ParameterSpec
from od.estimation.kinematic import elevation_sigma

from ...study.forces import SatelliteSpec, build_force_model

__all__ = ["force_model", "transmitters", "antenna_rtn", "corrections", "measurements_of", "clock_bridge"]


def force_model(job, epoch, forces=None, empirical=True, like=None):
    """The force model of the job's table (``forces``: an ablation's), with Cd and Cr as the job says;
    ``empirical=False`` leaves the empirical accelerations out (the a-priori orbit's model); ``like``:
    a model whose Earth rotation, ephemeris and density grid this one shares."""
    f = dict(forces or job.forces)
    if not empirical:
        f["empirical"] = "none"
    sat = job.sat
    sc = Spacecraft(sat["mass"], sat["area"], sat["area"], sat["name"])
    spec = SatelliteSpec(sat["name"], sc,
                         ParameterSpec(sat["cd"], sat["estimate_cd"], sat["cd_sigma"], minimum=0.5, maximum=6.0),
                         ParameterSpec(sat["cr"], sat["estimate_cr"], sat["cr_sigma"], minimum=0.1, maximum=10.0), np.zeros(6))
    share = {}
    if like is not None:
        share = {"rotation": like.rotation, "ephemeris": like.ephemeris}
        drag = next((c for c in like.components if c.name == "drag"), None)
        if drag is not None:
            share["atmosphere"] = drag.atmosphere
    return build_force_model(f, epoch=epoch, satellite=spec, days=max(job.hours / 24.0, 0.05) + 0.05, path=job.path,
                             **share)


def transmitters(job, inputs, ephemeris, corrections=None):
    c = corrections or job.corrections
    return Transmitters(inputs.orbits, ephemeris.sun, inputs.antex if c["satellite_antenna"] else None,
                        inputs.obs.epoch, job.clock_interpolation)


def antenna_rtn(job, corrections=None, pitch=0.016) -> np.ndarray:
    """The receiver antenna's offset in RTN in the nominal attitude: z to nadir and x at the partner,
    whose line of sight dips ``pitch`` rad below the along-track direction (half the angle the
    partner's separation subtends at the Earth's centre: 220 km at 6,850 km)."""
    c = corrections or job.corrections
    if not c["receiver_antenna"]:
        return np.zeros(3)
    x, y, z = job.sat["antenna"]
    s = -1.0 if job.sat["partner"] == "behind" else 1.0
    ca, sa = np.cos(pitch), np.sin(pitch)
    ex = np.array([-sa, s * ca, 0.0])            # body x in (R, T, N)
    ez = np.array([-ca, -s * sa, 0.0])           # body z: nadir, tilted with x
    ey = np.cross(ez, ex)
    return x * ex + y * ey + z * ez


def clock_knots(job) -> int:
    """Interior knots per GPS clock interval estimated (:class:`~measurements.modifiers.SatelliteClockBridge`):
    the job's for the batch; none for the EKF, which keeps the whole interpolation error in its sigmas."""
    return job.clock_knots if job.estimator == "batch" else 0


def clock_bridge(job, tx) -> dict | None:
    """The Problem's ``clock_bridge`` option for the job (None: the clocks are not estimated)."""
    n = clock_knots(job)
    if n == 0:
        return None
    q = tx.orbits.clock_increment_variance() * C_LIGHT ** 2
    return {"times": tx.orbits.ts, "variance": dict(zip(tx.orbits.prns, q)), "knots": n}


def corrections(job, tx, t, cols, r_rx, v_rx, arc, corr=None) -> dict:
    """The reductions of :mod:`this module <od.apps.fit.gps.model>` at the links (t, transmitter
    column, a-priori receiver GCRF r and v, arc), each (N,) [m]; NaN where a clock is flagged bad."""
    c = corr or job.corrections
    tau, r_s, v_s, t_tx = tx.emission(cols, t, r_rx)
    out = {"clock": -tx.clock_range(cols, t_tx), "clock_sigma": tx.clock_sigma_range(cols, t_tx, clock_knots(job)),
           "elevation": elevation(r_rx, r_s)}
    out["relativity"] = relativistic_clock(r_s, v_s) if c["relativity"] else np.zeros(t.size)
    off, var, (ex, ey, ez) = tx.antenna(cols, r_s, t_tx, r_rx)
    if c["satellite_antenna"]:
        out["satellite_antenna"] = np.linalg.norm(r_s + off - r_rx, axis=1) - np.linalg.norm(r_s - r_rx, axis=1) + var
    else:
        out["satellite_antenna"] = np.zeros(t.size)
    out["shapiro"] = shapiro(r_s + off, r_rx) if c["shapiro"] else np.zeros(t.size)
    if c["wind_up"]:
        los = r_rx - (r_s + off)
        los /= np.linalg.norm(los, axis=1)[:, None]
        bx, by, _ = receiver_axes(r_rx, v_rx, job.sat["partner"])
        # the receiver antenna looks to the zenith (-z): its dipole axes are body x and -y
        out["wind_up"] = LAMBDA_NL * wind_up(los, (ex, ey), (bx, -by), arcs=arc)
    else:
        out["wind_up"] = np.zeros(t.size)
    return out


def measurements_of(job, obs, arcs, red, e, s, sat_name) -> Measurements:
    """Code and phase rows of the links (epoch e, column s) with the reductions ``red`` taken off;
    each arc's phase levelled to its code (the ambiguity then starts near zero).  Each row's sigma
    adds the interpolated GPS clock's expected error to the job's sigma; the code's sigma is the job's
    zenith sigma grown with the elevation (:func:`~od.estimation.kinematic.elevation_sigma`)."""
    pc = arcs.comb["PC"][e, s] - (red["clock"] + red["relativity"] + red["satellite_antenna"] + red["shapiro"])
    lc = arcs.comb["LC"][e, s] - (red["clock"] + red["relativity"] + red["satellite_antenna"] + red["shapiro"]
                                  + red["wind_up"])
    arc = arcs.arc[e, s]
    lev = np.zeros(arc.size)
    for a in np.unique(arc):
        k = arc == a
        lev[k] = np.round(np.mean(lc[k] - pc[k]), 3)
    n = e.size
    prn = np.array(obs.sats, dtype=object)[s]
    t = obs.t[e]
    return Measurements(obs.epoch, np.concatenate([t, t]), ["gps_code"] * n + ["gps_phase"] * n,
                        np.concatenate([pc, lc - lev]),
                        np.concatenate([np.hypot(elevation_sigma(job.code_sigma_m, red["elevation"]), red["clock_sigma"]),
                                        np.hypot(job.phase_sigma_m, red["clock_sigma"])]),
                        [sat_name] * (2 * n), np.concatenate([prn, prn]), np.concatenate([arc, arc]))
