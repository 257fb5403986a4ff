"""The drag-free simulation of GRM (seed 003, chapter 4): proof mass, outer satellite and DISCOS control.

State (GCRF, SI): ``y = [r_pm, v_pm, eps, eps_dot]``, the proof mass's inertial position and
velocity (eq. 4.4: two-body plus a low-degree field, no surface forces) and its position and
velocity relative to the outer satellite, eps = r_pm - r_om, integrated directly (eq. 4.6):

    eps'' = g(r_pm) - g(r_om) - f_drag - f_thrust - f_bc,        r_om = r_pm - eps

``f_drag`` (eq. 4.9) is the outer satellite's drag in an atmosphere co-rotating with the Earth,
Jacchia 1971 / Roberts density; ``f_thrust`` the along-track (+-16 N), cross-track and radial
(+-4 N) thrusters along the outer satellite's RTN axes (eqs. 4.10-4.12); ``f_bc`` the
ball-centring lift and sideslip of the pitch and yaw biases (eqs. 4.21-4.23):

    f_bc = f_drag,T * alpha * R  -  f_drag,T * beta * N,
    alpha = -K1N x_R - K2N x_R',   beta = K1R x_N + K2R x_N'

with f_drag,T < 0 the along-track drag, so both laws pull the outer satellite towards the ball
(the yaw's sideslip sign is the one that centres; the study writes magnitudes).  The ball's
position x = (x_R, x_T, x_N) is measured in the outer satellite's RTN frame, and x' is its rate
in that rotating frame.

Integration (§4.5): Runge-Kutta-Fehlberg 4(5), 5th-order solution (the toolkit's tableau,
:data:`models.propagation.tableaux.RKF45_A`), fixed steps of 0.5 s while coasting and 20 ms while
any thruster fires, each step shortened to land exactly on the next predicted switch.

The along-track controller is §4.6's steps 1-15:

- every third coast step (t, x_T) is recorded; through the last three a parabola
  x = a1 t^2 + a2 t + a3 is fitted (eq. 4.14), the velocities follow (eq. 4.15), and through
  (x', x) the coast-arc phase-plane parabola x = b1 x'^2 + b2 x' + b3 (eq. 4.16);
- its intersection with the thrust arc 1/2 x'^2 = a_thr (x - x_max), a_thr = D - F/m < 0
  (eq. 4.17), is the turn-on velocity x'_on (eqs. 4.18-4.19, the positive root) and, from
  eq. 4.15, the turn-on time;
- at turn-on the drag is estimated from the coast, D = (x'_on - x'_off) / t_coast (eq. 4.20),
  and the thrust time predicted, (x'_on - x'_off) / (F/m - D) (eq. 4.21);
- the turn-off velocity x'_off is the job's constant (Table 4.4), or, with the adaptive switch,
  the one that puts the next coast apex at x_min for the estimated drag:
  x'_off = -sqrt(2 (x_max - x_min) / (1/(F/m - D) + 1/D)).

The ball reaching x_max moving forwards with no prediction turns the thrusters on at once; the ball reaching
the aft deadband (-1 mm) fires the fore thrusters until it stops; the radial and cross-track
thrusters fire only if the ball reaches their +-1 mm deadbands moving outwards, until it moves
inwards: at |x| / ``lateral_return_s`` the first time, then at the speed that puts the apex half a
deadband beyond the centre for the disturbance measured since the last firing on that side (its
inward speed turned into the outward one over the time between).  Fuel is F / (g0 Isp) per second
of firing, and the mass falls with it.

Everything runs in one compiled loop (:func:`simulate_chunk`), resumable chunk by chunk; its
interpreted ``py_func`` is the readable reference, and the tests compare the two, and the direct
relative integration against the difference of two absolute orbits.
"""
from __future__ import annotations

import math

import numpy as np

from models.atmosphere.jacchia import density_of
from models.compiled import kernel_jit
from models.forces.drag import drag_physics
from models.frames import geodetic_point, rtn_rows
from models.gravity import field_acceleration
from models.propagation.tableaux import RKF45_A, RKF45_B5, RKF45_C

