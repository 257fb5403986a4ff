"""SGP4 mean-element fitting: accuracy, speed, prediction error growth.

Case: 500 km circular, i = 89 deg, GGM05S 120x120 with Harris-Priester drag and SRP
with shadow; six orbits at 10-minute sampling.  Targets: position RMS <= 250 m (Orekit's TLE
generation: about 247 m) in <= 50 ms (Orekit: about 0.1 s).  Orekit's converters report the RMS over
residual components (its getRMS(): sqrt(sum dr_k^2 / 3N)), so the line prints that per-coordinate
figure beside the 3D RMS sqrt(mean |dr|^2).  The fit residual is SGP4's own floor (no tesserals:
C22 alone leaves ~170 m 3D on this orbit); it depends on where the arc starts relative to Greenwich,
so the RMS is also printed over a sweep of the node.  Also: the SGP4 prediction error
against the numerical truth over seven days, with B* free and with B* fixed (zero).
Also through the command line: ``od tle fit --ephemeris`` on this truth written as an OEM, the
fit time the command reports (its own process, cold) and the command's wall time.
Run: python benchmarks/bench_tle.py
"""
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from models.atmosphere import HarrisPriester
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.forces import Drag, EarthGravity, ForceModel, SolarRadiationPressure, Spacecraft
from models.frames import IAU2006Rotation
from models.gravity import load_field
from models.propagation import Propagator
from models.tle import SGP4
from models.time import Epoch
from od.apps.study.ephemeris_files import write_oem
from od.estimation.tlefit import fit_trajectory
from results import figure, record

EPOCH = Epoch("2004-09-29T00:00:00")


def main():
    field = load_field("GGM05S", 120)
    sc = Spacecraft(450.0, 1.0, 1.0)
    model = ForceModel([EarthGravity(field), Drag(HarrisPriester(), sc, 2.3), SolarRadiationPressure(sc, 1.3)],
                       IAU2006Rotation(EPOCH), make_ephemeris("de421", EPOCH), sc)
    x0 = kepler_to_cartesian([6878137.0, 0.0, np.radians(89.0), 0.3, 0.0, 0.1], field.gm)
    truth = Propagator(model).propagate(x0, 7.5 * 86400.0)
    fit_trajectory(truth, EPOCH)                                  # warm-up
    # a physical B* = Cd A / (2 m) rho0, rho0 = 0.15696615 kg/m^2/ER (Vallado): 4.0e-4 for this spacecraft
    bstar_phys = 2.3 * 1.0 / (2 * 450.0) * 0.15696615
    times, rms, week = {}, {}, {}
    for label, kw in (("B* free", {}), ("B* fixed (0)", {"fit_bstar": False}),
                      ("B* with a-priori", {"bstar": bstar_phys, "bstar_sigma": 1e-4})):
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            f = fit_trajectory(truth, EPOCH, **kw)
            best = min(best, time.perf_counter() - t0)
        times[label], rms[label] = best, (f.rms_position_m, f.rms_component_m)
        r = f.rms_rtn_m
        print(f"{label:>13}: fit RMS {f.rms_position_m:.1f} m 3D, {f.rms_component_m:.1f} m per coordinate "
              f"(R {r[0]:.1f}, T {r[1]:.1f}, N {r[2]:.1f}) in "
              f"{best * 1e3:.1f} ms; B* {f.tle.bstar:.3e}; mean a {f.mean_sma_m / 1e3:.4f} km +- {f.mean_sma_sigma_m:.2f} m")
        days = np.arange(0.0, 7.01, 0.25)
        tt = days * 86400.0
        rg, _ = SGP4(f.tle).gcrf(EPOCH + tt)
        err = np.linalg.norm(rg[0] - truth.state(tt)[:, :3], axis=1)
        week[label] = err[-1]
        print(f"{'':>15}prediction error vs truth: " + ", ".join(f"day {d:.0f}: {e / 1e3:.2f} km"
                                                                  for d, e in zip(days[::4], err[::4])))
    figs = {"fit_ms": figure(times["B* free"] * 1e3, "ms", "TLE fit, six orbits at 10 min, B* free (API, warm)",
                             "<= 50 ms (Orekit 60-120 ms)"),
            "fit_rms_m": figure(rms["B* free"][0], "m", "its position RMS, 3D", ""),
            "fit_rms_coordinate_m": figure(rms["B* free"][1], "m", "its position RMS per coordinate (Orekit's getRMS)",
                                           "<= 250 m (Orekit about 247 m)")}
    figs["prediction_7d_km"] = figure(week["B* free"] / 1e3, "km", "SGP4 prediction error after 7 days against the "
                                      "truth: B* free / fixed at 0 / with a physical a-priori", "",
                                      text=" / ".join(f"{week[k] / 1e3:.0f}" for k in week) + " km")
    figs.update(_cli(truth))
    fits = []
    for raan in np.radians(np.arange(0.0, 180.0, 30.0)):
        x0 = kepler_to_cartesian([6878137.0, 0.0, np.radians(89.0), raan, 0.0, 0.1], field.gm)
        fits.append(fit_trajectory(Propagator(model).propagate(x0, 0.45 * 86400.0), EPOCH))
    d3 = np.array([f.rms_position_m for f in fits])
    dc = np.array([f.rms_component_m for f in fits])
    print(f"node sweep 0-150 deg (B* free): 3D RMS {d3.min():.0f}-{d3.max():.0f} m (mean {d3.mean():.0f}); "
          f"per coordinate {dc.min():.0f}-{dc.max():.0f} m (mean {dc.mean():.0f})")
    figs["sweep_rms_coordinate_m"] = figure(dc.mean(), "m", "per-coordinate RMS, mean over a sweep of the node", "")
    print(f"wrote {record('bench_tle', figs)}")


def _cli(truth) -> dict:
    """``od tle fit --ephemeris`` on the first 0.45 day of the truth as an OEM, in its own process."""
    with tempfile.TemporaryDirectory() as tmp:
        t = np.arange(0.0, 0.45 * 86400.0, 60.0)
        write_oem(Path(tmp) / "truth.oem", EPOCH, t, truth.state(t), "truth")
        od = Path(sys.executable).with_name("od")
        cmd = [str(od) if od.exists() else sys.executable, *([] if od.exists() else ["-m", "od"]), "tle", "fit",
               "--ephemeris", str(Path(tmp) / "truth.oem"), "-o", str(Path(tmp) / "runs"), "-q"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        fit = json.loads(next((Path(tmp) / "runs").glob("*/fit.json")).read_text())
    print(f"od tle fit --ephemeris (its own process): fit {fit['wall_s'] * 1e3:.1f} ms, command {wall:.2f} s wall")
    return {"cli_fit_ms": figure(fit["wall_s"] * 1e3, "ms", "the same fit through `od tle fit --ephemeris` (cold process)",
                                 "<= 50 ms"),
            "cli_wall_s": figure(wall, "s", "`od tle fit --ephemeris`, the whole command (imports, read, fit, write)", "")}

if __name__ == "__main__":
    main()
