"""od fit on the real LAGEOS-2 laser ranges of 11-14 February 2016: the fit converges from the CPF's
state, its residuals per station are at the centimetre level, the orbit agrees with the CPF to
its metre-level accuracy, and a fit of the first passes predicts the held-out last ones; bad
jobs and files are refused with the key or line named."""
import json
from types import SimpleNamespace

import numpy as np
import pytest

from models.files import DATA_DIR
from od.apps.fit import DEFAULT_FIT, STUDY as FIT, load_fit_job
from od.apps.study import JobError, Runner, run_study
from od.cli import main
from strict_ccsds import ndm_parse, orekit_parse

CRD = DATA_DIR / "slr" / "lageos2-2016" / "lageos2_20160214.npt"


def run(job, base):
    """The fit study on ``job`` in ``base``: (solution.json of the run, its folder)."""
    folder = run_study(FIT, job, base, runner=Runner(serial=True), log=lambda *a: None)
    return folder.results("fit"), folder.path


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    return run(load_fit_job(), tmp_path_factory.mktemp("fit"))


def test_fit_of_all_95_ranges(full):
    out, folder = full
    assert out["converged"] and out["ranges_fitted"] == 95
    r = out["residuals"]
    assert r["edited"] <= 2
    assert r["rms_m"] < 0.025                       # Orekit's careful configuration: 2.3 cm; its test: 26 cm
    assert set(r["stations"]) == {"7090", "7119", "7825", "7941"}
    assert all(s["rms_m"] < 0.04 for s in r["stations"].values())
    p = out["parameters"]
    assert 0.8 < p["srp.Cr"]["value"] < 1.4 and p["srp.Cr"]["sigma"] < 0.05
    assert all(abs(p[f"slr_bias[{c}]"]["value"]) < 0.1 for c in r["stations"])
    # sigmas scaled by the residuals: 1.6 cm RMS against 1 cm data sigmas, with 95 ranges and 11 parameters
    n = out["ranges_fitted"] - r["edited"]
    assert out["residual_scale"] == pytest.approx(r["rms_m"] / 0.01 * np.sqrt(n / (n - len(p))), rel=1e-6)
    assert p["srp.Cr"]["sigma_scaled"] == pytest.approx(p["srp.Cr"]["sigma"] * out["residual_scale"])
    # the CPF is a prediction good to about a metre: the fit lies within it
    assert out["cpf"]["rms_3d_m"] < 1.0 and out["cpf"]["at_cpf_middle_m"] < 1.0
    for name in ("solution.json", "residuals.csv", "orbit.oem", "residuals.png", "cpf_rtn.png", "report.md"):
        assert (folder / name).stat().st_size > 500, name
    ndm_parse(folder / "orbit.oem")
    oem = orekit_parse(folder / "orbit.oem", "oem")           # the strict reader: Orekit
    assert len(oem["covariances"]) == 1
    rows = (folder / "residuals.csv").read_text().splitlines()
    assert len(rows) == 96 and rows[0].startswith("time_utc,station,pass")
    assert json.loads((folder / "solution.json").read_text())["residuals"]["rms_m"] == pytest.approx(r["rms_m"])


def test_fit_of_the_first_passes_predicts_the_last(tmp_path):
    job = load_fit_job(overrides={"fit.fit_until": "2016-02-14T03:00:00", "fit.validate": str(CRD)})
    out, _ = run(job, tmp_path)
    assert out["converged"] and out["ranges_fitted"] == 70
    v = out["validation"]
    assert v["count"] == 25
    assert v["rms_m"] < 0.05                         # Orekit's careful configuration: 6.1 cm


def test_meteo_missing_for_a_pass_falls_back_to_the_standard_atmosphere():
    from measurements.modifiers import MendesPavlis
    from measurements.slr import Station
    mod = MendesPavlis({0: ([0.0, 100.0], [950.0, 951.0], [290.0, 290.0], [50.0, 50.0])})
    ctx = SimpleNamespace(measurements=SimpleNamespace(arc=np.array([0, 0, 1]), t=np.array([10.0, 50.0, 20.0])))
    st = Station("7090", "Yarragadee", np.array([-2389009.0, 5043332.0, -3078525.0]), -0.508, 2.013, 244.0)
    P, T, H = mod._met(ctx, np.arange(3), st)
    assert P[0] == pytest.approx(950.1) and P[1] == pytest.approx(950.5)
    assert 980 < P[2] < 1000 and mod.fallback_arcs == {1}


