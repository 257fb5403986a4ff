"""The telemetry method (seed 001 eq. 1): Tsiolkovsky from the tank telemetry's fuel use, the nominal
Isp, the thrusters' offset angle and the performance scale factor f.

>>> round(tsiolkovsky_dv(0.08, 70.0, 450.0, 64.3) * 100, 3)       # cm/s
1.143
"""
from __future__ import annotations

import math
import time

import numpy as np

from models.constants import G0

from .results import MethodResult, burn_entry

__all__ = ["tsiolkovsky_dv", "telemetry_dv", "telemetry_values", "telemetry"]


def tsiolkovsky_dv(thrust, isp, mass, duration, scale=1.0, offset_deg=0.0):
    """Telemetry dv: f Isp g0 cos(theta) ln(M0 / (M0 - mdot dt)) (seed 001, eq. 1).

    The paper prints the scale factor f inside the logarithm, where a factor of 0.97 would
    dominate the ~1e-5 mass ratio (giving -21 m/s for a 1 cm/s burn); as a thruster
    efficiency it multiplies dv, which is how it is applied here.  ``offset_deg``: the
    thrust vector's angle to the x axis (GRACE: 9.1 deg per orbit-trim thruster).
    """
    mdot = thrust / (isp * G0)
    return telemetry_dv(mdot * duration, isp, mass, scale, offset_deg)


def telemetry_dv(fuel, isp, mass, scale=1.0, offset_deg=0.0):
    """Eq. 1 with the fuel used (mdot dt, from the tank pressure and temperature) given directly."""
    return scale * isp * G0 * math.cos(math.radians(offset_deg)) * math.log(mass / (mass - fuel))


def telemetry_values(scen):
    """Per burn (dv, sigma) from the telemetry: the fuel the tank reports, the a-priori mass less the
    fuel of the earlier burns, the nominal Isp and offset, and the scale factor f."""
    case = scen.case
    prev = case.errors.get("efficiency_sigma", 0.0)
    sig_f = 0.02 if prev == 0 else prev                 # the scatter of f, without earlier calibrations to say
    out = []
    mass = scen.mass0_apriori
    for b in scen.burns:
        dv = telemetry_dv(b.fuel_telemetry, case.isp, mass, case.telemetry_scale, case.offset_deg)
        rel = math.hypot(sig_f, case.errors.get("mass_flow", 0.0))
        out.append((dv, rel * dv))
        mass -= b.fuel_telemetry
    return out


def telemetry(scen, x0=None, progress=lambda *a: None) -> MethodResult:
    """The telemetry dv of every burn along its planned direction (a prediction, never degraded)."""
    t0 = time.perf_counter()
    entries = []
    for (dv, sig), b, plan in zip(telemetry_values(scen), scen.burns, scen.case.burns):
        cov = np.outer(plan.direction, plan.direction) * sig ** 2
        entries.append(burn_entry(b.name, plan.direction * dv, cov, b, dv))
        entries[-1]["degraded"], entries[-1]["degraded_reason"] = False, ""
    res = MethodResult("telemetry", True, wall_s=time.perf_counter() - t0, burns=entries,
                       details={"scale_factor": scen.case.telemetry_scale, "isp_s": scen.case.isp,
                                "offset_deg": scen.case.offset_deg})
    progress("telemetry: " + "; ".join(f"{e['name']} {e['dv_cm_s']:.4f} cm/s ({e['error_percent']:+.2f} %)"
                                       for e in entries))
    return res
