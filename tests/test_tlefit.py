"""SGP4 mean-element fitting against numerically integrated GRACE-like states."""
import numpy as np
import pytest

from conftest import EPOCH, GM, grace_like_model
from models.elements import kepler_to_cartesian
from models.propagation import Propagator
from models.tle import SGP4, TLE
from od.estimation.tlefit import FitError, fit_tle, fit_trajectory


@pytest.fixture(scope="module")
def pair():
    """Two GRACE-like satellites 220 km apart (same orbit and ballistic properties) for 1.5 days, 60x60."""
    out = []
    for M in (0.1, 0.1 - 0.032):
        model = grace_like_model(degree=60, burns=False, empirical=False, estimate=False)
        x0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, M], GM)
        out.append(Propagator(model).propagate(x0, 1.5 * 86400.0))
    return out


def test_fit_gives_a_valid_tle_and_a_few_hundred_metres_rms(pair):
    f = fit_trajectory(pair[0], EPOCH)
    assert f.converged
    l1, l2 = f.tle.lines()
    back = TLE.from_lines(l1, l2)
    assert abs(back.mean_motion - f.tle.mean_motion) < 1e-8
    assert f.rms_position_m < 350.0                   # 60x60 truth, drag, SRP, Sun/Moon; six orbits
    # SGP4 from the written TLE reproduces the fitted trajectory (TEME -> GCRF included)
    t = np.array([0.0, 3000.0, 6000.0])
    r, _ = SGP4(back).gcrf(EPOCH + t)
    assert np.linalg.norm(r[0] - pair[0].state(t)[:, :3], axis=1).max() < 1500.0
    assert 6860e3 < f.mean_sma_m < 6890e3 and f.mean_sma_sigma_m < 20.0


def test_bstar_free_fits_better_than_fixed(pair):
    free = fit_trajectory(pair[0], EPOCH, fit_bstar=True)
    fixed = fit_trajectory(pair[0], EPOCH, fit_bstar=False, bstar=0.0)
    assert fixed.tle.bstar == 0.0 and free.tle.bstar != 0.0
    assert free.rms_position_m < fixed.rms_position_m


def test_mean_sma_difference_scatter_below_half_a_metre(pair):
    """Fits started at eight times of a day: the mean semi-major-axis difference of the pair is smooth."""
    da = []
    for start in np.arange(0.0, 86400.0, 10800.0):
        a = fit_trajectory(pair[0], EPOCH, start=start).mean_sma_m
        b = fit_trajectory(pair[1], EPOCH, start=start).mean_sma_m
        da.append(a - b)
    da = np.array(da)
    assert np.std(da) < 0.5, da


def test_fit_to_another_epoch_and_from_samples(pair):
    t = np.arange(0.0, 34000.0, 600.0)
    f = fit_tle(t, pair[1].state(t), EPOCH, tle_epoch=t[10])
    assert abs((f.tle.epoch - (EPOCH + t[10]))) < 1e-3


def test_fit_failures_say_why(pair):
    t = np.arange(0.0, 1800.0, 600.0)
    with pytest.raises(FitError, match="at least 4 samples"):
        fit_tle(t, pair[0].state(t), EPOCH)
    t = np.arange(0.0, 34000.0, 600.0)
    x = pair[0].state(t)
    x[5, :3] *= 0.9                                  # inside the Earth
    with pytest.raises(FitError, match="below the Earth's surface"):
        fit_tle(t, x, EPOCH)
    with pytest.raises(FitError, match="coincide with a sample"):
        fit_tle(t, pair[0].state(t), EPOCH, tle_epoch=123.0)


