"""The fit job: tracking files, station coordinates, the a-priori state, the satellite, the force model
(the toolkit's force-model table, the geodetic model by default), the measurement corrections and
the estimator; every key's type and range in :data:`SCHEMA`, files checked to exist at load.

>>> job = load_fit_job()
>>> job.name, job.estimator, len(job.files)
('lageos2-2016', 'batch', 1)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.files import DATA_DIR
from models.time import Epoch

from ..study.forces import FORCE_KEYS, check_orbit, check_area_to_mass
from ..study.schema import NUMBER, JobBase, JobError, Key, Table, checked_name, job_epoch, load_tables

__all__ = ["DEFAULT_FIT", "SCHEMA", "FitJob", "load_fit_job", "FORCE_DEFAULTS"]

DEFAULT_FIT = DATA_DIR / "jobs" / "lageos2_fit.toml"
#: the fit's force model where the job says nothing: the geodetic model of laser-ranging orbits
FORCE_DEFAULTS = {"gravity": "GGM05S", "degree": 40, "earth_rotation": "iau2006", "third_bodies": ["sun", "moon"],
                  "atmosphere": "none", "srp": True, "relativity": True, "solid_tides": True, "empirical": "none"}
SCHEMA = {
    "fit": Table({"name": Key(str, required=True), "epoch": Key(str), "fit_until": Key(str),
                  "fit_from": Key(str, doc="fit only the ranges from this UTC time (ISO) on"),
                  "estimator": Key(str, choices=("batch", "ekf")), "max_iterations": Key(int, minimum=1, maximum=200),
                  "edit_sigma": Key(NUMBER, above=0.0, infinite=True), "output_dir": Key(str),
                  "process_noise": Key(NUMBER, above=0.0, maximum=1e-3, unit="m/s^2/sqrt(s)"),
                  "oem_step": Key(NUMBER, above=0.0, maximum=86400.0, unit="s"),
                  "validate": Key(str, doc="a tracking file predicted from the fitted orbit, not fitted"),
                  "ablation": Key(bool, doc="fit again with each correction switched off in turn")}, required=True),
    "tracking": Table({"files": Key(list, required=True, items=str, min_length=1),
                       "sigma_m": Key(NUMBER, above=0.0, maximum=100.0, unit="m")}, required=True),
    "stations": Table({"sinex": Key(list, required=True, items=str, min_length=1), "eccentricities": Key(list, items=str)},
                      required=True),
    "satellite": Table({"name": Key(str, required=True), "mass": Key(NUMBER, required=True, above=0.0, maximum=1e6,
                                                                     unit="kg"),
                        "area": Key(NUMBER, required=True, above=0.0, maximum=1e4, unit="m^2"),
                        "cr": Key(NUMBER, minimum=0.0, maximum=10.0), "estimate_cr": Key(bool),
                        "cr_sigma": Key(NUMBER, above=0.0, infinite=True),
                        "cd": Key(NUMBER, minimum=0.0, maximum=10.0), "estimate_cd": Key(bool),
                        "cd_sigma": Key(NUMBER, above=0.0, infinite=True),
                        "reflector_offset_m": Key(list, items=NUMBER, length=3, minimum=-10.0, maximum=10.0, unit="m",
                                                  doc="the retroreflector's offset from the centre of mass in the "
                                                      "yaw-steering frame (x flight direction over the ground, "
                                                      "z nadir)"),
                        "estimate_reflector_offset": Key(bool),
                        "reflector_sigma_m": Key(NUMBER, above=0.0, maximum=100.0, unit="m"),
                        "com_offset_m": Key(NUMBER, minimum=0.0, maximum=10.0, unit="m")}, required=True),
    "apriori": Table({"cpf": Key(str), "tle": Key(str), "state": Key(list, items=NUMBER, length=6, minimum=-2e9, maximum=2e9, unit="m, m/s",
                                   doc="GCRF r [m] and v [m/s] at state_epoch"),
                      "state_epoch": Key(str),
                      "phase_search_s": Key(NUMBER, minimum=0.0, maximum=3000.0, unit="s",
                                            doc="TLE only: search the along-track time shift of its orbit within "
                                                "+-this against the first two days of ranges"),
                      "sigma_position_m": Key(NUMBER, above=0.0, maximum=1e8, unit="m"),
                      "sigma_velocity_m_s": Key(NUMBER, above=0.0, maximum=1e4, unit="m/s")}, required=True),
    "force_model": Table(FORCE_KEYS),
    "burns": Table({"name": Key(str, required=True), "time": Key(str, required=True, doc="the burn's median time (UTC, ISO)"),
                    "duration_s": Key(NUMBER, required=True, above=0.0, maximum=86400.0, unit="s"),
                    "dv_sigma_m_s": Key(NUMBER, above=0.0, infinite=True, unit="m/s",
                                        doc="a-priori sigma of each RTN component (inf: none)"),
                    "dv_sigma_rtn_m_s": Key(list, items=NUMBER, length=3, above=0.0, infinite=True, unit="m/s",
                                            doc="a-priori sigmas of the R, T and N components (instead of "
                                                "dv_sigma_m_s)")}, array=True),
    "calibration": Table({"before_days": Key(NUMBER, above=0.0, maximum=30.0, unit="d",
                                             doc="the arc before a group's first burn"),
                          "after_days": Key(NUMBER, above=0.0, maximum=30.0, unit="d",
                                            doc="the arc after a group's last burn"),
                          "group_hours": Key(NUMBER, minimum=0.0, maximum=240.0, unit="h",
                                             doc="burns closer than this share one arc"),
                          "holdout_hours": Key(NUMBER, minimum=0.0, maximum=240.0, unit="h",
                                               doc="the ranges after the arc predicted, not fitted"),
                          "holdout_every": Key(int, minimum=0, maximum=100,
                                               doc="every n-th pass after the burns is predicted, not fitted "
                                                   "(0: none)"),
                          "min_passes": Key(int, minimum=1, maximum=1000,
                                            doc="passes needed on each side of a group to determine its burns"),
                          "separation_sigma_m_s": Key(NUMBER, above=0.0, maximum=1.0, unit="m/s",
                                                      doc="two burns of a group one of which the data determine "
                                                          "worse than this are refused")}),
    "detection": Table({"window_days": Key(NUMBER, minimum=0.5, maximum=30.0, unit="d",
                                           doc="the consecutive windows fitted on their own"),
                        "rms_threshold_m": Key(NUMBER, above=0.0, maximum=1e4, unit="m",
                                               doc="a window fitting worse than this holds an event"),
                        "da_threshold_m": Key(NUMBER, above=0.0, maximum=1e5, unit="m",
                                              doc="a semi-major axis step between clean windows above this"),
                        "scan_days": Key(NUMBER, above=0.0, maximum=10.0, unit="d",
                                         doc="the arc either side of a flagged boundary scanned for the burn"),
                        "scan_step_s": Key(NUMBER, minimum=1.0, maximum=3600.0, unit="s"),
                        "fine_step_s": Key(NUMBER, minimum=0.1, maximum=600.0, unit="s"),
                        "window_chi2": Key(NUMBER, above=0.0, maximum=1e4,
                                           doc="the chi-square rise (variance factors) bounding an event's window"),
                        "max_burns": Key(int, minimum=1, maximum=10, doc="events sought per flagged arc"),
                        "degree": Key(int, minimum=2, maximum=360, doc="the gravity degree of the detection fits"),
                        "radial_sigma_m_s": Key(NUMBER, above=0.0, infinite=True, unit="m/s",
                                                doc="the a-priori sigma of an event's radial dv")}),
    "measurement": Table({"troposphere": Key(str, choices=("mendes-pavlis", "marini-murray", "none")),
                          "station_tides": Key(bool), "shapiro": Key(bool), "centre_of_mass": Key(bool),
                          "bias": Key(str, choices=("station", "pass", "none")),
                          "bias_sigma_m": Key(NUMBER, above=0.0, maximum=1e4, unit="m")}),
}


@dataclass(kw_only=True)
class FitJob(JobBase):
    files: list
    sinex: list
    eccentricities: list
    epoch: Epoch | None
    fit_until: Epoch | None
    fit_from: Epoch | None = None
    burns: list = field(default_factory=list)
    calibration: dict | None = None   #: the ``[calibration]`` settings (None: one fit of the whole span)
    detection: dict | None = None     #: the ``[detection]`` settings (None: no maneuver detection)
    validate: Path | None = None
    ablation: bool = False
    estimator: str = "batch"
    max_iterations: int = 15
    process_noise: float = 3e-10     #: the EKF's white-noise acceleration [m/s^2/sqrt(s)]
    edit_sigma: float = 5.0
    sigma_m: float = 0.01
    oem_step: float = 60.0
    sat: dict = field(default_factory=dict)
    apriori: dict = field(default_factory=dict)
    forces: dict = field(default_factory=dict)
    corrections: dict = field(default_factory=dict)

    def inputs(self) -> list:
        """Every file the fit reads besides the job."""
        return [*self.files, *self.sinex, *self.eccentricities, *[v for k, v in self.apriori.items()
                                                                  if k in ("cpf", "tle")]] + \
            ([self.validate] if self.validate else [])


def _path(job_path: Path, v: str) -> Path:
    p = Path(v)
    if p.is_absolute() or p.exists():
        return p
    for base in (job_path.parent, DATA_DIR.parent):
        if (base / p).exists():
            return base / p
    return p


def existing_files(p, key, lst) -> list:
    out = [_path(p, x) for x in lst]
    for f in out:
        if not f.exists():
            raise JobError(f"{p}: '{key}': file not found: {f}")
    return out


def _apriori(p, ap) -> dict:
    if sum(k in ap for k in ("cpf", "tle", "state")) != 1:
        raise JobError(f"{p}: '[apriori]' needs one of 'cpf' (a CPF file), 'tle' (a TLE file) or 'state' "
                       "(GCRF r, v at state_epoch)")
    apr = {"sigma_position_m": float(ap.get("sigma_position_m", 1000.0)),
           "sigma_velocity_m_s": float(ap.get("sigma_velocity_m_s", 1.0))}
    if "cpf" in ap:
        apr["cpf"] = existing_files(p, "apriori.cpf", [ap["cpf"]])[0]
    elif "tle" in ap:
        apr["tle"] = existing_files(p, "apriori.tle", [ap["tle"]])[0]
        apr["phase_search_s"] = float(ap.get("phase_search_s", 0.0))
    else:
        if "phase_search_s" in ap:
            raise JobError(f"{p}: 'apriori.phase_search_s' goes with 'apriori.tle' only")
        if "state_epoch" not in ap:
            raise JobError(f"{p}: 'apriori.state' needs 'apriori.state_epoch'")
        apr["state"] = np.array(ap["state"], float)
        check_orbit(apr["state"][:3], apr["state"][3:], "apriori.state", p)
        apr["state_epoch"] = job_epoch(ap["state_epoch"], "apriori.state_epoch", p)
    return apr


def _burns(p, raw) -> list:
    """The ``[[burns]]``: (name, median Epoch, duration [s], a-priori sigma [m/s]) in time order; two
    burns that overlap are refused, naming both."""
    out = []
    for k, b in enumerate(raw):
        name = checked_name(b["name"], f"burns[{k}].name", p)
        if "dv_sigma_m_s" in b and "dv_sigma_rtn_m_s" in b:
            raise JobError(f"{p}: 'burns[{k}]': give dv_sigma_m_s or dv_sigma_rtn_m_s, not both")
        sig = [float(v) for v in b["dv_sigma_rtn_m_s"]] if "dv_sigma_rtn_m_s" in b else [float(b.get("dv_sigma_m_s", 1.0))] * 3
        out.append({"name": name, "time": job_epoch(b["time"], f"burns[{k}].time", p), "duration_s": float(b["duration_s"]),
                    "dv_sigma_m_s": sig})
    if len({b["name"] for b in out}) != len(out):
        raise JobError(f"{p}: two burns share a name")
    out.sort(key=lambda b: float(b["time"].mjd("UTC")))
    for a, b in zip(out, out[1:]):
        if (b["time"] - a["time"]) < 0.5 * (a["duration_s"] + b["duration_s"]):
            raise JobError(f"{p}: burns '{a['name']}' and '{b['name']}' overlap")
    return out


def _calibration(p, raw):
    if "calibration" not in raw:
        return None
    from .calibration import DEFAULT_CALIBRATION
    if not raw.get("burns"):
        raise JobError(f"{p}: '[calibration]' needs the [[burns]] it calibrates")
    return {**DEFAULT_CALIBRATION, **raw["calibration"]}


def _detection(p, raw):
    if "detection" not in raw:
        return None
    from .detection import DEFAULT_DETECTION
    if "calibration" not in raw:
        raise JobError(f"{p}: '[detection]' runs with a '[calibration]' table (the burns it is compared with)")
    return {**DEFAULT_DETECTION, **raw["detection"]}


def load_fit_job(path=None, overrides: dict | None = None) -> FitJob:
    """Read and check a fit job (None: the LAGEOS-2 case); every problem names the key."""
    p = Path(path) if path is not None else DEFAULT_FIT
    raw = load_tables(p, SCHEMA, overrides)
    ft, tr, stn, sat = raw["fit"], raw["tracking"], raw["stations"], raw["satellite"]
    check_area_to_mass(float(sat["area"]), float(sat["mass"]), "'satellite.area' / 'satellite.mass'", p)
    ms = raw.get("measurement", {})
    validate = None
    if "validate" in ft:
        validate = Path(ft["validate"])
        if not validate.exists():
            raise JobError(f"--validate: file not found: {validate}")
    return FitJob(
        path=p, raw=raw, name=checked_name(ft["name"], "fit.name", p), output_dir=Path(ft.get("output_dir", "runs")),
        files=existing_files(p, "tracking.files", tr["files"]), sinex=existing_files(p, "stations.sinex", stn["sinex"]),
        eccentricities=existing_files(p, "stations.eccentricities", stn.get("eccentricities", [])),
        epoch=job_epoch(ft["epoch"], "fit.epoch", p) if "epoch" in ft else None,
        fit_until=job_epoch(ft["fit_until"], "fit.fit_until", p) if "fit_until" in ft else None,
        fit_from=job_epoch(ft["fit_from"], "fit.fit_from", p) if "fit_from" in ft else None,
        validate=validate, ablation=bool(ft.get("ablation", False)), estimator=ft.get("estimator", "batch"),
        max_iterations=int(ft.get("max_iterations", 15)), process_noise=float(ft.get("process_noise", 3e-10)),
        edit_sigma=float(ft.get("edit_sigma", 5.0)), sigma_m=float(tr.get("sigma_m", 0.01)),
        oem_step=float(ft.get("oem_step", 60.0)),
        sat={"name": sat["name"], "mass": float(sat["mass"]), "area": float(sat["area"]), "cr": float(sat.get("cr", 1.13)),
             "estimate_cr": bool(sat.get("estimate_cr", True)), "cr_sigma": float(sat.get("cr_sigma", math.inf)),
             "cd": float(sat.get("cd", 2.3)), "estimate_cd": bool(sat.get("estimate_cd", False)),
             "cd_sigma": float(sat.get("cd_sigma", math.inf)),
             "com_offset_m": float(sat.get("com_offset_m", 0.0)),
             "reflector_offset_m": [float(v) for v in sat["reflector_offset_m"]] if "reflector_offset_m" in sat else None,
             "estimate_reflector_offset": bool(sat.get("estimate_reflector_offset", False)),
             "reflector_sigma_m": float(sat.get("reflector_sigma_m", 1.0))},
        burns=_burns(p, raw.get("burns", [])), calibration=_calibration(p, raw), detection=_detection(p, raw),
        apriori=_apriori(p, raw["apriori"]), forces={**FORCE_DEFAULTS, **raw.get("force_model", {})},
        corrections={"troposphere": ms.get("troposphere", "mendes-pavlis"), "station_tides": bool(ms.get("station_tides", True)),
                     "shapiro": bool(ms.get("shapiro", True)), "centre_of_mass": bool(ms.get("centre_of_mass", True)),
                     "bias": ms.get("bias", "station"), "bias_sigma_m": float(ms.get("bias_sigma_m", 1.0))})
