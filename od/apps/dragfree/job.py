"""The drag-free job (seed 003, chapter 4): schema, checks at load, and the cases it builds.

One job holds the study's set-up -- Table 4.1's initial state, Table 4.2's gravity constants,
Table 4.3's satellite, Table 4.4's deadband and turn-off velocities, Table 4.5's gains -- and
the cases: each solar activity at each fuel level.  Unknown keys, wrong types and impossible
values are refused at load with the key named.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from models.files import DATA_DIR
from models.time import Epoch

from ..jobs import NUMBER, JobError, check_table, checked_name, number_list, read_study_job
from .simulation import Physical

DEFAULT_DRAGFREE = DATA_DIR / "jobs" / "dragfree.toml"

SCHEMA = {
    "study": {"name": (str, False), "orbits": (NUMBER, False), "figure_orbits": (NUMBER, False),
              "revolutions_six_months": (NUMBER, False), "workers": (int, False), "output_dir": (str, False)},
    "orbit": {"r": (list, True), "v": (list, True), "gravity": (str, False), "degree": (int, False),
              "gm": (NUMBER, False), "radius": (NUMBER, False), "omega": (NUMBER, False)},
    "satellite": {"dry_mass": (NUMBER, False), "cd": (NUMBER, False), "area": (NUMBER, False),
                  "thrust_along": (NUMBER, False), "thrust_lateral": (NUMBER, False), "isp": (NUMBER, False)},
    "control": {"x_max_mm": (NUMBER, False), "x_min_mm": (NUMBER, False), "aft_deadband_mm": (NUMBER, False),
                "lateral_deadband_mm": (NUMBER, False), "lateral_return_s": (NUMBER, False), "wall_mm": (NUMBER, False),
                "ball_centring": (bool, False), "gains": (list, False), "step_coast": (NUMBER, False),
                "step_thrust": (NUMBER, False), "sample_every": (int, False), "initial_drag_um_s2": (NUMBER, False),
                "x0_along_mm": (NUMBER, False)},
    "activity": None,
    "fuel": {"levels": (list, True), "mass": (list, True)},
    "adaptive": {"enabled": (bool, False)},
    "law_off": {"enabled": (bool, False), "activity": (str, False), "fuel": (str, False), "orbits": (NUMBER, False)},
    "mission": {"enabled": (bool, False), "revolutions": (NUMBER, False), "switch": (str, False),
                "start_mass": (NUMBER, False), "segment_days": (NUMBER, False)},
}
ACTIVITY_KEYS = {"epoch": (str, True), "space_weather": ((str, dict), False), "xdot_off_mm_s": (list, True),
                 "label": (str, False)}
WEATHER_KEYS = {"f107": (NUMBER, True), "f107a": (NUMBER, True), "ap": (NUMBER, True)}


@dataclass
class Activity:
    name: str
    label: str
    epoch: Epoch
    weather: object                   # "celestrak" or {f107, f107a, ap}
    xdot_off: list                    # m/s per fuel level


@dataclass
class Case:
    """One simulation: an activity level, a fuel level, the controller variant."""
    activity: Activity
    fuel: str
    physical: Physical
    orbits: float
    variant: str = "constant"         # constant | adaptive | law-off

    @property
    def key(self) -> str:
        return f"{self.activity.name}-{self.fuel.rstrip('%')}pct-{self.variant}"


@dataclass
class DragFreeJob:
    path: Path
    raw: dict
    name: str
    orbits: float
    figure_orbits: float
    revolutions_six_months: float
    workers: int
    output_dir: Path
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
                out.append(Case(act, lvl, phys, self.figure_orbits, variant))
        return out

    def law_off_case(self) -> Case:
        act = next(a for a in self.activities if a.name == self.law_off["activity"])
        k = self.fuel_levels.index(self.law_off["fuel"])
        phys = replace(self.physical, mass=self.fuel_mass[k], xdot_off=act.xdot_off[k], ball_centring=False)
        return Case(act, self.fuel_levels[k], phys, self.law_off["orbits"], "law-off")

    def turn_off_schedule(self, act: Activity, mass: float) -> float:
        """Table 4.4's turn-off velocity interpolated (linearly in mass) between the fuel levels."""
        m = np.array(self.fuel_mass)
        v = np.array(act.xdot_off)
        order = np.argsort(m)
        return float(np.interp(mass, m[order], v[order]))


