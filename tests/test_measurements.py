"""Measurement models, the tracking simulator and the measurement container."""
import re

import numpy as np
import pytest

from conftest import EPOCH, GM, grace_like_model
from measurements.container import FLAG_OUTLIER, Measurements, MeasurementError
from measurements.gps import almanac_constellation, light_time, read_sp3, read_yuma, write_sp3
from measurements.geometry import (gps_code, gps_range, integrated_doppler, isl_instantaneous, kband_range,
                                 navigation_solution, slr_range)
from measurements.simulator import simulate, tracking_config
from measurements.slr import load_stations, marini_murray, station
from models.constants import C_LIGHT
from models.elements import kepler_to_cartesian
from models.propagation import Propagator

DAY = 86400.0


@pytest.fixture(scope="module")
def leo():
    model = grace_like_model(degree=30, burns=False, empirical=False, estimate=False)
    x0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
    traj = Propagator(model).propagate(x0, DAY)
    return model, traj


@pytest.fixture(scope="module")
def gps(leo):
    return almanac_constellation(leo[0].rotation)


class Shifted:
    """A trajectory perturbed linearly about time t_ref: x(t) + [dr + dv (t - t_ref), dv]."""

    def __init__(self, traj, dx, t_ref):
        self.traj, self.dx, self.t_ref, self.span = traj, np.asarray(dx, float), t_ref, traj.span

    def state(self, t):
        x = self.traj.state(t).copy()
        t = np.asarray(t, float)
        dt = (t - self.t_ref)[..., None] if x.ndim == 2 else t - self.t_ref
        x[..., :3] += self.dx[:3] + self.dx[3:] * dt
        x[..., 3:] += self.dx[3:]
        return x


def test_light_time_equals_distance_over_c(leo, gps):
    _, traj = leo
    t = np.array([1000.0, 5000.0])
    idx = np.array([0, 5])
    g = gps_range(traj, gps, t, idx)
    r_rx = traj.state(t)[:, :3]
    r_tx = gps.positions(idx, t - g["tau"])
    assert np.allclose(np.linalg.norm(r_tx - r_rx, axis=1), C_LIGHT * g["tau"], rtol=0, atol=1e-6)
    assert g["residual"] < 1e-6 and g["iterations"] <= 5


def test_sagnac_term_has_the_right_size(leo, gps):
    """Inertial light-time range = Earth-fixed range (transmitter at its transmit-time ECEF position,
    receiver at receive-time ECEF) + omega/c (x_tx y_rx - y_tx x_rx) (the Sagnac term)."""
    model, traj = leo
    rot = model.rotation
    t = np.array([2000.0])
    terms = []
    for k in range(len(gps.prns)):
        g = gps_range(traj, gps, t, np.array([k]))
        if g["elevation"][0] < 0:
            continue
        r_rx_e = rot.matrix(t[0]) @ traj.state(t)[0, :3]
        t_tx = t[0] - g["tau"][0]
        r_tx_e = rot.matrix(t_tx) @ gps.positions(np.array([k]), np.array([t_tx]))[0]
        sagnac = rot.omega / C_LIGHT * (r_tx_e[0] * r_rx_e[1] - r_tx_e[1] * r_rx_e[0])
        assert abs(g["rho"][0] - (np.linalg.norm(r_tx_e - r_rx_e) + sagnac)) < 5e-3
        assert abs(sagnac) < 50.0                   # omega/c |r_tx x r_rx| < 45 m for GPS-LEO
        terms.append(abs(sagnac))
    # and it matters: an Earth-fixed computation without it is metres off for most links
    assert max(terms) > 5.0


def test_gps_visibility_zenith_antenna(leo, gps):
    _, traj = leo
    counts = []
    for t in np.arange(0.0, DAY, 600.0):
        g = gps_range(traj, gps, np.full(len(gps.prns), t), np.arange(len(gps.prns)))
        counts.append(np.sum(g["elevation"] > 0))
    assert 8 <= np.mean(counts) <= 12 and min(counts) >= 6


def test_slr_passes_per_day(leo):
    model, traj = leo
    meas, rep = simulate({"S": traj}, model.rotation, {"gps": {"enabled": False}}, seed=2)
    slr = meas.select(kind="slr_range")
    passes = np.unique(slr.arc)
    lengths = np.array([np.ptp(slr.t[slr.arc == p]) for p in passes]) / 60.0
    assert 15 <= passes.size <= 60                         # 10 stations, ~2-5 passes each
    assert lengths.max() < 12.0 and np.median(lengths) > 2.0
    el = slr_range(traj, station("7090"), model.rotation, slr.select(other="7090").t)["elevation"]
    assert np.degrees(el.min()) >= 9.9