def test_issue_case_rms_is_the_least_squares_minimum_and_within_orekits_figure():
    """500 km circular, i = 89 deg, 120x120 + Harris-Priester drag + SRP, six orbits at 10 min.

    Orekit's converters report the RMS over residual components (3D RMS / sqrt 3); held against
    its ~247 m, ours must be at most 250 m.  And no other SGP4 elements fit the samples better:
    a general-purpose least-squares solver started around our solution finds no lower cost.
    """
    from scipy.optimize import least_squares

    from models.atmosphere import HarrisPriester
    from models.ephemeris import make_ephemeris
    from models.forces import Drag, EarthGravity, ForceModel, SolarRadiationPressure, Spacecraft
    from models.frames import IAU2006Rotation, gcrf_to_teme
    from models.gravity import load_field
    from od.estimation import tlefit as T

    field = load_field("GGM05S", 120)
    sc = Spacecraft(450.0, 1.0, 1.0)
    model = ForceModel([EarthGravity(field), Drag(HarrisPriester(), sc, 2.3), SolarRadiationPressure(sc, 1.3)],
                       IAU2006Rotation(EPOCH), make_ephemeris("de421", EPOCH), sc)
    x0 = kepler_to_cartesian([6878137.0, 0.0, np.radians(89.0), 0.3, 0.0, 0.1], field.gm)
    truth = Propagator(model).propagate(x0, 0.45 * 86400.0)
    f = fit_trajectory(truth, EPOCH)
    assert f.converged
    assert f.rms_component_m <= 250.0, f.rms_component_m
    assert abs(f.rms_component_m * np.sqrt(3.0) - f.rms_position_m) < 1e-9

    period = 2 * np.pi * np.sqrt(6878137.0 ** 3 / T.MU_WGS72)
    t = np.arange(0.0, 6 * period + 1e-6, 600.0)
    x = truth.state(t)
    r, _ = gcrf_to_teme(EPOCH, t, x[:, :3], x[:, 3:])
    ej1, ej2 = EPOCH.jd("UTC")
    days = float(ej1 - T.JD_1950) + float(ej2)
    jd1, jd2 = (np.asarray(v, float) for v in (EPOCH + t).jd("UTC"))
    scale = np.array([1e-6, 1e-5, 1e-5, 1e-5, 1e-3, 1e-3, 1e-4])

    def resid(p):
        rr, _v, _s = T.propagate_elements(f.elements + p * scale, days, jd1, jd2)
        return np.full(r.size, 1e6) if rr is None else (rr - r).ravel()
    p0 = np.random.default_rng(3).normal(0.0, 1.0, 7)
    sol = least_squares(resid, p0, xtol=1e-12, ftol=1e-12, diff_step=1e-4)
    other = np.sqrt(np.mean(np.sum(sol.fun.reshape(-1, 3) ** 2, 1)))
    assert other > f.rms_position_m * (1 - 1e-4), (other, f.rms_position_m)


def test_od_tle_fit_from_oem_and_csv_ephemerides(pair, tmp_path, capsys):
    """`od tle fit --ephemeris` on the two ephemeris formats the toolkit writes: the same TLE from
    both, close to a fit of the live trajectory; a malformed file names its line."""
    from od.cli import main
    from od.apps.study.ephemeris_files import write_ephemeris_csv, write_oem
    t = np.arange(0.0, 40000.0, 60.0)
    x = pair[0].state(t)
    write_oem(tmp_path / "a.oem", EPOCH, t, x, "A")
    write_ephemeris_csv(tmp_path / "a.csv", EPOCH, t, x, "A")
    tles = []
    for name in ("a.oem", "a.csv"):
        assert main(["tle", "fit", "--ephemeris", str(tmp_path / name), "-o", str(tmp_path / "runs")]) == 0
        out = capsys.readouterr().out.splitlines()
        l1, l2 = (ln for ln in out if ln[:2] in ("1 ", "2 "))
        tles.append(TLE.from_lines(l1, l2))
        assert any("fit RMS" in ln and "per coordinate" in ln for ln in out)
    live = fit_trajectory(pair[0], EPOCH).tle
    for tle in tles:
        assert abs(tle.mean_motion - live.mean_motion) < 1e-7            # rev/day
        assert abs(tle.inclination_deg - live.inclination_deg) < 1e-4    # deg
        assert abs(tle.epoch - live.epoch) < 1e-3
    bad = (tmp_path / "a.oem").read_text().splitlines()
    k = next(i for i, ln in enumerate(bad) if ln[:4].isdigit())
    bad[k + 5] = bad[k + 5].rsplit(" ", 1)[0] + " 7.6x"
    (tmp_path / "bad.oem").write_text("\n".join(bad) + "\n")
    assert main(["tle", "fit", "--ephemeris", str(tmp_path / "bad.oem"), "-o", str(tmp_path / "runs")]) == 2
    assert f"bad.oem:{k + 6}: non-numeric state" in capsys.readouterr().err


