"""Tracking simulation speed and the GRM one-way Doppler figures.

Target: one day of 30 s GPS code + phase (all visible satellites) plus SLR from the
shipped stations for one LEO, from a stored trajectory, in at most 5 s.
Run: python benchmarks/bench_measurements.py
"""
import time

import numpy as np

from measurements.geometry import integrated_doppler, isl_instantaneous
from measurements.simulator import simulate
from models.files import DATA_DIR
from models.propagation import Propagator, SampledTrajectory
from od.apps.simulate import load_simulate_job as load_job
from results import figure, record


def main():
    job = load_job(None)
    sat = job.satellites[0]
    model = job.force_model(sat)
    traj = Propagator(model).propagate(sat.x0, 86400.0)
    tg = np.arange(0.0, 86400.0 + 1e-9, 10.0)
    stored = SampledTrajectory(tg, traj.state(tg))            # as read back from an ephemeris file
    simulate({"warm": stored}, model.rotation, {"span": [0.0, 600.0]})
    for label, tr in (("propagated trajectory", traj), ("stored 10 s ephemeris", stored)):
        t0 = time.perf_counter()
        meas, rep = simulate({sat.name: tr}, model.rotation, {"gps": {"rate": 30.0}}, seed=1)
        wall = time.perf_counter() - t0
        print(f"{label:>24}: {len(meas)} measurements (code {rep.counts[f'gps {sat.name}: code']}, "
              f"SLR {rep.counts[f'slr {sat.name}: normal points']} in {rep.counts[f'slr {sat.name}: passes']} passes) "
              f"in {wall:.2f} s")
    figs = {"day_simulation_s": figure(wall, "s", "one day of 30 s GPS code + phase + SLR for one LEO, from a stored "
                                       "10 s ephemeris", "<= 5 s"),
            "day_measurements": figure(len(meas), "", "its measurements", "", better="")}
    # GRM study: integrated one-way Doppler, one day at h = 4 s
    grm = load_job(DATA_DIR / "jobs" / "grm_true_orbits.toml")
    t0 = time.perf_counter()
    trajs = [Propagator(grm.force_model(s)).propagate(s.x0, 86400.0) for s in grm.satellites]
    tp = time.perf_counter() - t0
    t = np.arange(8.0, 86400.0 + 1e-9, 4.0)
    t0 = time.perf_counter()
    od = integrated_doppler(trajs[0], trajs[1], t, 4.0)
    to = time.perf_counter() - t0
    d = od["rate"] - isl_instantaneous(trajs[0], trajs[1], t)["range_rate"]
    ab = od["rate_A"] - od["rate_B"]
    print(f"GRM one day (GGM05S 180x180, Table 2.1/2.4): propagation {tp:.1f} s, {t.size} one-way Doppler points "
          f"in {to:.2f} s, {od['iterations']} light-time iterations, worst residual {od['residual_m']:.1e} m")
    print(f"  one-way Doppler - instantaneous: +{d.max() * 1e3:.2f} / {d.min() * 1e3:.2f} mm/s (study +2.5 / -3.5)")
    print(f"  satellite 1 - satellite 2: +-{np.abs(ab).max() * 1e6:.0f} um/s (study +-100)")
    figs.update(grm_doppler_s=figure(to, "s", "GRM one-way Doppler, one day at 4 s (21,600 points)", ""),
                grm_doppler_minus_instantaneous_max_mm_s=figure(d.max() * 1e3, "mm/s", "GRM one-way Doppler minus "
                                                                "instantaneous range-rate, largest", "study +2.5", better=""),
                grm_doppler_minus_instantaneous_min_mm_s=figure(d.min() * 1e3, "mm/s", "... smallest", "study -3.5",
                                                                better=""))
    print(f"wrote {record('bench_measurements', figs)}")


if __name__ == "__main__":
    main()