def test_marini_murray_zenith_delay():
    # ~2.4 m at zenith for a sea-level site at 532 nm, growing roughly as 1/sin(E)
    z = marini_murray(np.pi / 2, 0.8, 0.0)
    assert 2.2 < z < 2.6
    ratio = marini_murray(np.radians(20.0), 0.8, 0.0) / z
    assert 0.95 / np.sin(np.radians(20.0)) < ratio < 1.05 / np.sin(np.radians(20.0))


def test_gps_partials_against_differences(leo, gps):
    _, traj = leo
    t = np.array([3000.0, 3000.0])
    idx = np.array([0, 7])
    _, H, dclk = gps_code(traj, gps, t, idx, 0.0)
    assert np.all(dclk == 1.0)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1.0 if k < 3 else 1e-3
        vp = gps_code(Shifted(traj, d, 3000.0), gps, t, idx, 0.0)[0]
        vm = gps_code(Shifted(traj, -d, 3000.0), gps, t, idx, 0.0)[0]
        assert np.allclose(H[:, k], (vp - vm) / (2 * d[k]), rtol=0, atol=1e-6)


def test_slr_partials_against_differences(leo):
    model, traj = leo
    st = station("7839")
    sim, _ = simulate({"S": traj}, model.rotation, {"gps": {"enabled": False}, "slr": {"stations": ["7839"]}}, seed=1)
    t = sim.t[:2]
    out = slr_range(traj, st, model.rotation, t)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1.0 if k < 3 else 1e-2
        num = np.array([(slr_range(Shifted(traj, d, ti), st, model.rotation, np.array([ti]))["value"]
                         - slr_range(Shifted(traj, -d, ti), st, model.rotation, np.array([ti]))["value"])[0] / (2 * d[k])
                        for ti in t])
        assert np.allclose(out["H"][:, k], num, rtol=0, atol=2e-7)


def test_isl_partials_against_differences(leo):
    model, traj = leo
    other = Propagator(grace_like_model(degree=30, burns=False, empirical=False, estimate=False)).propagate(
        kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.068], GM), 7200.0)
    t = np.array([1000.0, 4000.0])
    inst = isl_instantaneous(traj, other, t)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1.0 if k < 3 else 1e-3
        p = isl_instantaneous(Shifted(traj, d, t[0]), other, t[:1])
        m = isl_instantaneous(Shifted(traj, -d, t[0]), other, t[:1])
        assert np.allclose(inst["H_range"][0][0, k], (p["range"] - m["range"]) / (2 * d[k]), atol=1e-7)
        assert np.allclose(inst["H_rate"][0][0, k], (p["range_rate"] - m["range_rate"]) / (2 * d[k]), atol=1e-9)
    # K-band and one-way Doppler: a constant position offset of A
    _, Hk, _ = kband_range(traj, other, t)
    od = integrated_doppler(traj, other, t)
    for k in range(3):
        d = np.zeros(6)
        d[k] = 1.0
        kp = kband_range(Shifted(traj, d, 0.0), other, t)[0]
        km = kband_range(Shifted(traj, -d, 0.0), other, t)[0]
        assert np.allclose(Hk[0][:, k], (kp - km) / 2.0, atol=1e-8)
        op = integrated_doppler(Shifted(traj, d, 0.0), other, t)["rate"]
        om = integrated_doppler(Shifted(traj, -d, 0.0), other, t)["rate"]
        assert np.allclose(od["H"][0][0][:, k] + od["H"][0][1][:, k], (op - om) / 2.0, atol=1e-8)


def test_navigation_solution_partials(leo):
    model, traj = leo
    v, H = navigation_solution(traj, model.rotation, np.array([100.0]), with_velocity=True)
    for k in range(6):
        d = np.zeros(6)
        d[k] = 1.0 if k < 3 else 1e-3
        vp = navigation_solution(Shifted(traj, d, 100.0), model.rotation, np.array([100.0]), True)[0]
        vm = navigation_solution(Shifted(traj, -d, 100.0), model.rotation, np.array([100.0]), True)[0]
        assert np.allclose(H[0][:, k], (vp - vm)[0] / (2 * d[k]), atol=1e-8)


