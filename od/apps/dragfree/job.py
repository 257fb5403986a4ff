"""The drag-free job (seed 003, chapter 4): schema, checks at load, and the cases it builds.

One job holds the study's set-up -- Table 4.1's initial state, Table 4.2's gravity constants,
Table 4.3's satellite, Table 4.4's deadband and turn-off velocities, Table 4.5's gains -- and
the cases: each solar activity at each fuel level.  Unknown keys, wrong types and impossible
values are refused at load with the key named.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from models.files import DATA_DIR
from models.time import Epoch

from ..study.forces import POSITION, VELOCITY, check_area_to_mass
from ..study.schema import NUMBER, JobBase, JobError, Key, Table, checked_name, job_epoch, load_tables
from .simulation import Physical

DEFAULT_DRAGFREE = DATA_DIR / "jobs" / "dragfree.toml"

MM = {"unit": "mm"}
ACTIVITY_KEYS = {"epoch": Key(str, required=True),
                 "space_weather": Key((str, dict), choices=("celestrak",), table={
                     "f107": Key(NUMBER, required=True, minimum=0.0, maximum=500.0),
                     "f107a": Key(NUMBER, required=True, minimum=0.0, maximum=500.0),
                     "ap": Key(NUMBER, required=True, minimum=0.0, maximum=400.0)}),
                 "xdot_off_mm_s": Key(list, required=True, items=NUMBER, minimum=-100.0, below=0.0, unit="mm/s"),
                 "label": Key(str)}
SCHEMA = {
    "study": Table({"name": Key(str), "orbits": Key(NUMBER, above=0.0, maximum=1e4),
                    "figure_orbits": Key(NUMBER, above=0.0, maximum=1e4),
                    "revolutions_six_months": Key(NUMBER, above=0.0, maximum=1e5), "output_dir": Key(str)}),
    "orbit": Table({"r": replace(POSITION, required=True), "v": replace(VELOCITY, required=True),
                    "gravity": Key(str), "degree": Key(int, minimum=0, maximum=30),
                    "gm": Key(NUMBER, above=3.9e14, below=4.1e14, unit="m^3/s^2"),
                    "radius": Key(NUMBER, above=6.3e6, below=6.4e6, unit="m"),
                    "omega": Key(NUMBER, above=0.0, maximum=1e-3, unit="rad/s")}, required=True),
    "satellite": Table({"dry_mass": Key(NUMBER, above=0.0, maximum=1e6, unit="kg"),
                        "cd": Key(NUMBER, above=0.0, maximum=20.0), "area": Key(NUMBER, above=0.0, maximum=1e3, unit="m^2"),
                        "thrust_along": Key(NUMBER, above=0.0, maximum=1e4, unit="N"),
                        "thrust_lateral": Key(NUMBER, above=0.0, maximum=1e4, unit="N"),
                        "isp": Key(NUMBER, above=0.0, maximum=1e5, unit="s")}),
    "control": Table({"x_max_mm": Key(NUMBER, above=0.0, maximum=100.0, **MM),
                      "x_min_mm": Key(NUMBER, minimum=-100.0, below=0.0, **MM),
                      "aft_deadband_mm": Key(NUMBER, minimum=-100.0, below=0.0, **MM),
                      "lateral_deadband_mm": Key(NUMBER, above=0.0, maximum=100.0, **MM),
                      "lateral_return_s": Key(NUMBER, above=0.0, maximum=1e5, unit="s"),
                      "wall_mm": Key(NUMBER, above=0.0, maximum=1e3, **MM), "ball_centring": Key(bool),
                      "gains": Key(list, items=NUMBER, length=4, minimum=0.0, maximum=1e7),
                      "step_coast": Key(NUMBER, above=0.0, maximum=60.0, unit="s"),
                      "step_thrust": Key(NUMBER, above=0.0, maximum=60.0, unit="s"),
                      "sample_every": Key(int, minimum=1, maximum=20),
                      "initial_drag_um_s2": Key(NUMBER, above=0.0, maximum=1e5, unit="um/s^2"),
                      "x0_along_mm": Key(NUMBER, minimum=-100.0, maximum=100.0, **MM)}),
    "activity": Table(ACTIVITY_KEYS, required=True, named=True),
    "fuel": Table({"levels": Key(list, required=True, items=str, min_length=1, unique=True),
                   "mass": Key(list, required=True, items=NUMBER, above=0.0, maximum=1e6, unit="kg")}, required=True),
    "adaptive": Table({"enabled": Key(bool)}),
    "law_off": Table({"enabled": Key(bool), "activity": Key(str), "fuel": Key(str),
                      "orbits": Key(NUMBER, above=0.0, maximum=1e4)}),
    "mission": Table({"enabled": Key(bool), "revolutions": Key(NUMBER, above=0.0, maximum=1e5),
                      "switch": Key(str, choices=("scheduled", "adaptive")),
                      "start_mass": Key(NUMBER, above=0.0, maximum=1e6, unit="kg"),
                      "segment_days": Key(NUMBER, above=0.0, maximum=1e3, unit="days")}),
}


@dataclass
class Activity:
    name: str
    label: str
    epoch: Epoch
    weather: object                   # "celestrak" or {f107, f107a, ap}
    xdot_off: list                    # m/s per fuel level


@dataclass
class DragFreeCase:
    """One simulation: an activity level, a fuel level, the controller variant."""
    activity: Activity
    fuel: str
    physical: Physical
    orbits: float
    variant: str = "constant"         # constant | adaptive | law-off

    @property
    def key(self) -> str:
        return f"{self.activity.name}-{self.fuel.rstrip('%')}pct-{self.variant}"


@dataclass(kw_only=True)
class DragFreeJob(JobBase):
    orbits: float
    figure_orbits: float
    revolutions_six_months: float
    r0: np.ndarray
    v0: np.ndarray
    gravity: str
    degree: int
    gm: float
    radius: float
    omega: float
    dry_mass: float
    physical: Physical
    activities: list
    fuel_levels: list
    fuel_mass: list
    adaptive: bool = True
    law_off: dict = field(default_factory=dict)
    mission: dict = field(default_factory=dict)

    def cases(self, variant="constant") -> list:
        """The study's cases (each activity at each fuel level) with the controller ``variant``."""
        out = []
        for act in self.activities:
            for k, (lvl, m) in enumerate(zip(self.fuel_levels, self.fuel_mass)):
                phys = replace(self.physical, mass=m, xdot_off=act.xdot_off[k], adaptive=variant == "adaptive",
                               ball_centring=self.physical.ball_centring and variant != "law-off")
                out.append(DragFreeCase(act, lvl, phys, self.figure_orbits, variant))
        return out

    def law_off_case(self) -> DragFreeCase:
        act = next(a for a in self.activities if a.name == self.law_off["activity"])
        k = self.fuel_levels.index(self.law_off["fuel"])
        phys = replace(self.physical, mass=self.fuel_mass[k], xdot_off=act.xdot_off[k], ball_centring=False)
        return DragFreeCase(act, self.fuel_levels[k], phys, self.law_off["orbits"], "law-off")

    def turn_off_schedule(self, act: Activity, mass: float) -> float:
        """Table 4.4's turn-off velocity interpolated (linearly in mass) between the fuel levels."""
        m = np.array(self.fuel_mass)
        v = np.array(act.xdot_off)
        order = np.argsort(m)
        return float(np.interp(mass, m[order], v[order]))


