"""The simulate job: a scenario (epoch, span, sampling), the Earth rotation, the force model, the
integrator, the satellites (initial states, spacecraft, burns) and the tracking to simulate.

>>> job = load_simulate_job()
>>> [s.name for s in job.satellites], job.duration
(['GRACE-A', 'GRACE-B'], 86400.0)
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from models.files import DATA_DIR
from models.propagation import Propagator
from models.time import Epoch
from measurements.simulator import TRACKING_KEYS

from ..study.forces import FORCE_KEYS, FRAMES_KEYS, SATELLITE_KEYS, SatelliteSpec, build_force_model, satellite_spec
from ..study.schema import NUMBER, JobBase, JobError, Key, Table, checked_name, job_epoch, load_tables

__all__ = ["DEFAULT_SIMULATE", "SCHEMA", "SimulateJob", "load_simulate_job"]

DEFAULT_SIMULATE = DATA_DIR / "jobs" / "default_simulate.toml"

INTEGRATOR_KEYS = {"method": Key(str, choices=("dop853", "rkf45", "abm")),
                   "rtol": Key(NUMBER, above=0.0, maximum=1e-2), "atol": Key(NUMBER, above=0.0, maximum=1e3, unit="m"),
                   "h_max": Key(NUMBER, above=0.0, unit="s"),
                   "step": Key(NUMBER, above=0.0, unit="s"), "order": Key(int, minimum=2, maximum=16),
                   "encke": Key(bool)}
SCHEMA = {
    "scenario": Table({"name": Key(str), "epoch": Key(str, required=True),
                       "duration": Key(NUMBER, above=0.0, maximum=400 * 86400.0, unit="s"),
                       "duration_h": Key(NUMBER, above=0.0, maximum=400 * 24.0, unit="h"),
                       "output_step": Key(NUMBER, above=0.0, maximum=86400.0, unit="s"), "output_dir": Key(str)},
                      required=True),
    "frames": Table(FRAMES_KEYS),
    "force_model": Table(FORCE_KEYS),
    "integrator": Table(INTEGRATOR_KEYS),
    "tracking": Table(TRACKING_KEYS),
    "satellites": Table(SATELLITE_KEYS, required=True, array=True, min_items=1),
}
#: at most this many ephemeris rows per satellite (a day at 10 s is 8,641)
MAX_ROWS = 5_000_000


@dataclass
class SimulateJob(JobBase):
    epoch: Epoch = None
    duration: float = 86400.0
    output_step: float = 10.0
    satellites: list = None

    def force_model(self, sat: SatelliteSpec):
        return build_force_model(self.raw.get("force_model", {}), epoch=self.epoch, satellite=sat,
                                 frames=self.raw.get("frames", {}), days=self.duration / 86400.0 + 1.0,
                                 path=self.path)

    def propagator(self, model) -> Propagator:
        return Propagator(model, **self.raw.get("integrator", {}))


def load_simulate_job(path=None, overrides=None) -> SimulateJob:
    """Read and check a simulate job (None: the embedded default); every problem names the key."""
    p = Path(path) if path is not None else DEFAULT_SIMULATE
    raw = load_tables(p, SCHEMA, overrides)
    scen = raw["scenario"]
    epoch = job_epoch(scen["epoch"], "scenario.epoch", p)
    if "duration" in scen and "duration_h" in scen:
        raise JobError(f"{p}: give scenario.duration (s) or scenario.duration_h, not both")
    duration = float(scen["duration"]) if "duration" in scen else float(scen.get("duration_h", 24.0)) * 3600.0
    step = float(scen.get("output_step", 10.0))
    if not step <= duration:
        raise JobError(f"{p}: 'scenario.output_step' must be within (0, duration], got {step:g} s")
    if duration / step > MAX_ROWS:
        raise JobError(f"{p}: 'scenario.output_step' {step:g} s over {duration:g} s gives more than {MAX_ROWS:,} "
                       "ephemeris rows per satellite")
    sats = [satellite_spec(s, f"satellites[{k}]", p, duration) for k, s in enumerate(raw["satellites"])]
    names = [s.name for s in sats]
    if len(set(names)) != len(names):
        raise JobError(f"{p}: satellite names must be unique: {names}")
    return SimulateJob(p, raw, checked_name(scen.get("name", p.stem), "scenario.name", p),
                       Path(scen.get("output_dir", "runs")), epoch, duration, step, sats)
