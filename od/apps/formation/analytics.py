"""GRACE formation-keeping analytics (Kirschner, Montenbruck, Bettadpur): eqs. (1)-(6), Tables 1-2.

Notation: L along-track separation [m], Da difference of the mean semi-major axes (leading minus
trailing) [m], DB difference of the ballistic coefficients B = cD A / m [m^2/kg], rho density
[kg/m^3], a semi-major axis [m], n mean motion [1/s].

>>> round(da_max(1.56e-5, 2.35e-12, 6878e3, 100e3), 1)
15.2
>>> round(cycle_time(1.56e-5, 2.35e-12, 6878e3, 0.0011, 100e3) / 86400)
185
"""
from __future__ import annotations

import math

import numpy as np

from models.constants import G0, GM_EARTH

R_EARTH = 6378137.0


def along_track_drift_rate(n, da):
    """Eq. (1): dL/dt = a dn = -3/2 n Da [m/s] (about 150 m/day per metre of Da at 500 km)."""
    return -1.5 * n * da


def da_rate(dB, rho, a, n):
    """Eq. (2): dDa/dt = -DB rho v^2 / n = -DB rho a^2 n [m/s]."""
    return -dB * rho * a * a * n


def separation(L0, da, dB, rho, a):
    """Eq. (4): L = L0 + 3/4 Da^2 / (DB rho a^2) (constant density)."""
    return L0 + 0.75 * da * da / (dB * rho * a * a)


def da_max(dB, rho, a, width):
    """Eq. (5): the semi-major axis offset of the leading spacecraft at the start of a cycle [m]."""
    return math.sqrt(4.0 / 3.0 * dB * rho * a * a * width)


def cycle_time(dB, rho, a, n, width):
    """Eq. (6): time between correction manoeuvres [s].

    t_cyc = 2 Da_max / |dDa/dt| = sqrt(16/3 (L_max - L_min) / (DB rho a^2 n^2)); the extracted
    paper text squares the box width, which would give ~58,000 days for the Table 2 inputs instead
    of the tabulated 185 days.
    """
    return math.sqrt(16.0 / 3.0 * width / (dB * rho * a * a * n * n))


def pitch_angle_deg(separation_m, altitude_m, r_earth=R_EARTH):
    """Table 1: pitch that points the K-band boresight at the partner on the same circular orbit,
    half the angle the chord subtends at the Earth's centre: asin(L / 2r)."""
    return math.degrees(math.asin(separation_m / (2.0 * (r_earth + altitude_m))))


def correction_burn(da, a, mass, thrust, isp, gm=GM_EARTH):
    """The manoeuvre that removes a semi-major axis offset: dv = v Da / (2a), propellant from the rocket
    equation with ``isp``, duration at ``thrust``.  Returns (dv [m/s], propellant [kg], duration [s])."""
    v = math.sqrt(gm / a)
    dv = v * abs(da) / (2.0 * a)
    fuel = mass * (1.0 - math.exp(-dv / (isp * G0)))
    return dv, fuel, mass * dv / thrust


def grace_model(table: dict, epoch, **shared):
    """The force model of one GRACE spacecraft (450 kg, 1 m^2, Cd 2.3, Cr 1.3) from a force-model table
    through the toolkit's one builder; ``shared``: rotation, ephemeris, atmosphere, area_scale."""
    from models.forces import Spacecraft
    from models.parameters import ParameterSpec

    from od.apps.study.forces import SatelliteSpec, build_force_model
    sat = SatelliteSpec("GRACE", Spacecraft(450.0, 1.0, 1.0), ParameterSpec(2.3), ParameterSpec(1.3), np.zeros(6))
    return build_force_model(table, epoch=epoch, satellite=sat, **shared)


def table1(separations_km=(100, 170, 270, 500), altitudes_km=(300, 500)):
    """Table 1 as {altitude_km: [pitch_deg, ...]}."""
    return {h: [round(pitch_angle_deg(L * 1e3, h * 1e3), 2) for L in separations_km] for h in altitudes_km}