def _physical(raw, p) -> Physical:
    """The satellite, thrusters and controller of the job (the cross-key checks of [control])."""
    sat, ctl = raw.get("satellite", {}), raw.get("control", {})
    mm = 1e-3
    x_max, x_min = ctl.get("x_max_mm", 1.0) * mm, ctl.get("x_min_mm", -0.5) * mm
    if x_max <= abs(x_min):
        raise JobError(f"{p}: 'control.x_max_mm' {x_max / mm:g} must exceed |control.x_min_mm| {abs(x_min) / mm:g} "
                       "(the limit cycle's thrust apex lies beyond its coast apex)")
    x_aft = ctl.get("aft_deadband_mm", -1.0) * mm
    if x_aft >= x_min:
        raise JobError(f"{p}: 'control.aft_deadband_mm' {x_aft / mm:g} must lie aft of control.x_min_mm {x_min / mm:g}")
    wall = ctl.get("wall_mm", 10.0) * mm
    lat_db = ctl.get("lateral_deadband_mm", 1.0) * mm
    for key, v in (("control.x_max_mm", x_max), ("control.lateral_deadband_mm", lat_db),
                   ("control.aft_deadband_mm", abs(x_aft))):
        if v >= wall:
            raise JobError(f"{p}: '{key}' must lie inside the cavity wall margin control.wall_mm = {wall / mm:g}")
    h_coast, h_thrust = float(ctl.get("step_coast", 0.5)), float(ctl.get("step_thrust", 0.02))
    if h_thrust > h_coast:
        raise JobError(f"{p}: 'control.step_thrust' {h_thrust:g} s must not exceed control.step_coast {h_coast:g} s")
    return Physical(
        mass=float(sat.get("dry_mass", 1334.0)), xdot_off=-0.3e-3, cd=float(sat.get("cd", 3.5)),
        area=float(sat.get("area", 1.06)), thrust_along=float(sat.get("thrust_along", 16.0)),
        thrust_lateral=float(sat.get("thrust_lateral", 4.0)), isp=float(sat.get("isp", 200.0)), x_max=x_max,
        x_min=x_min, x_aft=x_aft, lateral_deadband=lat_db, lateral_return_s=float(ctl.get("lateral_return_s", 100.0)),
        wall=wall, gains=tuple(float(g) for g in ctl.get("gains", [3.0, 200.0, 100.0, 3000.0])), h_coast=h_coast,
        h_thrust=h_thrust, sample_every=int(ctl.get("sample_every", 3)), ball_centring=bool(ctl.get("ball_centring", True)),
        initial_drag=float(ctl.get("initial_drag_um_s2", 60.0)) * 1e-6, x0_along=float(ctl.get("x0_along_mm", 0.95)) * mm)


