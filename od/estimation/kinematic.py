"""Kinematic point positioning: the receiver's position and clock, epoch by epoch, from
ionosphere-free code and precise GPS orbits and clocks, with no dynamics at all.

Each epoch is its own four-parameter least-squares problem (position in GCRF, clock as a range),
solved for all epochs at once by Gauss-Newton from the geocentre.  The receive time is the time
tag corrected by the estimated receiver clock, so the position belongs to true GPS time.  Links
below the elevation cut-off are dropped after the first iterations; the worst link of an epoch is
screened while its residual exceeds ``edit_sigma`` times the code sigma and the epoch keeps more
than the minimum.  Epochs with fewer than ``min_satellites`` usable links get NaN.

The result is the a-priori orbit of a dynamic fit and a check of the data: a clock jump, an
unhealthy satellite or a bad antenna model shows here first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from measurements.gnss import body_to_frame, elevation, receiver_axes, relativistic_clock, shapiro
from models.constants import C_LIGHT

__all__ = ["KinematicPositions", "kinematic_positions", "code_model"]


@dataclass(frozen=True)
class KinematicPositions:
    """``t``: receive times (true GPS time, s past the constellation's epoch); ``r`` (N,3) GCRF [m],
    NaN where an epoch had too few links; ``clock`` the receiver clock [s]; ``nsat`` links used;
    ``pdop``; ``sigma_3d`` the formal 3D position sigma [m] from the links' sigmas; ``rms`` the epoch's
    residual RMS [m]; ``used`` and ``residual`` per (epoch, satellite)."""

    t: np.ndarray
    r: np.ndarray
    clock: np.ndarray
    nsat: np.ndarray
    pdop: np.ndarray
    rms: np.ndarray
    used: np.ndarray
    residual: np.ndarray
    iterations: int
    excluded: dict          #: satellite column -> its residual RMS [m], for satellites excluded as inconsistent
    sigma_3d: np.ndarray | None = None

    @property
    def valid(self) -> np.ndarray:
        return np.isfinite(self.r[:, 0])


def code_model(tx, idx, t_rx, r_com, rx_offset=None, shapiro_delay=True, antenna=True):
    """Modelled ionosphere-free code without the receiver clock [m], and the unit line of sight
    receiver -> transmitter (N,3), for links (satellite index, true receive time, GCRF centre of
    mass of the receiver, the receiver antenna's offset from it in GCRF (N,3) or None)."""
    r_rx = r_com if rx_offset is None else r_com + rx_offset
    tau, r_s, v_s, t_tx = tx.emission(idx, t_rx, r_rx)
    if antenna:
        off, var, _ = tx.antenna(idx, r_s, t_tx, r_rx)
        r_pc = r_s + off
    else:
        r_pc, var = r_s, 0.0
    d = r_pc - r_rx
    rho = np.linalg.norm(d, axis=1)
    model = rho - tx.clock_range(idx, t_tx) + relativistic_clock(r_s, v_s) + var
    if shapiro_delay:
        model = model + shapiro(r_pc, r_rx)
    return model, d / rho[:, None]


def _epoch_solve(A, w, y, ok):
    """Batched 4x4 weighted normal equations; epochs with a singular system get NaN."""
    Aw = A * (w * ok)[..., None]
    N = np.einsum("eki,ekj->eij", Aw, A)
    b = np.einsum("eki,ek->ei", Aw, np.where(ok, y, 0.0))
    det = np.linalg.det(N)
    good = np.isfinite(det) & (np.abs(det) > 1e-30)
    dx = np.full((A.shape[0], 4), np.nan)
    if good.any():
        dx[good] = np.linalg.solve(N[good], b[good][..., None])[..., 0]
    return dx, N, good


class _Links:
    """The code model of the links in use, for the current epoch states X (ne, 4)."""

    def __init__(self, tx, pc, t_tag, cols, antenna_body, partner, model_kw):
        self.tx, self.pc, self.t_tag, self.cols = tx, pc, t_tag, cols
        self.antenna_body = None if antenna_body is None else np.asarray(antenna_body, float)
        self.partner, self.kw = partner, model_kw

    def offsets(self, X):
        """The receiver antenna's offset (ne, 3) in GCRF in the nominal attitude."""
        if self.antenna_body is None or not np.any(self.antenna_body):
            return None
        r = X[:, :3]
        placed = np.linalg.norm(r, axis=1) > 6.0e6
        v = np.gradient(r, self.t_tag, axis=0) if r.shape[0] > 1 else np.zeros_like(r)
        v[~np.isfinite(v).all(axis=1)] = 0.0
        out = np.zeros_like(r)
        if placed.any():
            out[placed] = body_to_frame(receiver_axes(r[placed], v[placed] + 1e-9, self.partner), self.antenna_body)
        return out

    def residuals(self, X, used):
        """(residuals (ne, ns) NaN where unused, design (ne, ns, 4), unit lines of sight at the links)."""
        ne, ns = self.pc.shape
        t_rx = self.t_tag - X[:, 3] / C_LIGHT
        e, s = np.nonzero(used)
        off = self.offsets(X)
        model, u = code_model(self.tx, self.cols[s], t_rx[e], X[e, :3], None if off is None else off[e], **self.kw)
        res = np.full((ne, ns), np.nan)
        res[e, s] = self.pc[e, s] - model - X[e, 3]
        A = np.zeros((ne, ns, 4))
        A[e, s, :3], A[e, s, 3] = -u, 1.0
        return res, A, (e, s, u)


#: the elevation [deg] below which an elevation-weighted link keeps the sigma it has there
ELEVATION_WEIGHT_FLOOR_DEG = 5.0


def elevation_sigma(sigma, el):
    """A link's code sigma at elevation ``el`` [rad]: ``sigma`` (the zenith sigma) / sin(el), the
    elevation held at ``ELEVATION_WEIGHT_FLOOR_DEG`` or above.  Multipath and the antenna gain make
    low code noisier: on GRACE-B's BlackJack, 0.8 m at 15 deg against 0.2 m near the zenith."""
    return sigma / np.sin(np.maximum(el, np.radians(ELEVATION_WEIGHT_FLOOR_DEG)))


def kinematic_positions(tx, pc, t_tag, sat_index, sigma=1.0, elevation_cutoff_deg=0.0, min_satellites=5,
                        edit_sigma=4.0, max_pdop=None, max_iterations=10, antenna_body=None, partner="behind",
                        satellite_factor=5.0, elevation_weighting=False, max_sigma_3d=None,
                        **model_kw) -> KinematicPositions:
    """Positions (of the centre of mass) and clocks from ionosphere-free code ``pc`` (epochs,
    satellites) [m] with NaN where absent; ``sigma`` [m]: one number or one per (epoch, satellite); ``t_tag`` (epochs,) receiver time tags [s]; ``sat_index``
    the transmitter index of each column of ``pc``; ``antenna_body`` the receiver antenna's offset
    from the centre of mass in the body frame of :func:`~measurements.gnss.receiver_axes` [m];
    ``max_pdop``: epochs of weaker geometry get NaN; ``elevation_weighting``: ``sigma`` is the zenith
    sigma, each link's sigma :func:`elevation_sigma` once the positions are placed;
    ``max_sigma_3d`` [m]: epochs whose formal 3D position sigma exceeds it get NaN.  A satellite whose residual RMS over the data
    exceeds ``satellite_factor`` times the median satellite's (and 2 sigma) is excluded whole: an
    inconsistent orbit, clock or tracking channel bends every epoch it is in, by less than the epoch
    screening sees.  ``model_kw`` go to :func:`code_model`."""
    ne, ns = pc.shape
    links = _Links(tx, pc, np.asarray(t_tag, float), np.asarray(sat_index), antenna_body, partner, model_kw)
    X = np.zeros((ne, 4))
    used = np.isfinite(pc)
    S = np.broadcast_to(np.asarray(sigma, float), (ne, ns))
    w = 1.0 / S ** 2
    it = 0
    for it in range(1, max_iterations + 1):
        res, A, (e, s, u) = links.residuals(X, used)
        ok = used & np.isfinite(res)
        if it > 2:
            el = np.full((ne, ns), np.nan)
            el[e, s] = elevation(X[e, :3], X[e, :3] + u * 2e7)
            ok &= ~(np.degrees(el) < elevation_cutoff_deg)
            if elevation_weighting and it == 3:
                S = np.where(np.isfinite(el), elevation_sigma(S, np.nan_to_num(el, nan=np.pi / 2)), S)
                w = 1.0 / S ** 2
        ok &= ok.sum(axis=1, keepdims=True) >= 4
        dx, _, good = _epoch_solve(A, w, np.nan_to_num(res), ok)
        X[good] += dx[good]
        used = ok
        step = np.nanmax(np.abs(dx[good, :3])) if good.any() else 0.0
        if it > 3 and step < 1e-4:
            break
    used, res = _screen(links, X, used, S, edit_sigma, min_satellites)
    excluded = {}
    for _ in range(3):
        bad = _bad_satellites(res, used, satellite_factor, S)
        if not bad:
            break
        excluded.update(bad)
        used[:, list(bad)] = False
        used, res = _screen(links, X, used, S, edit_sigma, min_satellites)
    nsat = used.sum(axis=1)
    _, A, _ = links.residuals(X, used)
    _, N, good = _epoch_solve(A, w / np.median(w), np.zeros((ne, ns)), used)
    good &= nsat >= min_satellites
    pdop = np.full(ne, np.nan)
    Ninv = np.linalg.inv(N[good])
    pdop[good] = np.sqrt(np.trace(Ninv[:, :3, :3], axis1=1, axis2=2))
    sig3 = np.full(ne, np.nan)
    sig3[good] = pdop[good] * float(np.sqrt(1.0 / np.median(w)))
    if max_pdop is not None:
        good &= pdop <= max_pdop
    if max_sigma_3d is not None:
        good &= sig3 <= max_sigma_3d
    r = np.where(good[:, None], X[:, :3], np.nan)
    sq = np.where(used, res, 0.0) ** 2
    rms = np.sqrt(sq.sum(axis=1) / np.maximum(nsat, 1))
    return KinematicPositions(links.t_tag - X[:, 3] / C_LIGHT, r, np.where(good, X[:, 3] / C_LIGHT, np.nan), nsat,
                              pdop, np.where(good, rms, np.nan), used & good[:, None], res, it, excluded,
                              np.where(good, sig3, np.nan))


def _bad_satellites(res, used, factor, S) -> dict:
    """Columns whose normalised residual RMS is ``factor`` times the median column's and above 2;
    returns their residual RMS [m]."""
    n = used.sum(axis=0)
    z = np.sqrt(np.where(used, res / S, 0.0).__pow__(2).sum(axis=0) / np.maximum(n, 1))
    rms = np.sqrt(np.where(used, res, 0.0).__pow__(2).sum(axis=0) / np.maximum(n, 1))
    have = n > 0
    if have.sum() < 3:
        return {}
    med = float(np.median(z[have]))
    return {int(j): float(rms[j]) for j in np.nonzero(have & (z > factor * med) & (z > 2.0))[0]}


def _leave_one_out(A, res, used, flagged, w):
    """For each flagged epoch, the link whose removal leaves the smallest residual sum of squares
    (the linearised re-solution without it): a blunder spreads into the other residuals, so the
    largest residual is not always the bad link."""
    best = np.full(flagged.size, -1)
    rss_best = np.full(flagged.size, np.inf)
    for j in range(A.shape[1]):
        keep = used[flagged].copy()
        has = keep[:, j]
        keep[:, j] = False
        Ak, rk = A[flagged], np.nan_to_num(res[flagged])
        dx, _, good = _epoch_solve(Ak, w[flagged], rk, keep)
        post = np.where(keep, rk - np.einsum("eki,ei->ek", Ak, np.nan_to_num(dx)), 0.0)
        rss = np.where(good & has, np.sum(w[flagged] * post ** 2, axis=1), np.inf)
        better = rss < rss_best
        best[better], rss_best[better] = j, rss[better]
    return best


def _screen(links, X, used, S, edit_sigma, min_satellites, rounds=4):
    """Drop, while an epoch's worst residual exceeds ``edit_sigma`` of its sigma ``S`` and the epoch
    keeps more than the minimum, the link whose removal fits the rest best; re-solve the epoch."""
    ne, ns = links.pc.shape
    w = 1.0 / S ** 2
    for _ in range(rounds):
        for _inner in range(3):
            res, A, _ = links.residuals(X, used)
            dx, _, good = _epoch_solve(A, w, np.nan_to_num(res), used)
            X[good] += dx[good]
        res, A, _ = links.residuals(X, used)
        n = used.sum(axis=1)
        worst = np.nanmax(np.where(used, np.abs(res) / S, -1.0), axis=1)
        flagged = np.nonzero((worst > edit_sigma) & (n > min_satellites))[0]
        if not flagged.size:
            break
        drop = _leave_one_out(A, res, used, flagged, w)
        sel = drop >= 0
        used[flagged[sel], drop[sel]] = False
    return used, res