def table2_prediction(dB=1.56e-5, rho=2.35e-12, a=6878e3, n=0.0011, width=100e3):
    """Table 2's prediction row: (Da_max [m], t_cyc [days])."""
    return da_max(dB, rho, a, width), cycle_time(dB, rho, a, n, width) / 86400.0


def phase_plane(dB, rho, a, n, width, L_min, points=201):
    """The ideal L-Da parabola of one cycle (Fig. 4): arrays (Da [m], L [m], t [s])."""
    dmax = da_max(dB, rho, a, width)
    da = np.linspace(dmax, -dmax, points)
    t = (dmax - da) / (dB * rho * a * a * n)
    return da, separation(L_min, da, dB, rho, a), t


def line_of_sight_angles(r_own, v_own, r_other):
    """Nominal pitch and yaw [rad] of the line of sight to the partner in the own RTN frame:
    pitch = atan2(LOS_R, |LOS_T|) (about the cross-track axis), yaw = atan2(LOS_N, |LOS_T|)."""
    from models.frames import to_rtn
    los = to_rtn(r_own, v_own, r_other - r_own)
    along = np.abs(los[..., 1])
    return np.arctan2(los[..., 0], along), np.arctan2(los[..., 2], along)


def relative_pointing_study(traj_a, traj_b, epoch, days=7.0, step=60.0, fit_kw=None):
    """TLEs fitted to both trajectories, SGP4 prediction of both over ``days``, pitch/yaw errors of
    the predicted line of sight against the numerical truth.

    The fits span 32 orbits (about two days) by default: at 300 km a six-orbit fit leaves B* to absorb
    along-track model differences, and although the common errors still cancel in the line of sight
    (pitch 0.51 mrad max), the individual positions drift by thousands of kilometres in a week; a day
    of data gives positions within ~20 km (pitch 0.12 mrad max), two days within ~7 km (0.10 mrad).
    The pitch error that remains is mostly the common eccentricity-vector error (SGP4 has zonals to
    J4 only), which tilts both spacecraft's local horizontal alike: pitch error ~ de.

    Returns dict with times, pitch/yaw errors [rad], their maxima and RMS, and the two fits.
    """
    from models.tle import SGP4

    from od.estimation.tlefit import fit_trajectory
    kw = {"orbits": 32.0}
    kw.update(fit_kw or {})
    fa = fit_trajectory(traj_a, epoch, **kw)
    fb = fit_trajectory(traj_b, epoch, **kw)
    t = np.arange(0.0, days * 86400.0 + 1e-6, step)
    (ra, rb), (va, _vb) = (lambda rv: ((rv[0][0], rv[0][1]), (rv[1][0], rv[1][1])))(SGP4([fa.tle, fb.tle]).gcrf(epoch + t))
    xa, xb = traj_a.state(t), traj_b.state(t)
    p_true, y_true = line_of_sight_angles(xa[:, :3], xa[:, 3:], xb[:, :3])
    p_tle, y_tle = line_of_sight_angles(ra, va, rb)
    dp, dy = p_tle - p_true, y_tle - y_true
    return {"t": t, "pitch_error": dp, "yaw_error": dy,
            "pitch_max": float(np.abs(dp).max()), "yaw_max": float(np.abs(dy).max()),
            "pitch_rms": float(np.sqrt(np.mean(dp ** 2))), "yaw_rms": float(np.sqrt(np.mean(dy ** 2))),
            "position_error_max_m": float(max(np.linalg.norm(ra - xa[:, :3], axis=1).max(),
                                              np.linalg.norm(rb - xb[:, :3], axis=1).max())),
            "fits": (fa, fb)}


# ============================================================================ separation and drift stop


def separation_states(x_stage, dv=0.275, pitch_deg=30.0):
    """GCRF states of spacecraft 1 (ejected backward and inward) and 2 (forward and outward).

    The ejection is perpendicular to the stage's symmetry axis; with the stage flying along track and
    pitched by ``pitch_deg``, the ejection direction has radial component cos(pitch) and along-track
    component sin(pitch) (30 deg: half the along-track increment of an along-track ejection).
    """
    from models.frames import rtn_matrix
    R = rtn_matrix(x_stage[:3], x_stage[3:])
    p = math.radians(pitch_deg)
    d_rtn = dv * np.array([math.cos(p), math.sin(p), 0.0])
    x1, x2 = x_stage.copy(), x_stage.copy()
    x1[3:] -= R.T @ d_rtn
    x2[3:] += R.T @ d_rtn
    return x1, x2


