"""iSAM2 incremental updates against re-solving the robust factor graph after every block.

Case: 2 h (and 4 h) of 30 s GPS code + phase for a GRACE-like orbit (truth 30x30 + HP drag + SRP +
Sun/Moon; 1 % of pseudoranges with 5-50 m gross errors, a few metre-level phase outliers), the
robust (Huber) smoother estimating state, Cd, Cr, clocks and ambiguities.  New data arrive in
10-minute blocks; after each block the user wants the current estimate.  Reference: a
Levenberg-Marquardt re-solve of all data so far, warm-started from the previous block's state.
Prints the wall time, the propagations, and the 3D orbit RMS against the truth of both ways.
Run: python benchmarks/bench_isam2.py
"""
import time

import numpy as np

from measurements.gps import almanac_constellation
from measurements.simulator import simulate
from models.atmosphere import HarrisPriester
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.forces import Drag, EarthGravity, ForceModel, SolarRadiationPressure, Spacecraft, ThirdBody
from models.frames import IAU2006Rotation
from models.gravity import load_field
from models.propagation import Propagator
from models.time import Epoch
from od.estimation import Problem, RobustSmoother
from results import figure, record

EPOCH = Epoch("2004-09-29T00:00:00")
OUTLIERS = {"outlier_fraction_code": 0.01, "outlier_min": 5.0, "outlier_max": 50.0,
            "outlier_fraction_phase": 0.002, "phase_outlier_min": 1.0, "phase_outlier_max": 5.0}


def model(estimate):
    sc = Spacecraft(450.0, 1.0, 1.2)
    drag = Drag(HarrisPriester(), sc, 2.0 if estimate else 2.3, estimate_cd=estimate)
    srp = SolarRadiationPressure(sc, 1.0 if estimate else 1.3, estimate_cr=estimate)
    if estimate:
        drag.cd.sigma, srp.cr.sigma = 1.0, 0.5
    return ForceModel([EarthGravity(load_field("GGM05S", 30)), ThirdBody("sun"), ThirdBody("moon"), drag, srp],
                      IAU2006Rotation(EPOCH), make_ephemeris("de421", EPOCH), sc)


def main():
    x0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], 3.986004415e14)
    err = np.array([20.0, -15.0, 10.0, 0.01, -0.01, 0.005])
    figs = {}
    for hours in (2.0, 4.0):
        T = hours * 3600.0
        truth_model, est = model(False), model(True)
        truth = Propagator(truth_model).propagate(x0, T)
        gps = almanac_constellation(est.rotation)
        meas, _ = simulate({"S": truth}, truth_model.rotation, {"slr": {"enabled": False}, "gps": OUTLIERS}, seed=31)
        ts = np.linspace(0.0, T, 300)

        def rms(traj):
            return float(np.sqrt(np.mean(np.sum((traj.state(ts)[:, :3] - truth.state(ts)[:, :3]) ** 2, 1))))
        t0 = time.perf_counter()
        sm = RobustSmoother(Problem(est, x0 + err, meas, gps=gps, kinds=("gps_code", "gps_phase")))
        inc = sm.solve_incremental(chunk=600.0)
        t_inc = time.perf_counter() - t0
        t0 = time.perf_counter()
        x, props = x0 + err, 0
        for edge in np.arange(600.0, T + 1.0, 600.0):
            r = RobustSmoother(Problem(model(True), x, meas.subset(meas.t <= edge), gps=gps, kinds=("gps_code", "gps_phase"),
                                       t_end=T))
            sol = r.solve()
            x, props = sol.values[:6], props + r.propagations
        t_re = time.perf_counter() - t0
        blocks = len(inc.history)
        print(f"{hours:.0f} h, {len(meas)} measurements, {blocks} blocks of 10 min:")
        print(f"  iSAM2 incremental : {t_inc:6.1f} s ({t_inc / blocks:.2f} s per block), {sm.propagations} propagations, "
              f"orbit RMS {rms(inc.trajectory) * 1e3:.2f} mm")
        print(f"  LM re-solve/block : {t_re:6.1f} s ({t_re / blocks:.2f} s per block), {props} propagations, "
              f"orbit RMS {rms(sol.trajectory) * 1e3:.2f} mm")
        print(f"  ratio (re-solve / iSAM2): {t_re / t_inc:.1f}x")
        h = f"{hours:.0f}h"
        figs[f"isam2_{h}_s"] = figure(t_inc, "s", f"iSAM2, {hours:.0f} h of GPS code + phase with outliers, "
                                      f"{blocks} ten-minute blocks: all block estimates", "")
        figs[f"resolve_over_isam2_{h}"] = figure(t_re / t_inc, "x", f"re-solving after every block over iSAM2 "
                                                 f"({hours:.0f} h)", "iSAM2 where it helps: > 1", better="higher")
        figs[f"isam2_{h}_orbit_rms_mm"] = figure(rms(inc.trajectory) * 1e3, "mm", f"iSAM2's orbit RMS against the truth "
                                                 f"({hours:.0f} h)", "")
    print(f"wrote {record('bench_isam2', figs)}")


if __name__ == "__main__":
    main()
