"""The calibration job on its embedded default (the paper's 29 September 2004 case): the figures the
issue asks for, asserted.  One run (~100 s) serves every test."""
import json
import re

import pytest

from od.apps.calibrate import empirical_intervals, load_calibration_job, run_calibration, tsiolkovsky_dv


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal")
    folder, summary, results = run_calibration(load_calibration_job(None), progress=lambda *a: None, out_base=out)
    return folder, summary


def test_dv_within_half_a_percent(calibration):
    _, s = calibration
    assert abs(s["dv"]["error_percent"]) < 0.5
    assert abs(s["dv"]["telemetry_error_percent"] + 3.0) < 0.01          # the a-priori was 3 % low


def test_orbit_within_2_cm_of_the_truth(calibration):
    _, s = calibration
    assert s["runs"]["calibrated"]["orbit_rms_m"]["3d"] < 0.02
    assert s["runs"]["calibrated"]["converged"]


def test_residuals_match_the_simulated_noise(calibration):
    _, s = calibration
    res = s["runs"]["calibrated"]["residuals"]
    assert abs(res["gps_code"]["rms"] / 0.4 - 1) < 0.1
    assert abs(res["gps_phase"]["rms"] / 0.007 - 1) < 0.1
    assert 0.8 < res["chi2"]["normalised"] < 1.2


def test_slr_residuals_with_and_without_calibration(calibration):
    _, s = calibration
    cal = s["runs"]["calibrated"]["slr"]
    raw = s["runs"]["no burn modelled"]["slr"]
    assert cal["rms_all_m"] < 0.02                                     # simulated noise 1 cm
    assert raw["rms_all_m"] > 10 * cal["rms_all_m"]
    assert s["runs"]["no burn modelled"]["residuals"]["gps_phase"]["rms"] > 10 * 0.007


def test_ekf_with_smoother_within_twice_the_batch(calibration):
    _, s = calibration
    ekf = s["runs"]["ekf+rts"]
    assert ekf["orbit_rms_m"]["3d"] < 2 * s["runs"]["calibrated"]["orbit_rms_m"]["3d"]
    assert abs(ekf["residuals"]["gps_phase"]["rms"] / 0.007 - 1) < 0.2
    assert 0.5 < ekf["nis_median"] < 1.5


def test_outputs_written(calibration):
    folder, s = calibration
    names = {p.name for p in folder.iterdir()}
    assert {"report.json", "measurements.csv", "calibrated_residuals.png", "no_burn_residuals.png",
            "ekf_rts_residuals.png", "calibrated_statistics.json", "empirical_along_track.png",
            "orbit_error_rtn.png", "slr_residuals.png"} <= names
    white = json.loads((folder / "calibrated_statistics.json").read_text())["whiteness"]["gps_code"]
    assert white["p_value"] > 1e-3                                      # white code residuals after calibration
    assert json.loads((folder / "report.json").read_text())["dv"]["true_cm_s"] == pytest.approx(s["dv"]["true_cm_s"])
    assert s["runs"]["calibrated"]["wall_s"] < 120                     # speed is benchmarked; this only guards


def test_intervals_do_not_straddle_the_burn():
    iv = empirical_intervals(0.0, 86401.0, 900.0, 49953.0, 50017.3)
    assert (49953.0, 50017.3) in iv
    for a, b in iv:
        assert not (a < 49953.0 < b) and not (a < 50017.3 < b)
    assert iv[0][0] == 0.0 and iv[-1][1] == 86401.0
    assert all(b > a for a, b in iv) and all(iv[k][1] == iv[k + 1][0] for k in range(len(iv) - 1))


def test_tsiolkovsky():
    dv = tsiolkovsky_dv(0.08, 70.0, 450.0, 64.3)
    assert abs(dv - 0.08 * 64.3 / 450.0) < 1e-7
    assert abs(tsiolkovsky_dv(0.08, 70.0, 450.0, 64.3, 0.97) / dv - 0.97) < 1e-12


def test_calibration_job_errors_name_the_key(tmp_path):
    from od.apps.calibrate import DEFAULT_CALIBRATE
    from od.apps.jobs import JobError
    text = DEFAULT_CALIBRATE.read_text()
    for edit, message in ((("\n[burn]\n", "\n[burn]\nthrust_mN = 80\n"), "burn.thrust_mN"),
                          (("\n[estimation]\n", "\n[estimation]\nempirical_sigma_nm = 5\n"), "estimation.empirical_sigma_nm"),
                          (("\n[truth]\n", "\n[truht]\n"), "unknown section [truht]")):
        p = tmp_path / "c.toml"
        p.write_text(text.replace(*edit, 1))
        with pytest.raises(JobError, match=re.escape(message)):
            load_calibration_job(p)


def test_a_filter_that_cannot_run_does_not_lose_the_batch_fits(tmp_path, monkeypatch):
    """The EKF fails outright: the report and figures of both batch fits are still written, and the
    filter is marked not converged with its reason."""
    from od.apps import calibrate as C
    from od.estimation import FilterDiverged
    text = C.DEFAULT_CALIBRATE.read_text().replace("duration_h = 24.0", "duration_h = 3.0").replace(
        'start = "2004-09-29T13:52:33"', 'start = "2004-09-29T01:30:00"').replace(
        "degree = 120", "degree = 30").replace("order = 120", "order = 30").replace(
        "degree = 100", "degree = 30").replace("order = 100", "order = 30")     # a short arc, one field degree
    job = tmp_path / "short.toml"
    job.write_text(text)

    def broken(*a, **k):
        raise FilterDiverged("EKF diverged at t = 0.0 s (test)", 0.0, None, None)
    monkeypatch.setattr(C, "_ekf_run", broken)
    folder, summary, _ = C.run_calibration(C.load_calibration_job(job), progress=lambda *a: None, out_base=tmp_path)
    assert summary["runs"]["ekf+rts"] == {"converged": False, "message": "EKF diverged at t = 0.0 s (test)"}
    report = json.loads((folder / "report.json").read_text())
    assert report["runs"]["calibrated"]["converged"] and abs(report["dv"]["error_percent"]) < 5
    for name in ("calibrated_residuals.png", "no_burn_residuals.png", "orbit_error_rtn.png"):
        assert (folder / name).exists()
    assert not (folder / "ekf_rts_residuals.png").exists()
