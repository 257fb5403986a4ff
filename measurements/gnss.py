"""GNSS observation models for a receiver in orbit: dual-frequency combinations, the transmitter at
signal emission (light time, clocks, relativity, antenna offsets in the yaw-steering attitude), the
Shapiro delay and the carrier-phase wind-up.

All geometry is in GCRF with times in seconds of GPS time past the constellation's epoch; ranges in
metres.  The models are functions of arrays, one row per link, so that a day of 10 s observations
is computed at once.

The model of an ionosphere-free code observation of satellite s at receive time t (true GPS time):

    PC = |r_s(t - tau) + d_s - r_rx(t) - d_rx| + c (dt_rx - dt_s + dt_rel) + shapiro

with ``d_s`` the satellite antenna's ionosphere-free phase-centre offset in the yaw-steering frame
(:func:`yaw_steering_axes`), ``d_rx`` the receiver antenna's offset, ``dt_rel = 2 r.v / c^2`` the
periodic relativistic clock term (IS-GPS-200, with the sign such that it is added to the range),
and the Shapiro delay of :func:`shapiro`.  The carrier phase adds an ambiguity per arc and the
wind-up of :func:`wind_up`.
"""
from __future__ import annotations

import numpy as np

from models.constants import C_LIGHT, GM_EARTH_IERS

__all__ = ["F1", "F2", "LAMBDA1", "LAMBDA2", "LAMBDA_WL", "LAMBDA_NL", "IF1", "IF2", "combinations",
           "yaw_steering_axes", "receiver_axes", "body_to_frame", "relativistic_clock", "shapiro", "wind_up", "elevation", "Transmitters"]

F1 = 1575.42e6                         #: GPS L1 [Hz]
F2 = 1227.60e6                         #: GPS L2 [Hz]
LAMBDA1 = C_LIGHT / F1                 #: [m]
LAMBDA2 = C_LIGHT / F2                 #: [m]
LAMBDA_WL = C_LIGHT / (F1 - F2)        #: wide lane, 0.862 m
LAMBDA_NL = C_LIGHT / (F1 + F2)        #: narrow lane, 0.107 m
IF1 = F1 ** 2 / (F1 ** 2 - F2 ** 2)    #: ionosphere-free coefficient of L1 (2.546)
IF2 = -F2 ** 2 / (F1 ** 2 - F2 ** 2)   #: of L2 (-1.546)


def combinations(p1, p2, l1, l2) -> dict:
    """The dual-frequency combinations [m] of code (p1, p2 [m]) and phase (l1, l2 [cycles]):
    ``PC`` and ``LC`` (ionosphere-free), ``MW`` (Melbourne-Wuebbena: the wide-lane ambiguity times
    :data:`LAMBDA_WL` plus code noise) and ``GF`` (geometry-free phase: ionosphere plus ambiguities)."""
    L1, L2 = l1 * LAMBDA1, l2 * LAMBDA2
    return {"PC": IF1 * p1 + IF2 * p2, "LC": IF1 * L1 + IF2 * L2,
            "MW": (F1 * L1 - F2 * L2) / (F1 - F2) - (F1 * p1 + F2 * p2) / (F1 + F2),
            "GF": L1 - L2}


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def yaw_steering_axes(r_sat, r_sun):
    """Body axes (ex, ey, ez), each (N,3), of a GPS satellite in nominal yaw steering: z to the
    Earth's centre, y along z x (Sun direction), x completing the frame (towards the Sun's side)."""
    ez = -_unit(r_sat)
    es = _unit(r_sun - r_sat)
    ey = _unit(np.cross(ez, es))
    ex = np.cross(ey, ez)
    return ex, ey, ez


def receiver_axes(r, v, partner="behind"):
    """Body axes (ex, ey, ez), each (N,3), of a satellite flying in a leader-follower formation: z to
    nadir, x along the line of sight to the partner (``behind``: the trailing satellite, about
    against the velocity; ``ahead``: along it), y completing the frame.  The line of sight of a
    220 km formation is within 1 deg of the along-track direction; its pitch does not move a
    phase centre that sits on the z axis."""
    ez = -_unit(r)
    along = v - ez * np.einsum("ij,ij->i", v, ez)[:, None]
    ex = _unit(along) * (-1.0 if partner == "behind" else 1.0)
    ey = np.cross(ez, ex)
    return ex, ey, ez


def body_to_frame(axes, offset):
    """A body-frame vector ``offset`` (3,) in the frame of ``axes`` (ex, ey, ez): (N,3)."""
    ex, ey, ez = axes
    return offset[0] * ex + offset[1] * ey + offset[2] * ez


def relativistic_clock(r, v):
    """The periodic relativistic clock correction as a range [m]: + 2 r.v / c (added to the model)."""
    return 2.0 * np.einsum("ij,ij->i", r, v) / C_LIGHT


def shapiro(r_tx, r_rx, gm=GM_EARTH_IERS):
    """Gravitational (Shapiro) signal delay in the Earth's field [m]."""
    a, b = np.linalg.norm(r_tx, axis=-1), np.linalg.norm(r_rx, axis=-1)
    rho = np.linalg.norm(r_tx - r_rx, axis=-1)
    inside = b < 6.0e6                      # a receiver not yet placed (a first iteration from the geocentre)
    return np.where(inside, 0.0, 2.0 * gm / C_LIGHT ** 2 * np.log((a + b + rho) / np.where(inside, 1.0, a + b - rho)))