def _num(v, where, p, lo=-math.inf, hi=math.inf, strict_lo=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise JobError(f"{p}: '{where}' must be a finite number, got {v!r}")
    if v < lo or (strict_lo and v <= lo) or v > hi:
        bound = f"> {lo:g}" if strict_lo else f">= {lo:g}"
        raise JobError(f"{p}: '{where}' must be {bound}" + (f" and <= {hi:g}" if hi < math.inf else "") + f", got {v!r}")
    return float(v)


def load_dragfree_job(path=None, overrides: dict | None = None) -> DragFreeJob:
    """Read and check a drag-free job (default: the study's set-up, ``data/jobs/dragfree.toml``).

    ``overrides``: {"table.key": value} replacing the file's values before the checks."""
    p = Path(path) if path is not None else DEFAULT_DRAGFREE
    raw = read_study_job(p, SCHEMA, ("orbit", "activity", "fuel"), overrides)
    st, orb, sat, ctl = raw.get("study", {}), raw["orbit"], raw.get("satellite", {}), raw.get("control", {})
    r0, v0 = number_list(orb["r"], 3, "orbit.r", p), number_list(orb["v"], 3, "orbit.v", p)
    if not 6.4e6 < np.linalg.norm(r0) < 8e6:
        raise JobError(f"{p}: 'orbit.r' must be a low-orbit GCRF position in metres, got |r| = {np.linalg.norm(r0):.0f} m")
    gm = _num(orb.get("gm", 3.9860044e14), "orbit.gm", p, 0, strict_lo=True)
    degree = int(orb.get("degree", 5))
    if not 0 <= degree <= 30:
        raise JobError(f"{p}: 'orbit.degree' must be within 0..30, got {degree}")
    gravity = str(orb.get("gravity", "GGM05S"))
    if not (DATA_DIR / "gravity" / f"{gravity}.gfc").exists():
        raise JobError(f"{p}: 'orbit.gravity': no shipped field {gravity!r} (data/gravity/*.gfc)")
    # satellite and control
    mm = 1e-3
    x_max = _num(ctl.get("x_max_mm", 1.0), "control.x_max_mm", p) * mm
    x_min = _num(ctl.get("x_min_mm", -0.5), "control.x_min_mm", p) * mm
    if x_max <= 0:
        raise JobError(f"{p}: 'control.x_max_mm' must be positive (the forward deadband), got {x_max / mm:g}")
    if x_min >= 0:
        raise JobError(f"{p}: 'control.x_min_mm' must be negative (the aft coast apex), got {x_min / mm:g}")
    if x_max <= abs(x_min):
        raise JobError(f"{p}: 'control.x_max_mm' {x_max / mm:g} must exceed |control.x_min_mm| {abs(x_min) / mm:g} "
                       "(the limit cycle's thrust apex lies beyond its coast apex)")
    x_aft = _num(ctl.get("aft_deadband_mm", -1.0), "control.aft_deadband_mm", p) * mm
    if x_aft >= x_min:
        raise JobError(f"{p}: 'control.aft_deadband_mm' {x_aft / mm:g} must lie aft of control.x_min_mm {x_min / mm:g}")
    wall = _num(ctl.get("wall_mm", 10.0), "control.wall_mm", p, 0, strict_lo=True) * mm
    lat_db = _num(ctl.get("lateral_deadband_mm", 1.0), "control.lateral_deadband_mm", p, 0, strict_lo=True) * mm
    for key, v in (("control.x_max_mm", x_max), ("control.lateral_deadband_mm", lat_db), ("control.aft_deadband_mm", abs(x_aft))):
        if v >= wall:
            raise JobError(f"{p}: '{key}' must lie inside the cavity wall margin control.wall_mm = {wall / mm:g}")
    h_coast = _num(ctl.get("step_coast", 0.5), "control.step_coast", p, 0, strict_lo=True)
    h_thrust = _num(ctl.get("step_thrust", 0.02), "control.step_thrust", p, 0, strict_lo=True)
    if h_thrust > h_coast:
        raise JobError(f"{p}: 'control.step_thrust' {h_thrust:g} s must not exceed control.step_coast {h_coast:g} s")
    gains = ctl.get("gains", [3.0, 200.0, 100.0, 3000.0])
    gains = tuple(number_list(gains, 4, "control.gains", p))
    sample_every = int(ctl.get("sample_every", 3))
    if not 1 <= sample_every <= 20:
        raise JobError(f"{p}: 'control.sample_every' must be within 1..20 steps, got {sample_every}")
    isp = _num(sat.get("isp", 200.0), "satellite.isp", p, 0, strict_lo=True)
    dry = _num(sat.get("dry_mass", 1334.0), "satellite.dry_mass", p, 0, strict_lo=True)
    phys = Physical(
        mass=dry, xdot_off=-0.3e-3, cd=_num(sat.get("cd", 3.5), "satellite.cd", p, 0, strict_lo=True),
        area=_num(sat.get("area", 1.06), "satellite.area", p, 0, strict_lo=True),
        thrust_along=_num(sat.get("thrust_along", 16.0), "satellite.thrust_along", p, 0, strict_lo=True),
        thrust_lateral=_num(sat.get("thrust_lateral", 4.0), "satellite.thrust_lateral", p, 0, strict_lo=True),
        isp=isp, x_max=x_max, x_min=x_min, x_aft=x_aft, lateral_deadband=lat_db,
        lateral_return_s=_num(ctl.get("lateral_return_s", 100.0), "control.lateral_return_s", p, 0, strict_lo=True),
        wall=wall, gains=gains, h_coast=h_coast, h_thrust=h_thrust, sample_every=sample_every,
        ball_centring=bool(ctl.get("ball_centring", True)),
        initial_drag=_num(ctl.get("initial_drag_um_s2", 60.0), "control.initial_drag_um_s2", p, 0, strict_lo=True) * 1e-6,
        x0_along=_num(ctl.get("x0_along_mm", 0.95), "control.x0_along_mm", p) * mm)
    # fuel levels
    fu = raw["fuel"]
    levels = fu["levels"]
    masses = fu["mass"]
    if not (isinstance(levels, list) and all(isinstance(x, str) for x in levels) and levels):
        raise JobError(f"{p}: 'fuel.levels' must list the fuel level names, got {levels!r}")
    if not (isinstance(masses, list) and len(masses) == len(levels)):
        raise JobError(f"{p}: 'fuel.mass' must give one mass per fuel level ({len(levels)}), got {masses!r}")
    masses = [_num(m, "fuel.mass", p, 0, strict_lo=True) for m in masses]
    for m in masses:
        if m < dry:
            raise JobError(f"{p}: 'fuel.mass' {m:g} kg is below the dry mass satellite.dry_mass = {dry:g} kg")
    # activities
    acts = raw["activity"]
    if not isinstance(acts, dict) or not acts:
        raise JobError(f"{p}: '[activity.<name>]' tables are required (high, low)")
    activities = []
    for name, a in acts.items():
        where = f"activity.{name}"
        if not isinstance(a, dict):
            raise JobError(f"{p}: '{where}' must be a table")
        check_table(a, ACTIVITY_KEYS, where, p)
        try:
            ep = Epoch(a["epoch"])
        except Exception as exc:                                    # noqa: BLE001 - named below
            raise JobError(f"{p}: '{where}.epoch' is not an ISO date ({exc})") from None
        sw = a.get("space_weather", "celestrak")
        if isinstance(sw, str):
            if sw != "celestrak":
                raise JobError(f"{p}: '{where}.space_weather' must be \"celestrak\" or a table {{f107, f107a, ap}}")
        else:
            check_table(sw, WEATHER_KEYS, f"{where}.space_weather", p)
            sw = {k: _num(sw[k], f"{where}.space_weather.{k}", p, 0) for k in WEATHER_KEYS}
        xo = a["xdot_off_mm_s"]
        if not (isinstance(xo, list) and len(xo) == len(levels)):
            raise JobError(f"{p}: '{where}.xdot_off_mm_s' must give one turn-off velocity per fuel level, got {xo!r}")
        xo = [_num(v, f"{where}.xdot_off_mm_s", p) for v in xo]
        for v in xo:
            if v >= 0:
                raise JobError(f"{p}: '{where}.xdot_off_mm_s' must be negative (the ball moves aft after a firing), "
                               f"got {v:g}")
        for v in xo:
            # the coast of a cycle designed for this turn-off velocity (apex at x_min): 4 (x_max - x_min) / |v|
            t_coast = 4.0 * (x_max - x_min) / abs(v * mm)
            if 3 * sample_every * h_coast >= t_coast:
                raise JobError(f"{p}: 'control.step_coast' {h_coast:g} s is too long for {where}'s turn-off velocity "
                               f"{v:g} mm/s: its coast arcs last about {t_coast:.1f} s, and the controller needs "
                               f"three samples ({3 * sample_every} steps) within one")
        activities.append(Activity(checked_name(name, where, p), str(a.get("label", name)), ep, sw, [v * mm for v in xo]))
    orbits = _num(st.get("orbits", 1.0), "study.orbits", p, 0, strict_lo=True)
    fig_orbits = _num(st.get("figure_orbits", 2.0), "study.figure_orbits", p, 0, strict_lo=True)
    if fig_orbits < orbits:
        raise JobError(f"{p}: 'study.figure_orbits' must be at least study.orbits")
    lo = raw.get("law_off", {})
    law_off = {"enabled": bool(lo.get("enabled", True)), "activity": lo.get("activity", activities[0].name),
               "fuel": lo.get("fuel", levels[len(levels) // 2]),
               "orbits": _num(lo.get("orbits", 1.0), "law_off.orbits", p, 0, strict_lo=True)}
    if law_off["enabled"] and law_off["activity"] not in [a.name for a in activities]:
        raise JobError(f"{p}: 'law_off.activity' {law_off['activity']!r} is not an activity of the job")
    if law_off["enabled"] and law_off["fuel"] not in levels:
        raise JobError(f"{p}: 'law_off.fuel' {law_off['fuel']!r} is not one of fuel.levels {levels}")
    mi = raw.get("mission", {})
    switch = mi.get("switch", "scheduled")
    if switch not in ("scheduled", "adaptive"):
        raise JobError(f"{p}: 'mission.switch' must be \"scheduled\" (Table 4.4 by fuel level) or \"adaptive\", "
                       f"got {switch!r}")
    mission = {"enabled": bool(mi.get("enabled", False)), "switch": switch,
               "revolutions": _num(mi.get("revolutions", st.get("revolutions_six_months", 2953)), "mission.revolutions",
                                   p, 0, strict_lo=True),
               "start_mass": _num(mi.get("start_mass", masses[0]), "mission.start_mass", p, dry, strict_lo=True),
               "segment_days": _num(mi.get("segment_days", 1.0), "mission.segment_days", p, 0, strict_lo=True)}
    workers = int(st.get("workers", 2))
    if workers < 1:
        raise JobError(f"{p}: 'study.workers' must be at least 1")
    return DragFreeJob(
        path=p, raw=raw, name=checked_name(st.get("name", "dragfree"), "study.name", p), orbits=orbits,
        figure_orbits=fig_orbits,
        revolutions_six_months=_num(st.get("revolutions_six_months", 2953), "study.revolutions_six_months", p, 0,
                                    strict_lo=True),
        workers=workers, output_dir=Path(st.get("output_dir", "runs")), r0=r0, v0=v0, gravity=gravity, degree=degree,
        gm=gm, radius=_num(orb.get("radius", 6378137.0), "orbit.radius", p, 6e6),
        omega=_num(orb.get("omega", 7.29211611e-5), "orbit.omega", p), dry_mass=dry, physical=phys,
        activities=activities, fuel_levels=list(levels), fuel_mass=masses,
        adaptive=bool(raw.get("adaptive", {}).get("enabled", True)), law_off=law_off, mission=mission)
