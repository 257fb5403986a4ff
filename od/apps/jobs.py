"""Job files (TOML): schema, validation with named errors, and model construction.

A job describes a scenario without code: epoch and span, Earth rotation,
force model, integrator and satellites (initial state in Cartesian GCRF or
Keplerian elements, spacecraft properties, finite burns).  Unknown keys, wrong
types and values that look like the wrong unit are errors that name the key.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # pragma: no cover
    import tomli as tomllib

from models.atmosphere import FixedSpaceWeather, make_atmosphere
from models.files import DATA_DIR, UnsafeName, safe_filename
from models.elements import kepler_to_cartesian
from models.ephemeris import make_ephemeris
from models.forces import (Drag, EarthGravity, FiniteBurn, ForceModel, SolarRadiationPressure, Spacecraft,
                           ThirdBody)
from models.frames import make_rotation
from models.gravity import load_field
from models.propagation import Propagator
from models.time import Epoch

DEFAULT_SIMULATE = DATA_DIR / "jobs" / "default_simulate.toml"


class JobError(ValueError):
    """A job file problem; the message names the file, the key and what is wrong."""


# ---------------------------------------------------------------- schema: key -> (type, required)
NUMBER = (int, float)
SCHEMA = {
    "scenario": {"name": (str, False), "epoch": (str, True), "duration": (NUMBER, False), "duration_h": (NUMBER, False),
                 "output_step": (NUMBER, False), "output_dir": (str, False)},
    "frames": {"earth_rotation": (str, False), "gha0_deg": (NUMBER, False), "omega": (NUMBER, False)},
    "force_model": {"gravity": (str, False), "degree": (int, False), "order": (int, False), "synthetic": (bool, False),
                    "seed": (int, False), "third_bodies": (list, False), "ephemeris": (str, False),
                    "atmosphere": (str, False), "space_weather": ((str, dict), False), "harris_priester_n": (NUMBER, False),
                    "srp": (bool, False), "shadow": (bool, False), "constants": (str, False)},
    "integrator": {"method": (str, False), "rtol": (NUMBER, False), "atol": (NUMBER, False), "h_max": (NUMBER, False),
                   "step": (NUMBER, False), "order": (int, False), "encke": (bool, False)},
    "tracking": None,        # checked by measurements.simulator.tracking_config
}
PARAMETER = (int, float, dict)  # a parameter: a number (fixed) or a table {value, estimate, sigma}
PARAMETER_KEYS = {"value": (NUMBER, False), "estimate": (bool, False), "sigma": (NUMBER, False)}
FORCE_SCHEMA = SCHEMA["force_model"]


def check_force_numbers(fm: dict, where: str, path):
    """Numbers of a force-model table that cannot be right: a negative or huge degree, an order above
    the degree, a non-positive Harris-Priester exponent or space-weather index."""
    for k in ("degree", "order"):
        if k in fm and not 0 <= fm[k] <= 10800:
            raise JobError(f"{path}: '{where}.{k}' must be within 0..10800, got {fm[k]!r}")
    if "degree" in fm and "order" in fm and fm["order"] > fm["degree"]:
        raise JobError(f"{path}: '{where}.order' {fm['order']} is above '{where}.degree' {fm['degree']}")
    if "harris_priester_n" in fm and not (math.isfinite(fm["harris_priester_n"]) and fm["harris_priester_n"] > 0):
        raise JobError(f"{path}: '{where}.harris_priester_n' must be positive, got {fm['harris_priester_n']!r}")
    sw = fm.get("space_weather")
    if isinstance(sw, dict):
        for k, v in sw.items():
            if k in ("f107", "f107a", "ap") and not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise JobError(f"{path}: '{where}.space_weather.{k}' must be a finite number >= 0, got {v!r}")


SAT_KEYS = {"name": (str, True), "mass": (NUMBER, True), "drag_area": (NUMBER, False), "srp_area": (NUMBER, False),
            "cd": (PARAMETER, False), "cr": (PARAMETER, False), "keplerian": (dict, False), "cartesian": (dict, False),
            "burns": (list, False)}
KEP_KEYS = {"a": NUMBER, "a_km": NUMBER, "e": NUMBER, "i_deg": NUMBER, "raan_deg": NUMBER, "argp_deg": NUMBER,
            "mean_anomaly_deg": NUMBER}
CART_KEYS = {"r": list, "v": list, "r_km": list, "v_km_s": list, "frame": str}
BURN_KEYS = {"start": NUMBER, "end": NUMBER, "duration": NUMBER, "mode": str, "dv": list, "thrust": NUMBER,
             "direction": list, "frame": str, "isp": NUMBER, "name": str, "estimate": bool, "sigma": NUMBER}


def check_table(table: dict, schema: dict, where: str, path):
    for k, v in table.items():
        if k not in schema:
            raise JobError(f"{path}: unknown key '{where}.{k}'; allowed: {', '.join(schema)}")
        spec = schema[k]
        typ = spec[0] if isinstance(spec, tuple) else spec
        types = typ if isinstance(typ, tuple) else (typ,)
        if isinstance(v, bool) and bool not in types or not isinstance(v, typ):
            raise JobError(f"{path}: '{where}.{k}' has the wrong type ({type(v).__name__}: {v!r})")
    for k, spec in schema.items():
        if isinstance(spec, tuple) and spec[1] and k not in table:
            raise JobError(f"{path}: missing required key '{where}.{k}'")


@dataclass(frozen=True)
class ParameterSetting:
    """What a job says of one parameter: its value, whether it is estimated, its a-priori sigma."""
    value: float
    estimate: bool = False
    sigma: float = math.inf


def parameter_setting(v, where, path, default) -> ParameterSetting:
    """A job's parameter entry: a number (a fixed value) or a table {value, estimate, sigma}."""
    if v is None:
        return ParameterSetting(float(default))
    if isinstance(v, dict):
        check_table(v, PARAMETER_KEYS, where, path)
        value = float(v.get("value", default))
        sigma = float(v.get("sigma", math.inf))
        if not (sigma > 0):
            raise JobError(f"{path}: '{where}.sigma' must be positive, got {sigma}")
        return ParameterSetting(value, bool(v.get("estimate", False)), sigma)
    return ParameterSetting(float(v))