# ----------------------------------------------------------------------------- parameter vector
P_GM, P_RE, P_THETA0, P_OMEGA, P_CDA, P_F_AT, P_F_LAT, P_MDOT_AT, P_MDOT_LAT = range(9)
P_XMAX, P_XMIN, P_XDOT_OFF, P_ADAPTIVE, P_H_COAST, P_H_THRUST, P_SAMPLE, P_BC = range(9, 17)
P_K1N, P_K2N, P_K1R, P_K2R, P_LAT_DB, P_LAT_RETURN, P_WALL, P_JD0, P_X_AFT, P_ELL_A, P_ELL_F = range(17, 28)
N_PAR = 28

# ----------------------------------------------------------------------------- controller state
C_PHASE, C_T_CS, C_NSTEP, C_NSAMP = range(4)
C_ST = 4                        # 4..6: sample times since coast start (last three)
C_SX = 7                        # 7..9: sample along-track positions
C_HAVE, C_T_ON, C_XD_ON, C_D, C_XD_OFF_PREV = range(10, 15)
C_T_OFF, C_SIGN_AT, C_MASS, C_T_OFF_R, C_SIGN_R, C_T_OFF_N, C_SIGN_N, C_ALPHA, C_BETA = range(15, 24)
C_APEX, C_STATUS, C_XD_OFF_CMD, C_T_START, C_XD_ON_MEAS, C_FUEL, C_THRUST_TIME, C_FIRINGS = range(24, 32)
C_FIRINGS_R, C_FIRINGS_N, C_FIRINGS_FORE, C_T_COAST, C_X_ON_MEAS, C_LAT_TIME = range(32, 38)
C_LAT_END_R, C_LAT_END_N, C_LAT_SIDE_R, C_LAT_SIDE_N, C_LAT_V_R, C_LAT_V_N = range(38, 44)
N_CTL = 44

PHASE_COAST, PHASE_THRUST = 0.0, 1.0
#: s, the longest firing the controller commands: eq. 4.21 gives more (or a negative time) only when
#: the thrust per unit mass no longer exceeds the estimated drag, and the ball then drifts to the wall
MAX_ON_TIME = 10.0
STATUS_OK, STATUS_WALL, STATUS_DENSITY, STATUS_BUFFER = 0, 1, 2, 3

#: per-step record columns
REC_COLUMNS = ("t", "x_r", "x_t", "x_n", "xd_r", "xd_t", "xd_n", "alpha", "beta", "thrust", "lateral", "drag_r",
               "drag_t", "drag_n", "density", "height", "mass")
#: per-cycle record columns (one row per along-track firing, written at its turn-off)
CYCLE_COLUMNS = ("t_on", "t_coast", "thrust_time", "drag_estimate", "xd_on_predicted", "xd_on_measured",
                 "xd_off_command", "coast_apex", "x_on", "xd_off_measured")
#: lateral firing columns
LATERAL_COLUMNS = ("t_on", "axis", "thrust_time", "x", "xd")


@kernel_jit
def _row_before(tab, t):
    """Index of the last row of ``tab`` whose time (column 0) is <= t (0 before the first)."""
    k = np.searchsorted(tab[:, 0], t, side="right") - 1
    return max(0, min(k, tab.shape[0] - 1))


@kernel_jit
def _lookup_weather(sw, t):
    """(F10.7, F10.7 81-day mean, Kp) of the table row holding t (rows: t, f107, f107a, kp; step function)."""
    k = _row_before(sw, t)
    return sw[k, 1], sw[k, 2], sw[k, 3]


@kernel_jit
def _sun_direction(sun, t, out):
    """Sun unit vector (GCRF), linear interpolation of the rows (t, ux, uy, uz); constant with one row."""
    n = sun.shape[0]
    k = min(_row_before(sun, t), max(n - 2, 0))
    if n == 1:
        for i in range(3):
            out[i] = sun[0, 1 + i]
        return
    w = min(max((t - sun[k, 0]) / (sun[k + 1, 0] - sun[k, 0]), 0.0), 1.0)
    for i in range(3):
        out[i] = (1.0 - w) * sun[k, 1 + i] + w * sun[k + 1, 1 + i]