def separation_study(model_factory, x_stage, dv=0.275, pitch_deg=30.0, days=4.0, target=220e3, step=30.0):
    """Relative motion after separation (paper Fig. 2) and the drift to the target separation.

    ``model_factory()`` returns a fresh force model (one per spacecraft).  Returns a dict with the
    RTN relative motion of spacecraft 1 w.r.t. 2, the distance after 80 minutes, the time at which
    1 overtakes 2 along track, the drift per orbit and the time to reach ``target``.
    """
    from models.frames import to_rtn
    from models.propagation import Propagator
    x1, x2 = separation_states(x_stage, dv, pitch_deg)
    t1 = Propagator(model_factory()).propagate(x1, days * 86400.0)
    t2 = Propagator(model_factory()).propagate(x2, days * 86400.0)
    t = np.arange(0.0, days * 86400.0 + 1e-6, step)
    s1, s2 = t1.state(t), t2.state(t)
    rel = to_rtn(s2[:, :3], s2[:, 3:], s1[:, :3] - s2[:, :3])
    dist = np.linalg.norm(s1[:, :3] - s2[:, :3], axis=1)
    # along-track arc separation (1 ahead of 2 is positive after the overtake)
    u1 = s1[:, :3] / np.linalg.norm(s1[:, :3], axis=1)[:, None]
    u2 = s2[:, :3] / np.linalg.norm(s2[:, :3], axis=1)[:, None]
    arc = np.arccos(np.clip(np.sum(u1 * u2, 1), -1, 1)) * np.linalg.norm(s2[:, :3], axis=1) * np.sign(rel[:, 1])
    a = 1.0 / (2.0 / np.linalg.norm(x_stage[:3]) - x_stage[3:] @ x_stage[3:] / GM_EARTH)
    period = 2 * math.pi * math.sqrt(a ** 3 / GM_EARTH)
    late = t > 2 * period
    drift = np.polyfit(t[late], arc[late], 1)[0] * period
    reach = t[np.argmax(arc >= target)] if np.any(arc >= target) else float("nan")
    first = t < 3 * period
    ahead = np.nonzero(first & (rel[:, 1] > 0) & (t > 0))[0]
    i80 = int(np.argmin(np.abs(t - 80 * 60.0)))
    peak = np.nonzero((np.diff(dist[:-1]) > 0) & (np.diff(dist[1:]) <= 0))[0]
    i_peak = int(peak[0] + 1) if peak.size else i80
    return {"t": t, "rel_rtn": rel, "distance": dist, "arc": arc, "period": period,
            "drift_per_orbit_m": float(drift), "time_to_target_days": float(reach / 86400.0),
            "overtake_min": float(t[ahead[0]] / 60.0) if ahead.size else float("nan"),
            "distance_80min_m": float(dist[i80]), "first_peak_min": float(t[i_peak] / 60.0),
            "first_peak_m": float(dist[i_peak]),
            "trajectories": (t1, t2)}


def drift_stop_single(da, a, mass, thrust, gm=GM_EARTH):
    """One along-track burn removing ``da``: (dv [m/s], duration [s]) -- the paper: ~0.3 m/s, ~25 min."""
    v = math.sqrt(gm / a)
    dv = v * abs(da) / (2.0 * a)
    return dv, mass * dv / thrust