def apply_parameter_settings(model: ForceModel, settings: dict, path="job"):
    """Set ``estimated`` and ``sigma`` of the model's parameters named in ``settings`` (name -> setting)."""
    params = model.parameters()
    for name, st in settings.items():
        hits = [q for q in params if q.name == name]
        if not hits:
            raise JobError(f"{path}: no parameter {name!r} in the force model "
                           f"(it has: {', '.join(q.name for q in params) or 'none'})")
        for q in hits:
            q.estimated, q.sigma = st.estimate, st.sigma


@dataclass
class SatelliteSpec:
    name: str
    spacecraft: Spacecraft
    cd: float
    cr: float
    x0: np.ndarray
    burns: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)      #: parameter name -> ParameterSetting


@dataclass
class Job:
    path: str
    raw: dict
    name: str
    epoch: Epoch
    duration: float
    output_step: float
    output_dir: Path
    satellites: list[SatelliteSpec]

    # ------------------------------------------------------------ model construction
    def force_model(self, sat: SatelliteSpec) -> ForceModel:
        return make_force_model(self.raw.get("force_model", {}), self.raw.get("frames", {}), self.epoch, sat,
                                self.path)

    def propagator(self, model: ForceModel) -> Propagator:
        ig = dict(self.raw.get("integrator", {}))
        try:
            return Propagator(model, **ig)
        except TypeError as exc:
            raise JobError(f"{self.path}: integrator: {exc}") from None