@kernel_jit
def _gravity_gcrf(r, c, s, par, N, M, off, rec, ca, out, a):
    """Field acceleration (central term included) at GCRF r, the Earth turned by (c, s) = cos, sin theta
    (``a``: a 3-vector of scratch space)."""
    xi = c * r[0] + s * r[1]
    yi = -s * r[0] + c * r[1]
    field_acceleration(xi, yi, r[2], par[P_GM], par[P_RE], N, M, off, rec, ca, a)
    out[0] = c * a[0] - s * a[1]
    out[1] = s * a[0] + c * a[1]
    out[2] = a[2]


@kernel_jit
def density_at(t, r, par, sw, sun, u):
    """(density [kg/m^3], geodetic height [m]) at the GCRF position r, time t [s past the epoch]
    (``u``: a 3-vector of scratch space, left holding the Sun's direction)."""
    th = par[P_THETA0] + par[P_OMEGA] * t
    c, s = math.cos(th), math.sin(th)
    lat, lon, h = geodetic_point(c * r[0] + s * r[1], -s * r[0] + c * r[1], r[2], par[P_ELL_A], par[P_ELL_F])
    _sun_direction(sun, t, u)
    dec = math.atan2(u[2], math.sqrt(u[0] * u[0] + u[1] * u[1]))
    ha = math.atan2(r[1], r[0]) - math.atan2(u[1], u[0])
    f107, f107a, kp = _lookup_weather(sw, t)
    return density_of(par[P_JD0] + t / 86400.0, lat, h / 1e3, dec, ha, f107, f107a, kp), h


@kernel_jit
def rhs(t, y, par, N, M, off, rec, ca, sw, sun, thr, alpha, beta, mass, dy, diag, wk, R):
    """Derivative of y = [r_pm, v_pm, eps, eps_dot] (eqs. 4.4, 4.6).  ``thr``: thrust acceleration
    (R, T, N) [m/s^2]; ``diag`` receives the outer satellite's drag (R, T, N), density and height.
    ``wk`` (36,) and ``R`` (3, 3): scratch space.  The drag is the force model's term
    (:func:`models.forces.drag.drag_physics`) in the atmosphere turning about the GCRF z axis."""
    th = par[P_THETA0] + par[P_OMEGA] * t
    c, s = math.cos(th), math.sin(th)
    r_pm = y[0:3]
    r_om = wk[0:3]
    v_om = wk[3:6]
    for i in range(3):
        r_om[i] = y[i] - y[6 + i]
        v_om[i] = y[3 + i] - y[9 + i]
    g_pm = wk[6:9]
    g_om = wk[9:12]
    _gravity_gcrf(r_pm, c, s, par, N, M, off, rec, ca, g_pm, wk[12:15])
    _gravity_gcrf(r_om, c, s, par, N, M, off, rec, ca, g_om, wk[12:15])
    rho, h = density_at(t, r_om, par, sw, sun, wk[15:18])
    drag = wk[18:21]
    drag[:] = 0.0
    Mz = wk[24:33].reshape((3, 3))                    # the Earth's rotation about z: its third row is z
    Mz[:] = 0.0
    Mz[2, 2] = 1.0
    drag_physics(rho, wk[15:18], r_om, v_om, Mz, par[P_OMEGA], par[P_CDA], 1.0, mass, False, drag, R, R,
                 wk[21:24].reshape((3, 1)))
    rtn_rows(r_om, v_om, R)
    d_r = drag[0] * R[0, 0] + drag[1] * R[0, 1] + drag[2] * R[0, 2]
    d_t = drag[0] * R[1, 0] + drag[1] * R[1, 1] + drag[2] * R[1, 2]
    d_n = drag[0] * R[2, 0] + drag[1] * R[2, 1] + drag[2] * R[2, 2]
    # surface forces and thrust of the outer satellite, RTN components
    f_r = d_r + d_t * alpha + thr[0]
    f_t = d_t + thr[1]
    f_n = d_n - d_t * beta + thr[2]
    for i in range(3):
        f = f_r * R[0, i] + f_t * R[1, i] + f_n * R[2, i]
        dy[i] = y[3 + i]
        dy[3 + i] = g_pm[i]
        dy[6 + i] = y[9 + i]
        dy[9 + i] = g_pm[i] - g_om[i] - f
    diag[0], diag[1], diag[2], diag[3], diag[4] = d_r, d_t, d_n, rho, h


