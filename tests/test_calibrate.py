"""The calibration job on its embedded default (seed 001's 29 September 2004 case, with realistic
error sources in the truth): the three methods against the truth, the no-calibration baseline,
the report; the job checks; a two-burn case inside a GPS gap that must come out degraded."""
import json
import re

import numpy as np
import pytest

from od.apps.calibration import CALIBRATE, DEFAULT_CALIBRATE, load_calibration_job
from od.apps.calibration.fitting import empirical_intervals, intervals_around
from od.apps.calibration.run import calibrate_case
from od.apps.calibration.telemetry import tsiolkovsky_dv
from od.apps.study import JobError, Runner, run_study


def run_case(job, runner=None):
    return calibrate_case(job, None, runner)


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal")
    folder = run_study(CALIBRATE, load_calibration_job(None), out, runner=Runner(workers=2))
    return folder.path, folder.results("calibrate")


def _burn(rep, method):
    return rep["methods"][method]["burns"][0]


def test_precise_calibration_against_the_truth(calibration):
    _, rep = calibration
    b = _burn(rep, "precise")
    assert rep["methods"]["precise"]["converged"] and not b["degraded"]
    assert abs(b["error_percent"]) < 1.5               # the error sources make it imperfect (0.3 % here)
    assert rep["methods"]["precise"]["orbit"]["rms_3d_m"] < 0.10
    assert rep["methods"]["precise"]["slr"]["rms_window_m"] < 0.04


def test_precise_beats_operational_beats_nothing(calibration):
    _, rep = calibration
    pre, op, tel = (abs(_burn(rep, m)["error_percent"]) for m in ("precise", "operational", "telemetry"))
    assert rep["methods"]["operational"]["converged"]
    assert op < 6.0 and tel < 6.0
    assert pre < op
    # the formal sigmas are of the right order: operational's is far larger than precise's
    assert _burn(rep, "operational")["sigma_cm_s"] > 5 * _burn(rep, "precise")["sigma_cm_s"]


def test_telemetry_is_tsiolkovsky_of_the_telemetered_fuel(calibration):
    _, rep = calibration
    tb = rep["burns"][0]
    from models.constants import G0
    mass0 = 450.0 + rep["errors"]["drawn"]["mass_error_kg"]
    expect = 70.0 * G0 * np.cos(np.radians(9.1)) * np.log(mass0 / (mass0 - tb["telemetry_fuel_kg"]))
    assert _burn(rep, "telemetry")["dv_cm_s"] == pytest.approx(100 * expect, rel=1e-12)


def test_residuals_match_the_noise_and_errors(calibration):
    _, rep = calibration
    res = rep["methods"]["precise"]["residuals"]
    assert abs(res["gps_code"]["rms"] - 0.4) < 0.04                 # simulated code noise 0.4 m
    assert 0.007 < res["gps_phase"]["rms"] < 0.02                   # 7 mm noise + cm-level product errors


def test_no_calibration_baseline_is_worse(calibration):
    _, rep = calibration
    cal, nc = rep["methods"]["precise"], rep["methods"]["no-calibration"]
    assert nc["burns"] == []
    assert nc["slr"]["rms_window_m"] > 1.5 * cal["slr"]["rms_window_m"]
    assert nc["residuals"]["gps_phase"]["rms"] > cal["residuals"]["gps_phase"]["rms"]


def test_outputs_written(calibration):
    folder, rep = calibration
    names = {p.name for p in folder.iterdir()}
    assert {"report.json", "report.md", "stage.json", "calibration.csv", "measurements.csv", "precise_residuals.png",
            "no_calibration_residuals.png", "empirical_along_track.png", "orbit_error_rtn.png", "slr_residuals.png",
            "dv_error_by_method.png"} <= names
    assert folder.name == "calibration-2004-09-29-seed1"
    assert "| precise | burn1 |" in (folder / "report.md").read_text()
    assert json.loads((folder / "report.json").read_text())["burns"][0]["true_dv_cm_s"] == \
        pytest.approx(rep["burns"][0]["true_dv_cm_s"])
    rows = (folder / "calibration.csv").read_text().splitlines()
    assert rows[0].startswith("method,burn,") and len(rows) == 1 + 3          # three methods calibrate the burn