def plan_drift_stop(L0, da0, a, n, target_L, t_final, n_burns=1, mass=450.0, thrust=0.08, duty=1.0,
                    period=None, gm=GM_EARTH):
    """Least-dv sequence of along-track burns (casadi + IPOPT) that arrives at ``target_L`` with zero
    semi-major axis difference at ``t_final``.

    Linear mean-element model: dL/dt = -3/2 n Da (eq. 1); a burn dv changes Da by 2 a dv / v.
    Decision variables: burn times (within [0, t_final]) and sizes; constraints: final L and Da, each
    burn within thrust x duty x one orbit.  Returns a list of (time [s], dv [m/s], duration [s]).
    """
    import casadi as ca
    v = math.sqrt(gm / a)
    period = period or 2 * math.pi / n
    k = 2 * a / v                                   # dDa per unit dv
    opti = ca.Opti()
    tb = opti.variable(n_burns)
    dv = opti.variable(n_burns)
    # L(t_f) = L0 - 3/2 n [Da0 t_f + sum_k k dv_k (t_f - t_k)]
    Lf = L0 - 1.5 * n * (da0 * t_final + ca.sum1(k * dv * (t_final - tb)))
    daf = da0 + ca.sum1(k * dv)
    opti.subject_to(Lf == target_L)
    opti.subject_to(daf == 0)
    dv_max = thrust * duty * period / mass
    opti.subject_to(opti.bounded(-dv_max, dv, dv_max))
    opti.subject_to(opti.bounded(0.0, tb, t_final))
    for i in range(n_burns - 1):
        opti.subject_to(tb[i + 1] - tb[i] >= period)
    opti.minimize(ca.sumsqr(dv))
    guess = np.linspace(0.3, 0.9, n_burns) * t_final
    opti.set_initial(tb, guess)
    opti.set_initial(dv, -da0 / k / n_burns)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    sol = opti.solve()
    tbv = np.atleast_1d(sol.value(tb))
    dvv = np.atleast_1d(sol.value(dv))
    return [(float(t_), float(d), float(mass * abs(d) / thrust)) for t_, d in sorted(zip(tbv, dvv))]


def verify_drift_stop(model_factory, x1, x2, plan, t_final, spacecraft_mass=450.0, thrust=0.08, step=60.0):
    """Propagate both spacecraft with the full force model, spacecraft 1 firing the planned along-track
    burns (finite, ``thrust`` on ``spacecraft_mass``, centred on the planned times).  Returns the
    along-track separation at ``t_final`` and the drift per orbit over the last two orbits."""
    from models.forces import FiniteBurn, Spacecraft
    from models.propagation import Propagator
    m1 = model_factory()
    sc = m1.spacecraft or Spacecraft(spacecraft_mass)
    for k, (tb, dv, dur) in enumerate(plan):
        m1.components.append(FiniteBurn(tb - dur / 2, tb + dur / 2, spacecraft=sc, mode="thrust",
                                        thrust=math.copysign(thrust, dv), direction=(0, 1, 0), frame="RTN",
                                        name=f"stop{k}"))
    t1 = Propagator(m1).propagate(x1, t_final)
    t2 = Propagator(model_factory()).propagate(x2, t_final)
    a = 1.0 / (2.0 / np.linalg.norm(x2[:3]) - x2[3:] @ x2[3:] / GM_EARTH)
    period = 2 * math.pi * math.sqrt(a ** 3 / GM_EARTH)
    t = np.arange(t_final - 2 * period, t_final + 1e-6, step)
    s1, s2 = t1.state(t), t2.state(t)
    u1 = s1[:, :3] / np.linalg.norm(s1[:, :3], axis=1)[:, None]
    u2 = s2[:, :3] / np.linalg.norm(s2[:, :3], axis=1)[:, None]
    arc = np.arccos(np.clip(np.sum(u1 * u2, 1), -1, 1)) * np.linalg.norm(s2[:, :3], axis=1)
    return {"separation_m": float(arc[-1]), "drift_per_orbit_m": float(np.polyfit(t, arc, 1)[0] * period)}


