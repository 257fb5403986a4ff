"""GNSS observation models, preprocessing and kinematic positioning: identities, a simulated
receiver, and the real GRACE-B day against CODE's reduced-dynamic orbit."""
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from measurements.antex import read_antex
from measurements.gnss import (LAMBDA1, LAMBDA_WL, Transmitters, combinations, receiver_axes, relativistic_clock,
                               shapiro, wind_up, yaw_steering_axes)
from measurements.gnss_preprocess import find_arcs, smoothed_code
from measurements.gps import read_sp3
from measurements.rinex import read_rinex_obs
from models.constants import C_LIGHT, GM_EARTH_IERS
from models.elements import kepler_to_cartesian, solve_kepler
from models.ephemeris import make_ephemeris
from models.files import DATA_DIR
from models.frames import IAU2006Rotation
from od.estimation.kinematic import code_model, kinematic_positions

GRACE = DATA_DIR / "gps" / "grace-b-2010"


def test_relativistic_clock_is_the_kepler_term():
    """2 r.v / c = 2 sqrt(mu a) e sin E / c on a Kepler orbit (IS-GPS-200's F e sqrt(a) sin E)."""
    a, e = 26.56e6, 0.012
    for M in (0.3, 1.9, 4.4):
        x = kepler_to_cartesian([a, e, 0.96, 0.2, 0.4, M], GM_EARTH_IERS)
        E = float(solve_kepler(np.array([M]), np.array([e]))[0])
        want = 2.0 * np.sqrt(GM_EARTH_IERS * a) * e * np.sin(E) / C_LIGHT
        assert relativistic_clock(x[None, :3], x[None, 3:])[0] == pytest.approx(want, rel=1e-9)


def test_shapiro_gps_to_leo():
    """A GPS satellite at the zenith of a 480 km receiver: about 1.2 cm (twice GM/c^2 times the log)."""
    r_rx = np.array([[6.858e6, 0.0, 0.0]])
    r_tx = np.array([[26.56e6, 0.0, 0.0]])
    d = shapiro(r_tx, r_rx)[0]
    assert d == pytest.approx(2 * GM_EARTH_IERS / C_LIGHT ** 2 * np.log(2 * 26.56e6 / (2 * 6.858e6)), rel=1e-12)
    assert 0.010 < d < 0.014


def test_yaw_steering_frame():
    rng = np.random.default_rng(1)
    r = rng.normal(size=(20, 3)) * 2.6e7
    sun = rng.normal(size=(20, 3)) * 1.5e11
    ex, ey, ez = yaw_steering_axes(r, sun)
    for u, v in ((ex, ey), (ey, ez), (ez, ex)):
        assert np.allclose(np.einsum("ij,ij->i", u, v), 0.0, atol=1e-12)
    assert np.allclose(np.cross(ex, ey), ez, atol=1e-12)
    assert np.allclose(ez, -r / np.linalg.norm(r, axis=1)[:, None])
    assert np.all(np.einsum("ij,ij->i", ex, sun - r) > 0)       # x towards the Sun's side
    assert np.allclose(np.einsum("ij,ij->i", ey, sun - r), 0.0, atol=1e-3)


def test_wind_up_one_turn():
    """A receiver antenna turned once about the line of sight winds the phase by one cycle."""
    n = 73
    ang = np.linspace(0.0, 2 * np.pi, n)
    k = np.tile([0.0, 0.0, -1.0], (n, 1))                 # transmitter above, signal travelling down
    xt, yt = np.tile([1.0, 0.0, 0.0], (n, 1)), np.tile([0.0, -1.0, 0.0], (n, 1))   # boresight x * y down
    xr = np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)
    yr = np.stack([-np.sin(ang), np.cos(ang), 0 * ang], 1)
    w = wind_up(k, (xt, yt), (xr, yr))
    assert abs(w[-1] - w[0]) == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(np.diff(w)) < 0.1)                 # continuous


def test_combinations():
    """The ionosphere cancels in PC/LC; MW recovers the wide-lane ambiguity; GF sees the ionosphere."""
    f1, f2 = 1575.42e6, 1227.60e6
    rho, iono1 = 2.2e7, 3.1
    iono2 = iono1 * f1 ** 2 / f2 ** 2
    n1, n2 = 17, 4
    p1, p2 = rho + iono1, rho + iono2
    l1 = (rho - iono1) / LAMBDA1 + n1
    l2 = (rho - iono2) / (C_LIGHT / f2) + n2
    c = combinations(np.array([p1]), np.array([p2]), np.array([l1]), np.array([l2]))
    assert c["PC"][0] == pytest.approx(rho, abs=1e-6)
    assert c["MW"][0] == pytest.approx((n1 - n2) * LAMBDA_WL, abs=1e-6)
    assert c["GF"][0] == pytest.approx(-(iono1 - iono2) + n1 * LAMBDA1 - n2 * C_LIGHT / f2, abs=1e-6)


