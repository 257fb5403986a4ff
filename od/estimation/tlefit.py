"""SGP4 mean-element fitting: two-line elements from numerically integrated states.

The seven SGP4 parameters -- Kozai mean motion, eccentricity, inclination, node,
argument of perigee, mean anomaly (the six mean elements at the TLE epoch) and B*
-- are fitted by weighted least squares (Gauss-Newton, finite-difference partials
through the ``sgp4`` package) to positions, or positions and velocities, sampled
from a trajectory over a span (the GRACE paper: six orbits at 10-minute spacing).
Starting values come from an osculating-to-mean conversion by fixed-point
iteration of SGP4 itself at the epoch (elements whose SGP4 state at the epoch is
the osculating state).  Outputs: a TLE, the fit's RTN residual RMS, the mean
semi-major axis (Brouwer, from SGP4's un-Kozai'd mean motion) with its sigma.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from sgp4.api import WGS72, Satrec

from models.elements import cartesian_to_kepler
from models.frames import gcrf_to_teme, rtn_matrix
from models.time import Epoch
from models.tle import TLE, TLEError

from .solution import Solution

__all__ = ["TLEFit", "FitError", "SGP4Fit", "fit_tle", "fit_trajectory", "fit_problem", "osculating_to_mean",
           "ELEMENT_NAMES"]

MU_WGS72 = 398600.8e9                 # m^3/s^2 (SGP4's WGS-72 constants)
XKE = 60.0 / math.sqrt(6378.135 ** 3 / 398600.8)
R_WGS72 = 6378135.0
TWO_PI = 2.0 * math.pi
JD_1950 = 2433281.5                  # 1949 December 31 00:00 UTC: SGP4's epoch origin


class FitError(ValueError):
    """Data a TLE fit cannot start from (too few samples, below the Earth's surface, no navigation
    fixes).  A fit that starts but does not converge is not an error: its TLEFit says so."""


@dataclass(kw_only=True, frozen=True)
class TLEFit(Solution):
    """The SGP4 fit as a Solution (the seven elements, their covariance, the TEME position residuals)
    with its products: the TLE, the RTN residual RMS over the span, the mean semi-major axis."""
    tle: TLE = None
    rms_rtn_m: np.ndarray = None    # radial, along-track, cross-track RMS over the fit span
    rms_position_m: float = math.nan    # 3D: sqrt(mean |dr|^2)
    mean_sma_m: float = math.nan
    mean_sma_sigma_m: float = math.nan
    wall_s: float = 0.0

    @property
    def elements(self) -> np.ndarray:
        """n [rad/min], e, i, raan, argp, M [rad], B* [1/earth radii]."""
        return self.values

    @property
    def rms_component_m(self) -> float:
        """Per-coordinate RMS, sqrt(sum dr_k^2 / (3 N)) = 3D RMS / sqrt(3).

        This is the figure Orekit's propagator converters report as ``getRMS()`` (the RMS over all
        residual components), so it is the one to hold against Orekit's TLE-generation numbers.
        """
        return self.rms_position_m / math.sqrt(3.0)

    def summary(self):
        r = self.rms_rtn_m
        try:
            txt = str(self.tle)
        except TLEError as exc:          # a catalogue number past Alpha-5: only an OMM can hold it
            txt = f"{self.tle.name or ''} (no two-line form: {exc})"
        return (f"{txt}\nfit RMS: position {self.rms_position_m:.1f} m 3D (R {r[0]:.1f}, T {r[1]:.1f}, N {r[2]:.1f} m; "
                f"per coordinate {self.rms_component_m:.1f} m); "
                f"mean semi-major axis {self.mean_sma_m / 1e3:.4f} km +- {self.mean_sma_sigma_m:.3f} m; "
                f"{len(self.iterations)} iterations, {self.wall_s * 1e3:.1f} ms"
                f"{'' if self.converged else ' (NOT converged: ' + self.message + ')'}")


def _satrec(el, epoch_days, satnum=99999):
    s = Satrec()
    s.sgp4init(WGS72, "i", satnum, epoch_days, el[6], 0.0, 0.0, el[1], el[4], el[2], el[5], el[0], el[3])
    return s


def propagate_elements(el, epoch_days, jd1, jd2):
    s = _satrec(el, epoch_days)
    if s.error:
        return None, None, s
    e, r, v = s.sgp4_array(jd1, jd2)
    if np.any(e):
        return None, None, s
    return r * 1e3, v * 1e3, s


def _nonsingular(kep):
    """(a, e cos w, e sin w, i, raan, u = w + M): regular for near-circular orbits."""
    a, e, i, O, w, M = kep
    return np.array([a, e * math.cos(w), e * math.sin(w), i, O, w + M])


def _from_nonsingular(ns):
    a, ex, ey, i, O, u = ns
    e = max(math.hypot(ex, ey), 1e-7)
    w = math.atan2(ey, ex)
    return np.array([a, e, i, O % TWO_PI, w % TWO_PI, (u - w) % TWO_PI])


def osculating_to_mean(x_teme, epoch_days, bstar=0.0, iterations=15):
    """Elements (n, e, i, raan, argp, M, B*) whose SGP4 state at the epoch is x_teme.

    Fixed-point iteration in non-singular elements: x_mean <- x_mean + (x_osc - SGP4(x_mean)(epoch)).
    """
    jd = np.array([2433281.5 + epoch_days])
    z = np.zeros(1)
    target = _nonsingular(cartesian_to_kepler(x_teme, MU_WGS72))

    def to_el(ns):
        a, e, i, O, w, M = _from_nonsingular(ns)
        return np.array([math.sqrt(MU_WGS72 / a ** 3) * 60.0, e, i, O, w, M, bstar])
    ns = target.copy()
    for _ in range(iterations):
        r, v, _s = propagate_elements(to_el(ns), epoch_days, jd, z)
        if r is None:
            break
        got = _nonsingular(cartesian_to_kepler(np.concatenate([r[0], v[0]]), MU_WGS72))
        d = target - got
        d[4:] = (d[4:] + math.pi) % TWO_PI - math.pi
        ns = ns + d
        if np.abs(d[0]) < 1e-4 and np.abs(d[1:]).max() < 1e-12:
            break
    return to_el(ns)


ELEMENT_NAMES = ["n_rad_min", "e", "i", "raan", "argp", "M", "bstar"]
_STEPS = np.array([1e-8, 1e-7, 1e-7, 1e-7, 1e-6, 1e-6, 1e-6])


@dataclass
class _Setup:
    """The fit's fixed inputs: TEME observations, SGP4 epoch and time tags."""
    t: np.ndarray
    r_teme: np.ndarray
    v_teme: np.ndarray
    obs: np.ndarray
    weights: np.ndarray
    epoch_days: float
    jd1: np.ndarray
    jd2: np.ndarray
    tle_epoch: Epoch
    use_velocity: bool

    def model(self, el):
        r, v, _s = propagate_elements(el, self.epoch_days, self.jd1, self.jd2)
        if r is None:
            return None
        return np.concatenate([r, v * 1e3], 1) if self.use_velocity else r