def drift_stop(model_factory, x1, x2, da0, target_L, t_final, n_burns=1, iterations=3, tolerance=20.0, **kw):
    """Plan (casadi) and verify (full force model) the drift stop, with differential correction.

    The linear model fixes the burn times; the verified residual drift r (m per orbit) against the
    drift before the burns D0 rescales the burn sizes by D0 / (D0 - r), until |r| < ``tolerance``."""
    a = 1.0 / (2.0 / np.linalg.norm(x2[:3]) - x2[3:] @ x2[3:] / GM_EARTH)
    n = math.sqrt(GM_EARTH / a ** 3)
    period = 2 * math.pi / n
    d0 = -3.0 * math.pi * da0                       # drift per orbit before the burns
    plan = plan_drift_stop(0.0, da0, a, n, target_L, t_final - 2.5 * period, n_burns=n_burns, period=period, **kw)
    history = []
    for _ in range(iterations):
        check = verify_drift_stop(model_factory, x1, x2, plan, t_final)
        history.append({"plan": plan, **check})
        r = check["drift_per_orbit_m"]
        if abs(r) < tolerance:
            break
        f = d0 / (d0 - r)
        plan = [(tb, dv * f, dur * f) for tb, dv, dur in plan]
    return history




# ============================================================================ station keeping


def predict_drift(L0, da0, a, n, dB, density, days, dt=3600.0, burns=()):
    """Integrate eqs. (1)-(2) forward: dL/dt = -3/2 n Da, dDa/dt = -DB rho(t) a^2 n, with instantaneous
    semi-major axis changes ``burns`` = [(t [s], dDa [m]), ...]; ``density(t)`` [kg/m^3].
    Returns (t, L, Da) arrays."""
    t = np.arange(0.0, days * 86400.0 + dt / 2, dt)
    L = np.empty(t.size)
    da = np.empty(t.size)
    L[0], da[0] = L0, da0
    pending = sorted(burns)
    for k in range(1, t.size):
        d = da[k - 1]
        rho = density(t[k - 1] + 0.5 * dt)
        d_mid = d - 0.5 * dB * rho * a * a * n * dt
        L[k] = L[k - 1] - 1.5 * n * d_mid * dt
        da[k] = d - dB * rho * a * a * n * dt
        while pending and pending[0][0] <= t[k]:
            da[k] += pending.pop(0)[1]
    return t, L, da