def test_intervals_do_not_straddle_the_burns():
    iv = empirical_intervals(0.0, 86401.0, 900.0, 49953.0, 50017.3)
    assert (49953.0, 50017.3) in iv
    iv2 = intervals_around(0.0, 86401.0, 900.0, [(21600.0, 22120.0), (54000.0, 54580.0)])
    for ivals, windows in ((iv, [(49953.0, 50017.3)]), (iv2, [(21600.0, 22120.0), (54000.0, 54580.0)])):
        for w in windows:
            assert w in ivals
            for a, b in ivals:
                assert not (a < w[0] < b) and not (a < w[1] < b)
        assert ivals[0][0] == 0.0 and ivals[-1][1] == 86401.0
        assert all(b > a for a, b in ivals) and all(ivals[k][1] == ivals[k + 1][0] for k in range(len(ivals) - 1))


def test_tsiolkovsky():
    dv = tsiolkovsky_dv(0.08, 70.0, 450.0, 64.3)
    assert abs(dv - 0.08 * 64.3 / 450.0) < 1e-7
    assert abs(tsiolkovsky_dv(0.08, 70.0, 450.0, 64.3, 0.97) / dv - 0.97) < 1e-12


@pytest.mark.parametrize("edit, message", [
    (("\n[[burns]]\n", "\n[[burns]]\nthrust_mN = 80\n"), "burns[0].thrust_mN"),
    (("\nedit_sigma = 5.0\n", "\nedit_sigma = 5.0\nempirical_sigma_nm = 5\n"), "estimation.empirical_sigma_nm"),
    (("\n[truth]\n", "\n[truht]\n"), "unknown table '[truht]'"),
    (('methods = ["telemetry",', 'methods = ["telepathy",'), "'scenario.methods[0]' must be one of"),
    (("dv_sigma = 0.005", "dv = { estimate = true, sigma = 0.005 }"), "unknown key 'estimation.dv'"),
    (("empirical_sigma = 5e-9", "empirical_sigma = -5e-9"), "'estimation.empirical_sigma' must be above 0"),
    (('start = "2004-09-29T13:52:33"', 'start = "2004-09-30T13:52:33"'), "burns[0].start"),
    (("[tracking]\n", "[tracking]\ngaps = [[0.0, 90000.0]]\n"), "tracking.gaps"),
    (("[thrusters]", '[[burns]]\nstart = "2004-09-29T13:52:50"\nduration = 10.0\nthrust = 0.08\n\n[thrusters]'),
     "overlaps"),
])
def test_calibration_job_errors_name_the_key(tmp_path, edit, message):
    text = DEFAULT_CALIBRATE.read_text()
    assert edit[0] in text
    p = tmp_path / "c.toml"
    p.write_text(text.replace(*edit, 1))
    with pytest.raises(JobError, match=re.escape(message)):
        load_calibration_job(p)