@pytest.fixture(scope="module")
def grace():
    obs = read_rinex_obs(GRACE / "GRCB2080.10D")
    rot = IAU2006Rotation(obs.epoch)
    sp3 = read_sp3([GRACE / f"COD1594{d}.EPH" for d in (1, 2, 3)], rot)
    tx = Transmitters(sp3, make_ephemeris("de421", obs.epoch).sun, read_antex(GRACE / "igs05.atx"), obs.epoch)
    rows = [line.split(",") for line in (GRACE / "grcb_truth.csv").read_text().split()]
    ref = CubicSpline(np.arange(len(rows)) * 10.0, np.array([[float(v) for v in r[2:5]] for r in rows]) * 1e3)
    return obs, rot, sp3, tx, ref


def _errors(k, rot, ref, n):
    ok = k.valid[:n]
    t = k.t[:n][ok]
    r_itrf = np.einsum("nij,nj->ni", np.stack([rot.matrix(x) for x in t]), k.r[:n][ok])
    return np.linalg.norm(r_itrf - ref(t), axis=1)


def test_simulated_receiver_recovered(grace):
    """Code simulated by the model itself from the reference orbit, with a clock and 30 cm noise:
    positions back to the noise times the geometry."""
    obs, rot, sp3, tx, ref = grace
    n = 90
    t = obs.t[:n]
    r_true = np.einsum("nji,nj->ni", np.stack([rot.matrix(x) for x in t]), ref(t))
    cols = np.array([sp3.index(s) for s in obs.sats])
    have = np.isfinite(obs.obs["P1"][:n])
    e, s = np.nonzero(have)
    clock = 1e-6 * np.sin(t / 300.0)
    model, _ = code_model(tx, cols[s], t[e] - clock[e], r_true[e])
    pc = np.full(have.shape, np.nan)
    pc[e, s] = model + C_LIGHT * clock[e] + np.random.default_rng(2).normal(0.0, 0.3, e.size)
    k = kinematic_positions(tx, pc, t, cols, sigma=0.3)
    err = np.linalg.norm(k.r[k.valid] - r_true[k.valid], axis=1)
    assert k.valid.sum() >= 0.95 * n
    assert np.sqrt(np.mean(err ** 2)) < 1.0 and np.median(err) < 0.7
    assert np.nanmax(np.abs(k.clock[k.valid] - clock[k.valid])) * C_LIGHT < 3.0


def test_grace_b_kinematic_against_reference(grace):
    """One hour of the real day: raw ionosphere-free code and phase-levelled code, against CODE's
    orbit (the receiver antenna 0.414 m to the zenith), and the satellite the data disown."""
    obs, rot, sp3, tx, ref = grace
    n = 360
    cols = [sp3.index(s) for s in obs.sats]
    arcs = find_arcs(obs)
    raw = kinematic_positions(tx, arcs.comb["PC"][:n], obs.t[:n], cols, sigma=1.0, antenna_body=(0, 0, -0.414))
    smooth = kinematic_positions(tx, smoothed_code(arcs)[:n], obs.t[:n], cols, sigma=0.1, antenna_body=(0, 0, -0.414))
    e_raw, e_smooth = _errors(raw, rot, ref, n), _errors(smooth, rot, ref, n)
    assert raw.valid.sum() > 0.95 * n and smooth.valid.sum() > 0.9 * n
    assert np.sqrt(np.mean(e_raw ** 2)) < 1.6
    assert np.sqrt(np.mean(e_smooth ** 2)) < 0.6
    assert np.nanmedian(raw.rms) < 0.5 and np.nanmedian(smooth.rms) < 0.15
    # each link weighted by 0.2 m / sin(elevation), weak epochs (formal 3D sigma over 2 m) left out:
    # the low links' multipath no longer bends the epochs, and the formal sigma tells the weak ones
    weighted = kinematic_positions(tx, arcs.comb["PC"][:n], obs.t[:n], cols, sigma=0.2, antenna_body=(0, 0, -0.414),
                                   elevation_weighting=True, max_sigma_3d=2.0)
    e_w = _errors(weighted, rot, ref, n)
    assert weighted.valid.sum() > 0.85 * n
    assert np.sqrt(np.mean(e_w ** 2)) < 0.8 * np.sqrt(np.mean(e_raw ** 2))
    assert np.nanmax(weighted.sigma_3d) <= 2.0


def test_arcs_find_an_inserted_slip(grace):
    obs = grace[0]
    arcs = find_arcs(obs)
    row = max(arcs.table, key=lambda r: r["epochs"])
    j, k = row["column"], (row["first"] + row["last"]) // 2
    obs.obs["L1"][k:, j] += 1.0                      # one L1 cycle from epoch k on
    try:
        slipped = find_arcs(obs)
    finally:
        obs.obs["L1"][k:, j] -= 1.0
    assert slipped.arc[k, j] != slipped.arc[k - 1, j]
    assert any(ev.get("sat") == row["sat"] and ev["epoch"] == k for ev in slipped.events)
    lc = arcs.comb["LC"]
    sel = arcs.arc[:, j] == arcs.arc[k, j]
    assert np.all(np.isfinite(lc[sel, j]))
