"""The GRM study job (seed 003, chapters 2-3): its schema, the checks at load, and the models it builds.

One job describes the whole study: the truth orbits (Table 2.1 states, Table 2.3 Encke
references, Table 2.4 constants, a 360x360 field), the nominal orbit fit (Table 2.5
constants, a smaller field, the coefficients to adjust), the SST measurements and the
gravity recovery.  Unknown keys, wrong types and impossible values are refused at load
with the key named; a field degree above the field file's maximum needs ``synthetic = true``
(the Kaula extension is labelled synthetic in every output).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.constants import constant_sets, earth_constants
from models.files import DATA_DIR
from models.forces import EarthGravity, ForceModel
from models.frames import ConstantRateRotation
from models.gravity import GravityField, load_field
from models.propagation.multistep import check_corrector
from models.propagation import Propagator
from models.time import Epoch

from ..study.forces import POSITION, VELOCITY, check_orbit
from ..study.schema import NUMBER, JobBase, JobError, Key, Table, checked_name, job_epoch, load_tables, number_list

DEFAULT_GRM = DATA_DIR / "jobs" / "grm_study.toml"
SIDEREAL_DAY = 2757250.896 / 32       #: s, from the study: 32 sidereal days are 2,757,250.896 s
RATE_SPAN = 8.0           #: s, integration time of the range-rates the recovery uses (two 4 s Doppler counts)
STAGES = ("truth", "nominal", "sst", "recovery")
MISSION = {"radial": 100.0, "along": 300.0, "cross": 300.0}    #: m, GRM gravity-mission requirement (3 sigma)

FIELD_KEYS = {"gravity": Key(str, required=True), "degree": Key(int, required=True, minimum=2, maximum=2190),
              "synthetic": Key(bool), "seed": Key(int, minimum=0), "constants": Key(str, required=True,
                                                                              choices=constant_sets()),
              "rescale": Key(bool)}
SCHEMA = {
    "study": Table({"name": Key(str), "epoch": Key(str, required=True),
                    "duration_days": Key(NUMBER, required=True, above=0.0, maximum=400.0, unit="days"),
                    "repeat_s": Key(NUMBER, above=0.0, unit="s"), "step": Key(NUMBER, above=0.0, maximum=60.0, unit="s"),
                    "order": Key(int, minimum=2, maximum=16), "corrector": Key(str, choices=("pece", "pec")),
                    "output_dir": Key(str), "oem": Key(bool)}, required=True),
    "truth": Table(FIELD_KEYS, required=True),
    "nominal": Table({**FIELD_KEYS, "resonant_orders": Key(list, items=int, minimum=1, maximum=300, unique=True),
                      "zonals": Key(list, items=int, minimum=2, maximum=300, unique=True),
                      "observation_step": Key(NUMBER, above=0.0, unit="s"), "step": Key(NUMBER, above=0.0, maximum=30.0,
                                                                                         unit="s"),
                      "max_iterations": Key(int, minimum=1, maximum=100),
                      "arc_days": Key(list, items=NUMBER, above=0.0, maximum=400.0, unit="days"),
                      "compare_without_resonant": Key(bool)}, required=True),
    "sst": Table({"noise_um_s": Key(NUMBER, above=0.0, maximum=1e6, unit="um/s"), "seed": Key(int, minimum=0)}),
    "recovery": Table({"degree": Key(int, minimum=2, maximum=120), "resonant": Key(bool),
                       "observation_step": Key(NUMBER, above=0.0, unit="s"),
                       "step": Key(NUMBER, above=0.0, maximum=30.0, unit="s"),
                       "state_sigma_m": Key(NUMBER, above=0.0, maximum=1e7, unit="m"),
                       "iterations": Key(int, minimum=1, maximum=100),
                       "arc_days": Key(NUMBER, above=0.0, maximum=400.0, unit="days"),
                       "omission_um_s": Key(NUMBER, minimum=0.0, maximum=1e7, unit="um/s"),
                       "kaula_factor": Key(NUMBER, minimum=0.0, maximum=1e3)}),
    "satellites": Table({"name": Key(str, required=True),
                         "r": dataclasses.replace(POSITION, required=True),
                         "v": dataclasses.replace(VELOCITY, required=True),
                         "reference": Key(dict, required=True, table={
                             "a": Key(NUMBER, required=True, above=6.2e6, below=5e7, unit="m"),
                             "e": Key(NUMBER, minimum=0.0, below=0.5), "i_deg": Key(NUMBER, required=True, minimum=0.0,
                                                                                   maximum=180.0),
                             "raan_deg": Key(NUMBER, required=True, minimum=-360.0, maximum=360.0),
                             "argp_deg": Key(NUMBER, minimum=-360.0, maximum=360.0),
                             "mean_anomaly": Key(NUMBER, required=True, minimum=-2 * math.pi, maximum=2 * math.pi, unit="rad"),
                             "mean_motion": Key(NUMBER, required=True, above=0.0, maximum=0.01, unit="rad/s"),
                             "raan_rate": Key(NUMBER, minimum=-1e-3, maximum=1e-3, unit="rad/s"),
                             "argp_rate": Key(NUMBER, minimum=-1e-3, maximum=1e-3, unit="rad/s")})},
                        required=True, array=True, min_items=2),
}


@dataclass
class FieldSpec:
    gravity: str
    degree: int
    constants: str
    synthetic: bool = False
    seed: int = 1
    rescale: bool = False

    def load(self) -> GravityField:
        """The field with the job's constants; the coefficients rescaled to them when ``rescale``."""
        cst = earth_constants(self.constants)
        f = load_field(self.gravity, self.degree, synthetic=self.synthetic, seed=self.seed)
        return f.with_constants(cst.gm, cst.radius, rescale=self.rescale)