def make_force_model(fm: dict, fr: dict, epoch: Epoch, sat: SatelliteSpec, path="job", extra=(),
                     rotation=None, days=3.0) -> ForceModel:
    """The force model described by a job's [force_model] and [frames] tables for one satellite.

    ``extra``: further components (empirical accelerations, estimation-model burns); ``rotation``:
    reuse an Earth-rotation object (truth and estimation then share the frame tables); ``days``: the
    span a gridded atmosphere covers."""
    kind = fr.get("earth_rotation", "iau2006")
    kw = {}
    if kind == "constant":
        gha0 = fr.get("gha0_deg")
        if gha0 is None and "constants" in fm:
            from models.constants import earth_constants
            gha0 = earth_constants(fm["constants"]).gha0_deg
        if gha0 is None:
            raise JobError(f"{path}: frames.earth_rotation = 'constant' needs frames.gha0_deg")
        kw = {"gha0_deg": gha0}
        if "omega" in fr:
            kw["omega"] = fr["omega"]
    try:
        rot = rotation if rotation is not None else make_rotation(kind, epoch, **kw)
    except ValueError as exc:
        raise JobError(f"{path}: frames.earth_rotation: {exc}") from None
    try:
        field_ = load_field(fm.get("gravity", "GGM05S"), fm.get("degree"), fm.get("order"),
                            synthetic=fm.get("synthetic", False), seed=fm.get("seed", 1))
    except (ValueError, FileNotFoundError) as exc:
        raise JobError(f"{path}: force_model.gravity: {exc}") from None
    if "constants" in fm:
        from models.constants import earth_constants
        try:
            cst = earth_constants(fm["constants"])
        except KeyError as exc:
            raise JobError(f"{path}: force_model.constants: {exc.args[0]}") from None
        field_ = field_.with_constants(cst.gm, cst.radius)
    comps = [EarthGravity(field_)]
    bodies = fm.get("third_bodies", ["sun", "moon"])
    for b in bodies:
        if b not in ("sun", "moon"):
            raise JobError(f"{path}: force_model.third_bodies: unknown body {b!r} (sun, moon)")
        comps.append(ThirdBody(b))
    atm_kind = fm.get("atmosphere", "harris-priester")
    sc = sat.spacecraft
    if atm_kind != "none":
        akw = {}
        if atm_kind.endswith("-gridded"):
            akw["days"] = days
        if atm_kind.startswith(("nrlmsise", "msis", "jacchia", "j71")):
            sw = fm.get("space_weather", "celestrak")
            if isinstance(sw, dict):
                unknown = set(sw) - {"f107", "f107a", "ap"}
                if unknown:
                    raise JobError(f"{path}: force_model.space_weather: unknown keys {sorted(unknown)}")
                akw["space_weather"] = FixedSpaceWeather(**sw)
            elif sw != "celestrak":
                raise JobError(f"{path}: force_model.space_weather must be 'celestrak' or a table "
                               "{{f107, f107a, ap}}")
        elif atm_kind in ("harris-priester", "hp") and "harris_priester_n" in fm:
            akw["n"] = fm["harris_priester_n"]
        try:
            atm = make_atmosphere(atm_kind, epoch, **akw)
        except ValueError as exc:
            raise JobError(f"{path}: force_model.atmosphere: {exc}") from None
        comps.append(Drag(atm, sc, sat.cd))
    if fm.get("srp", True):
        comps.append(SolarRadiationPressure(sc, sat.cr, shadow=fm.get("shadow", True)))
    comps += list(sat.burns) + list(extra)
    needs_eph = bodies or fm.get("srp", True) or atm_kind in ("harris-priester", "hp")
    try:
        eph = make_ephemeris(fm.get("ephemeris", "de421"), epoch) if needs_eph else None
    except ValueError as exc:
        raise JobError(f"{path}: force_model.ephemeris: {exc}") from None
    model = ForceModel(comps, rot, eph, sc)
    apply_parameter_settings(model, {n: st for n, st in sat.settings.items()
                                     if any(q.name == n for q in model.parameters())}, path)
    return model


