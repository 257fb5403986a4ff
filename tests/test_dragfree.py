"""Drag-free control (seed 003, chapter 4): the compiled loop against its interpreted reference, the
direct relative integration against two absolute orbits, the controller against the physics it
relies on (momentum balance, thrust times, drag estimates, the adaptive apex), the attitude law,
the wall-contact stop, and od dragfree's refusals."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import edited_job

from od.apps.dragfree import dynamics as D
from od.apps.dragfree.job import DEFAULT_DRAGFREE, load_dragfree_job
from od.apps.dragfree.run import simulate_case as run_case, simulation
from od.apps.dragfree.simulation import G0, orbit_period
from od.apps.study import JobError
from od.cli import main

COL = {c: i for i, c in enumerate(D.REC_COLUMNS)}
CYC = {c: i for i, c in enumerate(D.CYCLE_COLUMNS)}


@pytest.fixture(scope="module")
def job():
    return load_dragfree_job()


def high_case(job, fuel=0, variant="constant"):
    return job.cases(variant)[fuel]


def test_default_job_is_the_study_setup(job):
    assert [c.key for c in job.cases()][:3] == ["high-95pct-constant", "high-50pct-constant", "high-5pct-constant"]
    c = high_case(job)
    assert c.physical.mass == 2664.0 and c.physical.xdot_off == pytest.approx(-0.308e-3)
    assert abs(c.physical.thrust_along / (G0 * c.physical.isp) - 0.0081633) < 1e-7           # eq. 4.25
    assert orbit_period(job.gm, job.r0, job.v0) == pytest.approx(5261.3, abs=0.5)


def test_compiled_loop_matches_its_interpreted_reference(job):
    """The same controller and dynamics, compiled and interpreted, over 40 s with several firings."""
    case = high_case(job)
    runs = []
    for compiled in (True, False):
        sim = simulation(job, case, 40.0, compiled=compiled)
        out = sim.run(40.0)
        runs.append((sim, out))
    (a, oa), (b, ob) = runs
    assert oa["cycles"].shape[0] >= 2 and oa["cycles"].shape == ob["cycles"].shape
    assert np.allclose(oa["cycles"], ob["cycles"], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(a.y[6:9] - b.y[6:9])) < 1e-12                 # the ball's position [m]
    assert np.max(np.abs(a.y[:3] - b.y[:3])) < 1e-6


def test_relative_motion_integrated_directly_matches_two_absolute_orbits(job):
    """Eq. 4.6 integrated directly against the difference of the proof mass's and the outer
    satellite's absolute orbits (both with drag and a fixed 16 N firing, tight DOP853), over 120 s."""
    case = high_case(job)
    sim = simulation(job, case, 200.0)
    par, inputs = sim.par, sim.inputs
    off, rec, ca = inputs.tables[:3]
    mass = case.physical.mass
    thr = np.array([0.0, case.physical.thrust_along / mass, 0.0])
    y = sim.y.copy()
    h = 0.5
    diag = np.empty(5)
    ynew = np.empty(12)
    for k in range(240):
        on = 20 <= k < 22                                     # one 1 s firing
        D.relative_step(k * h, y, h, par, 5, 5, off, rec, ca, inputs.weather, inputs.sun, thr if on else np.zeros(3),
                     0.0, 0.0, mass, ynew, diag)
        y[:] = ynew

    def absolute(t, z):
        out = np.empty(12)
        th = par[D.P_THETA0] + par[D.P_OMEGA] * t
        c, s = math.cos(th), math.sin(th)
        g, a = np.empty(3), np.empty(3)
        for j in (0, 6):
            D._gravity_gcrf(z[j:j + 3], c, s, par, 5, 5, off, rec, ca, g, a)
            out[j:j + 3] = z[j + 3:j + 6]
            out[j + 3:j + 6] = g
        r, v = z[6:9], z[9:12]
        rho, _ = D.density_at(t, r, par, inputs.weather, inputs.sun, np.empty(3))
        vr = v - np.cross([0.0, 0.0, par[D.P_OMEGA]], r)
        out[9:12] += -0.5 * par[D.P_CDA] / mass * rho * np.linalg.norm(vr) * vr
        if 10.0 <= t < 11.0:
            t_hat = np.cross(np.cross(r, v), r)
            out[9:12] += thr[1] * t_hat / np.linalg.norm(t_hat)
        return out

    z0 = np.concatenate([sim.y[:6], sim.y[:3] - sim.y[6:9], sim.y[3:6] - sim.y[9:12]])
    sol = None
    z = z0
    for a_, b_ in ((0.0, 10.0), (10.0, 11.0), (11.0, 120.0)):            # stop at the firing's switches
        sol = solve_ivp(absolute, (a_, b_), z, method="DOP853", rtol=1e-13, atol=1e-12)
        z = sol.y[:, -1]
    eps_abs = z[0:3] - z[6:9]
    assert np.linalg.norm(y[6:9] - eps_abs) < 2e-7                      # m, against a ~1 mm excursion
    assert np.linalg.norm(y[6:9] - sim.y[6:9]) > 1e-4                   # the firing moved the ball