@kernel_jit
def relative_step(t, y, h, par, N, M, off, rec, ca, sw, sun, thr, alpha, beta, mass, out, diag):
    """One step of :func:`rhs` with the toolkit's RKF4(5) tableau (thrust and attitude held over the
    step); ``diag`` at its start."""
    K = np.empty((6, 12))
    yt = np.empty(12)
    dg = np.empty(5)
    wk = np.empty(36)
    R = np.empty((3, 3))
    rhs(t, y, par, N, M, off, rec, ca, sw, sun, thr, alpha, beta, mass, K[0], diag, wk, R)
    for st in range(1, 6):
        for i in range(12):
            acc = 0.0
            for j in range(st):
                acc += RKF45_A[st, j] * K[j, i]
            yt[i] = y[i] + h * acc
        rhs(t + RKF45_C[st] * h, yt, par, N, M, off, rec, ca, sw, sun, thr, alpha, beta, mass, K[st], dg, wk, R)
    for i in range(12):
        acc = 0.0
        for j in range(6):
            acc += RKF45_B5[j] * K[j, i]
        out[i] = y[i] + h * acc


@kernel_jit
def relative_rtn(y, out):
    """The ball's position and rate (x_R, x_T, x_N, x_R', x_T', x_N') in the outer satellite's rotating
    RTN frame."""
    r = y[0:3] - y[6:9]
    v = y[3:6] - y[9:12]
    R = np.empty((3, 3))
    rtn_rows(r, v, R)
    r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    wx = (r[1] * v[2] - r[2] * v[1]) / r2
    wy = (r[2] * v[0] - r[0] * v[2]) / r2
    wz = (r[0] * v[1] - r[1] * v[0]) / r2
    e0, e1, e2 = y[6], y[7], y[8]
    q0 = y[9] - (wy * e2 - wz * e1)
    q1 = y[10] - (wz * e0 - wx * e2)
    q2 = y[11] - (wx * e1 - wy * e0)
    for a in range(3):
        out[a] = R[a, 0] * e0 + R[a, 1] * e1 + R[a, 2] * e2
        out[3 + a] = R[a, 0] * q0 + R[a, 1] * q1 + R[a, 2] * q2


@kernel_jit
def inertial_relative(r_om, v_om, x, out):
    """The inverse of :func:`relative_rtn`: (eps, eps_dot) GCRF from the RTN position and rate x (6,)."""
    R = np.empty((3, 3))
    rtn_rows(r_om, v_om, R)
    r2 = r_om[0] ** 2 + r_om[1] ** 2 + r_om[2] ** 2
    w = np.empty(3)
    w[0] = (r_om[1] * v_om[2] - r_om[2] * v_om[1]) / r2
    w[1] = (r_om[2] * v_om[0] - r_om[0] * v_om[2]) / r2
    w[2] = (r_om[0] * v_om[1] - r_om[1] * v_om[0]) / r2
    for i in range(3):
        out[i] = R[0, i] * x[0] + R[1, i] * x[1] + R[2, i] * x[2]
        out[3 + i] = R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5]
    e = out[0:3].copy()
    out[3] += w[1] * e[2] - w[2] * e[1]
    out[4] += w[2] * e[0] - w[0] * e[2]
    out[5] += w[0] * e[1] - w[1] * e[0]


