"""Drag-free control speed: one revolution of one case, the six cases of Tables 4.6-4.7, and the
right-hand side's parts; ratios against the interpreted controller loop (the same code, run by
Python, on a short span) and against the study's Cray X-MP/24 (86 CPU s per revolution).

    python benchmarks/bench_dragfree.py [--mission-orbits N]

``--mission-orbits N`` also times N revolutions of the direct mission integration without records,
and extrapolates to the six months (2953 revolutions).
"""
import argparse
import time
from dataclasses import replace

import numpy as np

from od.apps.dragfree import dynamics as D
from od.apps.dragfree.job import load_dragfree_job
from od.apps.dragfree.run import simulate_case, simulation
from od.apps.dragfree.simulation import orbit_period
from results import figure, record

CRAY_S_PER_ORBIT = 86.0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--mission-orbits", type=float, default=0.0)
    args = ap.parse_args()
    job = load_dragfree_job()
    P = orbit_period(job.gm, job.r0, job.v0)
    case = job.cases()[0]
    simulation(job, case, 60.0).run(60.0)                       # compile (cached on disk after the first run)
    # the interpreted reference on 30 s, the compiled loop on the same 30 s
    span = 30.0
    t = time.perf_counter()
    simulation(job, case, span, compiled=False).run(span)
    t_py = time.perf_counter() - t
    t = time.perf_counter()
    simulation(job, case, span).run(span)
    t_c = time.perf_counter() - t
    print(f"30 s of high 95 %: interpreted controller loop {t_py:.3f} s, compiled {t_c * 1e3:.1f} ms "
          f"(x{t_py / t_c:.0f})")
    # the right-hand side's parts
    sim = simulation(job, case, 60.0)
    par, inputs = sim.par, sim.inputs
    off, rec, ca = inputs.tables[:3]
    dy, diag, wk, R, thr = np.empty(12), np.empty(5), np.empty(36), np.empty((3, 3)), np.zeros(3)
    y = sim.y.copy()
    n = 20000
    D.rhs(0.0, y, par, 5, 5, off, rec, ca, inputs.weather, inputs.sun, thr, 0.0, 0.0, 2000.0, dy, diag, wk, R)
    t = time.perf_counter()
    for i in range(n):
        D.rhs(0.1 * i, y, par, 5, 5, off, rec, ca, inputs.weather, inputs.sun, thr, 0.0, 0.0, 2000.0, dy, diag, wk, R)
    print(f"right-hand side called from Python (dispatch included): {(time.perf_counter() - t) / n * 1e6:.2f} us")
    # one revolution of each case
    print(f"\none revolution ({P:.1f} s) per case, compiled:")
    total = 0.0
    for c in job.cases():
        r = simulate_case(job, replace(c, orbits=1.0))
        f = r["results"]
        total += f["seconds"]
        print(f"  {c.key:22s} {f['seconds']:.2f} s, {f['firings']} firings, {r['steps'].shape[0]} steps "
              f"(Cray X-MP: {CRAY_S_PER_ORBIT:.0f} s, x{CRAY_S_PER_ORBIT / f['seconds']:.0f})")
    print(f"the six cases, one revolution each, one process: {total:.2f} s (target <= 10 s)")
    figs = {"controller_speedup": figure(t_py / t_c, "x", "the compiled controller loop over the interpreted one "
                                         "(30 s of high 95 %)", "", better="higher"),
            "six_cases_s": figure(total, "s", "the six cases of Tables 4.6-4.7, one revolution each, one process",
                                  "<= 10 s"),
            "per_revolution_s": figure(total / 6, "s", "one revolution of one case (the Cray X-MP/24: 86 s)", "")}
    if args.mission_orbits > 0:
        sim = simulation(job, case, args.mission_orbits * P)
        t = time.perf_counter()
        sim.run(args.mission_orbits * P, record=False, chunk=86400.0)
        el = time.perf_counter() - t
        print(f"\nmission integration without records: {el / args.mission_orbits:.3f} s per revolution; "
              f"2953 revolutions: {el / args.mission_orbits * 2953 / 60:.1f} min (target <= 30 min)")
        figs["mission_min"] = figure(el / args.mission_orbits * 2953 / 60, "min", "the six-month mission (2953 "
                                     "revolutions) at this rate, one level", "<= 30 min")
    print(f"wrote {record('bench_dragfree', figs)}")


if __name__ == "__main__":
    main()