def number_list(v, n, where, path):
    """A job's list of ``n`` finite numbers as an array; otherwise a JobError naming the key."""
    if not (isinstance(v, list) and len(v) == n and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        and math.isfinite(x) for x in v)):
        raise JobError(f"{path}: '{where}' must be a list of {n} finite numbers, got {v!r}")
    return np.array(v, float)


def read_study_job(p: Path, schema: dict, required, overrides: dict | None = None) -> dict:
    """A study job's tables, checked against ``schema`` ({table: {key: (type, required)}}, or None for a
    table of named sub-tables checked by the caller): unknown tables and keys, wrong types and missing
    ``required`` tables are refused with the key named.  ``overrides`` {"table.key": value} replace
    the file's values first."""
    raw = read_toml(p)
    for key, value in (overrides or {}).items():
        table, _, name = key.partition(".")
        if not name or table not in schema or schema[table] is None:
            raise JobError(f"override {key!r}: expected 'table.key' with table one of "
                           f"{', '.join(k for k, v in schema.items() if v is not None)}")
        raw.setdefault(table, {})[name] = value
    for k in raw:
        if k not in schema:
            raise JobError(f"{p}: unknown table '{k}'; allowed: {', '.join(schema)}")
    for k, sch in schema.items():
        if sch is not None and k in raw:
            if not isinstance(raw[k], dict):
                raise JobError(f"{p}: '{k}' must be a table")
            check_table(raw[k], sch, k, p)
    for k in required:
        if k not in raw:
            raise JobError(f"{p}: missing table '[{k}]'")
    return raw


