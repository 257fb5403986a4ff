"""Observation models: predicted values and partial derivatives, vectorised over observations.

Every ``predict`` returns the modelled values and the partials with respect to
the receiving satellite's state (6 columns, at the measurement's time tag) and,
where the model has them, to its own parameters (clock, ambiguity, bias).  Light
time is solved in the inertial frame (GCRF), which contains the Sagnac effect;
the partials include the light-time correction of the geometry.

Trajectories are objects with ``state(t)`` (``models.propagation.Trajectory`` or
``SampledTrajectory``); times are seconds past the scenario epoch.
"""
from __future__ import annotations

import numpy as np

from models.constants import C_LIGHT
from models.frames import rtn_matrix

from .gps import light_time, rotate_to_gcrf
from .slr import Station, marini_murray


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


# ============================================================================ GPS


def gps_range(traj, gps, t, idx, antenna_rtn=None):
    """Inertial light-time range from GPS satellites idx to the receiver at t.

    Returns dict: rho, H (N,6) partials w.r.t. the receiver state at t, elevation
    of the GPS satellite above the receiver's horizon, iterations, residual.
    """
    t = np.asarray(t, float)
    idx = np.asarray(idx)
    x = traj.state(t)
    r = x[:, :3]
    if antenna_rtn is not None:
        R = rtn_matrix(r, x[:, 3:])
        r = r + np.einsum("nji,j->ni", R, np.asarray(antenna_rtn, float))
    rho, tau, r_tx, iters, resid = light_time(r, t, lambda tt: gps.positions(idx, tt))
    u = (r_tx - r) / rho[:, None]
    v_tx = gps.velocities(idx, t - tau)
    d = -u / (1.0 + np.sum(u * v_tx, axis=1) / C_LIGHT)[:, None]
    H = np.zeros((t.size, 6))
    H[:, :3] = d
    elev = np.arcsin(np.clip(np.sum(u * _unit(x[:, :3]), axis=1), -1, 1))
    return {"rho": rho, "H": H, "elevation": elev, "iterations": iters, "residual": resid, "tau": tau, "state": x}


def gps_code(traj, gps, t, idx, clock_m, antenna_rtn=None):
    """Ionosphere-free pseudorange: rho + receiver clock [m].  Partials: state (N,6), clock (1)."""
    g = gps_range(traj, gps, t, idx, antenna_rtn)
    return g["rho"] + clock_m, g["H"], np.ones(len(g["rho"]))


def gps_phase(traj, gps, t, idx, clock_m, ambiguity_m, antenna_rtn=None):
    """Ionosphere-free carrier phase [m]: rho + clock + float ambiguity of the arc."""
    g = gps_range(traj, gps, t, idx, antenna_rtn)
    one = np.ones(len(g["rho"]))
    return g["rho"] + clock_m + ambiguity_m, g["H"], one, one


def navigation_solution(traj, rotation, t, with_velocity=False):
    """GPS navigation fixes: ITRF position (and velocity).  Returns (values (N,3|6), H (N,3|6,6))."""
    t = np.asarray(t, float)
    x = traj.state(t)
    M = rotation.matrix(t) if t.size else np.zeros((0, 3, 3))
    M = M.reshape(t.size, 3, 3)
    ri = np.einsum("nij,nj->ni", M, x[:, :3])
    if not with_velocity:
        H = np.zeros((t.size, 3, 6))
        H[:, :, :3] = M
        return ri, H
    wx = np.array([[0, -rotation.omega, 0], [rotation.omega, 0, 0], [0, 0, 0.0]])
    vi = np.einsum("nij,nj->ni", M, x[:, 3:]) - ri @ wx.T
    H = np.zeros((t.size, 6, 6))
    H[:, :3, :3] = M
    H[:, 3:, 3:] = M
    H[:, 3:, :3] = -np.einsum("ij,njk->nik", wx, M)
    return np.concatenate([ri, vi], axis=1), H


# ============================================================================ SLR


