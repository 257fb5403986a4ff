"""``report.md`` of ``od dragfree``: Tables 4.6-4.8 beside the study, the attitude law, the adaptive
switch, the law-off case and the directly integrated mission."""
from __future__ import annotations

import math

from ..study.report import Report
from .tables import STUDY, STUDY_DENSITY, STUDY_DRAG, TABLE_4_8

ROWS = [("imparted velocity [mm/s]", "imparted_velocity_mm_s", "{:.5f}"), ("firings per orbit", "firings", "{:d}"),
        ("fuel per orbit [kg]", "fuel_kg", "{:.5f}"), ("six-month fuel [kg]", "six_month_kg", "{:.1f}"),
        ("maximum thrust time [ms]", "max_thrust_ms", "{:.2f}"), ("minimum thrust time [ms]", "min_thrust_ms", "{:.2f}"),
        ("maximum coast time [s]", "max_coast_s", "{:.3f}"), ("minimum coast time [s]", "min_coast_s", "{:.3f}"),
        ("total thrust time per orbit [s]", "total_thrust_s", "{:.3f}"),
        ("maximum estimated drag [um/s^2]", "max_drag_estimate_um_s2", "{:.2f}"),
        ("minimum estimated drag [um/s^2]", "min_drag_estimate_um_s2", "{:.2f}")]