@kernel_jit
def _predict_turn_on(ctl, par):
    """Eqs. 4.14-4.19 on the last three coast samples: sets C_HAVE, C_T_ON, C_XD_ON."""
    t1, t2, t3 = ctl[C_ST], ctl[C_ST + 1], ctl[C_ST + 2]
    x1, x2, x3 = ctl[C_SX], ctl[C_SX + 1], ctl[C_SX + 2]
    A = np.array([[t1 * t1, t1, 1.0], [t2 * t2, t2, 1.0], [t3 * t3, t3, 1.0]])
    a = np.linalg.solve(A, np.array([x1, x2, x3]))                          # eq. 4.14
    if a[0] <= 0.0:                                                            # not decelerating: no coast arc
        ctl[C_HAVE] = 0.0
        return
    v1, v2, v3 = 2 * t1 * a[0] + a[1], 2 * t2 * a[0] + a[1], 2 * t3 * a[0] + a[1]     # eq. 4.15
    B = np.array([[v1 * v1, v1, 1.0], [v2 * v2, v2, 1.0], [v3 * v3, v3, 1.0]])
    b = np.linalg.solve(B, np.array([x1, x2, x3]))                          # eq. 4.16
    m = ctl[C_MASS]
    a_thr = ctl[C_D] - par[P_F_AT] / m                                         # eq. 4.17 (< 0)
    qa = b[0] - 1.0 / (2.0 * a_thr)                                            # eq. 4.19
    qb = b[1]
    qc = b[2] - par[P_XMAX]
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0 or qa == 0.0:
        ctl[C_HAVE] = 0.0
        return
    xd_on = (-qb + math.sqrt(disc)) / (2.0 * qa)                               # eq. 4.18, positive root
    if xd_on <= 0.0:
        xd_on = (-qb - math.sqrt(disc)) / (2.0 * qa)
    if xd_on <= 0.0:
        ctl[C_HAVE] = 0.0
        return
    ctl[C_HAVE] = 1.0
    ctl[C_XD_ON] = xd_on
    ctl[C_T_ON] = ctl[C_T_CS] + (xd_on - a[1]) / (2.0 * a[0])                   # eq. 4.15 at x'_on


@kernel_jit
def turn_off_velocity(par, drag, mass):
    """The turn-off velocity: the job's constant, or (adaptive) the one that puts the coast apex at
    x_min for the drag ``drag`` [m/s^2] (and the thrust arc's apex at x_max)."""
    if par[P_ADAPTIVE] == 0.0 or drag <= 0.0:
        return par[P_XDOT_OFF]
    a_t = par[P_F_AT] / mass - drag
    return -math.sqrt(2.0 * (par[P_XMAX] - par[P_XMIN]) / (1.0 / a_t + 1.0 / drag))