@dataclass
class GrmSatellite:
    name: str
    x0: np.ndarray
    reference: np.ndarray          #: Encke reference elements (see models.propagation.fixed_abm)


@dataclass(kw_only=True)
class GrmJob(JobBase):
    epoch: Epoch
    duration: float                 #: s, a whole number of steps
    repeat: float                   #: s, the epoch of the repeat comparison (Tables 3.2-3.3)
    step: float
    order: int
    oem: bool
    truth: FieldSpec
    nominal: FieldSpec
    satellites: list
    resonant_orders: list = field(default_factory=lambda: [16, 17, 33, 49, 82])
    zonals: list = field(default_factory=lambda: [2, 3])
    observation_step: float = 64.0
    fit_step: float = 8.0
    max_iterations: int = 8
    arc_days: list = field(default_factory=lambda: [4.0, 16.0])
    compare_without_resonant: bool = True
    sst_noise: float = 1e-6
    sst_seed: int = 1
    recovery_degree: int = 36
    recovery_resonant: bool = True
    recovery_observation_step: float = 16.0
    recovery_step: float = 8.0
    recovery_state_sigma: float = 100.0
    recovery_iterations: int = 1
    recovery_arc_days: float = 1.0
    recovery_omission: float = 0.0   #: m/s, the signal of the truth beyond the estimated set, as data noise
    recovery_kaula: float = 0.0      #: a-priori sigma of the coefficients, this x 1e-5 / n^2 (0: none)
    corrector: str = "pece"          #: of the fixed-step integrations ("pec": one evaluation a step, order <= 8)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.step))

    def rotation(self):
        return ConstantRateRotation(self.epoch, earth_constants(self.truth.constants).gha0_deg,
                                    earth_constants(self.truth.constants).omega)

    def truth_model(self, field_: GravityField | None = None) -> ForceModel:
        return ForceModel([EarthGravity(field_ if field_ is not None else self.truth.load())], self.rotation())

    def orbit(self, k, field_: GravityField, x0=None, step=None, progress=None):
        """(UniformTrajectory, propagator stats) of satellite k over the arc with ``field_``: the compiled
        order-``order`` Adams PECE (or PEC, ``corrector``) about the satellite's Encke reference, at ``step``
        (default the study's)."""
        sat = self.satellites[k]
        prop = Propagator(self.truth_model(field_), method="abm", step=float(step or self.step), order=self.order,
                          encke=True, reference=sat.reference, corrector=self.corrector)
        traj = prop.propagate(sat.x0 if x0 is None else np.asarray(x0, float), self.duration, progress=progress)
        return traj, prop.stats

    def fit_coefficients(self, resonant=True):
        """The adjusted coefficients: the zonals, then C and S of degrees m and m+1 at each resonant order."""
        out = [("C", n, 0) for n in self.zonals]
        if resonant:
            for m in self.resonant_orders:
                for n in (m, m + 1):
                    out += [("C", n, m), ("S", n, m)]
        return out

    def nominal_field(self, resonant=True) -> GravityField:
        """The nominal field: the file truncated at the job's degree (Table 2.5 constants), widened to
        hold the resonant coefficients -- their values from the file where it has them, zero above it."""
        cst = earth_constants(self.nominal.constants)
        raw = load_field(self.nominal.gravity)
        base = raw.with_constants(cst.gm, cst.radius, rescale=self.nominal.rescale)
        N0 = self.nominal.degree
        coeffs = self.fit_coefficients(resonant)
        top = max([N0] + [n for _, n, _ in coeffs])
        C = np.zeros((top + 1, top + 1))
        S = np.zeros((top + 1, top + 1))
        C[:N0 + 1, :N0 + 1] = base.C[:N0 + 1, :N0 + 1]
        S[:N0 + 1, :N0 + 1] = base.S[:N0 + 1, :N0 + 1]
        for kind, n, m in coeffs:
            if n <= base.degree:
                C[n, m], S[n, m] = base.C[n, m], base.S[n, m]
        order = max([N0] + [m for _, _, m in coeffs])
        label = f"{base.name} {N0}x{N0}" + (f" + resonant orders {self.resonant_orders}" if resonant else "")
        return GravityField(base.gm, base.radius, C, S, top, order, label, base.tide_system, None)