def msis_daily_density(epoch, altitude_m, f107, f107a, ap=15.0, samples=24):
    """Orbit-averaged NRLMSISE-00 density at ``altitude_m`` for each day of a flux forecast
    (lists or scalars); returns ``density(t)`` usable by :func:`predict_drift`."""
    from models.atmosphere import FixedSpaceWeather, MSIS
    f107 = np.atleast_1d(np.asarray(f107, float))
    f107a = np.broadcast_to(np.asarray(f107a, float), f107.shape)
    daily = []
    for d in range(f107.size):
        atm = MSIS(epoch, 0, FixedSpaceWeather(f107[d], f107a[d], ap))
        vals = []
        for k in range(samples):
            lat = math.asin(math.sin(2 * math.pi * k / samples))          # a polar orbit samples latitudes
            lon = 2 * math.pi * k / samples * 7.0
            r = (R_EARTH + altitude_m) * np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                                                   math.sin(lat)])
            vals.append(atm.density(d * 86400.0 + k * 3600.0, r))
        daily.append(float(np.mean(vals)))
    daily = np.array(daily)
    return lambda t: float(daily[min(int(t // 86400.0), daily.size - 1)])


def plan_station_keeping(L0, da0, a, n, dB, density, box=(170e3, 270e3), spacing_days=15.0, horizon_days=200.0,
                         gm=GM_EARTH):
    """Propose the next formation-keeping burn.

    Predicts L and Da until the separation would leave the box; the burn is put on the last multiple
    of ``spacing_days`` before the exit, and raises the leading spacecraft's semi-major axis to the
    offset that makes the next parabola just touch the box's lower edge (eq. 4 with the mean forecast
    density).  Returns dict with the burn time [s], dDa [m], dv [m/s], the exit time without the burn,
    and the predicted L range over the 30 days after the burn and the days until the next exit.
    """
    L_min, L_max = box
    t, L, da = predict_drift(L0, da0, a, n, dB, density, horizon_days)
    out = np.nonzero((L > L_max) | (L < L_min))[0]
    if not out.size:
        return {"burn": None, "message": f"the separation stays within the box for {horizon_days:.0f} days"}
    t_exit = t[out[0]]
    spacing = spacing_days * 86400.0
    t_burn = math.floor(t_exit / spacing) * spacing
    if t_burn <= 0.0:
        t_burn = max(t_exit - 86400.0, 0.0)           # no whole spacing left: burn a day before the exit
    k = int(np.searchsorted(t, t_burn))
    rho_mean = float(np.mean([density(tt) for tt in np.arange(t_burn, t_burn + 120 * 86400.0, 86400.0)]))
    L_b = L[k]
    da_new = math.sqrt(max(4.0 / 3.0 * dB * rho_mean * a * a * (L_b - L_min), 0.0))
    dda = da_new - da[k]
    dv = math.sqrt(gm / a) * dda / (2.0 * a)
    t2, L2, _ = predict_drift(L0, da0, a, n, dB, density, horizon_days, burns=[(t_burn, dda)])
    after = (t2 >= t_burn) & (t2 <= t_burn + 30 * 86400.0)
    later = np.nonzero((t2 > t_burn) & ((L2 > L_max + 1.0) | (L2 < L_min - 1.0)))[0]
    return {"burn": {"t_s": t_burn, "t_days": t_burn / 86400.0, "dda_m": dda, "dv_m_s": dv},
            "exit_without_burn_days": t_exit / 86400.0,
            "L_range_30d_after_km": (float(L2[after].min() / 1e3), float(L2[after].max() / 1e3)),
            "days_in_box_after_burn": float((t2[later[0]] - t_burn) / 86400.0) if later.size else float(horizon_days - t_burn / 86400.0)}


# ============================================================================ numerical drift cycle

DB_COEFF = 0.0032 / math.radians(1.12) ** 2       # DB/B = c pitch^2: 0.32 % at 270 km and 500 km (paper)


def db_fraction(separation_m, altitude_m):
    """Relative ballistic-coefficient difference DB/B of the leading spacecraft, c * pitch^2 (c set so
    that 270 km at 500 km altitude gives the paper's 0.32 %)."""
    return DB_COEFF * math.asin(separation_m / (2.0 * (R_EARTH + altitude_m))) ** 2


def db_range_percent(separations_km=(170, 270), altitudes_km=(300, 500)):
    """The DB/B range over the nominal box implied by Table 1's pitch angles, in percent: (min, max)."""
    v = [100.0 * db_fraction(L * 1e3, h * 1e3) for L in separations_km for h in altitudes_km]
    return min(v), max(v)


def drift_cycle_simulation(epoch, days=200.0, L0=260e3, width=90e3, altitude=500e3, degree=10, passes=3,
                           fit_step_days=1.0, density_scale=1.0, pitch_following=True, progress=None):
    """One formation-keeping cycle with the full force model (gravity ``degree``, Sun, Moon, SRP, drag
    from NRLMSISE-00 with the real solar flux of the dates on a daily grid), the leading spacecraft's
    ballistic coefficient following the pitch angle (DB/B = c asin(L/2r)^2, 0.32 % at 270 km).

    The trailing spacecraft starts ``L0`` behind on the same orbit; the leading one is raised by the
    Da_max of eq. (5) for ``width`` with the mean density of the run.  Pass 1 uses the pitch at L0;
    later passes the pitch along the previous pass's separation, with the initial offset rescaled by
    sqrt(width / DL) (DL grows as Da^2) so that the cycle uses the box as the paper's simulation does.
    ``density_scale`` multiplies the MSIS density (to run at the paper's assumed density);
    ``pitch_following=False`` holds DB at its value for L0 throughout (the constant-DB model of
    eqs. 4-6).  Returns L(t), the mean Da(t) from daily SGP4 fits, and the cycle's figures
    (DL_max, Da_max, t_cyc) for Table 2's simulation row.
    """
    from models.atmosphere import GriddedMSIS
    from models.elements import kepler_to_cartesian
    from models.ephemeris import make_ephemeris
    from models.frames import IAU2006Rotation, rtn_matrix
    from models.propagation import Propagator

    from od.estimation.tlefit import fit_trajectory
    say = progress or (lambda *a: None)
    gm = GM_EARTH
    a = R_EARTH + altitude
    n = math.sqrt(gm / a ** 3)
    rot = IAU2006Rotation(epoch)
    eph = make_ephemeris("de421", epoch)
    atm = GriddedMSIS(epoch, days + 2, scale=density_scale)
    say(f"density grid for {days:.0f} days built")
    table = {"gravity": "GGM05S", "degree": degree, "third_bodies": ["sun", "moon"], "atmosphere": "nrlmsise-00-gridded",
             "srp": True}

    def model(scale=None):
        return grace_model(table, epoch, rotation=rot, ephemeris=eph, atmosphere=atm, area_scale=scale)
    B = 2.3 * 1.0 / 450.0
    # mean density along the orbit over the run (for eq. 5)
    rho_mean = float(np.mean([atm.density(t, a * np.array([math.cos(u), 0.0, math.sin(u)]))
                              for t, u in zip(np.linspace(0, days * 86400, 400), np.linspace(0, 400 * 2.1, 400))]))
    f0 = db_fraction(L0, altitude)                       # DB/B at the starting separation
    dB0 = f0 * B
    da0 = da_max(dB0, rho_mean, a, width)
    xa = kepler_to_cartesian([a, 0.0005, math.radians(89.0), 0.3, 0.0, 0.0], gm)
    xb = Propagator(model()).propagate(xa, -L0 / math.sqrt(gm / a)).final_state
    R = rtn_matrix(xa[:3], xa[3:])
    x_unraised = xa.copy()

    def raised(d):
        x = x_unraised.copy()
        x[3:] += R[1] * math.sqrt(gm / a) * d / (2 * a)          # raise the leading spacecraft by d
        return x
    xa = raised(da0)
    T = days * 86400.0
    tt = np.arange(0.0, T + 1e-6, 3600.0)
    scale = (np.array([0.0, T]), np.full(2, 1.0 + f0))   # pass 1 (and the constant-DB model): the pitch at L0
    for p in range(passes):
        ta = Propagator(model(scale)).propagate(xa, T)
        tb = Propagator(model()).propagate(xb, T)
        sa, sb = ta.state(tt), tb.state(tt)
        ua = sa[:, :3] / np.linalg.norm(sa[:, :3], axis=1)[:, None]
        ub = sb[:, :3] / np.linalg.norm(sb[:, :3], axis=1)[:, None]
        L = np.arccos(np.clip(np.sum(ua * ub, 1), -1, 1)) * np.linalg.norm(sb[:, :3], axis=1)
        r = np.linalg.norm(sb[:, :3], axis=1)
        pitch = np.arcsin(L / (2 * r))
        if pitch_following:
            scale = (tt, 1.0 + DB_COEFF * pitch ** 2)        # the leading spacecraft's area follows its pitch
        say(f"pass {p + 1}: initial Da {da0:.2f} m, separation {L.min() / 1e3:.1f}..{L.max() / 1e3:.1f} km")
        if p < passes - 1 and L[0] - L.min() > 0:
            da0 *= math.sqrt(width / (L[0] - L.min()))
            xa = raised(da0)
    fit_t = np.arange(0.0, T - 0.5 * 86400.0, fit_step_days * 86400.0)
    da_t = np.array([fit_trajectory(ta, epoch, start=s).mean_sma_m - fit_trajectory(tb, epoch, start=s).mean_sma_m
                     for s in fit_t])
    i_min = int(np.argmin(L))
    back = np.nonzero((tt > tt[i_min]) & (L >= L[0]))[0]
    t_cyc = float(tt[back[0]] / 86400.0) if back.size else float("nan")   # NaN: the cycle did not close
    return {"t": tt, "L": L, "fit_t": fit_t, "da": da_t, "rho_mean": rho_mean, "da0_m": da0,
            "density_scale": float(density_scale), "t_Lmin_days": float(tt[i_min] / 86400.0), "Lmin_at_end": bool(i_min >= len(tt) - 2),
            "dB_start": dB0, "dL_max_km": float((L[0] - L.min()) / 1e3), "da_max_m": float(da_t[0]),
            "t_cyc_days": t_cyc, "da_scatter_m": float(np.std(np.diff(da_t)) / math.sqrt(2))}