@pytest.fixture(scope="module")
def high95(job):
    case = replace(high_case(job), orbits=0.25)
    return run_case(job, case)


def test_thrust_balances_the_drag_impulse(job, high95):
    """Over a quarter orbit the along-track thrust impulse equals the drag impulse (momentum balance),
    and the fuel is the 16 N thrusters' rate times their on-time."""
    r = high95
    st, cy = r["steps"], r["cycles"]
    f = r["results"]
    m = f["mass_kg"]
    dt = np.diff(st[:, 0])
    drag_impulse = -np.sum(st[:-1, COL["drag_t"]] * dt)                 # m/s over the span
    thrust_impulse = np.sum(cy[:, CYC["thrust_time"]]) * job.physical.thrust_along / m
    # the ball's along-track velocity at both ends differs by at most one limit cycle's swing
    assert abs(thrust_impulse - drag_impulse) < 2 * 0.31e-3 + 0.01 * drag_impulse
    assert f["totals"]["fuel_kg"] == pytest.approx(f["totals"]["thrust_time_s"] * 0.0081633, rel=1e-5)
    assert f["totals"]["mass_kg"] == pytest.approx(m - f["totals"]["fuel_kg"], rel=1e-12)


def test_firings_follow_the_limit_cycle(job, high95):
    """Thrust time (x'_on - x'_off) / (F/m - D) near 2 |x'_off| m / F (Table 4.6: 104-105 ms), drag
    estimates (eq. 4.20) within a few per cent of the drag the coasts saw, the ball inside the
    deadband, no lateral firings with the attitude law on."""
    r = high95
    st, cy = r["steps"], r["cycles"]
    thrust = cy[1:, CYC["thrust_time"]]
    assert np.all((thrust > 0.100) & (thrust < 0.107))
    # the coast's mean drag from the records, against the controller's estimate at its end
    errs = []
    for k in range(2, cy.shape[0]):
        t_on, t_coast = cy[k, CYC["t_on"]], cy[k, CYC["t_coast"]]
        sel = (st[:, 0] >= t_on - t_coast) & (st[:, 0] < t_on) & (st[:, COL["thrust"]] == 0)
        errs.append(cy[k, CYC["drag_estimate"]] / -np.mean(st[sel, COL["drag_t"]]) - 1.0)
    assert np.max(np.abs(errs)) < 0.05
    assert st[:, COL["x_t"]].max() < job.physical.x_max + 2e-6
    assert st[:, COL["x_t"]].min() > job.physical.x_aft
    f = r["results"]
    assert f["radial_firings"] == 0 and f["cross_firings"] == 0
    assert max(abs(v) for v in f["x_n_mm"]) < 1.0 and max(abs(v) for v in f["x_r_mm"]) < 1.0


def test_adaptive_switch_puts_the_coast_apex_at_x_min(job):
    r = run_case(job, replace(high_case(job, variant="adaptive"), orbits=0.2))
    apex = r["cycles"][3:, CYC["coast_apex"]]
    assert abs(np.median(apex) - job.physical.x_min) < 0.03e-3
    assert abs(r["results"]["mean_x_t_mm"]) < 0.1                     # the mean excursion near zero