@pytest.mark.parametrize("change, key", [
    ({'troposphere = "mendes-pavlis"': 'troposphere = "saastamoinen"'}, "measurement.troposphere"),
    ({"mass = 405.38": "mass = -405.38"}, "satellite.mass"),
    ({"sigma_m = 0.01": "sigma_mm = 0.01"}, "tracking.sigma_mm"),
    ({'bias = "station"': 'bias = "daily"'}, "measurement.bias"),
    ({'estimator = "batch"': 'estimator = "magic"'}, "fit.estimator"),
    ({"edit_sigma = 5.0": "edit_sigma = nan"}, "fit.edit_sigma"),
    ({"max_iterations = 15": "max_iterations = 0"}, "fit.max_iterations"),
    ({"oem_step = 60.0": "oem_step = 0.0"}, "fit.oem_step"),
    ({'epoch = "2016-02-11T13:00:00"': 'epoch = "2016-02-31T13:00:00"'}, "fit.epoch"),
])
def test_bad_fit_jobs_are_refused_with_the_key(tmp_path, capsys, change, key):
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    for a, b in change.items():
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(JobError, match=key.replace(".", r"\.")):
        load_fit_job(p)
    assert main(["fit", str(p), "-o", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").iterdir())


@pytest.mark.parametrize("code, message", [
    ("9990", "bad.npt:2: unknown station id 9990"),
    ("7091", "station 7091: no SINEX solution valid at 2016-02-1"),      # its solution ended in 1990
])
def test_a_station_without_coordinates_is_named(tmp_path, capsys, code, message):
    lines = CRD.read_text().splitlines()
    lines[1] = lines[1].replace("7090", code)
    bad = tmp_path / "bad.npt"
    bad.write_text("\n".join(lines) + "\n")
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    text = text.replace(f'files = ["{DATA_DIR / "slr"}/lageos2-2016/lageos2_20160214.npt"]', f'files = ["{bad}"]')
    p = tmp_path / "job.toml"
    p.write_text(text)
    assert main(["fit", str(p), "-o", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_toolkit_own_measurement_files_fit_too(tmp_path):
    """The same ranges written as the toolkit's CSV (half the round trip, tagged at reception) read back
    to the same transmit epochs and times of flight, and fit without meteorological records (the
    standard atmosphere, which the solution lists for every pass)."""
    from od.apps.fit.readers import measurements_of, read_stations, read_tracking
    job = load_fit_job()
    stations = read_stations(job)
    crd = read_tracking(job.files, stations)
    path = tmp_path / "lageos2.csv"
    measurements_of(crd, job.epoch, 0.01, "lageos2").to_csv(path)
    own = read_tracking([path], stations)
    assert np.array_equal(own.tof, crd.tof)
    assert max(abs(a - b) for a, b in zip(own.epochs, crd.epochs)) < 1e-9
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    text = text.replace(f'files = ["{DATA_DIR / "slr"}/lageos2-2016/lageos2_20160214.npt"]', f'files = ["{path}"]')
    p = tmp_path / "job.toml"
    p.write_text(text)
    out, _ = run(load_fit_job(p), tmp_path)
    assert out["converged"] and out["ranges_fitted"] == 95
    assert out["residuals"]["rms_m"] < 0.05
    assert len(out["meteo_fallback_passes"]) == len(set(own.passes))


def test_a_tle_starts_the_fit(tmp_path, full):
    """A TLE of LAGEOS-2 (here: SGP4 mean elements fitted to the fitted orbit, kilometres from it)
    is an a-priori state the fit converges from, to the same residuals."""
    from od.apps.study.ephemeris_files import read_oem
    from od.estimation.tlefit import fit_tle
    out, folder = full
    epochs, states, _ = read_oem(folder / "orbit.oem")
    epoch, t = epochs[0], np.asarray(epochs - epochs[0], float)
    sel = t <= t[0] + 86400.0
    tle = fit_tle(t[sel][::10], states[sel][::10], epoch, fit_bstar=False, satnum=22195, name="LAGEOS 2").tle
    (tmp_path / "l2.tle").write_text("LAGEOS 2\n" + "\n".join(tle.lines()) + "\n")
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    text = text.replace(f'cpf = "{DATA_DIR / "slr"}/lageos2-2016/lageos2_cpf_160213_5441.sgf"', f'tle = "{tmp_path / "l2.tle"}"')
    p = tmp_path / "job.toml"
    p.write_text(text)
    res, _ = run(load_fit_job(p), tmp_path)
    assert res["converged"] and abs(res["residuals"]["rms_m"] - out["residuals"]["rms_m"]) < 0.002


def test_the_ekf_option_fits_the_real_ranges_from_the_cpf_state(tmp_path, full):
    """The EKF+RTS, iterated from the CPF's state (514 m off the fitted one, a-priori sigma 1 km):
    its first passes fit the orbit alone, the later ones Cr and the biases too; the smoothed states
    fit the ranges at the centimetre level and its epoch state agrees with the batch's."""
    out, _ = run(load_fit_job(overrides={"fit.estimator": "ekf"}), tmp_path)
    assert out["converged"] and out["estimator"] == "iterated ekf+rts", out["message"]
    passes = out["ekf_passes"]
    assert passes[0]["parameters_held"] and not passes[-1]["parameters_held"]
    assert passes[-1]["epoch_position_change_m"] < 0.01
    assert out["residuals"]["rms_m"] < 0.02                 # smoothed states (batch: 1.63 cm)
    assert out["orbit_residual_rms_m"] < 0.10                # the orbit propagated from the epoch state
    assert out["cpf"]["rms_3d_m"] < 1.0
    p, b = out["parameters"], full[0]["parameters"]
    d = np.linalg.norm([p[k]["value"] - b[k]["value"] for k in ("x", "y", "z")])
    assert d < 1.0                                            # measured: 0.21 m
    assert abs(p["srp.Cr"]["value"] - b["srp.Cr"]["value"]) < 0.15
    assert all(abs(p[f"slr_bias[{c}]"]["value"]) < 0.1 for c in out["residuals"]["stations"])


def test_range_partials_with_all_modifiers_match_finite_differences():
    """The design matrix carries the geometric range's partials; the troposphere, station tides,
    Shapiro delay and centre-of-mass offset add range corrections whose own dependence on the
    satellite state is below 1e-6 of the geometric one: central differences of the fully modified
    range of all 95 real ranges agree with the partials."""
    from od.apps.fit.apriori import apriori_state
    from od.apps.fit.model import force_model, modifiers
    from od.apps.fit.readers import measurements_of, read_stations, read_tracking, station_objects
    from od.estimation import Problem
    from od.estimation.ekf import PointTrajectory
    job = load_fit_job()
    tr = read_tracking(job.files, read_stations(job))
    meas = measurements_of(tr, job.epoch, job.sigma_m, job.sat["name"], None)
    model, rot, eph = force_model(job, job.epoch)
    pb = Problem(model, apriori_state(job, model, rot, job.epoch), meas,
                 stations=station_objects(tr.stations, tr.station, min(tr.epochs)), slr_bias_sigma=1.0,
                 slr_modifiers=modifiers(job, tr, job.epoch, eph))
    assert len(pb.modifiers) >= 6                       # clock, ambiguity, 4 corrections, bias
    traj = pb.propagate(variational=False)
    m = pb.measurements

    def rng(i, x):
        return pb.geometry(PointTrajectory(m.t[i], x), np.array([i]))[0][0]

    for i in range(len(m)):
        x = traj.state(m.t[i])
        _, H = pb.geometry(PointTrajectory(m.t[i], x), np.array([i]))
        for k, h in enumerate((1.0,) * 3 + (1e-3,) * 3):
            d = np.zeros(6)
            d[k] = h
            fd = (rng(i, x + d) - rng(i, x - d)) / (2 * h)
            assert abs(H[0, k] - fd) < 1e-6 * (1.0 if k < 3 else 1e3 * 0.05), (i, k, H[0, k], fd)


def test_a_fit_far_above_its_sigmas_is_not_called_converged(tmp_path, capsys):
    """An a-priori sigma far too small pins the orbit: the iteration settles with residuals a thousand
    times their sigmas.  That is not a converged fit: it says why and exits 1, as a diverging fit does."""
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    text = "\n".join("sigma_position_m = 0.001" if ln.startswith("sigma_position_m") else
                     "sigma_velocity_m_s = 1e-6" if ln.startswith("sigma_velocity_m_s") else ln
                     for ln in text.splitlines())
    p = tmp_path / "tight.toml"
    p.write_text(text)
    assert main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")]) == 1
    out = json.loads((tmp_path / "runs" / "lageos2-2016" / "solution.json").read_text())
    assert not out["converged"] and "times their sigmas" in out["message"]
    assert out["residuals"]["rms_m"] > 1.0                  # what it has is still returned and written


def test_the_estimator_option_runs_the_ekf_and_the_report_records_it(tmp_path):
    """``od fit --estimator ekf`` lays fit.estimator over the job's batch: the EKF+RTS fits the
    LAGEOS-2 ranges to their noise, and the report's provenance names the override."""
    from od.apps.study.provenance import read_footer
    assert main(["fit", "-q", "--estimator", "ekf", "-o", str(tmp_path)]) == 0
    folder = tmp_path / "lageos2-2016"
    out = json.loads((folder / "solution.json").read_text())
    assert "ekf" in out["estimator"]
    assert out["residuals"]["rms_m"] < 0.02
    assert read_footer(folder / "report.md")["overrides"] == {"fit.estimator": "ekf"}
    with pytest.raises(SystemExit) as refused:         # argparse names the choices, exit 2
        main(["fit", "-q", "--estimator", "kalman", "-o", str(tmp_path)])
    assert refused.value.code == 2