def test_od_tle_fit_from_a_job(tmp_path, capsys):
    """`od tle fit --job`: the job's satellite propagated and fitted; B* fixed from the command line."""
    from od.cli import main
    from od.apps.simulate import DEFAULT_SIMULATE
    text = DEFAULT_SIMULATE.read_text().replace("duration_h = 24.0", "duration_h = 10.0").replace(
        "degree = 120", "degree = 20").replace("order = 120", "order = 20")
    job = tmp_path / "job.toml"
    job.write_text(text)
    assert main(["tle", "fit", "--job", str(job), "--satellite", "GRACE-B", "--bstar", "0", "--satnum", "28377",
                 "-o", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out.splitlines()
    l1, l2 = (ln for ln in out if ln[:2] in ("1 ", "2 "))
    tle = TLE.from_lines(l1, l2)
    assert tle.satnum == 28377 and tle.bstar == 0.0 and abs(tle.inclination_deg - 89.0) < 0.1
    assert main(["tle", "fit", "--job", str(job), "--satellite", "GRACE-C", "-o", str(tmp_path / "runs")]) == 2
    assert "no satellite 'GRACE-C'" in capsys.readouterr().err


def test_od_tle_fit_of_a_foreign_csv_writes_omm_for_a_large_catalogue_number(pair, tmp_path, capsys):
    """A foreign CSV (UTC strings, km; no end line) is fitted with one warning; the elements go to OMM
    (KVN and XML) that Orekit reads, with a catalogue number no TLE can hold (no tle.txt then)."""
    from od.cli import main
    from models.omm import read_omm
    from strict_ccsds import orekit_parse
    t = np.arange(0.0, 40000.0, 60.0)
    x = pair[0].state(t)
    utc = (EPOCH + t).iso("UTC", 3)
    rows = ["utc,x_km,y_km,z_km,vx_km_s,vy_km_s,vz_km_s"]
    rows += [f"{u}," + ",".join(f"{v / 1e3:.9f}" for v in s) for u, s in zip(utc, x)]
    (tmp_path / "foreign.csv").write_text("\n".join(rows) + "\n")
    rc = main(["tle", "fit", "--ephemeris", str(tmp_path / "foreign.csv"), "--satnum", "412345",
               "-o", str(tmp_path / "runs")])
    out = capsys.readouterr().out
    assert rc == 0
    assert out.count("warning:") == 1 and "truncated" in out
    folder = tmp_path / "runs" / "foreign-tle"
    assert not (folder / "tle.txt").exists()
    live = fit_trajectory(pair[0], EPOCH).tle
    for name in ("elements.omm", "elements.xml"):
        assert orekit_parse(folder / name, "omm")["norad_id"] == 412345
        el = read_omm(folder / name)[0]
        assert el.satnum == 412345 and abs(el.mean_motion - live.mean_motion) < 1e-7


def test_an_absurd_bstar_is_warned_about(pair, tmp_path, capsys):
    """B* = 0.07 (what a free fit gives for LAGEOS-2) is a Cd A/m of 0.9 m^2/kg: warned; 1e-4 is not."""
    from od.apps.tle import bstar_warning
    from od.cli import main
    from od.apps.study.ephemeris_files import write_ephemeris_csv
    assert bstar_warning(1e-4) is None and bstar_warning(-2e-3) is None
    assert "0.89 m^2/kg" in bstar_warning(0.07)
    t = np.arange(0.0, 40000.0, 60.0)
    write_ephemeris_csv(tmp_path / "a.csv", EPOCH, t, pair[0].state(t), "A")
    assert main(["tle", "fit", "--ephemeris", str(tmp_path / "a.csv"), "--bstar", "0.07",
                 "-o", str(tmp_path / "runs")]) == 0
    out = capsys.readouterr().out
    assert out.count("warning:") == 1 and "Cd A/m = 0.89 m^2/kg" in out