def test_attitude_law_off_fires_the_lateral_thrusters(job):
    r = run_case(job, replace(job.law_off_case(), orbits=0.1))
    f = r["results"]
    assert f["radial_firings"] + f["cross_firings"] > 0
    assert max(abs(v) for v in f["x_n_mm"]) < 1.2                      # held at the +-1 mm deadband
    on = run_case(job, replace(high_case(job, 1), orbits=0.1))["results"]
    assert on["radial_firings"] + on["cross_firings"] == 0


def small_job(tmp_path, **edits):
    text = DEFAULT_DRAGFREE.read_text()
    text = text.replace("orbits = 1.0                     # revolutions", "orbits = 0.04                    # revolutions")
    text = text.replace("figure_orbits = 2.0", "figure_orbits = 0.04")
    text = text.replace("[adaptive]\nenabled = true", "[adaptive]\nenabled = false")
    text = text.replace("[law_off]\nenabled = true", "[law_off]\nenabled = false")
    return edited_job(tmp_path / "df.toml", text, edits)


def test_od_dragfree_writes_its_report(tmp_path):
    job = small_job(tmp_path, **{'levels = ["95%", "50%", "5%"]': 'levels = ["95%"]',
                                 "mass = [2664.0, 2034.0, 1404.0]": "mass = [2664.0]",
                                 "xdot_off_mm_s = [-0.308, -0.352, -0.437]": "xdot_off_mm_s = [-0.308]",
                                 "xdot_off_mm_s = [-0.240, -0.274, -0.330]": "xdot_off_mm_s = [-0.240]"})
    assert main(["dragfree", str(job), "-o", str(tmp_path / "runs"), "-q"]) == 0
    run = tmp_path / "runs" / "dragfree"
    text = (run / "report.md").read_text()
    assert "Table 4.6" in text and "Table 4.7" in text and "Table 4.8" in text
    for png in ("along_excursions_high.png", "along_phase_plane_low.png", "density_latitude.png", "attitude_law.png"):
        assert (run / png).stat().st_size > 5000
    assert (run / "cases" / "high-95pct-constant.npz").exists()


def test_wall_contact_stops_the_case_with_a_report(tmp_path, capsys, job):
    """Thrusters too weak for the drag: the ball drifts forward to the wall; the case stops and says
    when and why."""
    case = replace(high_case(job), orbits=0.1)
    case.physical = replace(case.physical, thrust_along=0.05)
    r = run_case(job, case)
    f = r["results"]
    assert f["status"] == D.STATUS_WALL
    assert "touched the cavity wall" in f["message"] and "along-track" in f["message"] and "t = " in f["message"]
    assert r["steps"][-1, 0] < 0.1 * f["revolution_s"]
    path = small_job(tmp_path, **{"thrust_along = 16.0": "thrust_along = 0.05",
                                  "figure_orbits = 0.04": "figure_orbits = 0.1", "orbits = 0.04 ": "orbits = 0.1 ",
                                  'levels = ["95%", "50%", "5%"]': 'levels = ["95%"]',
                                  "mass = [2664.0, 2034.0, 1404.0]": "mass = [2664.0]",
                                  "xdot_off_mm_s = [-0.308, -0.352, -0.437]": "xdot_off_mm_s = [-0.308]",
                                  "xdot_off_mm_s = [-0.240, -0.274, -0.330]": "xdot_off_mm_s = [-0.240]"})
    assert main(["dragfree", str(path), "-o", str(tmp_path / "runs"), "-q"]) == 1
    err = capsys.readouterr().err
    assert "touched the cavity wall" in err and "Traceback" not in err


