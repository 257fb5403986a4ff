"""GRACE formation-keeping analytics against the paper's Tables 1 and 2."""
import doctest
import math

import numpy as np
import pytest

import od.apps.formation.analytics as fm


def test_table1_pitch_angles_to_two_decimals():
    paper = {300: [0.43, 0.73, 1.16, 2.15], 500: [0.42, 0.71, 1.12, 2.08]}
    assert fm.table1() == paper


def test_table2_prediction_row():
    dmax, tcyc = fm.table2_prediction()
    assert abs(dmax - 15.3) < 0.15           # paper: 15.3 m
    assert abs(tcyc - 185.0) < 1.0           # paper: 185 d


def test_correction_burn_for_da_max():
    """Paper: 0.86 cm/s, about 6.6 g of nitrogen, about 50 s (80 mN on 450 kg; the simulated 15.5 m)."""
    dv, fuel, dur = fm.correction_burn(15.5, 6878e3, 450.0, 0.08, isp=60.0)
    assert abs(dv * 100 - 0.86) < 0.01
    assert abs(fuel * 1e3 - 6.6) < 0.2
    assert abs(dur - 50.0) < 3.0


def test_drift_rate_and_the_parabola():
    # eq. (1): roughly 150 m of along-track drift per day per metre of Da
    assert abs(abs(fm.along_track_drift_rate(0.0011, 1.0)) * 86400 - 150) < 10
    da, L, t = fm.phase_plane(1.56e-5, 2.35e-12, 6878e3, 0.0011, 100e3, 170e3)
    assert abs(L[0] - 270e3) < 1.0 and abs(L.min() - 170e3) < 1.0 and abs(L[-1] - 270e3) < 1.0
    assert abs(t[-1] / 86400 - fm.table2_prediction()[1]) < 1e-6
    # eq. (3) holds along the parabola: dL/dDa = 3/2 Da / (DB rho a^2)
    slope = np.gradient(L, da)
    assert np.allclose(slope[5:-5], 1.5 * da[5:-5] / (1.56e-5 * 2.35e-12 * 6878e3 ** 2), rtol=1e-3)


def test_doctests():
    assert doctest.testmod(fm).failed == 0


