"""The calibration job file: its schema, the checks made at load, and the case it describes.

A calibration job holds one satellite and one or more burns (``[[burns]]``), the truth and
estimation force models, the tracking, the truth error sources (``[errors]``, each off unless
given) and the calibration methods to run (``scenario.methods``).  Everything that cannot be
right -- a burn outside the arc, overlapping burns, data gaps that swallow the whole arc, an
unknown method, a non-positive thrust -- is refused at load with the key named.

>>> job = load_calibration_job()
>>> job.case.burns[0].name, round(job.case.burns[0].duration, 1)
('burn1', 64.3)
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.files import DATA_DIR
from models.forces import Spacecraft
from models.parameters import ParameterSpec
from models.time import Epoch
from measurements.simulator import TRACKING_KEYS

from ..study.folder import settings_digest
from ..study.forces import FORCE_KEYS, PARAMETER_KEYS, SATELLITE_KEYS, SatelliteSpec, parameter_spec, satellite_spec
from ..study.schema import NUMBER, JobBase, JobError, Key, Table, check_tables, checked_name, job_epoch, read_toml

__all__ = ["DEFAULT_CALIBRATE", "METHODS", "BURN_METHODS", "BOOTSTRAP_METHODS", "ERROR_SOURCES", "SCHEMA", "PlannedBurn",
           "CalibrationCase", "CalibrationJob", "load_calibration_job", "calibration_job"]

DEFAULT_CALIBRATE = DATA_DIR / "jobs" / "default_calibrate.toml"
#: the calibration methods, in report order: seed 001 section 3, the no-calibration baseline and the filter
METHODS = ("telemetry", "operational", "precise", "no-calibration", "precise-ekf", "detection")
#: the methods that calibrate given burns (the others also run on a day with no burn)
BURN_METHODS = ("telemetry", "operational", "precise", "precise-ekf")
#: the methods that start from the bootstrap epoch state (a case's methods share one)
BOOTSTRAP_METHODS = ("precise", "no-calibration", "precise-ekf", "detection")
DEFAULT_METHODS = ("telemetry", "operational", "precise", "no-calibration")

ERROR_KEYS = {
    "gps_orbit_m": Key(NUMBER, minimum=0.0, maximum=100.0, unit="m"),
    "gps_clock_ns": Key(NUMBER, minimum=0.0, maximum=1e3, unit="ns"),
    "gps_error_correlation_s": Key(NUMBER, above=0.0, maximum=1e6, unit="s"),
    "antenna_offset_m": Key(list, items=NUMBER, length=3, minimum=-1.0, maximum=1.0, unit="m"),
    "attitude_deg": Key(NUMBER, minimum=0.0, maximum=10.0, unit="deg"),
    "thrust_direction_deg": Key(NUMBER, minimum=0.0, maximum=10.0, unit="deg"),
    "ramp_s": Key(NUMBER, minimum=0.0, maximum=100.0, unit="s"), "timing_ms": Key(NUMBER, minimum=0.0, maximum=1e4, unit="ms"),
    "mass_kg": Key(NUMBER, minimum=0.0, maximum=1e3, unit="kg"),
    "density_factor": Key(NUMBER, minimum=0.0, maximum=3.0),
    "density_correlation_h": Key(NUMBER, above=0.0, maximum=1e4, unit="h"),
    "efficiency_sigma": Key(NUMBER, minimum=0.0, maximum=0.5), "mass_flow": Key(NUMBER, minimum=0.0, maximum=0.5),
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
ESTIMATION_KEYS = {
    **FORCE_KEYS,
    "empirical_interval_min": Key(NUMBER, above=0.0, maximum=1440.0, unit="min"),
    "empirical_sigma": Key(NUMBER, above=0.0, maximum=1e-3, unit="m/s^2"),
    "cd": Key((int, float, dict), minimum=0.0, maximum=20.0, table=PARAMETER_KEYS),
    "cr": Key((int, float, dict), minimum=0.0, maximum=10.0, table=PARAMETER_KEYS),
    "dv_sigma": Key(NUMBER, above=0.0, maximum=100.0, unit="m/s", doc="a-priori sigma of each RTN dv component"),
    "x0_error": Key(list, items=NUMBER, length=6, minimum=-1e5, maximum=1e5),
    "sigma_x0": Key(list, items=NUMBER, length=6, above=0.0, maximum=1e7, infinite=True),
    "edit_sigma": Key(NUMBER, above=0.0, infinite=True), "max_iterations": Key(int, minimum=1, maximum=100),
    "sigma_code": Key(NUMBER, above=0.0, maximum=100.0, unit="m"),
    "sigma_phase": Key(NUMBER, above=0.0, maximum=1.0, unit="m"),
}
SCHEMA = {
    "scenario": Table({"name": Key(str), "epoch": Key(str, required=True),
                       "duration_h": Key(NUMBER, above=0.0, maximum=240.0, unit="h"),
                       "duration": Key(NUMBER, above=0.0, maximum=864000.0, unit="s"), "seed": Key(int, minimum=0),
                       "output_dir": Key(str), "methods": Key(list, items=str, choices=METHODS, min_length=1, unique=True),
                       "noise_stream": Key(str)}, required=True),
    "burns": Table({"start": Key(str), "start_s": Key(NUMBER, above=0.0, unit="s"),
                    "duration": Key(NUMBER, required=True, above=0.0, maximum=86400.0, unit="s"),
                    "thrust": Key(NUMBER, required=True, above=0.0, maximum=1e4, unit="N"),
                    "direction_rtn": Key(list, items=NUMBER, length=3, norm=(1e-6, 1e6), hint="a direction, not the zero vector"),
                    "efficiency": Key(NUMBER, above=0.0, maximum=2.0), "name": Key(str)}, array=True),
    "thrusters": Table({"isp": Key(NUMBER, required=True, above=0.0, maximum=1e4, unit="s"),
                        "offset_deg": Key(NUMBER, minimum=0.0, below=90.0, unit="deg")}, required=True),
    "telemetry": Table({"scale": Key(NUMBER, above=0.0, maximum=2.0),
                        "previous_calibrations": Key(list, items=NUMBER, above=0.0, maximum=2.0, min_length=1)}),
    "errors": Table(ERROR_KEYS),
    "truth": Table(FORCE_KEYS, required=True),
    "estimation": Table(ESTIMATION_KEYS, required=True),
    "baseline": Table({"empirical_sigma": Key(NUMBER, above=0.0, maximum=1e-3, unit="m/s^2"),
                       "empirical_interval_min": Key(NUMBER, above=0.0, maximum=1440.0, unit="min"),
                       "edit_sigma": Key(NUMBER, above=0.0, infinite=True)}),
    "operational": Table({"arc_h": Key(NUMBER, above=0.0, maximum=240.0, unit="h"),
                          "sigma_position": Key(NUMBER, above=0.0, maximum=1e4, unit="m"),
                          "dv_sigma": Key(NUMBER, above=0.0, maximum=100.0, unit="m/s"),
                          "update_h": Key(NUMBER, above=0.0, maximum=240.0, unit="h"),
                          "degree": Key(int, minimum=2, maximum=360)}),
    "detection": Table({"interval_min": Key(NUMBER, above=0.0, maximum=1440.0, unit="min"),
                        "empirical_sigma": Key(NUMBER, above=0.0, maximum=1.0, unit="m/s^2"),
                        "threshold": Key(NUMBER, above=0.0), "min_acceleration": Key(NUMBER, above=0.0, unit="m/s^2"),
                        "arc_min": Key(NUMBER, above=0.0, maximum=1440.0, unit="min"),
                        "thrust": Key(NUMBER, above=0.0, maximum=1e4, unit="N"),
                        "grid_s": Key(NUMBER, above=0.0, maximum=3600.0, unit="s"),
                        "min_significance": Key(NUMBER, above=0.0), "min_chi2_drop": Key(NUMBER, above=0.0),
                        "degree": Key(int, minimum=2, maximum=360), "radial_sigma": Key(NUMBER, above=0.0, unit="m/s")}),
    "satellite": Table({k: v for k, v in SATELLITE_KEYS.items() if k != "burns"}, required=True),
    "tracking": Table(TRACKING_KEYS),
}


@dataclass
class PlannedBurn:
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
class CalibrationCase:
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
    cd: ParameterSpec
    cr: ParameterSpec
    dv_sigma: float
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

    def satellite(self, x0, mass0=None, estimate_cr: bool = True, estimate=True) -> SatelliteSpec:
        """A fresh estimation satellite (its own spacecraft) from x0 with the a-priori Cd and Cr; Cr
        fixed when not ``estimate_cr``, both fixed when not ``estimate``."""
        t = self.truth_sat.spacecraft
        craft = Spacecraft(t.mass0 if mass0 is None else mass0, t.drag_area, t.srp_area, self.truth_sat.name)
        cd = self.cd if estimate else dataclasses.replace(self.cd, estimate=False)
        cr = self.cr if (estimate and estimate_cr) else dataclasses.replace(self.cr, estimate=False)
        return SatelliteSpec(self.truth_sat.name, craft, cd, cr, np.asarray(x0, float))


@dataclass
class CalibrationJob(JobBase):
    """A checked calibration job: its tables and the case they describe."""
    case: CalibrationCase = None

    @property
    def digest(self) -> str:
        """The settings digest of the case (a campaign's task records carry it)."""
        return settings_digest({k: self.raw.get(k) for k in sorted(self.raw)})


def load_calibration_job(path=None, overrides=None) -> CalibrationJob:
    """Read and check a calibration job (None: the embedded default); every problem names the key."""
    p = Path(path) if path is not None else DEFAULT_CALIBRATE
    raw = read_toml(p)
    for key, value in (overrides or {}).items():
        table, _, name = key.partition(".")
        raw.setdefault(table, {})[name] = value
    return calibration_job(raw, p)


def calibration_job(raw: dict, p) -> CalibrationJob:
    """The checks of :func:`load_calibration_job` on tables already read (``p``: where they came from)."""
    raw = copy.deepcopy(raw)
    methods = raw.get("scenario", {}).get("methods", list(DEFAULT_METHODS))
    if isinstance(methods, list) and not any(m in BURN_METHODS for m in methods):
        raw.setdefault("burns", [])
    check_tables(raw, SCHEMA, p)
    if "burns" not in raw:
        raise JobError(f"{p}: missing [[burns]] (the methods {', '.join(m for m in methods if m in BURN_METHODS)} "
                       "calibrate given burns)")
    name = checked_name(raw["scenario"].get("name", "calibration"), "scenario.name", p)
    case = make_case(raw, p)
    return CalibrationJob(Path(p) if not isinstance(p, Path) else p, raw, name,
                          Path(raw["scenario"].get("output_dir", "runs")), case)


def _burns(raw, epoch, duration, path):
    burns = []
    for k, b in enumerate(raw["burns"]):
        where = f"burns[{k}]"
        if ("start" in b) == ("start_s" in b):
            raise JobError(f"{path}: give '{where}.start' (UTC) or '{where}.start_s' (s past the epoch), one of them")
        t0 = (job_epoch(b["start"], f"{where}.start", path) - epoch) if "start" in b else float(b["start_s"])
        dur = float(b["duration"])
        if not 0 < t0 < duration - dur:
            raise JobError(f"{path}: '{where}.start' must put the burn inside the arc (0..{duration:.0f} s), "
                           f"got {t0:.1f} s to {t0 + dur:.1f} s")
        d = np.asarray(b.get("direction_rtn", [0.0, 1.0, 0.0]), float)
        if not np.linalg.norm(d) > 0:
            raise JobError(f"{path}: '{where}.direction_rtn' must not be zero")
        burns.append(PlannedBurn(b.get("name", f"burn{k + 1}"), t0, dur, float(b["thrust"]), d / np.linalg.norm(d),
                                 float(b.get("efficiency", 1.0))))
    names = [b.name for b in burns]
    if len(set(names)) != len(names):
        raise JobError(f"{path}: 'burns': names must differ, got {names}")
    order = sorted(range(len(burns)), key=lambda i: burns[i].start)
    for i, j in zip(order[:-1], order[1:]):
        if burns[j].start < burns[i].end:
            raise JobError(f"{path}: 'burns[{j}]' ({burns[j].name}, {burns[j].start:.1f} s) overlaps 'burns[{i}]' "
                           f"({burns[i].name}, {burns[i].start:.1f}..{burns[i].end:.1f} s)")
    return [burns[i] for i in order]


def make_case(raw, path) -> CalibrationCase:
    scen = raw["scenario"]
    epoch = job_epoch(scen["epoch"], "scenario.epoch", path)
    if "duration" in scen and "duration_h" in scen:
        raise JobError(f"{path}: give scenario.duration (s) or scenario.duration_h, not both")
    duration = float(scen.get("duration", scen.get("duration_h", 24.0) * 3600.0))
    truth_sat = satellite_spec(raw["satellite"], "satellite", path)
    burns = _burns(raw, epoch, duration, path)
    gaps = _gaps(raw.get("tracking", {}).get("gaps", []), duration, path)
    th = raw["thrusters"]
    tel = raw.get("telemetry", {})
    scale = float(tel.get("scale", 1.0))
    prev = tel.get("previous_calibrations")
    if prev is not None:
        if "scale" in tel:
            raise JobError(f"{path}: give 'telemetry.scale' or 'telemetry.previous_calibrations', not both")
        scale = float(np.mean(prev))
    est = raw["estimation"]
    return CalibrationCase(str(path), scen.get("name", "calibration"), epoch, duration, int(scen.get("seed", 1)),
                           tuple(scen.get("methods", DEFAULT_METHODS)), truth_sat, burns, float(th["isp"]),
                           float(th.get("offset_deg", 0.0)), scale, dict(raw.get("errors", {})), gaps, est,
                           parameter_spec(est.get("cd"), "estimation.cd", path, 2.0, 0.0, 20.0),
                           parameter_spec(est.get("cr"), "estimation.cr", path, 1.0, 0.0, 10.0),
                           float(est.get("dv_sigma", 0.005)), dict(raw.get("baseline", {})),
                           dict(raw.get("operational", {})), dict(raw.get("detection", {})),
                           scen.get("noise_stream", scen.get("name", "calibration")))


def _gaps(gaps, duration, path):
    """The tracking gaps [[t0, t1], ...] s past the epoch, checked; refused when they cover the arc."""
    out = []
    Key(list).check(gaps, "tracking.gaps", path)
    for k, g in enumerate(gaps):
        Key(list, items=NUMBER, length=2, minimum=0.0).check(g, f"tracking.gaps[{k}]", path)
        a, b = float(g[0]), float(g[1])
        if not b > a:
            raise JobError(f"{path}: 'tracking.gaps[{k}]' must end after it starts, got {g!r}")
        out.append((a, b))
    covered, t = sorted(out), 0.0
    for a, b in covered:
        if a > t:
            break
        t = max(t, b)
    if covered and t >= duration:
        raise JobError(f"{path}: 'tracking.gaps' cover the whole arc (0..{duration:.0f} s): there would be no data")
    return out
