"""Batch least-squares speed and memory.

Targets: `od calibrate` (the default case, every method) end to end in at most 60 s, one precise
calibration of the day in at most 30 s, 2 GB; a 6 h arc of
30 s GPS position fixes estimating state, Cd and one burn in at most 3 s (Orekit's
BatchLSEstimator: 11-22 s on this machine for that case).
Run: python benchmarks/bench_batch.py
"""
import resource
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from measurements.simulator import simulate
from models.atmosphere import HarrisPriester
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.forces import Drag, EarthGravity, FiniteBurn, ForceModel, SolarRadiationPressure, Spacecraft, ThirdBody
from models.frames import IAU2006Rotation
from models.gravity import load_field
from models.propagation import Propagator
from models.time import Epoch
from od.estimation import BatchLeastSquares, Problem
from od.apps.calibration import CALIBRATE, load_calibration_job
from od.apps.calibration.run import run_method, scenario_for
from od.apps.study import Runner, run_study
from results import figure, record


def _position_fix_case(degree, burn):
    """6 h of 30 s position fixes (1 m) of a GRACE-like orbit: (model(estimated), x0, fixes).  The model:
    ``degree`` x ``degree`` gravity, Sun, Moon, Harris-Priester drag (Cd 2.3, 2.0 to start the estimate,
    an a-priori sigma of 1), SRP, and ``burn(spacecraft, estimated)``."""
    epoch = Epoch("2004-09-29T00:00:00")
    rot = IAU2006Rotation(epoch)
    eph = make_ephemeris("de421", epoch)
    field = load_field("GGM05S", degree)

    def model(est):
        sc = Spacecraft(450.0, 1.0, 1.2)
        drag = Drag(HarrisPriester(), sc, 2.3 if not est else 2.0, estimate_cd=est)
        drag.cd.sigma = 1.0
        return ForceModel([EarthGravity(field), ThirdBody("sun"), ThirdBody("moon"), drag,
                           SolarRadiationPressure(sc, 1.3), burn(sc, est)], rot, eph, sc)
    x0 = kepler_to_cartesian([6848137.0, 0.0015, np.radians(89.0), 2.1, 1.57, 0.0], field.gm)
    truth = Propagator(model(False)).propagate(x0, 6 * 3600.0)
    meas, _ = simulate({"S": truth}, rot, {"gps": {"enabled": False}, "slr": {"enabled": False},
                                           "gps_nav": {"enabled": True, "rate": 30.0, "sigma_position": 1.0}}, seed=3)
    return model, x0, meas


def nav_case():
    model, x0, meas = _position_fix_case(70, lambda sc, est: FiniteBurn(
        10800.0, 10864.3, mode="dv", dv=(0.0, 0.0114 if not est else 0.011, 0.0), name="burn", estimated=est))
    est = model(True)
    t0 = time.perf_counter()
    sol = BatchLeastSquares(Problem(est, x0 + np.array([30.0, -20.0, 10.0, 0.02, 0.01, -0.01]), meas,
                                    sigma_x0=(1e3, 1e3, 1e3, 1.0, 1.0, 1.0))).solve()
    wall = time.perf_counter() - t0
    dv = sol.value("burn.dv1")
    print(f"6 h of 30 s position fixes ({len(meas)} scalars), state + Cd + burn dv, 70x70: {wall:.2f} s, "
          f"{len(sol.iterations)} iterations ({', '.join('%.2f' % r['wall_s'] for r in sol.iterations)} s); "
          f"dv {dv * 100:.3f} cm/s (truth 1.140), Cd {sol.value('drag.Cd'):.3f} (truth 2.3)")
    return {"nav_batch_s": figure(wall, "s", "6 h of 30 s position fixes, 70x70, state + Cd + burn dv: the batch",
                                  "<= 2.8 s (Orekit 11-22 s)"),
            "nav_batch_iterations": figure(len(sol.iterations), "", "its iterations", "", better=""),
            "nav_batch_dv_cm_s": figure(dv * 100, "cm/s", "its estimated dv (truth 1.140 cm/s)", "", better="")}