def slr_geometry(traj, station: Station, rotation, t):
    """The bare two-way laser range at receive times t, tagged at reception (no troposphere, no bias).

    Up and down legs are solved iteratively with the station moving with the Earth
    (inertial frame); value = c (tau_up + tau_down) / 2.  Returns dict: value, H (N,6)
    w.r.t. the satellite state at t, elevation, tau, and the ITRF line of sight and
    rotation matrices the modifiers (troposphere) need, and the satellite's GCRF position and
    velocity at the bounce (``r_bounce``, ``v_bounce``) with the unit line of sight from the
    station (``u_down``), for its reflector offset.
    """
    t = np.asarray(t, float)
    s_rx = rotate_to_gcrf(rotation, t, np.repeat(station.r_itrf[None], t.size, 0))
    # down leg: satellite at bounce time t_b = t - tau_d
    rho_d, tau_d, r_b, it1, res1 = light_time(s_rx, t, lambda tt: traj.state(tt)[:, :3])
    t_b = t - tau_d
    # up leg: station at transmit time t_t = t_b - tau_u
    rho_u, tau_u, s_tx, it2, res2 = light_time(r_b, t_b, lambda tt: rotate_to_gcrf(
        rotation, tt, np.repeat(station.r_itrf[None], tt.size, 0)))
    geom = 0.5 * (rho_d + rho_u)
    # elevation at the station (ITRF, geodetic up)
    Ms = np.asarray(rotation.matrix(t)).reshape(t.size, 3, 3)
    los_itrf = np.einsum("nij,nj->ni", Ms, r_b - s_rx)
    elev = np.arcsin(np.clip(_unit(los_itrf) @ station.up(), -1, 1))
    # partials with the light-time terms of both legs (satellite velocity v, station velocity w x s)
    v_b = traj.state(t_b)[:, 3:]
    w = np.array([0.0, 0.0, rotation.omega])
    v_s = np.cross(w, s_tx)
    u_d = _unit(r_b - s_rx)
    u_u = _unit(r_b - s_tx)
    g_d = u_d / (1.0 + np.sum(u_d * v_b, 1) / C_LIGHT)[:, None]          # d rho_down / d r
    # r_b moves with tau_down: d r_b = d r - v_b d rho_down / c
    uu_db = u_u - (np.sum(u_u * v_b, 1) / C_LIGHT)[:, None] * g_d
    g_u = (uu_db + (np.sum(u_u * v_s, 1) / C_LIGHT)[:, None] * g_d) / (1.0 - np.sum(u_u * v_s, 1) / C_LIGHT)[:, None]
    H = np.zeros((t.size, 6))
    H[:, :3] = 0.5 * (g_d + g_u)
    H[:, 3:] = -tau_d[:, None] * H[:, :3]       # r(t_b) = r(t) - tau_d v(t)
    return {"value": geom, "H": H, "elevation": elev, "tau": tau_u + tau_d, "tau_down": tau_d,
            "los_itrf": los_itrf, "rotations": Ms, "r_bounce": r_b, "v_bounce": v_b, "u_down": u_d, "iterations": max(it1, it2), "residual": max(res1, res2)}


def slr_range(traj, station: Station, rotation, t, bias=0.0, troposphere=True):
    """Two-way laser range: :func:`slr_geometry` plus the Marini-Murray troposphere (with its
    partials) and a constant bias.  Returns the geometry's dict with ``troposphere``, ``d_bias``."""
    out = slr_geometry(traj, station, rotation, t)
    n = out["value"].size
    if troposphere:
        delay, dH = marini_murray_delay(out, station)
        out["H"] = out["H"] + dH
    else:
        delay = np.zeros(n)
    out["troposphere"] = delay
    out["value"] = out["value"] + delay + bias
    out["d_bias"] = np.ones(n)
    return out


def marini_murray_delay(geometry, station: Station):
    """(delay (N,), partials (N,6)) of the Marini-Murray correction for an :func:`slr_geometry` result
    (standard meteorology at the station)."""
    return elevation_delay(geometry, station, lambda e: marini_murray(e, station.lat, station.height))


def elevation_delay(geometry, station: Station, delay_of):
    """(delay (N,), partials (N,6)) of a delay that depends on the elevation only, ``delay_of(elev)``
    (arrays), for an :func:`slr_geometry` result: d delay / d r = d delay / dE * dE / dr."""
    elev, Ms, los = geometry["elevation"], geometry["rotations"], geometry["los_itrf"]
    delay = delay_of(elev)
    hE = 1e-6
    dT = (delay_of(elev + hE) - delay_of(elev - hE)) / (2 * hE)
    u_itrf = _unit(los)
    rng_ = np.linalg.norm(los, axis=1)
    dE_itrf = (station.up()[None, :] - np.sin(elev)[:, None] * u_itrf) / (rng_ * np.cos(elev))[:, None]
    g = dT[:, None] * np.einsum("nji,nj->ni", Ms, dE_itrf)
    H = np.zeros((elev.size, 6))
    H[:, :3] = g
    H[:, 3:] = -geometry["tau_down"][:, None] * g
    return delay, H


# ============================================================================ inter-satellite