def read_toml(p: Path) -> dict:
    """A job file's TOML table; a missing file or a syntax error is a JobError naming the file."""
    try:
        return tomllib.loads(p.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise JobError(f"job file not found: {p}") from None
    except IsADirectoryError:
        raise JobError(f"{p}: is a folder, not a job file") from None
    except UnicodeDecodeError as exc:
        raise JobError(f"{p}: not a UTF-8 text (TOML) file ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise JobError(f"{p}: not valid TOML: {exc}") from None


def load_job(path=None) -> Job:
    """Read and validate a job file (None: the embedded default)."""
    p = Path(path) if path is not None else DEFAULT_SIMULATE
    raw = read_toml(p)
    for section, value in raw.items():
        if section == "satellites":
            continue
        if section not in SCHEMA:
            raise JobError(f"{p}: unknown section [{section}]; allowed: {', '.join(list(SCHEMA) + ['satellites'])}")
        if SCHEMA[section] is not None:
            if not isinstance(value, dict):
                raise JobError(f"{p}: [{section}] must be a table")
            check_table(value, SCHEMA[section], section, p)
    check_force_numbers(raw.get("force_model", {}), "force_model", p)
    if "scenario" not in raw:
        raise JobError(f"{p}: missing section [scenario]")
    if "tracking" in raw:
        from measurements.container import MeasurementError
        from measurements.simulator import tracking_config
        try:
            tracking_config({k: v for k, v in raw["tracking"].items() if k != "seed"})
        except MeasurementError as exc:
            raise JobError(f"{p}: {exc}") from None
    sc = raw["scenario"]
    try:
        epoch = Epoch(sc["epoch"], "UTC")
    except ValueError as exc:
        raise JobError(f"{p}: scenario.epoch: {exc}") from None
    if "duration" in sc and "duration_h" in sc:
        raise JobError(f"{p}: give scenario.duration (s) or scenario.duration_h, not both")
    duration = float(sc["duration"]) if "duration" in sc else float(sc.get("duration_h", 24.0)) * 3600.0
    if not duration > 0:
        raise JobError(f"{p}: scenario duration must be positive")
    step = float(sc.get("output_step", 10.0))
    if not 0 < step <= duration:
        raise JobError(f"{p}: scenario.output_step must be within (0, duration]")
    sats_raw = raw.get("satellites", [])
    if not sats_raw:
        raise JobError(f"{p}: no [[satellites]] given")
    sats = [satellite_spec(s, k, p) for k, s in enumerate(sats_raw)]
    for k, sat in enumerate(sats):
        for j, b in enumerate(sat.burns):
            if b.t0 < 0 or b.t1 > duration:
                raise JobError(f"{p}: satellites[{k}].burns[{j}] ({b.t0:g}..{b.t1:g} s) is outside the arc "
                               f"(0..{duration:g} s)")
    ig = raw.get("integrator", {})
    for key in ("rtol", "atol", "h_max", "step"):
        if key in ig and not (math.isfinite(ig[key]) and ig[key] > 0):
            raise JobError(f"{p}: 'integrator.{key}' must be a positive number, got {ig[key]!r}")
    if "method" in ig and ig["method"].lower() not in ("dop853", "rkf45", "abm"):
        raise JobError(f"{p}: 'integrator.method' must be dop853, rkf45 or abm, got {ig['method']!r}")
    if "order" in ig and not 2 <= ig["order"] <= 16:
        raise JobError(f"{p}: 'integrator.order' must be within 2..16, got {ig['order']!r}")
    names = [s.name for s in sats]
    if len(set(names)) != len(names):
        raise JobError(f"{p}: satellite names must be unique: {names}")
    return Job(str(p), raw, checked_name(sc.get("name", p.stem), "scenario.name", p), epoch, duration, step,
               Path(sc.get("output_dir", "runs")), sats)


def checked_name(value, key, path) -> str:
    """A name from a job that becomes part of a file name: refused, with the key, if it is not safe."""
    try:
        return safe_filename(value, key)
    except UnsafeName as exc:
        raise JobError(f"{path}: {exc}") from None


def satellite_spec(s, k, p) -> SatelliteSpec:
    where = f"satellites[{k}]"
    check_table(s, SAT_KEYS, where, p)
    checked_name(s["name"], f"{where}.name", p)
    gm = 3.986004415e14
    if ("keplerian" in s) == ("cartesian" in s):
        raise JobError(f"{p}: {where} needs exactly one of 'keplerian' or 'cartesian'")
    if "keplerian" in s:
        kp = s["keplerian"]
        check_table(kp, {k2: (t, False) for k2, t in KEP_KEYS.items()}, f"{where}.keplerian", p)
        if ("a" in kp) == ("a_km" in kp):
            raise JobError(f"{p}: {where}.keplerian needs 'a' (m) or 'a_km'")
        a = kp["a"] if "a" in kp else kp["a_km"] * 1e3
        if "a" in kp and a < 1e6:
            raise JobError(f"{p}: {where}.keplerian.a = {a} m is inside the Earth: a is in metres (use a_km for km)")
        if not 0 <= kp.get("e", 0.0) < 1:
            raise JobError(f"{p}: {where}.keplerian.e must be within [0, 1)")
        if not a <= 2e9:
            raise JobError(f"{p}: {where}.keplerian: semi-major axis {a:g} m is beyond the Earth's sphere of influence")
        if a < 6.4e6:
            raise JobError(f"{p}: {where}.keplerian: semi-major axis {a / 1e3:.1f} km is below the Earth's surface")
        x0 = kepler_to_cartesian([a, kp.get("e", 0.0), math.radians(kp.get("i_deg", 0.0)), math.radians(kp.get("raan_deg", 0.0)),
                                  math.radians(kp.get("argp_deg", 0.0)), math.radians(kp.get("mean_anomaly_deg", 0.0))], gm)
    else:
        c = s["cartesian"]
        check_table(c, {k2: (t, False) for k2, t in CART_KEYS.items()}, f"{where}.cartesian", p)
        if c.get("frame", "GCRF").upper() != "GCRF":
            raise JobError(f"{p}: {where}.cartesian.frame: only GCRF is supported for initial states")
        if ("r" in c) == ("r_km" in c) or ("v" in c) == ("v_km_s" in c):
            raise JobError(f"{p}: {where}.cartesian needs r (m) or r_km, and v (m/s) or v_km_s")
        r = np.array(c["r"] if "r" in c else np.array(c["r_km"]) * 1e3, float)
        v = np.array(c["v"] if "v" in c else np.array(c["v_km_s"]) * 1e3, float)
        if r.shape != (3,) or v.shape != (3,):
            raise JobError(f"{p}: {where}.cartesian r and v need 3 components")
        if np.linalg.norm(r) < 6.3e6:
            raise JobError(f"{p}: {where}.cartesian.r has |r| = {np.linalg.norm(r):.1f} m: inside the Earth "
                           "(r is in metres; use r_km for km)")
        if np.linalg.norm(v) < 100:
            raise JobError(f"{p}: {where}.cartesian.v has |v| = {np.linalg.norm(v):.3f} m/s: v is in m/s (use v_km_s)")
        if not (np.linalg.norm(r) <= 2e9 and np.linalg.norm(v) <= 2e4):
            raise JobError(f"{p}: {where}.cartesian: |r| = {np.linalg.norm(r):g} m or |v| = {np.linalg.norm(v):g} m/s "
                           "is beyond an Earth orbit")
        x0 = np.concatenate([r, v])
    if not np.all(np.isfinite(x0)):
        raise JobError(f"{p}: {where}: the initial state is not finite ({x0})")
    mass = float(s["mass"])
    if not (math.isfinite(mass) and mass > 0):
        raise JobError(f"{p}: {where}.mass must be positive (kg)")
    if mass > 1e6:
        raise JobError(f"{p}: '{where}.mass' = {mass:g} kg is beyond any spacecraft (at most 1e6 kg)")
    for k in ("drag_area", "srp_area"):
        if k in s and not (math.isfinite(s[k]) and 0 <= s[k] <= 1e4):
            raise JobError(f"{p}: '{where}.{k}' must be within 0..1e4 m^2, got {s[k]!r}")
    spacecraft = Spacecraft(mass, s.get("drag_area", 1.0), s.get("srp_area"), s["name"])
    burns = []
    for j, b in enumerate(s.get("burns", [])):
        bw = f"{where}.burns[{j}]"
        if not isinstance(b, dict):
            raise JobError(f"{p}: {bw} must be a table")
        check_table(b, {k2: (t, False) for k2, t in BURN_KEYS.items()}, bw, p)
        if "start" not in b or (("end" in b) == ("duration" in b)):
            raise JobError(f"{p}: {bw} needs 'start' and one of 'end' or 'duration' (s past the epoch)")
        end = b["end"] if "end" in b else b["start"] + b["duration"]
        mode = b.get("mode", "dv")
        try:
            burn = FiniteBurn(b["start"], end, spacecraft=spacecraft, mode=mode, dv=tuple(b.get("dv", (0, 0, 0))),
                              thrust=b.get("thrust", 0.0), direction=tuple(b.get("direction", (0, 1, 0))),
                              frame=b.get("frame", "RTN"), isp=b.get("isp"), name=b.get("name", f"{s['name']}.burn{j}"),
                              estimated=bool(b.get("estimate", False)))
        except (ValueError, IndexError) as exc:
            raise JobError(f"{p}: {bw}: {exc}") from None
        if "sigma" in b:
            if not b["sigma"] > 0:
                raise JobError(f"{p}: '{bw}.sigma' must be positive, got {b['sigma']}")
            for q in burn.parameters:
                q.sigma = float(b["sigma"])
        burns.append(burn)
    cd = parameter_setting(s.get("cd"), f"{where}.cd", p, 2.3)
    cr = parameter_setting(s.get("cr"), f"{where}.cr", p, 1.3)
    for key, st, top in (("cd", cd, 20.0), ("cr", cr, 10.0)):
        if not (math.isfinite(st.value) and 0 <= st.value <= top):
            raise JobError(f"{p}: '{where}.{key}' must be within 0..{top:g}, got {st.value!r}")
    return SatelliteSpec(s["name"], spacecraft, cd.value, cr.value, x0, burns, {"drag.Cd": cd, "srp.Cr": cr})