def _field_spec(t, where, path) -> FieldSpec:
    spec = FieldSpec(t["gravity"], t["degree"], t["constants"], t.get("synthetic", False), t.get("seed", 1),
                     t.get("rescale", False))
    try:
        earth_constants(spec.constants)
    except KeyError as exc:
        raise JobError(f"{path}: '{where}.constants': {exc.args[0]}") from None
    gpath = DATA_DIR / "gravity" / f"{spec.gravity}.gfc"
    if not gpath.exists():
        raise JobError(f"{path}: '{where}.gravity': no shipped field {spec.gravity!r} (data/gravity/*.gfc)")
    nmax = _file_degree(gpath)
    if spec.degree < 2:
        raise JobError(f"{path}: '{where}.degree' must be at least 2, got {spec.degree}")
    if spec.degree > nmax and not spec.synthetic:
        raise JobError(f"{path}: '{where}.degree' {spec.degree} is above {spec.gravity}'s maximum degree {nmax}; "
                       f"set '{where}.synthetic = true' for a Kaula-rule extension (labelled synthetic)")
    return spec


def _file_degree(p: Path) -> int:
    with open(p, errors="replace") as fh:
        for line in fh:
            parts = line.split()
            if len(parts) >= 2 and parts[0] == "max_degree":
                return int(parts[1])
            if parts and parts[0] == "end_of_head":
                break
    return load_field(p.stem).degree