def test_two_burns_in_a_gps_gap_come_out_degraded(tmp_path):
    """Seed 001's 28 March 2002: two long burns about 9 h apart... here 4 h apart in a 6 h gap of a
    12 h arc (shortened for the test).  The precise calibration must flag both as degraded with the
    reason, so that a campaign never averages them in, and its covariance must show the gap."""
    text = DEFAULT_CALIBRATE.read_text().replace("duration_h = 24.0", "duration_h = 12.0").replace(
        'methods = ["telemetry", "operational", "precise", "no-calibration"]', 'methods = ["precise"]').replace(
        "[tracking]\n", "[tracking]\ngaps = [[10800.0, 32400.0]]\n").replace(
        'start = "2004-09-29T13:52:33"\nduration = 64.3', 'start = "2004-09-29T04:00:00"\nduration = 520.0').replace(
        "[thrusters]", '[[burns]]\nstart = "2004-09-29T08:00:00"\nduration = 580.0\nthrust = 0.08\n\n[thrusters]').replace(
        "degree = 120", "degree = 40").replace("order = 120", "order = 40").replace(
        "degree = 100", "degree = 30").replace("order = 100", "order = 30")
    p = tmp_path / "gap.toml"
    p.write_text(text)
    sc, res = run_case(load_calibration_job(p))
    r = res["precise"]
    assert len(r.burns) == 2 and r.degraded
    for b in r.burns:
        assert b["degraded"] and "no tracking" in b["degraded_reason"]
        # the gap's empirical intervals carry the accelerations the data needed elsewhere: the dv
        # sigma shows the gap (0.34 % here, against 0.02 % with the data-rich intervals' a-priori)
        assert b["sigma_cm_s"] > 0.002 * b["dv_cm_s"]
        assert abs(b["error_percent"]) < 5 * 100 * b["sigma_cm_s"] / b["dv_cm_s"]


def _short_job(tmp_path, methods, burns=True, name="short.toml"):
    """The default case on a 6 h arc with the burn at 3 h and low-degree fields."""
    text = DEFAULT_CALIBRATE.read_text().replace("duration_h = 24.0", "duration_h = 6.0").replace(
        'methods = ["telemetry", "operational", "precise", "no-calibration"]', f"methods = {methods!r}".replace("'", '"')).replace(
        'start = "2004-09-29T13:52:33"', 'start = "2004-09-29T03:02:33"').replace(
        "degree = 120", "degree = 40").replace("order = 120", "order = 40").replace(
        "degree = 100", "degree = 30").replace("order = 100", "order = 30")
    if not burns:
        a = text.index("[[burns]]")
        b = text.index("[thrusters]")
        text = text[:a] + text[b:]
    p = tmp_path / name
    p.write_text(text)
    return load_calibration_job(p)


def test_detection_finds_the_burn_without_its_epoch(tmp_path):
    sc, res = run_case(_short_job(tmp_path, ["detection"]))
    r = res["detection"]
    assert r.details["hits"] == 1 and r.details["false_alarms"] == 0
    b = r.burns[0]
    assert abs(b["start_error_s"]) < 30.0                  # a 64 s burn, 30 s data: start within half a minute
    assert abs(b["duration_error_s"]) < 10.0
    assert abs(b["error_percent"]) < 10.0                  # a detector's dv (short arc, 30x30): the precise
    #                                                        calibration at the detected epoch does better


def test_detection_on_a_day_without_a_burn_finds_nothing(tmp_path):
    sc, res = run_case(_short_job(tmp_path, ["detection", "no-calibration"], burns=False))
    assert res["detection"].details["hits"] == 0 and res["detection"].details["false_alarms"] == 0
    assert res["no-calibration"].converged


def test_burn_methods_need_burns(tmp_path):
    with pytest.raises(JobError, match=r"missing \[\[burns\]\]"):
        _short_job(tmp_path, ["precise"], burns=False)


def test_the_methods_as_worker_tasks_give_the_same_results(tmp_path):
    job = _short_job(tmp_path, ["precise", "no-calibration"])
    _, par = run_case(job, Runner(workers=2))
    _, ser = run_case(job, Runner(serial=True))
    for name in ("precise", "no-calibration"):
        assert par[name].slr["rms_all_m"] == pytest.approx(ser[name].slr["rms_all_m"], rel=1e-9)
        assert par[name].orbit["rms_3d_m"] == pytest.approx(ser[name].orbit["rms_3d_m"], rel=1e-9)
    assert par["precise"].burns[0]["dv_cm_s"] == pytest.approx(ser["precise"].burns[0]["dv_cm_s"], rel=1e-12)
