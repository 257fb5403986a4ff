"""``od fit [JOB] [--validate FILE] [--ablation]``: orbit determination from tracking files.

The job names the tracking files (ILRS CRD normal points), the station coordinates (SINEX positions,
velocities and eccentricities), the a-priori state (a CPF prediction, or an explicit GCRF state),
the force model and its estimated parameters, the measurement corrections and the estimator
(batch least squares; ``estimator = "ekf"`` runs the extended Kalman filter with the RTS smoother).
It writes one run folder (``runs/<name>-<time>/``, renamed into place when complete):

- ``solution.json``: the estimate, sigmas, convergence, residual statistics overall, per station and
  per pass, the agreement with the CPF, and what each correction contributed when asked;
- ``residuals.csv``: every range with its station, pass, observed, computed, residual and edit flag;
- ``orbit.oem``: the fitted orbit (CCSDS OEM, GCRF, UTC);
- ``residuals.png`` (against time, per station) and ``cpf_rtn.png`` (the fitted orbit minus the CPF
  along the arc, radial / along / cross);
- ``report.md``.

``fit_until`` (job) fits only the ranges before that time; ``--validate FILE`` predicts the ranges
of a tracking file from the fitted orbit without fitting them (the held-out part of the arc when it
is the same file), with the fitted biases of the stations the fit saw.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from measurements.container import Measurements
from measurements.ilrs import IlrsFormatError, read_cpf, read_crd, read_sinex
from measurements.modifiers import CentreOfMass, MendesPavlis, PassBias, Shapiro, StationTides, Troposphere
from measurements.slr import Station
from models.files import DATA_DIR, atomic_write_text, save_figure, write_json
from models.frames import geodetic_from_itrf, make_rotation, rtn_matrix
from models.time import Epoch

from .jobs import NUMBER, JobError, checked_name, read_study_job
from .output import RunFolder, pyplot, write_oem

C_LIGHT = 299792458.0
DEFAULT_FIT = DATA_DIR / "jobs" / "lageos2_fit.toml"

SCHEMA = {
    "fit": {"name": (str, True), "epoch": (str, False), "fit_until": (str, False), "estimator": (str, False),
            "max_iterations": (int, False), "edit_sigma": (NUMBER, False), "output_dir": (str, False),
            "process_noise": (NUMBER, False),
            "oem_step": (NUMBER, False)},
    "tracking": {"files": (list, True), "sigma_m": (NUMBER, False)},
    "stations": {"sinex": (list, True), "eccentricities": (list, False)},
    "satellite": {"name": (str, True), "mass": (NUMBER, True), "area": (NUMBER, True), "cr": (NUMBER, False),
                  "estimate_cr": (bool, False), "cr_sigma": (NUMBER, False), "com_offset_m": (NUMBER, False)},
    "apriori": {"cpf": (str, False), "tle": (str, False), "state": (list, False), "state_epoch": (str, False),
                "sigma_position_m": (NUMBER, False), "sigma_velocity_m_s": (NUMBER, False)},
    "force_model": {"gravity": (str, False), "degree": (int, False), "earth_rotation": (str, False),
                    "third_bodies": (bool, False), "srp": (bool, False), "relativity": (bool, False),
                    "solid_tides": (bool, False), "empirical": (str, False), "empirical_sigma": (NUMBER, False)},
    "measurement": {"troposphere": (str, False), "station_tides": (bool, False), "shapiro": (bool, False),
                    "centre_of_mass": (bool, False), "bias": (str, False), "bias_sigma_m": (NUMBER, False)},
}
#: the corrections ``--ablation`` switches off one at a time
ABLATION = (("troposphere", ("measurement", "troposphere", "none")),
            ("station tides", ("measurement", "station_tides", False)),
            ("relativity (Shapiro delay and Schwarzschild term)", None),
            ("centre of mass", ("measurement", "centre_of_mass", False)),
            ("SRP", ("force_model", "srp", False)),
            ("solid Earth tides on the orbit", ("force_model", "solid_tides", False)))


def _path(job_path: Path, v: str) -> Path:
    p = Path(v)
    if p.is_absolute() or p.exists():
        return p
    for base in (job_path.parent, DATA_DIR.parent):
        if (base / p).exists():
            return base / p
    return p


@dataclass
class FitJob:
    path: Path
    raw: dict
    name: str
    files: list
    sinex: list
    eccentricities: list
    epoch: Epoch | None
    fit_until: Epoch | None
    estimator: str = "batch"
    max_iterations: int = 15
    process_noise: float = 3e-10     #: the EKF's white-noise acceleration [m/s^2/sqrt(s)]
    edit_sigma: float = 5.0
    sigma_m: float = 0.01
    output_dir: Path = Path("runs")
    oem_step: float = 60.0
    sat: dict = field(default_factory=dict)
    apriori: dict = field(default_factory=dict)
    forces: dict = field(default_factory=dict)
    corrections: dict = field(default_factory=dict)


def load_fit_job(path=None, overrides: dict | None = None) -> FitJob:
    p = Path(path) if path is not None else DEFAULT_FIT
    raw = read_study_job(p, SCHEMA, ("fit", "tracking", "stations", "satellite", "apriori"), overrides)
    ft, tr, stn, sat = raw["fit"], raw["tracking"], raw["stations"], raw["satellite"]
    ap, fm, ms = raw["apriori"], raw.get("force_model", {}), raw.get("measurement", {})

    def files(key, lst):
        if not (isinstance(lst, list) and lst and all(isinstance(x, str) for x in lst)):
            raise JobError(f"{p}: '{key}' must list file names")
        out = [_path(p, x) for x in lst]
        for f in out:
            if not f.exists():
                raise JobError(f"{p}: '{key}': file not found: {f}")
        return out

    def epoch(key, v):
        try:
            return Epoch(v)
        except Exception as exc:                                   # noqa: BLE001 - named below
            raise JobError(f"{p}: '{key}' is not an ISO date ({exc})") from None

    est = ft.get("estimator", "batch")
    if est not in ("batch", "ekf"):
        raise JobError(f"{p}: 'fit.estimator' must be \"batch\" or \"ekf\", got {est!r}")
    for key, v in (("satellite.mass", sat["mass"]), ("satellite.area", sat["area"]),
                   ("tracking.sigma_m", tr.get("sigma_m", 0.01)),
                   ("apriori.sigma_position_m", ap.get("sigma_position_m", 1000.0)),
                   ("apriori.sigma_velocity_m_s", ap.get("sigma_velocity_m_s", 1.0)),
                   ("fit.process_noise", ft.get("process_noise", 3e-10))):
        if not (math.isfinite(v) and v > 0):
            raise JobError(f"{p}: '{key}' must be positive, got {v!r}")
    if not sat.get("cr_sigma", math.inf) > 0:
        raise JobError(f"{p}: 'satellite.cr_sigma' must be positive (inf: no a-priori), got {sat['cr_sigma']!r}")
    trop = ms.get("troposphere", "mendes-pavlis")
    if trop not in ("mendes-pavlis", "marini-murray", "none"):
        raise JobError(f"{p}: 'measurement.troposphere' must be mendes-pavlis, marini-murray or none, got {trop!r}")
    bias = ms.get("bias", "station")
    if bias not in ("station", "pass", "none"):
        raise JobError(f"{p}: 'measurement.bias' must be station, pass or none, got {bias!r}")
    emp = fm.get("empirical", "none")
    if emp not in ("none", "once-per-rev"):
        raise JobError(f"{p}: 'force_model.empirical' must be none or once-per-rev, got {emp!r}")
    if sum(k in ap for k in ("cpf", "tle", "state")) != 1:
        raise JobError(f"{p}: '[apriori]' needs one of 'cpf' (a CPF file), 'tle' (a TLE file) or 'state' "
                       "(GCRF r, v at state_epoch)")
    apr = {"sigma_position_m": float(ap.get("sigma_position_m", 1000.0)),
           "sigma_velocity_m_s": float(ap.get("sigma_velocity_m_s", 1.0))}
    if "cpf" in ap:
        apr["cpf"] = files("apriori.cpf", [ap["cpf"]])[0]
    elif "tle" in ap:
        apr["tle"] = files("apriori.tle", [ap["tle"]])[0]
    else:
        st = ap["state"]
        if not (isinstance(st, list) and len(st) == 6 and all(isinstance(x, (int, float)) for x in st)):
            raise JobError(f"{p}: 'apriori.state' must list 6 numbers (GCRF r [m], v [m/s])")
        if "state_epoch" not in ap:
            raise JobError(f"{p}: 'apriori.state' needs 'apriori.state_epoch'")
        apr["state"] = np.array(st, float)
        apr["state_epoch"] = epoch("apriori.state_epoch", ap["state_epoch"])
    return FitJob(
        path=p, raw=raw, name=checked_name(ft["name"], "fit.name", p), files=files("tracking.files", tr["files"]),
        sinex=files("stations.sinex", stn["sinex"]),
        eccentricities=files("stations.eccentricities", stn.get("eccentricities", [])) if stn.get("eccentricities") else [],
        epoch=epoch("fit.epoch", ft["epoch"]) if "epoch" in ft else None,
        fit_until=epoch("fit.fit_until", ft["fit_until"]) if "fit_until" in ft else None,
        estimator=est, max_iterations=int(ft.get("max_iterations", 15)),
        process_noise=float(ft.get("process_noise", 3e-10)), edit_sigma=float(ft.get("edit_sigma", 5.0)),
        sigma_m=float(tr.get("sigma_m", 0.01)), output_dir=Path(ft.get("output_dir", "runs")),
        oem_step=float(ft.get("oem_step", 60.0)),
        sat={"name": sat["name"], "mass": float(sat["mass"]), "area": float(sat["area"]), "cr": float(sat.get("cr", 1.13)),
             "estimate_cr": bool(sat.get("estimate_cr", True)), "cr_sigma": float(sat.get("cr_sigma", math.inf)),
             "com_offset_m": float(sat.get("com_offset_m", 0.0))},
        apriori=apr,
        forces={"gravity": fm.get("gravity", "GGM05S"), "degree": int(fm.get("degree", 40)),
                "earth_rotation": fm.get("earth_rotation", "iau2006"), "third_bodies": bool(fm.get("third_bodies", True)),
                "srp": bool(fm.get("srp", True)), "relativity": bool(fm.get("relativity", True)),
                "solid_tides": bool(fm.get("solid_tides", True)), "empirical": emp,
                "empirical_sigma": float(fm.get("empirical_sigma", 1e-9))},
        corrections={"troposphere": trop, "station_tides": bool(ms.get("station_tides", True)),
                     "shapiro": bool(ms.get("shapiro", True)), "centre_of_mass": bool(ms.get("centre_of_mass", True)),
                     "bias": bias, "bias_sigma_m": float(ms.get("bias_sigma_m", 1.0))})


# ----------------------------------------------------------------------------------------------- data
@dataclass
class Tracking:
    sessions: list
    stations: object                 # measurements.ilrs.Stations
    epochs: list                     # transmit epochs of the ranges (Epoch), in session order
    tof: np.ndarray
    station: np.ndarray
    passes: np.ndarray
    files: list


def read_tracking(files, stations) -> Tracking:
    """Two-way laser ranges from ILRS CRD files and from the toolkit's own CSV, Parquet or CCSDS TDM
    measurement files (kind ``slr_range``: half the round trip, tagged at reception; their passes
    carry no meteorological records, so the troposphere falls back to the standard atmosphere)."""
    sessions, epochs, tof, sta, passes = [], [], [], [], []
    own = []
    for f in files:
        suffix = Path(f).suffix.lower()
        if suffix in (".csv", ".parquet", ".tdm", ".kvn"):
            own.append(f)
            continue
        for s in read_crd(f, stations=stations.solutions.keys()):
            k = len(sessions)
            sessions.append(s)
            for r in s.ranges:
                if r.epoch_event != 2:
                    raise IlrsFormatError(f"{f}:{r.line}: epoch event {r.epoch_event}: only ground-transmit time tags "
                                          "(2) of two-way ranges are modelled")
                epochs.append(r.epoch)
                tof.append(r.time_of_flight)
                sta.append(s.station_id)
                passes.append(k)
    next_pass = len(sessions)
    for f in own:
        m = _own_measurements(f)
        keep = m.kind == "slr_range"
        if not keep.any():
            raise IlrsFormatError(f"{f}: no slr_range measurements")
        for code in sorted(set(m.other[keep])):
            if str(code) not in stations.solutions:
                raise IlrsFormatError(f"{f}: station {code} has no coordinates in the SINEX files")
            j = np.nonzero(keep & (m.other == code))[0]
            j = j[np.argsort(m.t[j])]
            gaps = np.concatenate([[True], np.diff(m.t[j]) > 1800.0])   # a pass: no gap above 30 min
            for i, new_pass in zip(j, gaps):
                if new_pass:
                    next_pass += 1
                t_of_flight = 2.0 * float(m.value[i]) / C_LIGHT
                epochs.append(m.epoch + (float(m.t[i]) - t_of_flight))
                tof.append(t_of_flight)
                sta.append(str(code))
                passes.append(next_pass - 1)
    if not epochs:
        raise IlrsFormatError(f"{', '.join(map(str, files))}: no range records")
    return Tracking(sessions, stations, epochs, np.array(tof), np.array(sta, dtype=object), np.array(passes), list(files))


def _own_measurements(path) -> Measurements:
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        return Measurements.from_csv(path)
    if suffix == ".parquet":
        return Measurements.from_parquet(path)
    # TDM time tags are absolute (TAI): any reference epoch will do, the ranges carry their own
    return Measurements.from_tdm(path, Epoch("2000-01-01T00:00:00"), sigma=0.01)


def read_stations(job) -> object:
    st = None
    for f in job.sinex:
        st = read_sinex(f, st)
    for f in job.eccentricities:
        st = read_sinex(f, st)
    return st


def station_objects(stations, codes, epoch) -> dict:
    out = {}
    for code in sorted(set(codes)):
        r = stations.position_at(code, epoch)
        lat, lon, h = geodetic_from_itrf(r)
        name = stations.sites.get(code, {}).get("name", code)
        out[code] = Station(code, name, r, float(lat), float(lon), float(h))
    return out


def measurements_of(tr: Tracking, epoch: Epoch, sigma: float, sat: str, select=None) -> Measurements:
    """Two-way ranges (half the round trip) tagged at reception: transmit epoch + time of flight."""
    idx = np.arange(tr.tof.size) if select is None else np.nonzero(select)[0]
    t = np.array([(tr.epochs[i] - epoch) + tr.tof[i] for i in idx])
    n = idx.size
    return Measurements(epoch, t, ["slr_range"] * n, C_LIGHT * tr.tof[idx] / 2.0, [sigma] * n, [sat] * n,
                        tr.station[idx], tr.passes[idx])


def meteo_of(tr: Tracking, epoch: Epoch) -> dict:
    return {k: ([m.epoch - epoch for m in s.meteo], [m.pressure_mbar for m in s.meteo],
                [m.temperature_k for m in s.meteo], [m.humidity_percent for m in s.meteo])
            for k, s in enumerate(tr.sessions)}


# ----------------------------------------------------------------------------------------------- model
def force_model(job, epoch, forces=None):
    from models.ephemeris import make_ephemeris
    from models.forces import (EarthGravity, EmpiricalAcceleration, ForceModel, Relativity, SolarRadiationPressure,
                               SolidTides, Spacecraft, ThirdBody)
    from models.gravity import load_field
    f = forces or job.forces
    field_ = load_field(f["gravity"], f["degree"])
    rot = make_rotation(f["earth_rotation"], epoch)
    eph = make_ephemeris("de421", epoch)
    sc = Spacecraft(job.sat["mass"], job.sat["area"], job.sat["area"], job.sat["name"])
    comps = [EarthGravity(field_)]
    if f["third_bodies"]:
        comps += [ThirdBody("sun"), ThirdBody("moon")]
    if f["srp"]:
        comps.append(SolarRadiationPressure(sc, cr=job.sat["cr"], estimate_cr=job.sat["estimate_cr"],
                                            cr_sigma=job.sat["cr_sigma"]))
    if f["relativity"]:
        comps.append(Relativity())
    if f["solid_tides"]:
        comps.append(SolidTides(zero_tide=field_.tide_system == "zero_tide"))
    if f["empirical"] == "once-per-rev":
        comps.append(EmpiricalAcceleration([(0.0, 30 * 86400.0)], harmonic=True, sigma=f["empirical_sigma"],
                                           estimated=True))
    return ForceModel(comps, rot, eph, sc), rot, eph


def modifiers(job, tr, epoch, eph, corrections=None):
    c = corrections or job.corrections
    mods = []
    if c["troposphere"] == "mendes-pavlis":
        mods.append(MendesPavlis(meteo_of(tr, epoch)))
    elif c["troposphere"] == "marini-murray":
        mods.append(Troposphere())
    if c["station_tides"]:
        mods.append(StationTides(eph))
    if c["shapiro"]:
        mods.append(Shapiro())
    if c["centre_of_mass"] and job.sat["com_offset_m"]:
        mods.append(CentreOfMass(job.sat["com_offset_m"]))
    if c["bias"] == "pass":
        mods.append(PassBias(np.unique(tr.passes), c["bias_sigma_m"]))
    return mods


def apriori_state(job, model, rot, epoch):
    """The a-priori GCRF state at the fit epoch: from the CPF (its middle, velocity from its
    interpolant, turned into the GCRF and propagated to the epoch), from the TLE (SGP4 at the fit
    epoch, TEME turned into the GCRF: kilometre-level, enough to start the fit) or the job's
    explicit state."""
    from models.propagation import Propagator
    if "cpf" in job.apriori:
        cpf = read_cpf(job.apriori["cpf"])
        tc = float(cpf.t[cpf.t.size // 2])
        p = cpf.position_at([tc - 1.0, tc, tc + 1.0])
        r_itrf, v_itrf = p[1], (p[2] - p[0]) / 2.0
        t_s = (cpf.epoch - epoch) + tc
        M = rot.matrix(t_s)
        w = np.array([0.0, 0.0, 7.292115146706979e-5])
        x = np.concatenate([M.T @ r_itrf, M.T @ (v_itrf + np.cross(w, r_itrf))])
    elif "tle" in job.apriori:
        from models.tle import SGP4, read_tle_file
        tles = read_tle_file(job.apriori["tle"])
        if not tles:
            raise JobError(f"{job.apriori['tle']}: no TLE in the file")
        r, v = SGP4(tles[-1]).gcrf(epoch)
        return np.concatenate([r[0, 0], v[0, 0]])
    else:
        x = job.apriori["state"]
        t_s = job.apriori["state_epoch"] - epoch
    if abs(t_s) < 1e-6:
        return x
    traj = Propagator(model, method="dop853").propagate(x, 0.0, t_start=t_s)
    return traj.state(np.array([0.0]))[0]


# ----------------------------------------------------------------------------------------------- the fit
def fit(job, tracking=None, forces=None, corrections=None, quiet=True):
    """The fit of the job's tracking (optionally with other forces or corrections, for the ablation):
    (problem, solution, context).  ``tracking`` (read with its stations) is read from the job when None."""
    from od.estimation import BatchLeastSquares
    from od.estimation.problem import Problem
    tr = tracking or read_tracking(job.files, read_stations(job))
    stations = tr.stations
    first = min(tr.epochs)
    epoch = job.epoch if job.epoch is not None else Epoch.from_mjd(math.floor(float(first.mjd("UTC")) * 24.0) / 24.0 - 1.0 / 24.0)
    use = np.array([job.fit_until is None or e < job.fit_until for e in tr.epochs])
    if not use.any():
        raise JobError(f"{job.path}: no ranges before fit.fit_until = {job.fit_until.iso('UTC', 0)}")
    if first < epoch:
        raise JobError(f"{job.path}: 'fit.epoch' {epoch.iso('UTC', 0)} is after the first range "
                       f"({first.iso('UTC', 0)})")
    meas = measurements_of(tr, epoch, job.sigma_m, job.sat["name"], use)
    mid = Epoch.from_mjd(0.5 * (float(first.mjd("UTC")) + float(max(tr.epochs).mjd("UTC"))))
    sta = station_objects(stations, tr.station, mid)
    model, rot, eph = force_model(job, epoch, forces)
    x0 = apriori_state(job, model, rot, epoch)
    c = corrections or job.corrections
    sig = (job.apriori["sigma_position_m"],) * 3 + (job.apriori["sigma_velocity_m_s"],) * 3

    def make(x, sigma):
        return Problem(model, x, meas, stations=sta, slr_bias_sigma=c["bias_sigma_m"] if c["bias"] == "station" else None,
                       sigma_x0=sigma, slr_modifiers=modifiers(job, tr, epoch, eph, corrections))
    t0 = time.perf_counter()
    if job.estimator == "batch":
        problem = make(x0, sig)
        sol = BatchLeastSquares(problem, edit_sigma=job.edit_sigma, max_iterations=job.max_iterations).solve()
    else:
        problem, sol = ekf_passes(make, x0, np.array(sig), job.max_iterations, q_acc=job.process_noise)
    seconds = time.perf_counter() - t0
    return problem, sol, {"epoch": epoch, "tracking": tr, "stations": sta, "rotation": rot, "ephemeris": eph,
                          "seconds": seconds, "used": use, "model": model}


RESTART_FLOOR = np.array([0.05, 0.05, 0.05, 5e-5, 5e-5, 5e-5])    #: least restart sigmas [m, m/s]


def ekf_passes(make_problem, x0, sigma0, max_passes, tol_m=0.01, q_acc=3e-10):
    """The EKF+RTS, iterated: each pass filters and smooths all the ranges from an epoch state, and the
    next pass starts from the smoothed state of the first range carried back to the epoch (with its
    covariance, through the transition matrix), the parameters at their smoothed values.  The first
    passes hold the force parameters and biases and fit the orbit alone, until one runs healthy through
    all the ranges: from an a-priori orbit hundreds of metres off, one laser pass a day cannot separate
    Cr and the biases from the orbit errors the filter is still removing, and the linearised filter
    would drive them far off.  A pass the filter stops on (divergence) still improves the epoch state
    from the ranges before the stop.
    After the first healthy pass the a-priori sigmas of the epoch state shrink to ten times the
    smoothed sigmas (at least ``RESTART_FLOOR``, at most the job's): a kilometre a-priori against
    centimetre ranges leaves the filter's covariance too ill-conditioned for its own updates (I - KH
    cancels to 1e-13), and a smoothed orbit that fits the ranges no longer needs it.
    The passes end when one with free parameters moves the epoch position less than ``tol_m``; the
    solution is converged when, besides, that pass's filter is healthy (its NIS within the band).
    ``q_acc``: the white-noise acceleration of the filter [m/s^2/sqrt(s)].  Returns (problem,
    solution at the epoch) of the last pass."""
    from models.forces import ReentryError
    from models.propagation import Propagator
    from od.estimation import ExtendedKalmanFilter, FilterDiverged
    x, values, passes, hold, sigma = np.asarray(x0, float), None, [], True, np.asarray(sigma0, float)
    for k in range(max_passes):
        problem = make_problem(x, sigma)
        free = problem.force_parameters + problem.families["bias"]
        if values is not None:
            for p, v in zip(free, values):
                p.set(v)
        try:
            sol = ExtendedKalmanFilter(problem, sigma_dmc=0.0, q_acc=q_acc, smoother=True,
                                       hold_parameters=hold).run()
        except (FilterDiverged, ReentryError) as exc:
            raise RuntimeError(f"the EKF diverged on these data in pass {k + 1} ({exc}); a tighter a-priori "
                               "(apriori.sigma_position_m) or the batch estimator (fit.estimator = \"batch\", the "
                               "default) may fit them") from None
        nf = len(problem.force_parameters)
        values = [float(v) for v in sol.values[6:]]
        for p, v in zip(problem.force_parameters, values):
            p.set(v)
        back = Propagator(problem.model).propagate(np.asarray(sol.values[:6]), 0.0, t_start=float(sol.epoch),
                                                   variational=True)
        J = np.eye(len(sol.values))
        J[:6, :6] = back.stm(0.0)
        J[:6, 6:6 + nf] = back.sensitivity(0.0)
        x_new = back.final_state
        moved = float(np.linalg.norm(x_new[:3] - x[:3]))
        keep = ~np.asarray(sol.edited, bool)
        passes.append({"pass": k + 1, "parameters_held": hold, "apriori_sigma_position_m": float(sigma[0]),
                       "epoch_position_change_m": moved,
                       "prefit_rms_m": float(np.sqrt(np.nanmean(sol.prefit[keep] ** 2))),
                       "smoothed_rms_m": float(np.sqrt(np.nanmean(sol.postfit[keep] ** 2))), "message": sol.message})
        sol.values = np.concatenate([x_new, values])
        sol.covariance = J @ np.asarray(sol.covariance) @ J.T
        sol.epoch, sol.trajectory = 0.0, None
        x = x_new
        if not hold and moved < tol_m:
            sol.iterations = passes          # converged passes; ``converged`` stays the filter's health
            return problem, sol
        if hold and sol.converged:
            smoothed = np.sqrt(np.clip(np.diag(sol.covariance)[:6], 0.0, None))
            sigma = np.minimum(np.maximum(10.0 * smoothed, RESTART_FLOOR), sigma0)
            hold = False
    sol.iterations = passes
    sol.converged = False
    sol.message = (f"EKF+RTS not converged in {len(passes)} passes (the last moved the epoch position "
                   f"{passes[-1]['epoch_position_change_m']:.3f} m; {passes[-1]['message'] or 'filter healthy'})")
    return problem, sol


def _stats(res, station, passes, edited):
    keep = ~edited
    out = {"rms_m": float(np.sqrt(np.mean(res[keep] ** 2))) if keep.any() else math.nan,
           "count": int(res.size), "edited": int(edited.sum()), "stations": {}, "passes": {}}
    for code in sorted(set(station)):
        j = (station == code) & keep
        out["stations"][code] = {"count": int((station == code).sum()), "rms_m": float(np.sqrt(np.mean(res[j] ** 2))),
                                 "mean_m": float(np.mean(res[j]))}
    for k in sorted(set(passes)):
        j = (passes == k) & keep
        if j.any():
            out["passes"][str(int(k))] = {"station": str(station[passes == k][0]), "count": int((passes == k).sum()),
                                          "rms_m": float(np.sqrt(np.mean(res[j] ** 2))), "mean_m": float(np.mean(res[j]))}
    return out


def predict(job, problem, sol, ctx, tracking, select=None, traj=None):
    """Residuals of ``tracking``'s ranges (``select``) computed from the fitted orbit and parameters,
    without fitting them: the fitted biases of the stations the fit saw, zero for others.  ``traj``:
    the fitted orbit, used when it covers the ranges (else propagated anew)."""
    from models.propagation import Propagator
    from od.estimation.problem import Problem
    epoch = ctx["epoch"]
    meas = measurements_of(tracking, epoch, job.sigma_m, job.sat["name"], select)
    if (meas.t < 0).any():
        raise JobError("the validation file starts before the fit epoch")
    problem.set_values(sol.values)
    x, _ = problem.cartesian(np.asarray(sol.values))
    sta = station_objects(tracking.stations, tracking.station, min(tracking.epochs))
    sta.update(ctx["stations"])
    t_end = float(meas.t.max()) + 60.0
    vprob = Problem(problem.model, x, meas, stations=sta, slr_bias_sigma=1.0,
                    slr_modifiers=modifiers(job, tracking, epoch, ctx["ephemeris"]), t_end=t_end)
    for name, p in zip(vprob.names, vprob.parameters):
        if name in sol.names:
            p.value = float(sol.values[sol.names.index(name)])
    if traj is None or max(traj.span) < float(meas.t.max()) + 1.0:
        traj = Propagator(problem.model, method="dop853").propagate(x, t_end)
    computed, _ = vprob.predict(traj, np.arange(len(vprob.measurements)), partials=False)
    res = vprob.measurements.value - computed
    return vprob.measurements, res


def cpf_comparison(job, sol, ctx, traj):
    """Fitted orbit minus the CPF, RTN of the fitted orbit, where the CPF and the fit arc overlap."""
    if "cpf" not in job.apriori:
        return None
    cpf = read_cpf(job.apriori["cpf"])
    t = (cpf.epoch - ctx["epoch"]) + cpf.t
    lo, hi = sorted(traj.span)
    keep = (t >= lo) & (t <= hi)
    t = t[keep]
    xs = traj.state(t)
    rot = ctx["rotation"]
    d = np.empty((t.size, 3))
    for k, tk in enumerate(t):
        M = rot.matrix(float(tk))
        r_cpf = M.T @ cpf.r_itrf[keep][k]
        d[k] = xs[k, :3] - r_cpf
    R = rtn_matrix(xs[:, :3], xs[:, 3:])
    rtn = np.einsum("nij,nj->ni", R, d)
    return t, rtn


def _figures(folder, meas, res, edited, cmp_, ctx):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4))
    t0 = ctx["epoch"]
    for k, code in enumerate(sorted(set(meas.other))):
        j = meas.other == code
        ax.plot(meas.t[j] / 3600.0, res[j] * 100, "o", ms=3, label=f"{code} {ctx['stations'][code].name}")
        je = j & edited
        if je.any():
            ax.plot(meas.t[je] / 3600.0, res[je] * 100, "kx", ms=5)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(f"hours from {t0.iso('UTC', 0)} UTC")
    ax.set_ylabel("post-fit residual [cm]")
    ax.legend(fontsize=7)
    ax.set_title("Laser-range residuals per station (x: edited)")
    fig.tight_layout()
    save_figure(fig, folder / "residuals.png")
    plt.close(fig)
    if cmp_ is not None:
        t, rtn = cmp_
        fig, ax = plt.subplots(figsize=(10, 4))
        for i, lab in enumerate(("radial", "along-track", "cross-track")):
            ax.plot(t / 3600.0, rtn[:, i], lw=1, label=lab)
        ax.set_xlabel(f"hours from {t0.iso('UTC', 0)} UTC")
        ax.set_ylabel("fit minus CPF [m]")
        ax.legend(fontsize=8)
        ax.set_title("Fitted orbit minus the ILRS prediction (CPF)")
        fig.tight_layout()
        save_figure(fig, folder / "cpf_rtn.png")
        plt.close(fig)


def run(job, folder: Path, validate=None, ablation=False, quiet=True) -> dict:
    from models.propagation import Propagator
    problem, sol, ctx = fit(job)
    m = problem.measurements
    edited = np.asarray(sol.edited, bool) if sol.edited is not None else np.zeros(len(m), bool)
    res = np.asarray(sol.postfit)
    stats = _stats(res, np.asarray(m.other), np.asarray(m.arc), edited)
    x, _ = problem.cartesian(np.asarray(sol.values))
    all_t = np.array([(e - ctx["epoch"]) for e in ctx["tracking"].epochs])
    traj = Propagator(problem.model, method="dop853").propagate(x, float(all_t.max()) + 600.0)
    sig = np.sqrt(np.clip(np.diag(np.asarray(sol.covariance)), 0, None))
    out = {"job": str(job.path), "estimator": sol.estimator, "converged": bool(sol.converged), "message": sol.message,
           "epoch": ctx["epoch"].iso("UTC", 3), "fit_seconds": ctx["seconds"], "iterations": len(sol.iterations),
           "ranges_fitted": int(len(m)), "ranges_in_files": int(ctx["tracking"].tof.size),
           "parameters": {n: {"value": float(v), "sigma": float(s)} for n, v, s in zip(sol.names, sol.values, sig)},
           "residuals": stats, "force_model": job.forces, "corrections": job.corrections,
           "meteo_fallback_passes": sorted(next((mod.fallback_arcs for mod in problem.modifiers
                                                 if isinstance(mod, MendesPavlis)), set()))}
    if sol.estimator.startswith("ekf"):
        # the smoothed states fit the ranges with the filter's process noise; the orbit written
        # (propagated from the smoothed epoch state) is judged on the same ranges too
        out["ekf_passes"] = sol.iterations
        _, ores = predict(job, problem, sol, ctx, ctx["tracking"], ctx["used"], traj)
        out["orbit_residual_rms_m"] = float(np.sqrt(np.mean(ores[~edited] ** 2)))
    cmp_ = cpf_comparison(job, sol, ctx, traj)
    if cmp_ is not None:
        t, rtn = cmp_
        cpf = read_cpf(job.apriori["cpf"])
        t_cpf_mid = (cpf.epoch - ctx["epoch"]) + float(cpf.t[cpf.t.size // 2])
        k = int(np.argmin(np.abs(t - t_cpf_mid)))
        out["cpf"] = {"rms_m": [float(np.sqrt(np.mean(rtn[:, i] ** 2))) for i in range(3)],
                      "rms_3d_m": float(np.sqrt(np.mean(np.sum(rtn ** 2, axis=1)))),
                      "max_3d_m": float(np.max(np.linalg.norm(rtn, axis=1))),
                      "at_cpf_middle_m": float(np.linalg.norm(rtn[k]))}
    # residuals file
    lines = ["time_utc,station,pass,observed_m,computed_m,residual_m,edited"]
    for i in range(len(m)):
        e = ctx["epoch"] + float(m.t[i])
        lines.append(f"{e.iso('UTC', 6)},{m.other[i]},{int(m.arc[i])},{m.value[i]:.4f},{m.value[i] - res[i]:.4f},"
                     f"{res[i]:.4f},{int(edited[i])}")
    atomic_write_text(folder / "residuals.csv", "\n".join(lines) + "\n")
    tt = np.arange(0.0, float(all_t.max()) + 600.0, job.oem_step)
    write_oem(folder / "orbit.oem", ctx["epoch"], tt, traj.state(tt), job.sat["name"],
              comments=[f"od fit {job.name}: {len(m)} laser ranges, RMS {stats['rms_m'] * 100:.2f} cm"])
    if validate is not None:
        vt = read_tracking([validate], ctx["tracking"].stations)
        sel = None
        if job.fit_until is not None and Path(validate).resolve() in [Path(f).resolve() for f in job.files]:
            sel = np.array([not (e < job.fit_until) for e in vt.epochs])
        vm, vres = predict(job, problem, sol, ctx, vt, sel, traj)
        out["validation"] = {"file": str(validate), "count": int(vres.size),
                             "rms_m": float(np.sqrt(np.mean(vres ** 2))),
                             "stations": _stats(vres, np.asarray(vm.other), np.asarray(vm.arc),
                                                np.zeros(vres.size, bool))["stations"]}
    if ablation:
        out["ablation"] = ablation_table(job, ctx["tracking"])
    _figures(folder, m, res, edited, cmp_, ctx)
    write_json(folder / "solution.json", out)
    atomic_write_text(folder / "report.md", report(job, out))
    return out


def ablation_table(job, tracking) -> list:
    rows = []
    for label, change in ABLATION:
        forces, corr = dict(job.forces), dict(job.corrections)
        if change is None:
            forces["relativity"] = False
            corr["shapiro"] = False
        elif change[0] == "force_model":
            forces[change[1]] = change[2]
        else:
            corr[change[1]] = change[2]
        problem, sol, ctx = fit(job, tracking, forces, corr)
        edited = np.asarray(sol.edited, bool) if sol.edited is not None else np.zeros(len(sol.postfit), bool)
        res = np.asarray(sol.postfit)
        rows.append({"without": label, "rms_m": float(np.sqrt(np.mean(res[~edited] ** 2))),
                     "rms_all_m": float(np.sqrt(np.mean(res ** 2))), "edited": int(edited.sum()),
                     "converged": bool(sol.converged)})
    return rows


def report(job, out) -> str:
    r = out["residuals"]
    L = [f"# od fit: {job.name}", "", f"Job `{out['job']}`; epoch {out['epoch']} UTC; {out['ranges_fitted']} of "
         f"{out['ranges_in_files']} ranges fitted ({r['edited']} edited); {out['estimator']}, "
         f"{'converged' if out['converged'] else 'NOT converged'} in {out['iterations']} iterations, "
         f"{out['fit_seconds']:.1f} s.", "",
         f"**Post-fit range residual RMS: {r['rms_m'] * 100:.2f} cm.**", "",
         "| station | ranges | RMS [cm] | mean [cm] |", "|---|---|---|---|"]
    for code, s in r["stations"].items():
        L.append(f"| {code} | {s['count']} | {s['rms_m'] * 100:.2f} | {s['mean_m'] * 100:+.2f} |")
    L += ["", "| pass | station | ranges | RMS [cm] | mean [cm] |", "|---|---|---|---|---|"]
    for k, s in r["passes"].items():
        L.append(f"| {k} | {s['station']} | {s['count']} | {s['rms_m'] * 100:.2f} | {s['mean_m'] * 100:+.2f} |")
    L += ["", "| parameter | value | sigma |", "|---|---|---|"]
    for n, p in out["parameters"].items():
        L.append(f"| {n} | {p['value']:.6g} | {p['sigma']:.2g} |")
    if "ekf_passes" in out:
        L += ["", f"EKF+RTS passes (the residuals above are those of the smoothed states; the orbit propagated "
              f"from the smoothed epoch state fits the same ranges to {out['orbit_residual_rms_m'] * 100:.2f} cm):", "",
              "| pass | parameters | a-priori sigma [m] | epoch moved [m] | smoothed RMS [cm] | filter |", "|---|---|---|---|---|---|"]
        for q in out["ekf_passes"]:
            L.append(f"| {q['pass']} | {'held' if q['parameters_held'] else 'free'} | {q['apriori_sigma_position_m']:.3g} | "
                     f"{q['epoch_position_change_m']:.3g} | {q['smoothed_rms_m'] * 100:.2f} | {q['message'] or 'healthy'} |")
    if out.get("meteo_fallback_passes"):
        L += ["", f"Passes without meteorological records (standard atmosphere used): {out['meteo_fallback_passes']}"]
    if "cpf" in out:
        c = out["cpf"]
        L += ["", f"Fitted orbit minus the CPF over its day: RMS radial {c['rms_m'][0]:.3f}, along {c['rms_m'][1]:.3f}, "
              f"cross {c['rms_m'][2]:.3f} m (3D {c['rms_3d_m']:.3f} m, largest {c['max_3d_m']:.3f} m); at the CPF's "
              f"middle {c['at_cpf_middle_m']:.3f} m.  The CPF is a prediction good to about a metre.", "",
              "![cpf](cpf_rtn.png)"]
    if "validation" in out:
        v = out["validation"]
        L += ["", f"## Prediction of `{v['file']}` (not fitted)", "", f"{v['count']} ranges, RMS {v['rms_m'] * 100:.2f} cm.", "",
              "| station | ranges | RMS [cm] | mean [cm] |", "|---|---|---|---|"]
        for code, s in v["stations"].items():
            L.append(f"| {code} | {s['count']} | {s['rms_m'] * 100:.2f} | {s['mean_m'] * 100:+.2f} |")
    if "ablation" in out:
        L += ["", "## Each correction switched off in turn", "", "| without | RMS [cm] | RMS with the edited [cm] | edited |",
              "|---|---|---|---|", f"| (nothing: the fit above) | {r['rms_m'] * 100:.2f} | - | {r['edited']} |"]
        for a in out["ablation"]:
            L.append(f"| {a['without']} | {a['rms_m'] * 100:.2f} | {a['rms_all_m'] * 100:.2f} | {a['edited']} |")
    L += ["", "![residuals](residuals.png)", ""]
    return "\n".join(L) + "\n"


def main(args) -> int:
    job = load_fit_job(args.job, {"fit.fit_until": args.fit_until} if getattr(args, "fit_until", None) else None)
    base = Path(args.output) if args.output else job.output_dir
    validate = Path(args.validate) if args.validate else None
    if validate is not None and not validate.exists():
        raise JobError(f"--validate: file not found: {validate}")
    with RunFolder(base, job.name) as rf:
        out = run(job, rf.path, validate, args.ablation, args.quiet)
    r = out["residuals"]
    per = ", ".join(f"{k} {v['rms_m'] * 100:.2f}" for k, v in r["stations"].items())
    print(f"od fit {job.name}: {out['ranges_fitted']} ranges, RMS {r['rms_m'] * 100:.2f} cm ({per}), "
          f"{'converged' if out['converged'] else 'NOT converged: ' + out['message']}"
          + (f"; prediction of {out['validation']['count']} ranges: RMS {out['validation']['rms_m'] * 100:.2f} cm"
             if "validation" in out else "") + f" -> {rf.final}")
    if not out["converged"]:
        print(f"od fit: the fit did not converge: {out['message']}", file=sys.stderr)
        return 1
    return 0


def read_oem_states(path):
    """(epoch, t [s past it], states (n, 6) GCRF m, m/s) of an OEM written by ``od fit``."""
    from .output import read_oem
    epochs, states, _ = read_oem(path)
    e0 = epochs[0]
    return e0, np.asarray(epochs - e0, float), states


def load_solution(folder) -> dict:
    return json.loads((Path(folder) / "solution.json").read_text())
