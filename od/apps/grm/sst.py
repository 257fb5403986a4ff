"""The SST stage: integrated one-way Doppler and instantaneous range-rate over the whole arc (GRM §2.5, §3.5).

At every receive epoch t_i = i h (i = 1..n) each satellite receives the other's signal; the
two one-way ranges come from light-time solutions in the inertial frame (eqs. 2.11-2.12),
their mean is the path length (2.13) and its difference over h the integrated range-rate
(2.14); the instantaneous range-rate is eq. 2.15.  The light time at the first epoch looks
a millisecond before the arc's start: the ephemeris' first interval is extrapolated there.
Computed on the truth orbits and, when the nominal stage has run, on the nominal orbits
(nominal minus true, Fig. 3.11).
"""
from __future__ import annotations

import numpy as np

from measurements.geometry import isl_instantaneous, one_way_ranges
from models.constants import C_LIGHT
from models.propagation import UniformTrajectory

from ..study.ephemeris_files import write_parquet_columns
from .truth import load_truth

MARGIN = 0.01              #: s, extrapolation allowed before the arc's start (light time ~1 ms)
CONVERGED_M = 1e-6         #: m, |rho - c tau| of a converged light-time solution


def _margin(trajs):
    return [UniformTrajectory(tr.t, tr.x, tr.a, tr.epoch, margin=MARGIN) for tr in trajs]


def sst_series(job, trajs):
    """All SST series of a pair of trajectories at the receive epochs h..duration."""
    a, b = _margin(trajs)
    h = job.step
    t_all = np.arange(0, job.n_steps + 1) * h
    rho_a, rho_b, info = one_way_ranges(a, b, t_all)
    res_a = np.abs(rho_a - C_LIGHT * info["tof_s"][0])
    res_b = np.abs(rho_b - C_LIGHT * info["tof_s"][1])
    rate_a = np.diff(rho_a) / h
    rate_b = np.diff(rho_b) / h
    inst = isl_instantaneous(a, b, t_all[1:])
    return {"t": t_all[1:], "rate_A": rate_a, "rate_B": rate_b, "rate": 0.5 * (rate_a + rate_b),
            "inst": inst["range_rate"], "range": inst["range"], "tof_A": info["tof_s"][0][1:], "tof_B": info["tof_s"][1][1:],
            "nonconverged_A": int(np.sum(res_a > CONVERGED_M)), "nonconverged_B": int(np.sum(res_b > CONVERGED_M)),
            "worst_residual_m": float(max(res_a.max(), res_b.max())),
            "iterations": int(max(info["iterations"]))}


def _band(x):
    return [float(np.min(x)), float(np.max(x))]


def sst_stage(job, ctx) -> dict:
    """Integrated one-way Doppler and instantaneous range-rate on both links, true (and nominal, when the
    nominal stage has run)."""
    import time
    truth_folder, nominal_folder, folder = ctx.input("truth"), ctx.input("nominal"), ctx.path
    t0 = time.perf_counter()
    truth = load_truth(job, truth_folder)
    s = sst_series(job, truth)
    seconds_truth = time.perf_counter() - t0
    day = 86400.0
    first = s["t"] <= 2 * day
    last = s["t"] >= s["t"][-1] - 2 * day
    res = {"epochs": int(s["t"].size), "seconds_truth": seconds_truth,
           "range_rate_first_2_days_m_s": _band(s["inst"][first]), "range_rate_last_2_days_m_s": _band(s["inst"][last]),
           "one_way_difference_um_s": _band((s["rate_A"] - s["rate_B"]) * 1e6),
           "one_way_minus_instantaneous_first_last_2_days_mm_s": [_band((s["rate"] - s["inst"])[first] * 1e3),
                                                                 _band((s["rate"] - s["inst"])[last] * 1e3)],
           "one_way_minus_instantaneous_mm_s": {"A": _band((s["rate_A"] - s["inst"]) * 1e3),
                                                "B": _band((s["rate_B"] - s["inst"]) * 1e3),
                                                "average": _band((s["rate"] - s["inst"]) * 1e3)},
           "tof_minus_1ms_us": {"A": _band((s["tof_A"] - 1e-3) * 1e6), "B": _band((s["tof_B"] - 1e-3) * 1e6)},
           "nonconverged": {"A": s["nonconverged_A"], "B": s["nonconverged_B"]},
           "worst_light_time_residual_m": s["worst_residual_m"], "light_time_iterations": s["iterations"]}
    cols = {k: s[k] for k in ("t", "rate_A", "rate_B", "rate", "inst", "tof_A", "tof_B", "range")}
    if nominal_folder is not None and (nominal_folder / "stage.json").exists():
        from .nominal import load_nominal
        t1 = time.perf_counter()
        n = sst_series(job, load_nominal(job, nominal_folder))
        res["seconds_nominal"] = time.perf_counter() - t1
        res["nominal_minus_true_mm_s"] = {"A": _band((n["rate_A"] - s["rate_A"]) * 1e3),
                                          "B": _band((n["rate_B"] - s["rate_B"]) * 1e3)}
        res["nominal_nonconverged"] = {"A": n["nonconverged_A"], "B": n["nonconverged_B"]}
        cols.update({"nominal_rate_A": n["rate_A"], "nominal_rate_B": n["rate_B"], "nominal_rate": n["rate"]})
    write_parquet_columns(folder / "sst.parquet", cols, {"h_s": job.step, "epoch_utc": job.epoch.iso("UTC")})
    from .figures import sst_plots
    sst_plots(job, cols, folder)
    return res