def _setup(t, states_gcrf, epoch, tle_epoch, use_velocity, weights, rotation):
    t = np.asarray(t, float)
    x = np.asarray(states_gcrf, float)
    if t.size < 4:
        raise FitError(f"a TLE fit needs at least 4 samples, got {t.size}")
    if np.any(np.linalg.norm(x[:, :3], axis=1) < 6.3e6):
        raise FitError("the trajectory to fit goes below the Earth's surface (re-entry)")
    r_teme, v_teme = gcrf_to_teme(epoch, t, x[:, :3], x[:, 3:], rotation=rotation)
    ep = epoch + tle_epoch
    ej1, ej2 = ep.jd("UTC")
    jd1, jd2 = (epoch + t).jd("UTC")
    obs = np.concatenate([r_teme, v_teme * 1e3], 1) if use_velocity else r_teme       # velocities weighted as mm/s ~ m
    w = np.ones(t.size) if weights is None else np.asarray(weights, float)
    return _Setup(t, r_teme, v_teme, obs, w, float(ej1 - JD_1950) + float(ej2), np.asarray(jd1, float),
                  np.asarray(jd2, float), ep, use_velocity)


def _gauss_newton(su, el, free, fit_bstar, bstar, bstar_sigma, max_iterations, tolerance):
    """Gauss-Newton on the free elements: dx = (A^T W A)^-1 A^T W r, partials by central differences.
    Returns (elements, covariance (7,7), log, converged, message)."""
    log, converged, msg = [], False, ""
    cov = np.full((7, 7), np.nan)
    for it in range(1, max_iterations + 1):
        y0 = su.model(el)
        if y0 is None:
            msg = f"SGP4 failed for the elements of iteration {it} (error {_satrec(el, su.epoch_days).error})"
            break
        res = (su.obs - y0).ravel()                          # r = z - h(x)
        W = np.repeat(su.weights, su.obs.shape[1])
        A = np.empty((res.size, len(free)))
        for j, p in enumerate(free):
            d = np.zeros(7)
            d[p] = _STEPS[p] * (1.0 if p != 0 else el[0] * 1e3)
            yp, ym = su.model(el + d), su.model(el - d)
            if yp is None or ym is None:
                msg = "SGP4 failed while differentiating (elements out of range)"
                return el, cov, log, False, msg
            A[:, j] = ((yp - ym) / (2 * d[p])).ravel()
        N = A.T @ (A * W[:, None])                            # N = A' W A
        b = A.T @ (W * res)                                   # b = A' W r
        if fit_bstar and bstar_sigma is not None:
            # the residuals are model error (~100 m), not 1 m noise: weigh the a-priori against the
            # current residual variance so that both are in the same units
            var = max(float(W @ res ** 2) / max(res.size - len(free), 1), 1.0)
            j = free.index(6)
            N[j, j] += var / bstar_sigma ** 2
            b[j] += var * (bstar - el[6]) / bstar_sigma ** 2
        try:
            dx = np.linalg.solve(N, b)
        except np.linalg.LinAlgError:
            msg = "normal matrix singular: the span is too short to determine the elements"
            break
        el = el.copy()
        el[free] += dx
        el[1] = min(max(el[1], 1e-7), 0.99)
        rms = math.sqrt(np.mean(res ** 2))
        sigma2 = float(W @ res ** 2) / max(res.size - len(free), 1)
        cov = np.zeros((7, 7))
        Ni = np.linalg.inv(N)
        cov[np.ix_(free, free)] = 0.5 * (Ni + Ni.T) * sigma2
        log.append({"iteration": it, "rms_m": rms, "correction": dx.tolist()})
        # convergence: the position change the correction makes, at most `tolerance` metres
        if np.abs(A @ dx).max() < tolerance:
            converged = True
            break
        if fit_bstar and abs(el[6]) > 0.5:
            msg = f"B* = {el[6]:.3e} at its bound: drag is not determinable from this span"
            el[6] = math.copysign(0.5, el[6])
            break
    if not converged and not msg:
        msg = f"not converged after {max_iterations} iterations"
    return el, cov, log, converged, msg


