"""GRM study speed: the 360x360 acceleration, the compiled fixed-step loop against the Python loop, the
order-8 PEC loop against the study's order-10 PECE, the public single-point call's overhead, and the SST
light-time solutions.

Ratios are against a reference run in the same process.  The 32-day figures of a full ``od grm`` run
(its stage.json) are printed when a study folder is given:  python benchmarks/bench_grm.py [runs/grm-study]
"""
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from models.forces import EarthGravity, ForceModel
from models.frames import ConstantRateRotation
from models.gravity import field_acceleration, load_field
from models.propagation import Propagator
from models.time import Epoch
from results import figure, record

X0 = np.array([262.16184162, -150104.5682242, 6515224.696995, -4.81851974e-2, -7816.577574349, -179.5770526472])
REF = np.array([6523600.811305, 0.0, math.pi / 2, math.pi / 2, 0.0, 1.593311064614, 0.0, 0.0, 1.1963632130262e-3, 0.0])
CRAY_S = 19.2 * 3600.0      #: the study's truth run on the Cray X-MP/24 (both satellites)


def best(fn, n, reps=7):
    fn()
    b = math.inf
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        b = min(b, (time.perf_counter() - t) / n)
    return b


def pec_runs(model):
    """Order-8 PEC (one evaluation a step) against the study's order-10 PECE over one hour at 360x360:
    wall time, and both errors against an order-12 PECE run at 1 s."""
    def run(order, step, corrector):
        p = Propagator(model, method="abm", step=step, order=order, encke=True, reference=REF, corrector=corrector)
        p.propagate(X0, 40.0)
        t = time.perf_counter()
        tr = p.propagate(X0, 3600.0)
        return tr, time.perf_counter() - t, p.stats["evaluations"]
    fine, _, _ = run(12, 1.0, "pece")
    tt = np.arange(0.0, 3600.0 + 1e-9, 4.0)
    err = {}
    for order, corrector in ((10, "pece"), (8, "pec")):
        tr, wall, ev = run(order, 4.0, corrector)
        err[corrector] = (np.abs(tr.state(tt)[:, :3] - fine.state(tt)[:, :3]).max(), wall, ev)
    e10, w10, n10 = err["pece"]
    e8, w8, n8 = err["pec"]
    print(f"  order-8 PEC: {n8} evaluations in {w8:.2f} s against order-10 PECE's {n10} in {w10:.2f} s "
          f"(ratio {w10 / w8:.2f}x); error against order 12 at 1 s: PEC {e8 * 1e3:.2f} mm, PECE {e10 * 1e3:.2f} mm")
    per_sat = w8 / 3600.0 * 2764800.0
    print(f"  32 days in PEC at this rate: {per_sat / 60:.1f} min per satellite ({CRAY_S / per_sat:.0f}x the Cray)")
    return {"pec_error_mm": figure(e8 * 1e3, "mm", "order-8 PEC at 4 s, one hour at 360x360: error against order 12 "
                                   "at 1 s", ""),
            "pece_error_mm": figure(e10 * 1e3, "mm", "the study's order-10 PECE, the same", ""),
            "pec_32_days_min": figure(per_sat / 60, "min", "32 days in order-8 PEC at this rate, one satellite", "")}


def main():
    figs = {}
    r = np.array([1.2e6, 2.3e6, 6.0e6])
    out = np.empty(3)
    print("public GravityField.acceleration(r) against the bare kernel (one point):")
    for N in (2, 180, 360):
        f = load_field("GGM05S", N, synthetic=N > 180)
        off, rec, ca, _ = f.tables
        tk = best(lambda: field_acceleration(r[0], r[1], r[2], f.gm, f.radius, N, N, off, rec, ca, out), 20000 if N == 2 else 300)
        tp = best(lambda: f.acceleration(r), 20000 if N == 2 else 300)
        print(f"  {N:3d}x{N:<3d} kernel {tk * 1e6:8.2f} us  public {tp * 1e6:8.2f} us  overhead {(tp - tk) * 1e6:6.2f} us")
        figs[f"api_overhead_{N}_us"] = figure((tp - tk) * 1e6, "us", f"the public call's overhead above the kernel, "
                                              f"{N}x{N}", "<= 2 us")
    rot = ConstantRateRotation(Epoch("1990-01-01T00:00:00"), 100.3399460)
    print("\nfixed-step order-10 Adams PECE at 4 s, Encke about the Table 2.3 reference, one hour:")
    for N in (180, 360):
        field = load_field("GGM05S", N, synthetic=N > 180).with_constants(3.986004404e14, 6378137.0)
        model = ForceModel([EarthGravity(field)], rot)
        off, rec, ca, _ = field.tables
        tk = best(lambda: field_acceleration(r[0], r[1], r[2], field.gm, field.radius, N, N, off, rec, ca, out), 300)
        runs = {}
        for label, kw in (("compiled loop", {"reference": REF}), ("Python loop", {"compiled": False})):
            p = Propagator(model, method="abm", step=4.0, order=10, encke=True, **kw)
            p.propagate(X0, 40.0)
            t = time.perf_counter()
            p.propagate(X0, 3600.0)
            wall = time.perf_counter() - t
            runs[label] = (wall, p.stats["evaluations"])
        wc, ec = runs["compiled loop"]
        wp, ep = runs["Python loop"]
        print(f"  {N}x{N}: kernel {tk * 1e6:.0f} us/acceleration; compiled loop {wc:.2f} s, {ec} evaluations "
              f"({wc / ec * 1e6:.0f} us each); Python loop {wp:.2f} s, {ep} evaluations ({wp / ep * 1e6:.0f} us each); "
              f"speed-up {wp / wc:.2f}x")
        figs[f"abm_{N}_us_per_evaluation"] = figure(wc / ec * 1e6, "us", f"the compiled Adams loop at {N}x{N}, per "
                                                    "evaluation", "")
        figs[f"abm_{N}_speedup"] = figure(wp / wc, "x", f"the compiled loop over the Python loop, {N}x{N}", "",
                                          better="higher")
        if N == 360:
            per_sat = wc / 3600.0 * 2764800.0
            print(f"  32 days at this rate: {per_sat / 60:.1f} min per satellite, both on two cores "
                  f"{per_sat / 60:.1f} min ({CRAY_S / per_sat:.0f}x the Cray's 19.2 h)")
            figs["truth_32_days_min"] = figure(per_sat / 60, "min", "the 32-day 360x360 truth at this rate, both "
                                               "satellites on two cores (the Cray X-MP/24: 19.2 h)", "<= 6 min")
            figs.update(pec_runs(model))
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        for stage in ("truth", "nominal", "sst", "recovery"):
            p = folder / stage / "stage.json"
            if p.exists():
                info = json.loads(p.read_text())
                extra = f"  ({CRAY_S / info['seconds']:.0f}x the Cray)" if stage == "truth" else ""
                print(f"full study {stage}: {info['seconds']:.0f} s{extra}")
    print(f"wrote {record('bench_grm', figs)}")


if __name__ == "__main__":
    main()