@kernel_jit
def simulate_chunk(t, t_end, y, ctl, par, N, M, off, rec, ca, sw, sun, record, rec_out, cyc_out, lat_out, counts):
    """Advance the drag-free simulation from t to t_end (state ``y`` and controller ``ctl`` updated in
    place).  ``record``: write one row per step into ``rec_out``; every along-track firing writes a
    row of ``cyc_out`` and every lateral firing one of ``lat_out``; ``counts`` = rows written
    (steps, cycles, lateral).  Returns the time reached (t_end, or where the status stopped it)."""
    x = np.empty(6)
    ynew = np.empty(12)
    diag = np.empty(5)
    thr = np.zeros(3)
    tol = 1e-9
    while t < t_end - tol and ctl[C_STATUS] == STATUS_OK:
        relative_rtn(y, x)
        if math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2) >= par[P_WALL]:
            ctl[C_STATUS] = STATUS_WALL
            break
        mass = ctl[C_MASS]
        # ---- along-track switches
        if ctl[C_SIGN_AT] != 0.0 and t >= ctl[C_T_OFF] - tol:
            dt = t - ctl[C_T_START]
            fuel = par[P_MDOT_AT] * dt
            ctl[C_MASS] -= fuel
            ctl[C_FUEL] += fuel
            ctl[C_THRUST_TIME] += dt
            if ctl[C_SIGN_AT] > 0.0:
                k = int(counts[1])
                if k < cyc_out.shape[0]:
                    cyc_out[k, 0] = ctl[C_T_START]
                    cyc_out[k, 1] = ctl[C_T_COAST]
                    cyc_out[k, 2] = dt
                    cyc_out[k, 3] = ctl[C_D]
                    cyc_out[k, 4] = ctl[C_XD_ON]
                    cyc_out[k, 5] = ctl[C_XD_ON_MEAS]
                    cyc_out[k, 6] = ctl[C_XD_OFF_CMD]
                    cyc_out[k, 7] = ctl[C_APEX]
                    cyc_out[k, 8] = ctl[C_X_ON_MEAS]
                    cyc_out[k, 9] = x[4]
                    counts[1] += 1
                else:
                    ctl[C_STATUS] = STATUS_BUFFER
                ctl[C_XD_OFF_PREV] = ctl[C_XD_OFF_CMD]
                ctl[C_APEX] = x[1]
            else:
                ctl[C_XD_OFF_PREV] = x[4]             # after a fore firing the coast restarts from rest
            ctl[C_T_CS] = t                           # a new coast arc begins (step 15 -> step 2)
            ctl[C_SIGN_AT] = 0.0
            ctl[C_PHASE] = PHASE_COAST
            ctl[C_NSTEP] = 0.0
            ctl[C_NSAMP] = 0.0
            ctl[C_HAVE] = 0.0
        mass = ctl[C_MASS]
        if ctl[C_PHASE] == PHASE_COAST and ctl[C_SIGN_AT] == 0.0:
            due = ctl[C_HAVE] != 0.0 and t >= ctl[C_T_ON] - tol
            if due or (x[1] >= par[P_XMAX] and x[4] > 0.0):
                # turn on (steps 10-13): drag estimate from the coast, thrust time
                xd_on = ctl[C_XD_ON] if due else x[4]
                t_coast = t - ctl[C_T_CS]
                if t_coast > 0.0 and xd_on > ctl[C_XD_OFF_PREV]:
                    ctl[C_D] = (xd_on - ctl[C_XD_OFF_PREV]) / t_coast             # eq. 4.20 (magnitude)
                ctl[C_XD_ON] = xd_on
                ctl[C_XD_ON_MEAS] = x[4]
                ctl[C_X_ON_MEAS] = x[1]
                ctl[C_T_COAST] = t_coast
                xd_off = turn_off_velocity(par, ctl[C_D], mass)
                ctl[C_XD_OFF_CMD] = xd_off
                a_t = par[P_F_AT] / mass - ctl[C_D]
                ctl[C_T_START] = t
                on_time = (xd_on - xd_off) / a_t if a_t > 0.0 else MAX_ON_TIME      # eq. 4.21
                ctl[C_T_OFF] = t + min(on_time, MAX_ON_TIME)
                ctl[C_SIGN_AT] = 1.0
                ctl[C_PHASE] = PHASE_THRUST
                ctl[C_FIRINGS] += 1.0
            elif x[1] <= par[P_X_AFT] and x[4] < 0.0:
                # the aft deadband: the fore thrusters stop the ball
                ctl[C_T_START] = t
                ctl[C_T_OFF] = t + (-x[4]) / (par[P_F_AT] / mass + max(ctl[C_D], 0.0))
                ctl[C_SIGN_AT] = -1.0
                ctl[C_FIRINGS_FORE] += 1.0
        # ---- radial (axis 0) and cross-track (axis 2) deadbands
        for ax in (0, 2):
            sign = C_SIGN_R if ax == 0 else C_SIGN_N
            tc = C_T_OFF_R if ax == 0 else C_T_OFF_N
            if ctl[sign] != 0.0 and t >= ctl[tc] - tol:
                ctl[sign] = 0.0                                   # the firing's fuel was counted at its start
            if ctl[sign] == 0.0 and abs(x[ax]) >= par[P_LAT_DB] and x[ax] * x[3 + ax] > 0.0:
                a_l = par[P_F_LAT] / mass
                side = 1.0 if x[ax] > 0.0 else -1.0
                ce = C_LAT_END_R if ax == 0 else C_LAT_END_N
                cs = C_LAT_SIDE_R if ax == 0 else C_LAT_SIDE_N
                cv = C_LAT_V_R if ax == 0 else C_LAT_V_N
                v_in = abs(x[ax]) / par[P_LAT_RETURN]
                if ctl[cs] == side and t > ctl[ce]:
                    # the disturbance turned the last inward speed into this outward one: aim the apex
                    # half a deadband beyond the centre
                    a_dist = (ctl[cv] + abs(x[3 + ax])) / (t - ctl[ce])
                    v_in = min(math.sqrt(2.0 * a_dist * (abs(x[ax]) + 0.5 * par[P_LAT_DB])), 1e-3)
                dur = (abs(x[3 + ax]) + v_in) / a_l
                ctl[sign] = side                                   # eps'' = -f: push the satellite towards the ball
                ctl[tc] = t + dur
                ctl[ce] = t + dur
                ctl[cs] = side
                ctl[cv] = v_in
                fuel = par[P_MDOT_LAT] * dur
                ctl[C_MASS] -= fuel
                ctl[C_FUEL] += fuel
                ctl[C_LAT_TIME] += dur
                if ax == 0:
                    ctl[C_FIRINGS_R] += 1.0
                else:
                    ctl[C_FIRINGS_N] += 1.0
                k = int(counts[2])
                if k < lat_out.shape[0]:
                    lat_out[k, 0] = t
                    lat_out[k, 1] = ax
                    lat_out[k, 2] = dur
                    lat_out[k, 3] = x[ax]
                    lat_out[k, 4] = x[3 + ax]
                    counts[2] += 1
                else:
                    ctl[C_STATUS] = STATUS_BUFFER
        mass = ctl[C_MASS]
        # ---- ball-centring attitude (held over the step)
        if par[P_BC] != 0.0:
            ctl[C_ALPHA] = -par[P_K1N] * x[0] - par[P_K2N] * x[3]
            ctl[C_BETA] = par[P_K1R] * x[2] + par[P_K2R] * x[5]
        else:
            ctl[C_ALPHA] = 0.0
            ctl[C_BETA] = 0.0
        thr[0] = ctl[C_SIGN_R] * par[P_F_LAT] / mass
        thr[1] = ctl[C_SIGN_AT] * par[P_F_AT] / mass
        thr[2] = ctl[C_SIGN_N] * par[P_F_LAT] / mass
        firing = ctl[C_SIGN_AT] != 0.0 or ctl[C_SIGN_R] != 0.0 or ctl[C_SIGN_N] != 0.0
        # ---- step size: reduced onto the next switch
        h = par[P_H_THRUST] if firing else par[P_H_COAST]
        t_ev = t_end
        if ctl[C_SIGN_AT] != 0.0:
            t_ev = min(t_ev, ctl[C_T_OFF])
        elif ctl[C_PHASE] == PHASE_COAST and ctl[C_HAVE] != 0.0:
            t_ev = min(t_ev, ctl[C_T_ON])
        if ctl[C_SIGN_R] != 0.0:
            t_ev = min(t_ev, ctl[C_T_OFF_R])
        if ctl[C_SIGN_N] != 0.0:
            t_ev = min(t_ev, ctl[C_T_OFF_N])
        if t_ev - t < h:
            h = t_ev - t
        if h < tol:
            h = tol
        relative_step(t, y, h, par, N, M, off, rec, ca, sw, sun, thr, ctl[C_ALPHA], ctl[C_BETA], mass, ynew, diag)
        if not math.isfinite(diag[3]):
            ctl[C_STATUS] = STATUS_DENSITY
            break
        if record:
            k = int(counts[0])
            if k >= rec_out.shape[0]:
                ctl[C_STATUS] = STATUS_BUFFER
                break
            rec_out[k, 0] = t
            for i in range(6):
                rec_out[k, 1 + i] = x[i]
            rec_out[k, 7] = ctl[C_ALPHA]
            rec_out[k, 8] = ctl[C_BETA]
            rec_out[k, 9] = ctl[C_SIGN_AT]
            rec_out[k, 10] = ctl[C_SIGN_R] + 2.0 * ctl[C_SIGN_N]
            for i in range(5):
                rec_out[k, 11 + i] = diag[i]
            rec_out[k, 16] = mass
            counts[0] += 1
        for i in range(12):
            y[i] = ynew[i]
        t = t + h
        # ---- coast sampling (steps 4-9)
        if ctl[C_PHASE] == PHASE_COAST and ctl[C_SIGN_AT] == 0.0:
            relative_rtn(y, x)
            if x[1] < ctl[C_APEX]:
                ctl[C_APEX] = x[1]
            ctl[C_NSTEP] += 1.0
            if int(ctl[C_NSTEP]) % int(par[P_SAMPLE]) == 0:
                ctl[C_ST], ctl[C_ST + 1] = ctl[C_ST + 1], ctl[C_ST + 2]
                ctl[C_SX], ctl[C_SX + 1] = ctl[C_SX + 1], ctl[C_SX + 2]
                ctl[C_ST + 2] = t - ctl[C_T_CS]
                ctl[C_SX + 2] = x[1]
                ctl[C_NSAMP] += 1.0
                if ctl[C_NSAMP] >= 3.0:
                    _predict_turn_on(ctl, par)
    return t