def _residual_fields(su, el0, el, cov, log, converged, msg, epoch) -> dict:
    """The Solution fields of the fit: TEME position residual rows (pos_x, pos_y, pos_z per sample)."""
    y0, y = su.model(el0), su.model(el)
    n = su.t.size
    kinds = np.tile(np.array(["pos_x", "pos_y", "pos_z"], object), n)
    pre = (su.r_teme - y0[:, :3]).ravel() if y0 is not None else None
    post = (su.r_teme - y[:, :3]).ravel()
    sig = np.repeat(1.0 / np.sqrt(su.weights), 3)
    return dict(estimator="sgp4 fit", epoch=epoch, names=list(ELEMENT_NAMES), values=el.copy(), apriori=el0.copy(),
                covariance=cov, t=np.repeat(su.t, 3), kinds=kinds, postfit=post, prefit=pre, row_sigma=sig,
                edited=np.zeros(3 * n, bool), converged=converged, message=msg, iterations=log,
                state_representation="sgp4")


def fit_tle(t, states_gcrf, epoch: Epoch, *, tle_epoch: float | None = None, fit_bstar: bool = True,
            bstar: float = 0.0, bstar_sigma: float | None = None, use_velocity: bool = False, weights=None,
            max_iterations: int = 20,
            tolerance: float = 1e-3, satnum: int = 99999, intl_designator: str = "", name: str | None = None,
            rotation=None) -> TLEFit:
    """Fit SGP4 to GCRF states at times t (seconds past ``epoch``).

    ``tle_epoch``: the TLE epoch in seconds past ``epoch`` (default: the first sample; give another
    satellite's TLE epoch to fit both to one epoch).  ``fit_bstar=False`` keeps ``bstar`` fixed;
    ``bstar_sigma`` constrains a fitted B* to ``bstar`` with that a-priori sigma (over a few orbits an
    unconstrained B* absorbs along-track model differences and can extrapolate badly).
    """
    t0_wall = time.perf_counter()
    t = np.asarray(t, float)
    tle_epoch = float(t[0]) if tle_epoch is None else float(tle_epoch)
    su = _setup(t, states_gcrf, epoch, tle_epoch, use_velocity, weights, rotation)
    # start: the osculating state at the TLE epoch converted to mean elements
    k0 = int(np.argmin(np.abs(t - tle_epoch)))
    if abs(t[k0] - tle_epoch) > 1.0:
        raise FitError("the TLE epoch must coincide with a sample (use tle_epoch equal to one of the times)")
    el0 = osculating_to_mean(np.concatenate([su.r_teme[k0], su.v_teme[k0]]), su.epoch_days, bstar)
    free = list(range(7 if fit_bstar else 6))
    el, cov, log, converged, msg = _gauss_newton(su, el0, free, fit_bstar, bstar, bstar_sigma, max_iterations,
                                                 tolerance)
    # statistics
    y = su.model(el)
    if y is None:                       # SGP4 fails for the last iterate: report the starting elements
        el, cov = el0, np.full((7, 7), np.nan)
        y = su.model(el)
        converged, msg = False, (msg or "SGP4 failed for the fitted elements") + "; the starting elements are returned"
        if y is None:
            raise FitError(msg)
    dr = su.r_teme - y[:, :3]
    R = rtn_matrix(su.r_teme, su.v_teme)
    d_rtn = np.einsum("nij,nj->ni", R, dr)
    rms_rtn = np.sqrt(np.mean(d_rtn ** 2, axis=0))
    sat = _satrec(el, su.epoch_days)
    n_unkozai = getattr(sat, "no_unkozai", None) or sat.no     # rad/min, Brouwer (un-Kozai) mean motion
    a_mean = R_WGS72 * (XKE / n_unkozai) ** (2.0 / 3.0)
    sig_n = math.sqrt(cov[0, 0]) if np.isfinite(cov[0, 0]) else float("nan")
    a_sig = abs(2.0 / 3.0 * a_mean / el[0] * sig_n)
    tle = TLE(satnum, su.tle_epoch, math.degrees(el[2]), math.degrees(el[3]) % 360, float(el[1]),
              math.degrees(el[4]) % 360, math.degrees(el[5]) % 360, el[0] * 1440.0 / TWO_PI, float(el[6]), 0.0, 0.0,
              "U", intl_designator, 0, 999, 0, name)
    tle.for_sgp4().lines()      # refuses overflowing fields (a catalogue number past Alpha-5 fits only an OMM)
    return TLEFit(**_residual_fields(su, el0, el, cov, log, converged, msg, tle_epoch), tle=tle, rms_rtn_m=rms_rtn,
                  rms_position_m=float(np.sqrt(np.mean(np.sum(dr ** 2, 1)))), mean_sma_m=a_mean,
                  mean_sma_sigma_m=a_sig, wall_s=time.perf_counter() - t0_wall)