def elevation(r_rx, r_tx):
    """Elevation [rad] of the transmitter above the receiver's local horizon (the plane normal to the
    geocentric radius, the zenith side of an orbiting receiver)."""
    return np.arcsin(np.einsum("ij,ij->i", _unit(r_tx - r_rx), _unit(r_rx)))


def wind_up(los, tx_axes, rx_axes, arcs=None):
    """Carrier-phase wind-up [cycles] (Wu et al. 1993), made continuous along each arc.

    ``los`` (N,3): unit vectors transmitter -> receiver; ``tx_axes``, ``rx_axes``: (x, y) axes of the
    two antennas (tuples of (N,3)); ``arcs`` (N,): rows of one arc in time order share a label."""
    k = los
    xt, yt = tx_axes
    xr, yr = rx_axes
    dt = xt - k * np.einsum("ij,ij->i", k, xt)[:, None] - np.cross(k, yt)
    dr = xr - k * np.einsum("ij,ij->i", k, xr)[:, None] + np.cross(k, yr)
    cosphi = np.einsum("ij,ij->i", dt, dr) / (np.linalg.norm(dt, axis=1) * np.linalg.norm(dr, axis=1))
    sign = np.sign(np.einsum("ij,ij->i", k, np.cross(dt, dr)))
    phi = sign * np.arccos(np.clip(cosphi, -1.0, 1.0)) / (2 * np.pi)
    if arcs is None:
        return np.unwrap(phi, period=1.0)
    out = phi.copy()
    arcs = np.asarray(arcs)
    for a in np.unique(arcs):
        sel = np.nonzero(arcs == a)[0]
        out[sel] = np.unwrap(phi[sel], period=1.0)
    return out


class Transmitters:
    """The GPS satellites as transmitters: positions at emission in GCRF, clocks, antenna offsets.

    ``orbits``: an :class:`~measurements.gps.SP3Constellation` (centre-of-mass orbits and clocks);
    ``antex``: an :class:`~measurements.antex.Antex` (None: no satellite antenna offsets);
    ``sun(t)``: GCRF Sun positions (N,3); ``clock_interpolation``: 'linear' or 'lagrange'."""

    def __init__(self, orbits, sun, antex=None, when=None, clock_interpolation="linear", pcv=True):
        self.orbits, self.sun, self.clock_interpolation, self.use_pcv = orbits, sun, clock_interpolation, pcv
        n = len(orbits.prns)
        self.pco = np.zeros((n, 3))
        self.pcv_zen = np.array([0.0, 90.0])
        self.pcv = np.zeros((n, 2))
        if antex is not None:
            ants = [antex.satellite(p, when) for p in orbits.prns]
            grid = ants[0].zen
            self.pcv_zen = grid
            self.pcv = np.zeros((n, grid.size))
            for i, a in enumerate(ants):
                off, var = a.ionosphere_free(F1, F2)
                self.pco[i] = off
                self.pcv[i] = np.interp(grid, a.zen, var)

    def emission(self, idx, t_rx, r_rx, tol=1e-12, max_iter=8):
        """For links (satellite index, receive time, receiver GCRF position): the light time [s], the
        satellite's centre of mass and velocity at emission (GCRF), and the antenna phase centre."""
        idx = np.asarray(idx)
        tau = np.full(t_rx.shape, 0.075)
        for _ in range(max_iter):
            r_s = self.orbits.positions(idx, t_rx - tau)
            new = np.linalg.norm(r_s - r_rx, axis=1) / C_LIGHT
            done = np.nanmax(np.abs(new - tau)) < tol if new.size else True
            tau = new
            if done:
                break
        t_tx = t_rx - tau
        v_s = self.orbits.velocities(idx, t_tx)
        return tau, r_s, v_s, t_tx

    def antenna(self, idx, r_s, t_tx, r_rx):
        """(phase-centre offset (N,3) GCRF, nadir-angle variation [m] (N,), body axes) of the links."""
        ex, ey, ez = yaw_steering_axes(r_s, self._sun_at(t_tx))
        p = self.pco[np.asarray(idx)]
        off = p[:, :1] * ex + p[:, 1:2] * ey + p[:, 2:3] * ez
        nadir = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", _unit(r_rx - r_s), ez), -1.0, 1.0)))
        var = np.zeros(len(nadir))
        if self.use_pcv:
            for i in np.unique(idx):
                sel = idx == i
                var[sel] = np.interp(nadir[sel], self.pcv_zen, self.pcv[i])
        return off, var, (ex, ey, ez)

    def _sun_at(self, t, step=300.0):
        """The Sun (GCRF) at many times: evaluated on a 5-minute grid and interpolated linearly
        (it moves 1 deg a day: the attitude is insensitive to far less than the grid's error)."""
        k0, k1 = int(np.floor(np.min(t) / step)), int(np.ceil(np.max(t) / step)) + 1
        grid = np.arange(k0, k1 + 1) * step
        s = np.array([self.sun(float(g)) for g in grid])
        return np.stack([np.interp(t, grid, s[:, i]) for i in range(3)], axis=-1)

    def clock_sigma_range(self, idx, t_tx, knots: int = 0):
        """The expected error [m] of the interpolated clock at emission (zero at its records); with
        ``knots`` estimated per interval, the error left between them."""
        return C_LIGHT * self.orbits.clock_sigma(idx, t_tx, knots)

    def clock_range(self, idx, t_tx):
        """c dt_s [m] at emission (NaN where the clock records used are flagged bad)."""
        return C_LIGHT * self.orbits.clocks(idx, t_tx, self.clock_interpolation)