def load_grm_job(path=None, overrides: dict | None = None) -> GrmJob:
    """Read and check a GRM job file (default: the study's set-up, ``data/jobs/grm_study.toml``).

    ``overrides``: {"table.key": value} replacing the file's values before the checks (a shortened
    arc for a notebook: {"study.duration_days": 0.25, "truth.degree": 60})."""
    p = Path(path) if path is not None else DEFAULT_GRM
    raw = load_tables(p, SCHEMA, overrides)
    st = raw["study"]
    epoch = job_epoch(st["epoch"], "study.epoch", p)
    step = float(st.get("step", 4.0))
    days = float(st["duration_days"])
    duration = round(days * 86400.0 / step) * step
    repeat = float(st.get("repeat_s", min(32 * SIDEREAL_DAY, duration)))
    if not 0 < repeat <= duration:
        raise JobError(f"{p}: 'study.repeat_s' {repeat} must be within the arc (0, {duration:.0f}] s")
    order = int(st.get("order", 10))
    try:
        corrector = check_corrector(st.get("corrector", "pece"), order)
    except ValueError as exc:
        raise JobError(f"{p}: 'study.corrector': {exc}") from None
    sats = raw["satellites"]
    if len(sats) != 2:
        raise JobError(f"{p}: '[[satellites]]' must list the two satellites (lead, trailing)")
    sat_list = []
    for k, s in enumerate(sats):
        where = f"satellites[{k}]"
        rf = s["reference"]
        a = float(rf["a"])
        e = float(rf.get("e", 0.0))
        el = np.array([a, e, math.radians(rf["i_deg"]), math.radians(rf["raan_deg"]),
                       math.radians(rf.get("argp_deg", 0.0)), float(rf["mean_anomaly"]), float(rf.get("raan_rate", 0.0)),
                       float(rf.get("argp_rate", 0.0)), float(rf["mean_motion"]), 0.0])
        x0 = np.concatenate([number_list(s["r"], 3, f"{where}.r", p), number_list(s["v"], 3, f"{where}.v", p)])
        check_orbit(x0[:3], x0[3:], where, p)
        sat_list.append(GrmSatellite(checked_name(s["name"], f"{where}.name", p), x0, el))
    nm = raw["nominal"]
    orders = nm.get("resonant_orders", [16, 17, 33, 49, 82])
    zonals = nm.get("zonals", [2, 3])
    arc_days = nm.get("arc_days", [4.0, 16.0])
    rec = raw.get("recovery", {})
    sst = raw.get("sst", {})
    job = GrmJob(
        path=p, raw=raw, name=checked_name(st.get("name", "grm-study"), "study.name", p), epoch=epoch, duration=duration,
        repeat=repeat, step=step, order=order, corrector=corrector,
        output_dir=Path(st.get("output_dir", "runs")), oem=bool(st.get("oem", True)),
        truth=_field_spec(raw["truth"], "truth", p), nominal=_field_spec(nm, "nominal", p), satellites=sat_list,
        resonant_orders=list(orders), zonals=list(zonals),
        observation_step=float(nm.get("observation_step", 64.0)), fit_step=float(nm.get("step", 8.0)),
        max_iterations=int(nm.get("max_iterations", 8)), arc_days=[float(v) for v in arc_days],
        compare_without_resonant=bool(nm.get("compare_without_resonant", True)),
        sst_noise=float(sst.get("noise_um_s", 1.0)) * 1e-6, sst_seed=int(sst.get("seed", 1)),
        recovery_degree=int(rec.get("degree", 36)), recovery_resonant=bool(rec.get("resonant", True)),
        recovery_observation_step=float(rec.get("observation_step", 16.0)), recovery_step=float(rec.get("step", 8.0)),
        recovery_state_sigma=float(rec.get("state_sigma_m", 100.0)), recovery_iterations=int(rec.get("iterations", 1)),
        recovery_arc_days=float(rec.get("arc_days", 1.0)), recovery_omission=float(rec.get("omission_um_s", 0.0)) * 1e-6,
        recovery_kaula=float(rec.get("kaula_factor", 0.0)))
    for key, v, base in (("nominal.observation_step", job.observation_step, job.fit_step),
                         ("recovery.observation_step", job.recovery_observation_step, job.recovery_step)):
        if not (v > 0 and abs(v / base - round(v / base)) < 1e-9 and abs(job.duration / v - round(job.duration / v)) < 1e-9):
            raise JobError(f"{p}: '{key}' {v:g} s must be a whole multiple of the integration step {base:g} s "
                           f"that divides the arc")
    for key, v in (("nominal.step", job.fit_step), ("recovery.step", job.recovery_step)):
        if not (v > 0 and abs(job.duration / v - round(job.duration / v)) < 1e-9 and v <= 30):
            raise JobError(f"{p}: '{key}' {v:g} s must divide the arc and be at most 30 s")
    arc = job.recovery_arc_days * 86400.0
    if not (arc > 0 and abs(arc / job.recovery_step - round(arc / job.recovery_step)) < 1e-9
            and arc >= 16 * RATE_SPAN):
        raise JobError(f"{p}: 'recovery.arc_days' {job.recovery_arc_days:g} must be a whole number of recovery "
                       f"steps and at least {16 * RATE_SPAN:g} s")
    return job