@pytest.mark.parametrize("change, key", [
    ({"x_max_mm = 1.0 ": "x_max_mm = 0.0 "}, "control.x_max_mm"),
    ({"x_min_mm = -0.5 ": "x_min_mm = 0.2 "}, "control.x_min_mm"),
    ({"x_max_mm = 1.0 ": "x_max_mm = 0.4 "}, "control.x_max_mm"),
    ({"isp = 200.0 ": "isp = -200.0 "}, "satellite.isp"),
    ({"mass = [2664.0, 2034.0, 1404.0]": "mass = [2664.0, -2034.0, 1404.0]"}, "fuel.mass"),
    ({"xdot_off_mm_s = [-0.308, -0.352, -0.437]": "xdot_off_mm_s = [0.308, -0.352, -0.437]"}, "xdot_off_mm_s"),
    ({"step_coast = 0.5 ": "step_coast = 3.0 "}, "control.step_coast"),
    ({"gains = [3.0, 200.0, 100.0, 3000.0]": "gains = [3.0, 200.0]"}, "control.gains"),
    ({"wall_mm = 10.0 ": "wall_mmm = 10.0 "}, "control.wall_mmm"),
    ({"v = [0.001, 0.001, 7808.03729]": "v = [0.001, 0.001, 7.80803729]"}, "orbit.v"),
    ({'levels = ["95%", "50%", "5%"]': 'levels = ["95%", "95%", "5%"]'}, "fuel.levels"),
    ({'levels = ["95%", "50%", "5%"]': 'levels = ["95%", "50/%", "5%"]'}, "fuel.levels"),
])
def test_bad_job_keys_are_named(tmp_path, capsys, change, key):
    path = small_job(tmp_path, **change)
    with pytest.raises(JobError, match=key.replace(".", r"\.")):
        load_dragfree_job(path)
    assert main(["dragfree", str(path), "-o", str(tmp_path / "runs"), "-q"]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").iterdir())


def test_weather_and_sun_tables_are_read_at_the_right_rows():
    sw = np.array([[0.0, 100.0, 90.0, 1.0], [10800.0, 110.0, 91.0, 2.0], [21600.0, 120.0, 92.0, 3.0]])
    assert D._lookup_weather(sw, -5.0)[0] == 100.0
    assert D._lookup_weather(sw, 10799.0)[0] == 100.0 and D._lookup_weather(sw, 10800.0)[0] == 110.0
    assert D._lookup_weather(sw, 1e9)[2] == 3.0
    sun = np.array([[0.0, 1.0, 0.0, 0.0], [86400.0, 0.0, 1.0, 0.0]])
    out = np.empty(3)
    D._sun_direction(sun, 43200.0, out)
    assert np.allclose(out, [0.5, 0.5, 0.0])
    D._sun_direction(sun, 2e5, out)
    assert np.allclose(out, [0.0, 1.0, 0.0])
    D._sun_direction(sun[:1], 2e5, out)
    assert np.allclose(out, [1.0, 0.0, 0.0])


def test_mission_segments_carry_the_state_and_the_fuel():
    """The direct mission in segments: the fuel of the segments adds up, the mass falls by it, the
    turn-off velocity follows Table 4.4 by mass, and the cycle continues across segment joins."""
    from od.apps.dragfree.run import run_mission
    job = load_dragfree_job(overrides={"mission.revolutions": 0.12, "mission.segment_days": 0.002})
    act = job.activities[0]
    m = run_mission(job, act)
    seg = np.array(m["segments"])
    assert seg.shape[0] >= 3 and m["status"] == D.STATUS_OK
    assert np.sum(seg[:, 3]) == pytest.approx(m["fuel_kg"], rel=1e-12)
    assert m["final_mass_kg"] == pytest.approx(job.mission["start_mass"] - m["fuel_kg"], rel=1e-12)
    assert seg[0, 9] == pytest.approx(job.turn_off_schedule(act, job.mission["start_mass"]))
    assert job.turn_off_schedule(act, 2034.0) == pytest.approx(-0.352e-3)
    # the fuel rate matches the one-orbit case's
    one = run_case(job, replace(high_case(job), orbits=0.12))["results"]["totals"]["fuel_kg"]
    assert m["fuel_kg"] == pytest.approx(one, rel=0.02)