def _fmt(fmt, v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(int(v)) if fmt == "{:d}" else fmt.format(v)


def _cases(summary, activity, variant):
    return [f for f in summary["cases"].values() if f["activity"] == activity and f["variant"] == variant]


def _density_section(r, job, summary):
    r.heading("Density and drag at 160 km (§4.4.2, Figs. 4.8-4.15)")
    rows = []
    p = job.physical
    for act in job.activities:
        b = summary["density_band"][act.name]
        cs = _cases(summary, act.name, "constant")
        drag = [min(c["drag_t_um_s2"][0] for c in cs), max(c["drag_t_um_s2"][1] for c in cs)] if cs else [math.nan] * 2
        dens = [min(c["density"][0] for c in cs), max(c["density"][1] for c in cs)] if cs else [math.nan] * 2
        sd = STUDY_DENSITY.get(act.name)
        sg = STUDY_DRAG.get(act.name)
        implied = "-"
        if sd:
            v2 = 7.81e3 ** 2                       # m^2/s^2: the speed relative to the co-rotating atmosphere
            k = [0.5 * p.cd * p.area / m * v2 for m in (max(job.fuel_mass), min(job.fuel_mass))]
            implied = f"{k[0] * sd[0] * 1e6:.0f}-{k[0] * sd[1] * 1e6:.0f}; {k[1] * sd[0] * 1e6:.0f}-{k[1] * sd[1] * 1e6:.0f}"
        rows.append([act.label, act.epoch.iso("UTC", 0), f"{b['f107']:.0f} / {b['f107a']:.0f} / {b['kp']:.2f}",
                     f"{b['min_160km'] * 1e10:.1f} - {b['max_160km'] * 1e10:.1f}",
                     f"{dens[0] * 1e10:.1f} - {dens[1] * 1e10:.1f}",
                     f"{sd[0] * 1e10:.1f} - {sd[1] * 1e10:.1f}" if sd else "-", f"{-drag[1]:.0f} to {-drag[0]:.0f}",
                     f"{-sg[0] * 1e6:.0f} to {-sg[1] * 1e6:.0f}" if sg else "-", implied])
    r.table(["activity", "epoch", "F10.7 / 81-day / Kp", "density at 160 km, all latitudes, day and night side "
             "[1e-10 kg/m^3]", "density on the drag-free orbit", "study's band at 160 km", "along-track drag on the "
             "orbit, all fuel levels [um/s^2]", "study", "eq. 4.9 with the study's band, 95 % and 5 % fuel"], rows)
    r.para("Space weather: " + "; ".join(
        f"{a.name}: " + ("the shipped CelesTrak history at the epoch (F10.7 of the day before, its 81-day mean, Kp "
                         "three hours earlier, as the Jacchia-Roberts model reads it)" if a.weather == "celestrak"
                         else f"fixed F10.7 {a.weather['f107']:g}, 81-day {a.weather['f107a']:g}, Ap {a.weather['ap']:g}")
        for a in job.activities) + ".  The study used fluxes predicted from 1975-1986.")
    r.para("At a fixed 160 km the density varies little with latitude and local time; on the orbit it varies by a "
           "factor of 2-3 because the proof mass's radius stays near 6538 km: its geodetic height is 160 km at the "
           "equator and 181 km at the poles, so drag peaks over the equator, as the study's Figs. 4.10-4.15 show.  "
           "The study's drag figures are about a quarter above what eq. 4.9 (C_D 3.5, S 1.06 m^2) gives for its own "
           "density band (last column), so no one space weather reproduces both; the drag decides the fuel.")
    r.figure("density_latitude.png", "density")


#: the per-case rows under Tables 4.6 and 4.7: (label, cell of a case)
EXCURSION_ROWS = (
    ("radial excursion [mm] (study -0.32 to +0.40)", lambda c: "{:+.2f} / {:+.2f}".format(*c["x_r_mm"])),
    ("cross-track excursion [mm] (study +-0.60)", lambda c: "{:+.2f} / {:+.2f}".format(*c["x_n_mm"])),
    ("along-track excursion [mm]", lambda c: "{:+.2f} / {:+.2f}".format(*c["x_t_mm"])),
    ("time-mean along-track position [mm]", lambda c: f"{c['mean_x_t_mm']:+.3f}"),
    ("coast apex, mean [mm] (designed -0.5)", lambda c: f"{c['coast_apex_mean_mm']:+.3f}"),
    ("pitch after 10 min [deg] (study 0.057 to 0.069)", lambda c: "{:+.3f} / {:+.3f}".format(*c["pitch_deg"])),
    ("yaw after 10 min [deg] (study +-3.4)", lambda c: "{:+.2f} / {:+.2f}".format(*c["yaw_deg"])),
    ("radial / cross-track firings (study: none)", lambda c: f"{c['radial_firings']} / {c['cross_firings']}"),
    ("fore firings", lambda c: f"{c['totals']['fore_firings']}"),
    ("run time per orbit [s]", lambda c: f"{c['seconds_per_orbit']:.2f}"))


def _fuel_tables(r, act, summary):
    """Table 4.6 or 4.7 beside the study, and the excursions of each case."""
    cs = _cases(summary, act.name, "constant")
    st = STUDY.get(act.name)
    r.heading(f"{act.label.capitalize()}: Table {'4.6' if act.name == 'high' else '4.7'}")
    rows = []
    for label, key, fmt in ROWS:
        cells = []
        for k, c in enumerate(cs):
            sv = st[key][k] if st and key in st and k < len(st[key]) else None
            cells += [_fmt(fmt, sv), _fmt(fmt, c.get(key))]
        rows.append([label] + cells)
    r.lines(["| | " + " | ".join(f"{c['fuel']} ({c['mass_kg']:.0f} kg) study | this run" for c in cs) + " |",
             "|---|" + "---|---|" * len(cs)] + ["| " + " | ".join(row) + " |" for row in rows] + [""])
    r.lines(["| | " + " | ".join(c["fuel"] for c in cs) + " |", "|---|" + "---|" * len(cs)]
            + [f"| {label} | " + " | ".join(fn(c) for c in cs) + " |" for label, fn in EXCURSION_ROWS])
    r.lines([""])
    r.lines([f"![along](along_excursions_{act.name}.png)", f"![phase](along_phase_plane_{act.name}.png)",
             f"![radial and cross](radial_cross_excursions_{act.name}.png)", f"![drag](drag_{act.name}.png)", ""])


def _table_4_8(r, summary):
    r.heading("Six-month fuel: Table 4.8")
    rows = []
    for case, act in (("worst", "high"), ("best", "low")):
        cs = _cases(summary, act, "constant")
        six = [c["six_month_kg"] for c in cs]
        mine = (max(six) if case == "worst" else min(six)) if six else math.nan
        t = TABLE_4_8[case]
        rows.append([f"{case} case", f"{mine:.0f} kg", f"{t['this report']:.0f} kg",
                     f"{t['Keating et al. 1986']:.0f} kg" if t["Keating et al. 1986"] else "N.A.",
                     f"{t['Ray & Jenkins 1981']:.0f} kg"])
    r.table(["", "this run (one orbit x revolutions)", "study", "Keating et al. 1986", "Ray & Jenkins 1981"], rows)
    r.figure("attitude_law.png", "attitude")


def _adaptive_section(r, summary):
    ad = [f for f in summary["cases"].values() if f["variant"] == "adaptive"]
    if not ad:
        return
    r.heading("Adaptive turn-off switch (beyond the study)")
    r.para("The turn-off velocity is chosen at each firing from the drag just estimated, so that the next coast "
           "apex falls at x_min: x'_off = -sqrt(2 (x_max - x_min) / (1/(F/m - D) + 1/D)).  Against the constant "
           "switch of Table 4.4, over the same orbit:")
    rows = []
    for f in ad:
        c = summary["cases"].get(f["case"].replace("-adaptive", "-constant"))
        for g, lab in ((c, "constant"), (f, "adaptive")):
            if g is not None:
                rows.append([f"{g['activity']} {g['fuel']} {lab}", f"{g['min_coast_s']:.2f} - {g['max_coast_s']:.2f}",
                             f"{g['coast_std_s']:.2f}", g["firings"], f"{g['fuel_kg']:.4f}",
                             f"{g['coast_apex_mean_mm']:+.3f} ({g['coast_apex_range_mm'][0]:+.2f} / "
                             f"{g['coast_apex_range_mm'][1]:+.2f})", f"{g['mean_x_t_mm']:+.3f}"])
    r.table(["case", "coast time min-max [s]", "coast std [s]", "firings", "fuel per orbit [kg]",
             "coast apex mean (range) [mm]", "time-mean along-track position [mm]"], rows)
    r.figure("adaptive_switch.png", "adaptive")


def _law_off_section(r, job, summary):
    off = [f for f in summary["cases"].values() if f["variant"] == "law-off"]
    if not off:
        return
    f = off[0]
    tot = f["totals"]

    def interval(name):
        v = f.get(f"{name}_interval_s")
        return f"median {v[0]:.0f} s (10-90 %: {v[1]:.0f}-{v[2]:.0f} s)" if v else "-"
    r.heading("The attitude law switched off")
    r.para(f"Case {f['case']}, {job.law_off['orbits']:g} revolution(s): the radial thrusters fired {tot['radial_firings']} "
           f"times, {interval('radial')} apart, and the cross-track thrusters {tot['cross_firings']} times, "
           f"{interval('cross')} apart (the study: both every 100 to 200 s), {tot['lateral_thrust_time_s']:.2f} s of 4 N "
           f"thrust in all; the ball reached {f['x_r_mm'][0]:+.2f} / {f['x_r_mm'][1]:+.2f} mm radially and "
           f"{f['x_n_mm'][0]:+.2f} / {f['x_n_mm'][1]:+.2f} mm cross-track.  Over the equator the co-rotating "
           "atmosphere's cross-track drag (about 6 % of the drag, some 5 um/s^2) returns the ball to a +-1 mm "
           "deadband within a minute whatever the thrusters impart, so cross-track firings cannot be rarer there."
           + (f"  {f['message']}." if f.get("message") else ""))
    r.figure("law_off.png", "law off")


def _mission_section(r, job, summary):
    if "mission" not in summary:
        return
    r.heading("Six months integrated directly (beyond the study)")
    r.para("The mission from each activity's epoch with the real CelesTrak history day by day, the Sun moving, "
           "the mass falling with every firing, and the turn-off velocity "
           + ("scheduled by mass from Table 4.4" if job.mission["switch"] == "scheduled" else "adaptive") + ".")
    rows = []
    for name, m in summary["mission"].items():
        c95 = summary["cases"].get(f"{name}-95pct-constant")
        ext = c95["fuel_kg"] * m["revolutions"] if c95 else math.nan
        st = STUDY.get(name, {}).get("six_month_kg", [math.nan])[0]
        rows.append([name, f"{m['simulated_s'] / c95['revolution_s'] if c95 else math.nan:.0f}", f"{m['fuel_kg']:.1f}",
                     f"{ext:.1f}", f"{st:.1f}", f"{m['firings']:,}", f"{m['final_mass_kg']:.1f}",
                     f"{m['lateral_firings']} / {m['fore_firings']}", f"{m['seconds']:.0f}"])
        if m.get("message"):
            rows.append(["", f"stopped: {m['message']}"] + [""] * 7)
    r.table(["activity", "revolutions", "fuel integrated [kg]", "one orbit x revolutions (95 % case) [kg]",
             "study [kg]", "firings", "final mass [kg]", "lateral / fore firings", "run time [s]"], rows)
    r.figure("mission.png", "mission")


def write_report(job, summary, folder):
    """Write ``report.md`` into ``folder``; returns its lines."""
    r = Report("GRM drag-free control (seed 003, chapter 4)")
    r.para(f"Job `{summary['job']}`. GGM05S to {job.degree}x{job.degree} stands in for OSU86F (Table 4.2's GM and "
           "radius). Density: Jacchia 1971 / Roberts in an atmosphere co-rotating with the Earth. "
           f"One revolution is {next(iter(summary['cases'].values()))['revolution_s']:.1f} s; the tables cover the "
           f"first {job.orbits:g} revolution(s) of each case, the figures {job.figure_orbits:g}.")
    _density_section(r, job, summary)
    for act in job.activities:
        _fuel_tables(r, act, summary)
    _table_4_8(r, summary)
    _adaptive_section(r, summary)
    _law_off_section(r, job, summary)
    _mission_section(r, job, summary)
    r.heading("Cost")
    r.para(f"All {len(summary['cases'])} cases: {summary['seconds_cases']:.1f} s wall on {summary.get('workers', 1)} "
           "process(es).  The study: 86 CPU s per revolution on the Cray X-MP/24.")
    r.write(folder / "report.md")
    return r.text().splitlines()