def isl_instantaneous(traj_a, traj_b, t):
    """Instantaneous range and range-rate (GRM eqs. 2.15-2.16) with partials w.r.t. both states."""
    t = np.asarray(t, float)
    xa, xb = traj_a.state(t), traj_b.state(t)
    d = xa[:, :3] - xb[:, :3]
    dv = xa[:, 3:] - xb[:, 3:]
    rho = np.linalg.norm(d, axis=1)
    e = d / rho[:, None]
    rr = np.sum(e * dv, axis=1)
    H_range_a = np.concatenate([e, np.zeros_like(e)], 1)
    dRR_dr = (dv - rr[:, None] * e) / rho[:, None]
    H_rate_a = np.concatenate([dRR_dr, e], 1)
    return {"range": rho, "range_rate": rr, "H_range": (H_range_a, -H_range_a), "H_rate": (H_rate_a, -H_rate_a)}


def _before(traj):
    """Positions at t - tau with tau at full precision, for trajectories that take the offset apart."""
    if hasattr(traj, "state_before"):
        return lambda t, tau: traj.state_before(t, tau)[:, :3]
    return None


def one_way_ranges(traj_a, traj_b, t):
    """Both one-way ranges at receive time t (GRM eqs. 2.11-2.12).

    rho_A: received by A from B (B transmitted at t - tau_B); rho_B: received by B from A.
    Returns (rho_A, rho_B, info) with iteration counts and worst residuals.
    """
    t = np.asarray(t, float)
    ra = traj_a.state(t)[:, :3]
    rb = traj_b.state(t)[:, :3]
    rho_a, tau_b, rb_tx, it_a, res_a = light_time(ra, t, lambda tt: traj_b.state(tt)[:, :3], before=_before(traj_b))
    rho_b, tau_a, ra_tx, it_b, res_b = light_time(rb, t, lambda tt: traj_a.state(tt)[:, :3], before=_before(traj_a))
    u_a = (ra - rb_tx) / rho_a[:, None]
    u_b = (rb - ra_tx) / rho_b[:, None]
    vb_tx = traj_b.state(t - tau_b)[:, 3:]
    va_tx = traj_a.state(t - tau_a)[:, 3:]
    f_a = 1.0 / (1.0 - np.sum(u_a * vb_tx, 1) / C_LIGHT)
    f_b = 1.0 / (1.0 - np.sum(u_b * va_tx, 1) / C_LIGHT)
    # d(mean range)/d(state of A at t): A receives at t (u_a f_a), A transmitted at t - tau_A (-u_b f_b)
    H_a = np.zeros((t.size, 6))
    H_a[:, :3] = 0.5 * (u_a * f_a[:, None] - u_b * f_b[:, None])
    H_a[:, 3:] = 0.5 * u_b * (f_b * tau_a)[:, None]
    H_b = np.zeros((t.size, 6))
    H_b[:, :3] = -H_a[:, :3]
    H_b[:, 3:] = 0.5 * u_a * (f_a * tau_b)[:, None]
    info = {"iterations": (it_a, it_b), "residual_m": (res_a, res_b), "tof_s": (tau_b, tau_a),
            "u_a": u_a, "u_b": u_b, "H_mean": (H_a, H_b)}
    return rho_a, rho_b, info


def kband_range(traj_a, traj_b, t, bias=0.0):
    """K-band-style biased dual one-way range: mean of the two one-way ranges plus an arc bias."""
    rho_a, rho_b, info = one_way_ranges(traj_a, traj_b, t)
    return 0.5 * (rho_a + rho_b) + bias, info["H_mean"], info


def integrated_doppler(traj_a, traj_b, t, h=4.0):
    """GRM integrated one-way Doppler range-rate (eqs. 2.13-2.14) at receive times t.

    rho_i = (rho_A,i + rho_B,i)/2, rate_i = (rho_i - rho_{i-1}) / h with rho_{i-1} at t - h.
    Returns dict with 'rate' (mean), 'rate_A', 'rate_B' (each satellite's own one-way rate),
    partials 'H' = ((dA_i, dA_prev), (dB_i, dB_prev)) w.r.t. each satellite's state at t and
    t - h (6 columns each), and the light-time convergence figures.
    """
    t = np.asarray(t, float)
    a1, b1, i1 = one_way_ranges(traj_a, traj_b, t)
    a0, b0, i0 = one_way_ranges(traj_a, traj_b, t - h)
    rate_a = (a1 - a0) / h
    rate_b = (b1 - b0) / h
    (Ha1, Hb1), (Ha0, Hb0) = i1["H_mean"], i0["H_mean"]
    return {"rate": 0.5 * (rate_a + rate_b), "rate_A": rate_a, "rate_B": rate_b,
            "H": ((Ha1 / h, -Ha0 / h), (Hb1 / h, -Hb0 / h)),
            "iterations": max(i1["iterations"] + i0["iterations"]),
            "residual_m": max(i1["residual_m"] + i0["residual_m"]),
            "tof_A": i1["tof_s"][0], "tof_B": i1["tof_s"][1]}