def load_sst(folder):
    import pyarrow.parquet as pq
    table = pq.read_table(folder / "sst.parquet")
    return {c: table.column(c).to_numpy() for c in table.column_names}


def report_section(job, f):
    out = ["## SST range-rates over the arc (§2.5, §3.5, Figs. 3.4-3.11)", "",
           f"{f['epochs']:,} receive epochs on each link; truth SST computed in {f['seconds_truth']:.1f} s"
           + (f", nominal in {f['seconds_nominal']:.1f} s" if "seconds_nominal" in f else "") + ".", "",
           "| quantity | this run | study |", "|---|---|---|"]
    r0, r1 = f["range_rate_first_2_days_m_s"], f["range_rate_last_2_days_m_s"]
    out.append(f"| instantaneous range-rate, first / last 2 days [m/s] | {r0[0]:+.3f}..{r0[1]:+.3f} / "
               f"{r1[0]:+.3f}..{r1[1]:+.3f} | ±0.8 growing to ±0.9 |")
    d = f["one_way_difference_um_s"]
    out.append(f"| rate A minus rate B [um/s] | {d[0]:+.1f}..{d[1]:+.1f} | ±100 |")
    for k, lab in (("A", "satellite 1 one-way"), ("B", "satellite 2 one-way"), ("average", "average")):
        b = f["one_way_minus_instantaneous_mm_s"][k]
        out.append(f"| {lab} minus instantaneous [mm/s] | {b[0]:+.2f}..{b[1]:+.2f} | +2.5/-3.5 |")
    if "one_way_minus_instantaneous_first_last_2_days_mm_s" in f:
        b0, b1 = f["one_way_minus_instantaneous_first_last_2_days_mm_s"]
        out.append(f"| average minus instantaneous, first / last 2 days [mm/s] | {b0[0]:+.2f}..{b0[1]:+.2f} / "
                   f"{b1[0]:+.2f}..{b1[1]:+.2f} | +2.5/-3.5 |")
    for k in ("A", "B"):
        b = f["tof_minus_1ms_us"][k]
        out.append(f"| time of flight minus 1 ms, {k} [us] | {b[0]:+.3f}..{b[1]:+.3f} | ~1 us variations |")
    if "nominal_minus_true_mm_s" in f:
        for k in ("A", "B"):
            b = f["nominal_minus_true_mm_s"][k]
            out.append(f"| nominal minus true one-way, {k} [mm/s] | {b[0]:+.2f}..{b[1]:+.2f} | below ±35 |")
    nc = f["nonconverged"]
    out.append(f"| non-converged light-time solutions A / B | {nc['A']} / {nc['B']} (worst residual "
               f"{f['worst_light_time_residual_m']:.1e} m) | 15 on link B |")
    out += ["", "![sst](sst/fig3_4_to_3_8.png)", "![sst](sst/fig3_9_to_3_11.png)", ""]
    return out
