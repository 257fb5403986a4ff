"""What a calibration method gives and how it is judged: per burn its dv with sigma against the truth
and the telemetry, the orbit against the truth around the burns, the SLR residuals (never fitted)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from measurements.geometry import slr_range
from measurements.slr import load_stations
from models.frames import to_rtn

__all__ = ["MethodResult", "burn_entry", "dv_magnitude", "not_calibrated", "orbit_error", "slr_residuals",
           "data_gap_reason", "DEGRADED_RELATIVE_SIGMA", "DEGRADED_DATA_WINDOW", "ORBIT_WINDOW"]

#: a burn's calibration is flagged degraded when its dv sigma exceeds this fraction of its dv
DEGRADED_RELATIVE_SIGMA = 0.10
#: ... or when no tracking falls within this many seconds of the burn
DEGRADED_DATA_WINDOW = 900.0
#: the orbit error "around the burn": this many seconds either side of its middle
ORBIT_WINDOW = 7200.0


@dataclass
class MethodResult:
    """What a calibration method gives: per burn its dv and how good it is, and the orbit."""
    method: str
    converged: bool
    message: str = ""
    wall_s: float = 0.0
    burns: list = field(default_factory=list)      #: per burn: see :func:`burn_entry`
    orbit: dict | None = None                      #: orbit error against the truth (RTN)
    slr: dict | None = None
    residuals: dict | None = None
    extra: dict = field(default_factory=dict)      #: series for figures, not written to the report
    details: dict = field(default_factory=dict)

    @property
    def degraded(self):
        return (not self.converged) or any(b.get("degraded") for b in self.burns)

    def as_dict(self):
        return {"method": self.method, "converged": self.converged, "degraded": self.degraded,
                "message": self.message, "wall_s": self.wall_s, "burns": self.burns, "orbit": self.orbit,
                "slr": self.slr, "residuals": self.residuals, **self.details}


def dv_magnitude(dv_rtn, cov_rtn):
    """(|dv|, its sigma): the covariance projected on the dv's direction."""
    mag = float(np.linalg.norm(dv_rtn))
    u = np.asarray(dv_rtn, float) / mag if mag > 0 else np.zeros(3)
    return mag, float(np.sqrt(max(u @ np.asarray(cov_rtn, float) @ u, 0.0)))


def burn_entry(name, dv_rtn, cov_rtn, truth, telemetry_dv=None, degraded_reason=""):
    """One burn's calibration: dv (RTN, magnitude) with sigmas, its error against the truth and, as
    seed 001 must report it, relative to the telemetry value."""
    dv_rtn = np.asarray(dv_rtn, float)
    cov = np.asarray(cov_rtn, float)
    mag, sig_mag = dv_magnitude(dv_rtn, cov)
    reason = degraded_reason
    if not reason and mag > 0 and sig_mag > DEGRADED_RELATIVE_SIGMA * mag:
        reason = f"dv sigma {100 * sig_mag / mag:.1f} % of the dv (above {100 * DEGRADED_RELATIVE_SIGMA:.0f} %)"
    return {"name": name, "dv_cm_s": 100 * mag, "sigma_cm_s": 100 * sig_mag,
            "dv_rtn_cm_s": (100 * dv_rtn).tolist(), "sigma_rtn_cm_s": (100 * np.sqrt(np.clip(np.diag(cov), 0, None))).tolist(),
            "true_dv_cm_s": 100 * truth.dv, "true_dv_rtn_cm_s": (100 * truth.dv_rtn).tolist(),
            "error_percent": 100 * (mag - truth.dv) / truth.dv,
            "vector_error_cm_s": float(100 * np.linalg.norm(dv_rtn - truth.dv_rtn)),
            "relative_to_telemetry_percent": (100 * (mag - telemetry_dv) / telemetry_dv
                                               if telemetry_dv else None),
            "degraded": bool(reason), "degraded_reason": reason}


def not_calibrated(plan, truth, reason):
    """The entry of a burn a method could not calibrate: no dv, flagged degraded with the reason."""
    return {"name": plan.name, "dv_cm_s": float("nan"), "sigma_cm_s": float("nan"), "degraded": True,
            "degraded_reason": reason, "error_percent": float("nan"), "true_dv_cm_s": 100 * truth.dv}


def orbit_error(traj, scen, t0=0.0, t1=None, offset=0.0):
    """RMS RTN of estimate - truth over [t0, t1] and within ORBIT_WINDOW of each burn (``offset``: the
    trajectory's own time origin in case time, for arcs that start later than the case epoch)."""
    t1 = scen.case.duration if t1 is None else t1
    ts = np.arange(t0, t1 + 1e-9, 30.0)
    xt = scen.truth.state(ts)
    d = to_rtn(xt[:, :3], xt[:, 3:], traj.state(ts - offset)[:, :3] - xt[:, :3])
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    out = {"rms_rtn_m": rms.tolist(), "rms_3d_m": float(np.linalg.norm(rms)), "max_along_m": float(np.abs(d[:, 1]).max())}
    windows = []
    for b in scen.burns:
        k = np.abs(ts - 0.5 * (b.start + b.end)) < ORBIT_WINDOW
        if k.any():
            w = np.sqrt(np.mean(d[k] ** 2, axis=0))
            windows.append({"name": b.name, "rms_rtn_m": w.tolist(), "rms_3d_m": float(np.linalg.norm(w))})
    out["around_burns"] = windows
    return out, {"t": ts, "d_rtn": d}


def slr_residuals(traj, scen):
    """SLR residuals (not used in any fit): all, and above 35 deg within 2 h of each burn (Table 1)."""
    slr = scen.measurements.select(kind="slr_range")
    if not len(slr):
        return {"n": 0, "rms_all_m": float("nan"), "window_n": 0, "rms_window_m": float("nan")}, {}
    stations = load_stations()
    res = np.empty(len(slr))
    elev = np.empty(len(slr))
    for st in dict.fromkeys(slr.other):
        k = slr.other == st
        out = slr_range(traj, stations[st], scen.rotation, slr.t[k])
        res[k] = slr.value[k] - out["value"]
        elev[k] = np.degrees(out["elevation"])
    window = np.zeros(len(slr), bool)
    for b in scen.burns:
        window |= (np.abs(slr.t - 0.5 * (b.start + b.end)) < 7200.0) & (elev > 35.0)
    return ({"n": int(len(slr)), "rms_all_m": float(np.sqrt(np.mean(res ** 2))), "window_n": int(window.sum()),
             "rms_window_m": float(np.sqrt(np.mean(res[window] ** 2))) if window.any() else float("nan")},
            {"slr_t": slr.t, "slr_res": res})


def data_gap_reason(scen, burn, kinds):
    """Why a burn's calibration is degraded by missing data ("" when tracking surrounds it)."""
    m = scen.measurements
    t = m.t[np.isin(m.kind, kinds)]
    before = np.any((t <= burn.start) & (t > burn.start - DEGRADED_DATA_WINDOW))
    after = np.any((t >= burn.end) & (t < burn.end + DEGRADED_DATA_WINDOW))
    if before and after:
        return ""
    side = "before and after" if not (before or after) else ("before" if not before else "after")
    return f"no tracking within {DEGRADED_DATA_WINDOW / 60:.0f} min {side} the burn"


