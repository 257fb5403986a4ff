"""The simulated world of a calibration case: the errors drawn for one seed, the truth orbit with
the burns as they really fired, and the tracking.

Truth burns.  The firing thrusters give ``thrust`` [N] along their axes, each ``offset_deg`` off the
body x axis (GRACE: 9.1 deg), so the pair's net thrust along x is ``thrust cos(offset)``; the
burn's efficiency (actual dv / Tsiolkovsky dv at the nominal Isp) scales it.  The fuel flow is
``thrust / (Isp g0)`` whatever the efficiency.  With ``[errors]`` the truth also has:

* ``ramp_s``: thrust ramp-up and ramp-down (four-step staircases of that length at each end);
* ``timing_ms``: start and stop times off the commanded ones (1-sigma, each);
* ``attitude_deg`` and ``thrust_direction_deg``: the thrust direction rotated off the planned one;
* ``efficiency_sigma``: the burn's efficiency varies about the job's value (relative 1-sigma);
* ``mass_kg``: the estimators' a-priori mass is off by this 1-sigma;
* ``mass_flow``: the telemetry's fuel use (tank pressure and temperature) is off by this relative 1-sigma;
* ``density_factor``: the truth density is the truth model's times exp(g(t)), g a Gauss-Markov series
  of this 1-sigma correlated over ``density_correlation_h`` (12 h);
* ``antenna_offset_m``: a GPS antenna phase-centre offset (RTN) in the truth, unknown to the estimators;
* ``gps_orbit_m`` and ``gps_clock_ns``: GPS orbit and clock product errors correlated over
  ``gps_error_correlation_s`` (1 h) along each satellite's pass.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from measurements.gps import almanac_constellation
from measurements.simulator import gauss_markov, simulate
from models.constants import G0
from models.forces import Drag, FiniteBurn
from models.frames import make_rotation
from models.propagation import Propagator

from ..study.forces import FORCE_KEYS, build_force_model
from .job import CalibrationCase, CalibrationJob


def small_rotation(rng, sigma_deg):
    """A random rotation matrix of about ``sigma_deg`` (1-sigma per axis)."""
    w = rng.normal(size=3) * math.radians(sigma_deg)
    th = float(np.linalg.norm(w))
    if th == 0.0:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


@dataclass
class BurnTruth:
    """One burn as it really happened, and as the telemetry saw it."""
    name: str
    start: float                 #: true start [s past the epoch]
    end: float
    direction: np.ndarray        #: true unit direction (RTN)
    efficiency: float
    dv: float                    #: true dv magnitude [m/s]
    fuel: float                  #: true fuel used [kg]
    fuel_telemetry: float        #: the fuel the tank telemetry reports [kg]

    @property
    def dv_rtn(self):
        return self.direction * self.dv


@dataclass
class ErrorDraw:
    """The errors of one seed (all zero for a job without [errors])."""
    mass_error: float = 0.0
    antenna: np.ndarray = field(default_factory=lambda: np.zeros(3))
    density: tuple | None = None           #: (t, factor) table of the truth density factor
    burns: list = field(default_factory=list)   #: per burn: dict(dt_start, dt_end, R, efficiency, fuel_factor)

    def as_dict(self):
        return {"mass_error_kg": self.mass_error, "antenna_offset_m": self.antenna.tolist(),
                "density_factor_range": None if self.density is None else
                [float(self.density[1].min()), float(self.density[1].max())],
                "burns": [{"start_error_ms": 1e3 * b["dt_start"], "stop_error_ms": 1e3 * b["dt_end"],
                           "direction_error_deg": float(np.degrees(np.arccos(np.clip(
                               (b["R"] @ np.array([0.0, 1.0, 0.0]))[1], -1, 1)))),
                           "efficiency": b["efficiency"], "telemetry_fuel_factor": b["fuel_factor"]}
                          for b in self.burns]}


def draw_errors(case: CalibrationCase, seed: int) -> ErrorDraw:
    """The error realisation of ``seed``: its own random stream, independent of the tracking noise."""
    e = case.errors
    rng = np.random.default_rng([case.stream_seed(seed), 20040929])
    draw = ErrorDraw()
    draw.mass_error = float(rng.normal() * e.get("mass_kg", 0.0))
    draw.antenna = np.asarray(e.get("antenna_offset_m", [0.0, 0.0, 0.0]), float)
    if e.get("density_factor", 0.0) > 0:
        t = np.arange(0.0, case.duration + 3600.0, 900.0)
        g = gauss_markov(rng, t, e["density_factor"], e.get("density_correlation_h", 12.0) * 3600.0)[:, 0]
        draw.density = (t, np.exp(g))
    for b in case.burns:
        sig_t = e.get("timing_ms", 0.0) * 1e-3
        R = small_rotation(rng, e.get("attitude_deg", 0.0)) @ small_rotation(rng, e.get("thrust_direction_deg", 0.0))
        draw.burns.append({"dt_start": float(rng.normal() * sig_t), "dt_end": float(rng.normal() * sig_t), "R": R,
                           "efficiency": b.efficiency * (1.0 + float(rng.normal()) * e.get("efficiency_sigma", 0.0)),
                           "fuel_factor": 1.0 + float(rng.normal()) * e.get("mass_flow", 0.0)})
    return draw


def as_fired(case: CalibrationCase, plan, d):
    """(start, end, RTN direction, effective Isp) of the burn ``plan`` as it really fired with the
    errors ``d``: the effective Isp folds in the efficiency and the thrusters' offset, so that the
    fuel flow F_eff / (Isp_eff g0) stays thrust / (Isp g0)."""
    return (plan.start + d["dt_start"], plan.end + d["dt_end"], d["R"] @ plan.direction,
            case.isp * d["efficiency"] * math.cos(math.radians(case.offset_deg)))


def truth_burns(case: CalibrationCase, draw: ErrorDraw, spacecraft):
    """The truth model's burns: thrust-mode segments (ramps as four-step staircases) with mass flow."""
    comps = []
    ramp = case.errors.get("ramp_s", 0.0)
    for b, d in zip(case.burns, draw.burns):
        t0, t1, direction, isp_eff = as_fired(case, b, d)
        r = min(ramp, 0.25 * (t1 - t0))
        pieces = []
        if r > 0:
            h = r / 4
            pieces += [(t0 + k * h, t0 + (k + 1) * h, (k + 0.5) / 4) for k in range(4)]
            pieces.append((t0 + r, t1 - r, 1.0))
            pieces += [(t1 - r + k * h, t1 - r + (k + 1) * h, 1.0 - (k + 0.5) / 4) for k in range(4)]
        else:
            pieces.append((t0, t1, 1.0))
        for k, (a, e, frac) in enumerate(pieces):
            comps.append(FiniteBurn(a, e, spacecraft=spacecraft, mode="thrust",
                                    thrust=b.thrust * frac * isp_eff / case.isp, direction=direction,
                                    frame="RTN", isp=isp_eff, name=f"{b.name}.truth{k}"))
    return comps