def test_relative_pointing_over_a_week_at_300_km():
    """Paper Fig. 5: TLE-based pitch and yaw of the K-band line of sight, 300 km, 170 km apart."""
    from conftest import GM, EPOCH, grace_like_model
    from models.elements import kepler_to_cartesian
    from models.propagation import Propagator
    a = 6378137.0 + 300e3
    xa = kepler_to_cartesian([a, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)
    tau = 170e3 / np.linalg.norm(xa[3:])
    model = lambda: grace_like_model(degree=30, burns=False, empirical=False, estimate=False)   # noqa: E731
    xb = Propagator(model()).propagate(xa, -tau).final_state        # the same orbit, 170 km behind
    ta, tb = (Propagator(model()).propagate(x, 7.2 * 86400.0) for x in (xa, xb))
    res = fm.relative_pointing_study(ta, tb, EPOCH)
    assert res["pitch_max"] < 0.5e-3 and res["yaw_max"] < 0.5e-3          # the 0.5 mrad budget
    assert res["pitch_rms"] < 0.15e-3                                     # near the paper's 0.15 mrad
    assert res["position_error_max_m"] < 25e3                            # individual positions: 1-20 km


def _stage():
    from conftest import GM
    from models.elements import kepler_to_cartesian
    return kepler_to_cartesian([6878137.0, 0.0005, np.radians(89.0), 0.3, 0.0, 0.0], GM)


def _model():
    from conftest import grace_like_model
    return grace_like_model(degree=20, burns=False, empirical=False, estimate=False)


def test_separation_from_the_upper_stage():
    """Paper: drift ~10 km/orbit per 1 km of Da, halved by the 30 deg pitch; 1 overtakes after some
    minutes; ~5 km after ~80 min; three to four days to 220 km."""
    res = fm.separation_study(_model, _stage(), days=4.0)
    assert 4.0e3 < res["drift_per_orbit_m"] < 5.5e3
    assert 3.0 <= res["time_to_target_days"] <= 4.0
    assert 2.0 < res["overtake_min"] < 20.0
    assert 60.0 < res["first_peak_min"] < 90.0 and 4e3 < res["first_peak_m"] < 6.5e3


def test_drift_stop_planned_with_casadi_and_verified():
    x1, x2 = fm.separation_states(_stage())
    da0 = -4681.6 / (3 * np.pi)                       # from the separation drift
    single = fm.drift_stop_single(da0, 6878137.0, 450.0, 0.08)
    assert 0.25 < single[0] < 0.3 and 20 * 60 < single[1] < 30 * 60      # ~0.3 m/s, ~25 min
    hist = fm.drift_stop(_model, x1, x2, da0, 220e3, 3.5 * 86400.0)
    last = hist[-1]
    assert abs(last["drift_per_orbit_m"]) < 20.0                         # drift stopped (was 4.7 km/orbit)
    assert abs(last["separation_m"] - 220e3) < 10e3
    three = fm.plan_drift_stop(0.0, da0, 6878137.0, 0.0011, 220e3, 3.0 * 86400.0, n_burns=3, duty=0.3)
    assert len(three) == 3 and all(abs(dv) <= 0.08 * 0.3 * 5712 / 450 + 1e-9 for _, dv, _ in three)
    assert abs(sum(dv for _, dv, _ in three) - single[0]) < 1e-3        # the same total dv, split


def test_od_formation_writes_the_report(tmp_path):
    import json

    from od.cli import main
    assert main(["formation", "-q", "-o", str(tmp_path), "--cycle-days", "5"]) == 0
    folder = tmp_path / "grace-formation"
    names = {p.name for p in folder.iterdir()}
    assert {"report.json", "report.md", "separation.png", "phase_plane.png", "pointing_errors.png"} <= names
    assert "Table 1" in (folder / "report.md").read_text()
    rep = json.loads((folder / "report.json").read_text())
    assert rep["table1_pitch_deg"]["computed"] == {str(k): v for k, v in rep["table1_pitch_deg"]["paper"].items()}
    assert rep["mean_sma_difference"]["scatter_m"] < 0.5
    assert rep["relative_pointing"]["pitch_max"] < 0.5e-3
    rows = rep["table2_simulation"]                       # the two default cases, run side by side
    assert [r["db_model"] for r in rows] == ["constant", "pitch2"]
    assert all(r["days_simulated"] == 5.0 for r in rows)
    assert rows[0]["mean_density"] > 2.0 * rows[1]["mean_density"]     # x2.49 against plain MSIS
    assert [r["fill_box"] for r in rows] == [True, False]             # constrained, then free
    assert rep["correction_burn"]["isp_s"] == 70.0
    assert 58.0 < rep["correction_burn"]["paper_fuel_implies_isp_s"] < 62.0
    assert abs(rep["correction_burn"]["fuel_g"] - 6.6 * rep["correction_burn"]["paper_fuel_implies_isp_s"] / 70.0) < 0.1
    assert "constrained" in (folder / "report.md").read_text()


def test_od_formation_job_with_its_own_cycles(tmp_path):
    import json

    from od.cli import main
    job = tmp_path / "two.toml"
    job.write_text('[formation]\ncycle_days = 4\n[[formation.cycle]]\nlabel = "A"\ndb_model = "pitch2"\n'
                   '[[formation.cycle]]\nlabel = "B"\ndensity_scale = 1.5\ndays = 3\n')
    assert main(["formation", "-q", "-o", str(tmp_path / "out"), str(job)]) == 0
    rep = json.loads((tmp_path / "out" / "grace-formation" / "report.json").read_text())
    rows = rep["table2_simulation"]
    assert [(r["label"], r["db_model"], r["density_scale"], r["days_simulated"]) for r in rows] == \
        [("A", "pitch2", 2.49, 4.0), ("B", "constant", 1.5, 3.0)]


def test_station_keeping_planner():
    rho = lambda t: 2.35e-12                                            # noqa: E731 (Table 2 conditions)
    a, n, dB = 6878e3, 0.0011, 1.56e-5
    # in the second half of a cycle: L growing towards the upper edge, weeks before the exit
    plan = fm.plan_station_keeping(200e3, -6.0, a, n, dB, rho)
    b = plan["burn"]
    assert b is not None and b["t_days"] % 15.0 == 0.0 and b["t_days"] < plan["exit_without_burn_days"]
    lo, hi = plan["L_range_30d_after_km"]
    assert 170.0 <= lo and hi <= 270.0 and plan["days_in_box_after_burn"] >= 30.0
    assert 0 < b["dv_m_s"] < 0.02                                          # a cm/s-class burn
    # too close to the edge for a whole spacing: burn a day before the exit
    late = fm.plan_station_keeping(255e3, -12.0, a, n, dB, rho)
    assert abs(late["burn"]["t_days"] - (late["exit_without_burn_days"] - 1.0)) < 1e-6
    # the prediction model is eq. (4): a constant density gives the parabola
    t, L, da = fm.predict_drift(270e3, fm.da_max(dB, 2.35e-12, a, 100e3), a, n, dB, rho, 185.0)
    assert abs(L.min() - 170e3) < 2e3 and abs(da[-1] + fm.da_max(dB, 2.35e-12, a, 100e3)) < 0.5


def test_msis_density_forecast():
    from models.time import Epoch
    dens = fm.msis_daily_density(Epoch("2004-09-29T00:00:00"), 480e3, [90.0, 150.0], 100.0, samples=6)
    assert 1e-13 < dens(0.0) < dens(86400.0 + 1.0) < 1e-11


def test_numerical_drift_cycle_start_follows_the_analytics():
    """Ten days of the full-force-model cycle (NRLMSISE-00 grid, pitch-following ballistic coefficient):
    the separation closes as eq. (1) with the fitted mean Da, and Da falls at the rate of eq. (2)."""
    from models.time import Epoch
    res = fm.drift_cycle_simulation(Epoch("2002-04-15T00:00:00"), days=10.0, passes=1)
    a, n = 6878137.0, math.sqrt(3.986004415e14 / 6878137.0 ** 3)
    da = res["da"]
    assert abs(da[0] - res["da0_m"]) < 2.0                      # the raise went into the mean semi-major axis
    assert res["da_scatter_m"] < 0.5                            # smooth daily mean-Da (paper: < 1 m)
    # eq. (1): dL/dt = -3/2 n Da with the mean Da
    t, L = res["t"], res["L"]
    pred = L[0] - 1.5 * n * np.trapezoid(np.interp(t, res["fit_t"], da), t)
    assert abs(pred - L[-1]) < 0.1 * (L[0] - L[-1])
    # eq. (2): the decay rate of Da, with the run's mean density
    rate = np.polyfit(res["fit_t"], da, 1)[0]
    assert 0.5 < rate / fm.da_rate(res["dB_start"], res["rho_mean"], a, n) < 2.0


def test_drift_cycle_reproduces_table2_simulation_row():
    """Table 2's simulation row (90 km, 15.5 m, 174 d) from the full force model, at the paper's mean
    density (NRLMSISE-00 of 2002 scaled by 2.49 to 2.35e-12 kg/m3) with DB held at its L0 value:
    one pass of 200 days, mean Da from SGP4 fits every two days."""
    from models.time import Epoch
    res = fm.drift_cycle_simulation(Epoch("2002-04-15T00:00:00"), days=200.0, passes=1, fit_step_days=2.0,
                                    density_scale=2.49, pitch_following=False)
    assert 80.0 < res["dL_max_km"] < 100.0                  # measured 87 km (3 passes: 89.9)
    assert 13.5 < res["da_max_m"] < 17.5                    # mean Da at the start (3 passes: 15.6 m)
    assert 150.0 < res["t_cyc_days"] < 200.0                # 3 passes: 167 d
    assert res["da"][-1] < -0.7 * res["da"][0]              # the leading spacecraft ends up lower


def test_ballistic_difference_range_implied_by_table1():
    """DB/B = c pitch^2 over the nominal box (170-270 km, 300-500 km altitude) against the paper's
    0.14-0.32 %: measured 0.128-0.342 %."""
    lo, hi = fm.db_range_percent()
    assert abs(lo - 0.14) < 0.025 and abs(hi - 0.32) < 0.025
    assert math.isclose(100 * fm.db_fraction(270e3, 500e3), 0.32, rel_tol=0.01)


def test_formation_job_file_and_its_errors(tmp_path, capsys):
    """The shipped job is the embedded default; a bad key or type is refused naming the file and key."""
    from pathlib import Path

    from od.cli import main
    from od.apps.formation import load_formation_job
    from od.apps.study import JobError
    shipped = Path(__file__).resolve().parents[1] / "data" / "jobs" / "grace_formation.toml"
    assert load_formation_job(shipped).raw == load_formation_job().raw          # the shipped job is the default
    assert main(["formation", "--print-default"]) == 0
    assert capsys.readouterr().out.strip() == shipped.read_text().strip()
    bad = tmp_path / "bad.toml"
    cases = [("[formation]\ncycle_dayz = 10\n", r"bad.toml: unknown key 'formation.cycle_dayz'"),
             ("[formation]\ndensity_scale = \"high\"\n", r"'formation.density_scale' must be a number"),
             ("[formation]\n[[formation.cycle]]\ndensity_scale = 2.0\ndb_mode = \"pitch2\"\n",
              r"unknown key 'formation.cycle\[0\].db_mode'"),
             ("[formation]\n[[formation.cycle]]\n[[formation.cycle]]\ndb_model = \"linear\"\n",
              r"'formation.cycle\[1\].db_model' must be one of constant, pitch2")]
    for text, message in cases:
        bad.write_text(text)
        with pytest.raises(JobError, match=message):
            load_formation_job(bad)
    bad.write_text("[formation]\ndb_model = \"pitch2\"\n")             # one-cycle shorthand
    assert [(c["db_model"], c["density_scale"]) for c in load_formation_job(bad).cycles] == [("pitch2", 2.49)]
    bad.write_text("[formation]\ncycle_days = \n")
    assert main(["formation", "-q", str(bad)]) != 0
    assert "not valid TOML" in capsys.readouterr().err
