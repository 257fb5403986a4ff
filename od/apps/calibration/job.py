"""The calibration job file: its schema, the checks made at load, and the case it describes.

A calibration job holds one satellite and one or more burns (``[[burns]]``), the truth and
estimation force models, the tracking, the truth error sources (``[errors]``, each off unless
given) and the calibration methods to run (``scenario.methods``).  Everything that cannot be
right -- a burn outside the arc, overlapping burns, data gaps that swallow the whole arc, an
unknown method, a non-positive thrust -- is refused at load with the key named.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.files import DATA_DIR
from models.forces import Spacecraft
from models.time import Epoch

from ..jobs import (FORCE_SCHEMA, NUMBER, PARAMETER, JobError, ParameterSetting, SatelliteSpec, check_force_numbers,
                    check_table, checked_name, parameter_setting, read_toml, satellite_spec)

DEFAULT_CALIBRATE = DATA_DIR / "jobs" / "default_calibrate.toml"
FORCE_KEYS = tuple(FORCE_SCHEMA)
#: the calibration methods, in report order: seed 001 section 3, the no-calibration baseline and the filter
METHODS = ("telemetry", "operational", "precise", "no-calibration", "precise-ekf", "detection")
#: the methods that calibrate given burns (the others also run on a day with no burn)
BURN_METHODS = ("telemetry", "operational", "precise", "precise-ekf")
#: the methods that start from the bootstrap epoch state (a case's methods share one)
BOOTSTRAP_METHODS = ("precise", "no-calibration", "precise-ekf", "detection")
DEFAULT_METHODS = ("telemetry", "operational", "precise", "no-calibration")

ERROR_SCHEMA = {
    "gps_orbit_m": (NUMBER, False), "gps_clock_ns": (NUMBER, False), "gps_error_correlation_s": (NUMBER, False),
    "antenna_offset_m": (list, False), "attitude_deg": (NUMBER, False), "thrust_direction_deg": (NUMBER, False),
    "ramp_s": (NUMBER, False), "timing_ms": (NUMBER, False), "mass_kg": (NUMBER, False),
    "density_factor": (NUMBER, False), "density_correlation_h": (NUMBER, False), "efficiency_sigma": (NUMBER, False),
    "mass_flow": (NUMBER, False),
}
#: the error sources a budget switches one at a time (keys of [errors] that are sizes of an error)
ERROR_SOURCES = {
    "gps_products": ("gps_orbit_m", "gps_clock_ns"),
    "antenna_offset": ("antenna_offset_m",),
    "attitude_and_direction": ("attitude_deg", "thrust_direction_deg"),
    "ramp_and_timing": ("ramp_s", "timing_ms"),
    "mass": ("mass_kg",),
    "atmosphere": ("density_factor",),
    "thruster_efficiency": ("efficiency_sigma",),
    "telemetry_mass_flow": ("mass_flow",),
}

CALIBRATION_SCHEMA = {
    "scenario": {"name": (str, False), "epoch": (str, True), "duration_h": (NUMBER, False),
                 "duration": (NUMBER, False), "seed": (int, False), "output_dir": (str, False),
                 "methods": (list, False), "noise_stream": (str, False)},
    "burns": None,
    "thrusters": {"isp": (NUMBER, True), "offset_deg": (NUMBER, False)},
    "telemetry": {"scale": (NUMBER, False), "previous_calibrations": (list, False)},
    "errors": ERROR_SCHEMA,
    "truth": FORCE_SCHEMA,
    "estimation": {**FORCE_SCHEMA, "empirical_interval_min": (NUMBER, False), "empirical_sigma": (NUMBER, False),
                   "cd": (PARAMETER, False), "cr": (PARAMETER, False), "dv": (dict, False),
                   "x0_error": (list, False), "sigma_x0": (list, False), "edit_sigma": (NUMBER, False),
                   "max_iterations": (int, False), "sigma_code": (NUMBER, False), "sigma_phase": (NUMBER, False)},
    "baseline": {"empirical_sigma": (NUMBER, False), "empirical_interval_min": (NUMBER, False),
                 "edit_sigma": (NUMBER, False)},
    "operational": {"arc_h": (NUMBER, False), "sigma_position": (NUMBER, False), "dv_sigma": (NUMBER, False),
                    "update_h": (NUMBER, False), "degree": (int, False)},
    "detection": {"interval_min": (NUMBER, False), "empirical_sigma": (NUMBER, False), "threshold": (NUMBER, False),
                  "min_acceleration": (NUMBER, False), "arc_min": (NUMBER, False), "thrust": (NUMBER, False),
                  "grid_s": (NUMBER, False), "min_significance": (NUMBER, False), "min_chi2_drop": (NUMBER, False),
                  "degree": (int, False), "radial_sigma": (NUMBER, False)},
    "satellite": None, "tracking": None,
}
BURN_SCHEMA = {"start": (str, False), "start_s": (NUMBER, False), "duration": (NUMBER, True),
               "thrust": (NUMBER, True), "direction_rtn": (list, False), "efficiency": (NUMBER, False),
               "name": (str, False)}
_POSITIVE = {"scenario": ("duration_h", "duration"), "thrusters": ("isp",), "telemetry": ("scale",),
             "estimation": ("empirical_interval_min", "empirical_sigma", "edit_sigma", "max_iterations",
                            "sigma_code", "sigma_phase"),
             "baseline": ("empirical_sigma", "empirical_interval_min", "edit_sigma"),
             "operational": ("arc_h", "sigma_position", "dv_sigma", "update_h", "degree"),
             "errors": ("gps_error_correlation_s", "density_correlation_h"),
             "detection": ("interval_min", "empirical_sigma", "threshold", "min_acceleration", "arc_min", "thrust",
                           "grid_s", "min_significance", "min_chi2_drop", "degree", "radial_sigma")}
_NON_NEGATIVE = {"errors": ("gps_orbit_m", "gps_clock_ns", "attitude_deg", "thrust_direction_deg", "ramp_s",
                            "timing_ms", "mass_kg", "density_factor", "efficiency_sigma", "mass_flow")}


def _finite_vector(v, n, where, path):
    if not (isinstance(v, list) and len(v) == n
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise JobError(f"{path}: '{where}' must be {n} finite numbers, got {v!r}")
    return np.asarray(v, float)


def load_calibration_job(path=None) -> dict:
    """Read and check a calibration job; every problem names the key.  Returns the raw tables with
    the checked case under ``"_case"`` (a :class:`Case`)."""
    p = Path(path) if path is not None else DEFAULT_CALIBRATE
    return check_calibration_job(read_toml(p), p)


def check_calibration_job(raw: dict, p) -> dict:
    """The checks of :func:`load_calibration_job` on tables already read (``p``: where they came from)."""
    raw = {k: v for k, v in raw.items() if not k.startswith("_")}
    for sec, val in raw.items():
        if sec not in CALIBRATION_SCHEMA:
            raise JobError(f"{p}: unknown section [{sec}]; allowed: {', '.join(CALIBRATION_SCHEMA)}")
        if sec == "burns":
            if not isinstance(val, list) or not all(isinstance(b, dict) for b in val):
                raise JobError(f"{p}: 'burns' must be one or more [[burns]] tables")
            continue
        if not isinstance(val, dict):
            raise JobError(f"{p}: [{sec}] must be a table")
        if CALIBRATION_SCHEMA[sec] is not None:
            check_table(val, CALIBRATION_SCHEMA[sec], sec, p)
    methods = raw.get("scenario", {}).get("methods", list(DEFAULT_METHODS))
    needs_burns = isinstance(methods, list) and any(m in BURN_METHODS for m in methods)
    for sec in ("scenario", "satellite", "burns", "thrusters", "truth", "estimation"):
        if sec == "burns" and not needs_burns:
            raw.setdefault("burns", [])
        if sec not in raw:
            raise JobError(f"{p}: missing section [{sec}]" if sec != "burns" else
                           f"{p}: missing [[burns]] (the methods {', '.join(m for m in methods if m in BURN_METHODS)} "
                           "calibrate given burns)")
    for sec, keys in _POSITIVE.items():
        for k in keys:
            v = raw.get(sec, {}).get(k)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise JobError(f"{p}: '{sec}.{k}' must be positive and finite, got {v!r}")
    for sec, keys in _NON_NEGATIVE.items():
        for k in keys:
            v = raw.get(sec, {}).get(k)
            if v is not None and not (math.isfinite(v) and v >= 0):
                raise JobError(f"{p}: '{sec}.{k}' must be a finite number >= 0, got {v!r}")
    for sec in ("truth", "estimation"):
        check_force_numbers(raw[sec], sec, p)
    methods = raw["scenario"].get("methods", list(DEFAULT_METHODS))
    for m in methods:
        if m not in METHODS:
            raise JobError(f"{p}: 'scenario.methods': unknown method {m!r}; known: {', '.join(METHODS)}")
    if not methods:
        raise JobError(f"{p}: 'scenario.methods' is empty; known: {', '.join(METHODS)}")
    if "antenna_offset_m" in raw.get("errors", {}):
        _finite_vector(raw["errors"]["antenna_offset_m"], 3, "errors.antenna_offset_m", p)
    checked_name(raw["scenario"].get("name", "calibration"), "scenario.name", p)
    raw["_path"] = str(p)
    raw["_case"] = make_case(raw)
    return raw


@dataclass
class Burn:
    """One burn as the job gives it: the commanded start and duration (the estimators' knowledge), the
    total thrust of the firing thrusters along their axes [N], the planned RTN direction, and the truth
    efficiency (the actual dv over the Tsiolkovsky dv of the nominal Isp)."""
    name: str
    start: float
    duration: float
    thrust: float
    direction: np.ndarray
    efficiency: float = 1.0

    @property
    def end(self):
        return self.start + self.duration


@dataclass
class Case:
    """The checked calibration case: arc, satellite, burns, thrusters, settings of every method."""
    path: str
    name: str
    epoch: Epoch
    duration: float
    seed: int
    methods: tuple
    truth_sat: SatelliteSpec
    burns: list
    isp: float
    offset_deg: float
    telemetry_scale: float
    errors: dict
    gaps: list
    est: dict
    cd: ParameterSetting
    cr: ParameterSetting
    dv: ParameterSetting
    baseline: dict = field(default_factory=dict)
    operational: dict = field(default_factory=dict)
    detection: dict = field(default_factory=dict)
    #: the name the random streams derive from with the seed: cases of a campaign draw different
    #: errors and noise for one seed; the variants of an error budget share their base case's
    noise_stream: str = ""

    def stream_seed(self, seed: int) -> int:
        """The integer seed of (seed, noise stream): stable across runs and machines."""
        import zlib
        return int(seed) + 1_000_003 * (zlib.crc32(self.noise_stream.encode()) % 1_000_003)

    def satellite(self, x0, mass0=None):
        """A fresh estimation satellite (own spacecraft) from x0 with the a-priori Cd and Cr."""
        t = self.truth_sat.spacecraft
        sc = Spacecraft(t.mass0 if mass0 is None else mass0, t.drag_area, t.srp_area, self.truth_sat.name)
        return SatelliteSpec(self.truth_sat.name, sc, self.cd.value, self.cr.value, np.asarray(x0, float),
                             settings={"drag.Cd": self.cd, "srp.Cr": self.cr})


def make_case(raw) -> Case:
    path = raw["_path"] if "_path" in raw else "job"
    sc = raw["scenario"]
    epoch = Epoch(sc["epoch"], "UTC")
    duration = float(sc.get("duration", sc.get("duration_h", 24.0) * 3600.0))
    sat_raw = dict(raw["satellite"])
    sat_raw.pop("burns", None)
    truth_sat = satellite_spec(sat_raw, 0, path)
    burns = []
    for k, b in enumerate(raw["burns"]):
        where = f"burns[{k}]"
        check_table(b, BURN_SCHEMA, where, path)
        if ("start" in b) == ("start_s" in b):
            raise JobError(f"{path}: give '{where}.start' (UTC) or '{where}.start_s' (s past the epoch), one of them")
        try:
            t0 = (Epoch(b["start"], "UTC") - epoch) if "start" in b else float(b["start_s"])
        except ValueError as exc:
            raise JobError(f"{path}: '{where}.start': {exc}") from None
        dur, thrust = float(b["duration"]), float(b["thrust"])
        for key, v in (("duration", dur), ("thrust", thrust), ("efficiency", b.get("efficiency", 1.0))):
            if not (math.isfinite(v) and v > 0):
                raise JobError(f"{path}: '{where}.{key}' must be positive and finite, got {v!r}")
        if not 0 < t0 < duration - dur:
            raise JobError(f"{path}: '{where}.start' must put the burn inside the arc (0..{duration:.0f} s), "
                           f"got {t0:.1f} s to {t0 + dur:.1f} s")
        d = _finite_vector(b.get("direction_rtn", [0.0, 1.0, 0.0]), 3, f"{where}.direction_rtn", path)
        if not np.linalg.norm(d) > 0:
            raise JobError(f"{path}: '{where}.direction_rtn' must not be zero")
        burns.append(Burn(b.get("name", f"burn{k + 1}"), t0, dur, thrust, d / np.linalg.norm(d),
                          float(b.get("efficiency", 1.0))))
    names = [b.name for b in burns]
    if len(set(names)) != len(names):
        raise JobError(f"{path}: 'burns': names must differ, got {names}")
    order = sorted(range(len(burns)), key=lambda i: burns[i].start)
    for i, j in zip(order[:-1], order[1:]):
        if burns[j].start < burns[i].end:
            raise JobError(f"{path}: 'burns[{j}]' ({burns[j].name}, {burns[j].start:.1f} s) overlaps 'burns[{i}]' "
                           f"({burns[i].name}, {burns[i].start:.1f}..{burns[i].end:.1f} s)")
    burns = [burns[i] for i in order]
    gaps = _gaps(raw.get("tracking", {}).get("gaps", []), duration, path)
    th = raw["thrusters"]
    offset = float(th.get("offset_deg", 0.0))
    if not 0 <= offset < 90:
        raise JobError(f"{path}: 'thrusters.offset_deg' must be within 0..90 deg, got {offset!r}")
    tel = raw.get("telemetry", {})
    scale = float(tel.get("scale", 1.0))
    prev = tel.get("previous_calibrations")
    if prev is not None:
        if not prev or not all(isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in prev):
            raise JobError(f"{path}: 'telemetry.previous_calibrations' must be positive efficiencies, got {prev!r}")
        if "scale" in tel:
            raise JobError(f"{path}: give 'telemetry.scale' or 'telemetry.previous_calibrations', not both")
        scale = float(np.mean(prev))
    est = raw["estimation"]
    methods = tuple(sc.get("methods", DEFAULT_METHODS))
    return Case(path, sc.get("name", "calibration"), epoch, duration, int(sc.get("seed", 1)), methods, truth_sat,
                burns, float(th["isp"]), offset, scale, dict(raw.get("errors", {})), gaps, est,
                parameter_setting(est.get("cd"), "estimation.cd", path, 2.0),
                parameter_setting(est.get("cr"), "estimation.cr", path, 1.0),
                parameter_setting(est.get("dv", {"estimate": True, "sigma": 0.005}), "estimation.dv", path, 0.0),
                dict(raw.get("baseline", {})), dict(raw.get("operational", {})), dict(raw.get("detection", {})),
                sc.get("noise_stream", sc.get("name", "calibration")))


def _gaps(gaps, duration, path):
    """The tracking gaps [[t0, t1], ...] s past the epoch, checked; refused when they cover the arc."""
    out = []
    if not isinstance(gaps, list):
        raise JobError(f"{path}: 'tracking.gaps' must be a list of [start, end] pairs (s past the epoch)")
    for k, g in enumerate(gaps):
        a, b = _finite_vector(g, 2, f"tracking.gaps[{k}]", path)
        if not b > a:
            raise JobError(f"{path}: 'tracking.gaps[{k}]' must end after it starts, got {g!r}")
        out.append((float(a), float(b)))
    covered, t = sorted(out), 0.0
    for a, b in covered:
        if a > t:
            break
        t = max(t, b)
    if covered and t >= duration:
        raise JobError(f"{path}: 'tracking.gaps' cover the whole arc (0..{duration:.0f} s): there would be no data")
    return out