def test_noise_statistics_and_no_unasked_outliers(leo):
    model, traj = leo
    cfg = {"gps": {"sigma_code": 0.4, "sigma_phase": 0.007}, "slr": {"sigma": 0.01}}
    noisy, _ = simulate({"S": traj}, model.rotation, cfg, seed=11)
    clean, _ = simulate({"S": traj}, model.rotation, {"gps": {"sigma_code": 1e-9, "sigma_phase": 1e-9},
                                                      "slr": {"sigma": 1e-9}}, seed=11)
    assert len(noisy) == len(clean)
    for kind, sig in (("gps_code", 0.4), ("gps_phase", 0.007), ("slr_range", 0.01)):
        a, b = noisy.select(kind=kind), clean.select(kind=kind)
        res = a.value - b.value
        n = res.size
        assert abs(np.std(res) / sig - 1) < 4 / np.sqrt(2 * n), kind       # 4-sigma sampling band
        assert abs(np.mean(res)) < 4 * sig / np.sqrt(n)
        assert np.max(np.abs(res)) < 6 * sig and not np.any(a.flag & FLAG_OUTLIER)


def test_outliers_gaps_and_slips_are_applied_and_counted(leo):
    model, traj = leo
    cfg = {"gaps": [[36000.0, 75600.0]], "gps": {"outlier_fraction_code": 0.01, "slip_probability": 0.002}}
    m, rep = simulate({"S": traj}, model.rotation, cfg, seed=5)
    assert not np.any((m.t >= 36000.0) & (m.t < 75600.0))                      # the 11-hour gap
    assert rep.dropped["gps S: in data gaps"] == 1320
    code = m.select(kind="gps_code")
    out = (code.flag & FLAG_OUTLIER) > 0
    assert abs(out.mean() - 0.01) < 0.004 and rep.corrupted["gps S: code outliers"] == out.sum()
    assert rep.corrupted["gps S: cycle slips"] > 0
    phase = m.select(kind="gps_phase")
    assert rep.counts["gps S: phase arcs"] == np.unique(phase.arc).size