def _activities(raw, p, levels, phys) -> list:
    acts = raw["activity"]
    if not acts:
        raise JobError(f"{p}: '[activity.<name>]' tables are required (high, low)")
    out = []
    for name, a in acts.items():
        where = f"activity.{name}"
        ep = job_epoch(a["epoch"], f"{where}.epoch", p)
        xo = a["xdot_off_mm_s"]
        if len(xo) != len(levels):
            raise JobError(f"{p}: '{where}.xdot_off_mm_s' must give one turn-off velocity per fuel level, got {xo!r}")
        for v in xo:
            # the coast of a cycle designed for this turn-off velocity (apex at x_min): 4 (x_max - x_min) / |v|
            t_coast = 4.0 * (phys.x_max - phys.x_min) / abs(v * 1e-3)
            if 3 * phys.sample_every * phys.h_coast >= t_coast:
                raise JobError(f"{p}: 'control.step_coast' {phys.h_coast:g} s is too long for {where}'s turn-off "
                               f"velocity {v:g} mm/s: its coast arcs last about {t_coast:.1f} s, and the controller "
                               f"needs three samples ({3 * phys.sample_every} steps) within one")
        sw = a.get("space_weather", "celestrak")
        out.append(Activity(checked_name(name, where, p), str(a.get("label", name)), ep,
                            dict(sw) if isinstance(sw, dict) else sw, [v * 1e-3 for v in xo]))
    return out