def fit_trajectory(traj, epoch: Epoch, start: float = 0.0, orbits: float = 6.0, step: float = 600.0, **kw) -> TLEFit:
    """Fit over ``orbits`` revolutions from ``start`` sampled every ``step`` seconds of a Trajectory."""
    x0 = traj.state(start)
    a = 1.0 / (2.0 / np.linalg.norm(x0[:3]) - x0[3:] @ x0[3:] / MU_WGS72)
    period = TWO_PI * math.sqrt(a ** 3 / MU_WGS72)
    end = min(start + orbits * period, traj.span[1])
    t = np.arange(start, end + 1e-6, step)
    return fit_tle(t, traj.state(t), epoch, **kw)


class SGP4Fit:
    """``SGP4Fit(problem, **options).solve()`` -> :class:`TLEFit`: SGP4 mean elements fitted to the
    problem's GPS navigation fixes (``options`` as :func:`fit_tle`)."""

    def __init__(self, problem, **options):
        self.problem = problem
        self.options = options

    def solve(self) -> TLEFit:
        return fit_problem(self.problem, **self.options)


def fit_problem(problem, **kw) -> TLEFit:
    """SGP4 mean elements fitted to a Problem's GPS navigation fixes (the operational TLE from onboard GPS).

    The fixes (ITRF positions ``nav_x``..``nav_z``, with velocities ``nav_vx``..``nav_vz`` when present)
    are rotated to GCRF with the problem's Earth rotation and weighted by their sigmas; without velocity
    fixes the start velocity comes from the positions (second-order differences).  ``kw`` as
    :func:`fit_tle`.  The problem's force model plays no part: SGP4 is the dynamics here.
    """
    m = problem.measurements
    pos = m.kind == "nav_x"
    if not np.any(pos):
        raise FitError("fitting a TLE to a Problem needs GPS navigation fixes (nav_x, nav_y, nav_z)")
    t = np.unique(np.round(m.t[pos], 6))
    index = {(round(float(ti), 6), k): i for i, (ti, k) in enumerate(zip(m.t, m.kind))}

    def column(kind):
        rows = [index.get((float(ti), kind)) for ti in t]
        if any(r is None for r in rows):
            return None, None
        return m.value[rows], m.sigma[rows]
    comps = [column(k) for k in ("nav_x", "nav_y", "nav_z")]
    if any(c[0] is None for c in comps):
        raise FitError("every navigation fix needs its three position components")
    r_itrf = np.stack([c[0] for c in comps], 1)
    sig = np.sqrt(np.mean(np.stack([c[1] for c in comps], 1) ** 2, axis=1))
    vel = [column(k) for k in ("nav_vx", "nav_vy", "nav_vz")]
    if all(c[0] is not None for c in vel):
        r, v = problem.rotation.itrf_to_gcrf(t, r_itrf, np.stack([c[0] for c in vel], 1))
    else:
        r = problem.rotation.itrf_to_gcrf(t, r_itrf)
        v = np.gradient(r, t, axis=0, edge_order=2)
    return fit_tle(t, np.concatenate([r, v], 1), problem.epoch, weights=1.0 / sig ** 2, **kw)