def test_same_seed_same_bytes(leo, tmp_path):
    model, traj = leo
    cfg = {"gps": {"outlier_fraction_code": 0.01, "slip_probability": 1e-3}, "span": [0.0, 7200.0]}
    a, _ = simulate({"S": traj}, model.rotation, cfg, seed=9)
    b, _ = simulate({"S": traj}, model.rotation, cfg, seed=9)
    a.to_csv(tmp_path / "a.csv")
    b.to_csv(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    c, _ = simulate({"S": traj}, model.rotation, cfg, seed=10)
    assert not np.array_equal(a.value, c.value)


def test_container_round_trips(leo, tmp_path):
    model, traj = leo
    m, _ = simulate({"S": traj}, model.rotation, {"span": [0.0, 10800.0]}, seed=4)
    m.to_csv(tmp_path / "m.csv")
    assert Measurements.from_csv(tmp_path / "m.csv") == m
    m.to_parquet(tmp_path / "m.parquet")
    assert Measurements.from_parquet(tmp_path / "m.parquet") == m
    slr = m.select(kind="slr_range")
    slr.to_tdm(tmp_path / "m.tdm")
    back = Measurements.from_tdm(tmp_path / "m.tdm", m.epoch, sigma=0.01).sorted()
    slr = slr.sorted()                     # a TDM groups by station; compare in time order
    assert np.allclose(back.value, slr.value, rtol=0, atol=1e-9) and np.allclose(back.t, slr.t, atol=1e-6)
    assert list(back.other) == list(slr.other)


def test_sp3_round_trip(leo, gps, tmp_path):
    model, _ = leo
    t = np.arange(0.0, 6 * 3600.0 + 1, 900.0)
    write_sp3(tmp_path / "g.sp3", gps, t, model.rotation.epoch)
    sp3 = read_sp3(tmp_path / "g.sp3", model.rotation)
    assert sp3.prns == gps.prns
    tq = np.array([4000.0, 10000.0])
    idx = np.array([3, 3])
    assert np.abs(sp3.positions(idx, tq) - gps.positions(idx, tq)).max() < 0.05   # 10-point Lagrange at 15 min


@pytest.mark.parametrize("text, message", [
    ("t,kind,value,sigma,sat,other,arc\n", "missing columns ['flag']"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,abc,0.4,S,G01,-1,0\n", "column 'value' is not numeric"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_cod,1.0,0.4,S,G01,-1,0\n", "unknown measurement kind"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,nan,0.4,S,G01,-1,0\n", "bad.csv:3: column 'value' is not finite"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,0.0,S,G01,-1,0\n", "bad.csv:3: sigma must be positive"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,nan,S,G01,-1,0\n", "bad.csv:3: sigma must be positive"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,-0.4,S,G01,-1,0\n", "bad.csv:3: sigma must be positive"),
    ("t,kind,value,sigma,sat,other,arc,flag\ninf,gps_code,1.0,0.4,S,G01,-1,0\n", "bad.csv:3: column 't' is not finite"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,0.4,S,G01,-1,0\n1.0,gps_code,2.0,0.4,S,G01,-1,0\n",
     "bad.csv:4: duplicates line 3"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,0.4,S,G01,-1,0\n", "no '# end: N rows' line"),
    ("t,kind,value,sigma,sat,other,arc,flag\n1.0,gps_code,1.0,0.4,S,G01,-1,0\n# end: 2 rows\n", "end line says 2"),
])
def test_bad_measurement_files(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text("# odkit measurements; epoch 2004-09-29T00:00:32.000000000 TAI; t = seconds\n" + text)
    with pytest.raises(MeasurementError, match=re.escape(message)):
        Measurements.from_csv(p)


def test_bad_ids_and_epochs(leo, gps):
    model, traj = leo
    with pytest.raises(KeyError, match="unknown SLR station '9999'"):
        station("9999")
    with pytest.raises(ValueError, match="unknown GPS satellite 'G29'"):
        gps.index("G29")
    with pytest.raises(MeasurementError, match="unknown station '1234'"):
        simulate({"S": traj}, model.rotation, {"slr": {"stations": ["1234"]}})
    with pytest.raises(MeasurementError, match="unknown key 'tracking.gps.sigma'"):
        tracking_config({"gps": {"sigma": 1.0}})
    with pytest.raises(ValueError, match="outside the trajectory span"):
        gps_range(traj, gps, np.array([DAY + 100.0]), np.array([0]))
    with pytest.raises(MeasurementError, match="outside the trajectories' span"):
        simulate({"S": traj}, model.rotation, {"span": [0.0, 2 * DAY]})


def test_navigation_fixes_simulation(leo):
    model, traj = leo
    cfg = {"gps": {"enabled": False}, "slr": {"enabled": False},
           "gps_nav": {"enabled": True, "rate": 60.0, "sigma_position": 2.0, "velocity": True, "sigma_velocity": 0.1}}
    m, rep = simulate({"S": traj}, model.rotation, cfg, seed=3)
    x = m.select(kind="nav_x")
    assert len(x) == 1441 and set(m.kind) == {"nav_x", "nav_y", "nav_z", "nav_vx", "nav_vy", "nav_vz"}
    truth, _ = navigation_solution(traj, model.rotation, x.t, True)
    res = x.value - truth[:, 0]
    assert abs(np.std(res) / 2.0 - 1) < 4 / np.sqrt(2 * res.size)
    vres = m.select(kind="nav_vz").value - truth[:, 5]
    assert abs(np.std(vres) / 0.1 - 1) < 4 / np.sqrt(2 * vres.size)


def test_light_time_accepts_a_sub_millimetre_limit_cycle_and_refuses_a_divergence():
    """A transmit time on the boundary of two integration steps whose dense outputs differ by 0.4 mm
    flips between them: accepted (the range within that 0.4 mm).  An iteration that runs away still
    raises, naming the link."""
    import pytest

    from measurements.gps import LightTimeError, light_time
    from models.constants import C_LIGHT
    d, t_rx = 7.0e6, np.array([335031.0])
    t0 = t_rx[0] - (d + 2e-4) / C_LIGHT

    def stepped(t):
        x = np.where(t < t0, d, d + 4e-4)
        return np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)
    rho, tau, *_ = light_time(np.zeros((1, 3)), t_rx, stepped)
    assert abs(rho[0] - d) < 5e-4

    def runaway(t):
        x = d + 2e9 * (t_rx[0] - t) ** 0.5 * 1e3
        return np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=-1)
    with pytest.raises(LightTimeError, match="link 0"):
        light_time(np.zeros((1, 3)), t_rx, runaway)