@dataclass
class Scenario:
    """The truth and the data of one seed: what every calibration method is given (and judged by)."""
    case: CalibrationCase
    seed: int
    rotation: object
    truth: object                        #: the truth trajectory
    measurements: object
    tracking_report: object
    gps: object                          #: the GPS constellation the estimators use (the product)
    draw: ErrorDraw
    burns: list                          #: BurnTruth per burn
    mass0_apriori: float                 #: the estimators' a-priori mass [kg]
    timing: dict = field(default_factory=dict)

    @property
    def force_table(self):
        """The estimation force-model table of the job."""
        return {k: v for k, v in self.case.est.items() if k in FORCE_KEYS}


def tracking_table(case: CalibrationCase, job: CalibrationJob, draw: ErrorDraw) -> dict:
    """The job's [tracking] with the truth error sources laid over it."""
    tr = copy.deepcopy(dict(job.raw.get("tracking", {})))
    gps = tr.setdefault("gps", {})
    e = case.errors
    if np.any(draw.antenna):
        gps["antenna_rtn"] = (np.asarray(gps.get("antenna_rtn", [0.0, 0.0, 0.0]), float) + draw.antenna).tolist()
    if e.get("gps_orbit_m", 0.0) > 0:
        gps["orbit_error_m"] = e["gps_orbit_m"]
    if e.get("gps_clock_ns", 0.0) > 0:
        gps["clock_error_ns"] = e["gps_clock_ns"]
    if "gps_error_correlation_s" in e:
        gps["error_correlation_s"] = e["gps_error_correlation_s"]
    if "operational" in case.methods:
        tr.setdefault("gps_nav", {}).setdefault("enabled", True)
    return tr


def make_scenario(job: CalibrationJob, seed: int | None = None, progress=lambda *a: None) -> Scenario:
    """Draw the errors, propagate the truth with its burns, simulate the tracking."""
    case = job.case
    seed = case.seed if seed is None else int(seed)
    timing = {}
    rotation = make_rotation("iau2006", case.epoch)
    draw = draw_errors(case, seed)
    truth_sat = copy.deepcopy(case.truth_sat)
    sc = truth_sat.spacecraft
    sc.burns, sc._flows = [], None
    burns = truth_burns(case, draw, sc)
    model = build_force_model(job.raw["truth"], epoch=case.epoch, satellite=truth_sat, extra=burns, rotation=rotation,
                              days=case.duration / 86400.0 + 1.0, path=case.path, where="truth")
    if draw.density is not None:
        drag = model.component(Drag)
        if drag is not None:
            drag.area_scale = draw.density
            drag._record = None
    t0 = time.perf_counter()
    truth = Propagator(model).propagate(truth_sat.x0, case.duration)
    timing["truth_propagation_s"] = time.perf_counter() - t0
    truths = []
    for b, d in zip(case.burns, draw.burns):
        t_a, t_b, direction, isp_eff = as_fired(case, b, d)
        m_a, m_b = sc.mass(t_a), sc.mass(t_b)
        truths.append(BurnTruth(b.name, t_a, t_b, direction, d["efficiency"],
                                isp_eff * G0 * math.log(m_a / m_b), m_a - m_b, (m_a - m_b) * d["fuel_factor"]))
    progress(f"truth: {len(truth.steps)} steps in {timing['truth_propagation_s']:.1f} s; "
             + "; ".join(f"{t.name} dv {t.dv * 100:.4f} cm/s" for t in truths))
    t0 = time.perf_counter()
    meas, report = simulate({truth_sat.name: truth}, rotation, tracking_table(case, job, draw),
                            seed=case.stream_seed(seed), epoch=case.epoch)
    timing["simulation_s"] = time.perf_counter() - t0
    progress(f"tracking: {len(meas)} measurements in {timing['simulation_s']:.1f} s")
    return Scenario(case, seed, rotation, truth, meas, report, almanac_constellation(rotation), draw, truths,
                    case.truth_sat.spacecraft.mass0 + draw.mass_error, timing)