def _options(raw, p, activities, levels, masses, dry):
    st = raw.get("study", {})
    orbits, fig_orbits = float(st.get("orbits", 1.0)), float(st.get("figure_orbits", 2.0))
    if fig_orbits < orbits:
        raise JobError(f"{p}: 'study.figure_orbits' must be at least study.orbits")
    lo = raw.get("law_off", {})
    law_off = {"enabled": bool(lo.get("enabled", True)), "activity": lo.get("activity", activities[0].name),
               "fuel": lo.get("fuel", levels[len(levels) // 2]), "orbits": float(lo.get("orbits", 1.0))}
    if law_off["enabled"] and law_off["activity"] not in [a.name for a in activities]:
        raise JobError(f"{p}: 'law_off.activity' {law_off['activity']!r} is not an activity of the job")
    if law_off["enabled"] and law_off["fuel"] not in levels:
        raise JobError(f"{p}: 'law_off.fuel' {law_off['fuel']!r} is not one of fuel.levels {levels}")
    mi = raw.get("mission", {})
    mission = {"enabled": bool(mi.get("enabled", False)), "switch": mi.get("switch", "scheduled"),
               "revolutions": float(mi.get("revolutions", st.get("revolutions_six_months", 2953))),
               "start_mass": float(mi.get("start_mass", masses[0])), "segment_days": float(mi.get("segment_days", 1.0))}
    if mission["start_mass"] <= dry:
        raise JobError(f"{p}: 'mission.start_mass' {mission['start_mass']:g} kg must exceed the dry mass "
                       f"satellite.dry_mass = {dry:g} kg")
    return orbits, fig_orbits, law_off, mission


def load_dragfree_job(path=None, overrides: dict | None = None) -> DragFreeJob:
    """Read and check a drag-free job (default: the study's set-up, ``data/jobs/dragfree.toml``).

    ``overrides``: {"table.key": value} replacing the file's values before the checks."""
    p = Path(path) if path is not None else DEFAULT_DRAGFREE
    raw = load_tables(p, SCHEMA, overrides)
    st, orb = raw.get("study", {}), raw["orbit"]
    r0, v0 = np.array(orb["r"], float), np.array(orb["v"], float)
    if not 6.4e6 < np.linalg.norm(r0) < 8e6:
        raise JobError(f"{p}: 'orbit.r' must be a low-orbit GCRF position in metres, got |r| = {np.linalg.norm(r0):.0f} m")
    if not 6e3 < np.linalg.norm(v0) < 9e3:
        raise JobError(f"{p}: 'orbit.v' must be a low-orbit GCRF velocity in m/s, got |v| = {np.linalg.norm(v0):.3f} m/s")
    gravity = str(orb.get("gravity", "GGM05S"))
    if not (DATA_DIR / "gravity" / f"{gravity}.gfc").exists():
        raise JobError(f"{p}: 'orbit.gravity': no shipped field {gravity!r} (data/gravity/*.gfc)")
    phys = _physical(raw, p)
    levels, masses = raw["fuel"]["levels"], [float(m) for m in raw["fuel"]["mass"]]
    for lvl in levels:
        checked_name(lvl, "fuel.levels", p)
    if len(masses) != len(levels):
        raise JobError(f"{p}: 'fuel.mass' must give one mass per fuel level ({len(levels)}), got {masses!r}")
    if len(set(masses)) != len(masses):
        raise JobError(f"{p}: 'fuel.mass' lists a mass twice: {masses!r}")
    for m in masses:
        check_area_to_mass(phys.area, m, "'satellite.area' / 'fuel.mass'", p)
        if m < phys.mass:
            raise JobError(f"{p}: 'fuel.mass' {m:g} kg is below the dry mass satellite.dry_mass = {phys.mass:g} kg")
    activities = _activities(raw, p, levels, phys)
    orbits, fig_orbits, law_off, mission = _options(raw, p, activities, levels, masses, phys.mass)
    return DragFreeJob(
        path=p, raw=raw, name=checked_name(st.get("name", "dragfree"), "study.name", p),
        output_dir=Path(st.get("output_dir", "runs")), orbits=orbits, figure_orbits=fig_orbits,
        revolutions_six_months=float(st.get("revolutions_six_months", 2953)), r0=r0, v0=v0, gravity=gravity,
        degree=int(orb.get("degree", 5)), gm=float(orb.get("gm", 3.9860044e14)), radius=float(orb.get("radius", 6378137.0)),
        omega=float(orb.get("omega", 7.29211611e-5)), dry_mass=phys.mass, physical=phys, activities=activities,
        fuel_levels=list(levels), fuel_mass=masses, adaptive=bool(raw.get("adaptive", {}).get("enabled", True)),
        law_off=law_off, mission=mission)