def orekit_case():
    """The case run with Orekit's BatchLSEstimator on this machine (11.2-22 s): 6 h of 30 s position
    fixes, 120x120, Harris-Priester drag, SRP, a 60 s along-track burn of 0.1 N; the state, Cd and
    the thrust estimated from a start 100 m and 5 cm/s off."""
    model, x0, meas = _position_fix_case(120, lambda sc, est: FiniteBurn(
        10800.0, 10860.0, spacecraft=sc, mode="thrust", thrust=0.1 if not est else 0.09, direction=(0.0, 1.0, 0.0),
        name="burn", estimated=est))
    off = np.array([100.0, 0.0, 0.0, 0.0, 0.05, 0.0])
    t0 = time.perf_counter()
    sol = BatchLeastSquares(Problem(model(True), x0 + off, meas, sigma_x0=(1e3, 1e3, 1e3, 1.0, 1.0, 1.0))).solve()
    wall = time.perf_counter() - t0
    thrust = sol.value("burn.F")
    print(f"the Orekit case (6 h of position fixes, 120x120, HP drag, SRP, 60 s burn; state + Cd + thrust, from "
          f"100 m and 5 cm/s off): {wall:.2f} s, {len(sol.iterations)} iterations; thrust error "
          f"{(thrust / 0.1 - 1) * 100:+.2f} %, Cd {sol.value('drag.Cd'):.3f} (truth 2.3); converged {sol.converged}")
    return {"orekit_case_s": figure(wall, "s", "the Orekit case: 6 h of position fixes, 120x120, HP drag, SRP, a 60 s "
                                    "burn; state + Cd + thrust from 100 m and 5 cm/s off", "<= 2.8 s (Orekit 11.2-22 s)"),
            "orekit_case_iterations": figure(len(sol.iterations), "", "its iterations", "", better=""),
            "orekit_case_thrust_error_percent": figure((thrust / 0.1 - 1) * 100, "%", "its thrust error", "",
                                                       better="")}


def main():
    figs = nav_case()
    figs.update(orekit_case())
    job = load_calibration_job(None)
    out = Path(tempfile.mkdtemp(prefix="odbench-"))
    t0 = time.perf_counter()
    folder = run_study(CALIBRATE, job, out, runner=Runner(), log=lambda *a: None)    # as od calibrate runs it
    total = time.perf_counter() - t0
    rep = folder.results("calibrate")
    tm = rep["timing_s"]
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"od calibrate default, end to end: {total:.1f} s (target 60 s: {total / 60.0:.2f}x); truth propagation "
          f"{tm['truth_propagation_s']:.1f} s, tracking simulation {tm['simulation_s']:.1f} s, bootstrap "
          f"{tm['bootstrap_s']:.1f} s, report and figures {total - tm['total_s']:.1f} s")
    methods = rep["methods"]
    for name, r in methods.items():
        b = r["burns"][0] if r["burns"] else None
        print(f"  {name:>15s}: {r['wall_s']:5.1f} s" + (f"; dv error {b['error_percent']:+.3f} %" if b else "")
              + (f"; {r['iterations']} iterations" if "iterations" in r else ""))
    precise = tm["bootstrap_s"] + methods["precise"]["wall_s"]
    print(f"  one precise calibration of the day (bootstrap + batch): {precise:.1f} s (target 30 s: "
          f"{precise / 30.0:.2f}x); with the truth and tracking: {precise + tm['truth_propagation_s'] + tm['simulation_s']:.1f} s")
    print(f"  peak memory of this process: {peak:.0f} MB")
    scen, x0 = scenario_for(job, job.case.seed)          # the scenario the run built, kept in this process
    ekf = run_method("precise-ekf", scen, x0)
    print(f"  EKF + RTS smoother on the same case: {ekf.wall_s:.1f} s, {ekf.details['measurements_per_s']:.0f} "
          f"measurements/s, 3D orbit RMS {ekf.orbit['rms_3d_m'] * 100:.2f} cm, dv error "
          f"{ekf.burns[0]['error_percent']:+.3f} % (batch {methods['precise']['burns'][0]['error_percent']:+.3f} %)")
    shutil.rmtree(out, ignore_errors=True)
    figs.update(calibrate_s=figure(total, "s", "`od calibrate`, the main job, end to end (every method)", "<= 60 s"),
                precise_s=figure(precise, "s", "one precise calibration of the day (bootstrap + batch)", "<= 30 s"),
                precise_dv_error_percent=figure(abs(methods["precise"]["burns"][0]["error_percent"]), "%",
                                                "the precise method's dv error against the truth (absolute)", ""),
                peak_memory_mb=figure(peak, "MB", "peak memory of the process", "<= 2048 MB"))
    print(f"wrote {record('bench_batch', figs)}")


if __name__ == "__main__":
    main()
