"""``od tle fit``: SGP4 mean elements fitted to an ephemeris file or to a simulate job's propagation.

The options are the job (``fit.ephemeris`` or ``fit.job``, the span, the sampling, B*); the study
folder ``runs/<object>-tle/`` holds ``tle.txt`` (the two-line elements with the object's name) and
``fit.json`` (the elements, the fit's RTN RMS, the mean semi-major axis, the iterations).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.files import atomic_write_text, write_json
from models.propagation import Propagator, SampledTrajectory
from models.time import Epoch

from .study import NUMBER, JobBase, JobError, Key, Option, StageSpec, Study, Table, checked_name
from .study.ephemeris_files import read_ephemeris_csv, read_oem
from .study.schema import check_tables

__all__ = ["STUDY", "TleJob", "load_tle_job"]

SCHEMA = {"fit": Table({"ephemeris": Key(str), "job": Key(str), "satellite": Key(str),
                        "start": Key(NUMBER, minimum=0.0, unit="s"), "orbits": Key(NUMBER, above=0.0, maximum=1000.0),
                        "step": Key(NUMBER, above=0.0, maximum=86400.0, unit="s"),
                        "bstar": Key(NUMBER, minimum=-1.0, maximum=1.0, unit="1/earth radii"),
                        "satnum": Key(int, minimum=0, maximum=99999), "output_dir": Key(str)}, required=True)}


@dataclass
class TleJob(JobBase):
    source: Path = None
    from_job: bool = False
    satellite: str | None = None
    start: float = 0.0
    orbits: float = 6.0
    step: float = 600.0
    bstar: float | None = None
    satnum: int = 99999


def load_tle_job(path=None, overrides=None) -> TleJob:
    raw = {"fit": {k.split(".", 1)[1]: v for k, v in (overrides or {}).items()}}
    check_tables(raw, SCHEMA, "od tle fit")
    ft = raw["fit"]
    if ("ephemeris" in ft) == ("job" in ft):
        raise JobError("od tle fit: give --ephemeris FILE or --job JOB, one of them")
    source = Path(ft.get("ephemeris") or ft["job"])
    if not source.exists():
        raise JobError(f"od tle fit: file not found: {source}")
    name = ft.get("satellite") or source.stem
    return TleJob(source, raw, checked_name(f"{name}-tle", "satellite", "od tle fit"), Path(ft.get("output_dir", "runs")),
                  source, "job" in ft, ft.get("satellite"), float(ft.get("start", 0.0)), float(ft.get("orbits", 6.0)),
                  float(ft.get("step", 600.0)), ft.get("bstar"), int(ft.get("satnum", 99999)))


def _trajectory(job: TleJob):
    """(trajectory, epoch, object name) of the job's source."""
    p = job.source
    if not job.from_job:
        if p.suffix.lower() == ".oem":
            epochs, states, meta = read_oem(p)
            epoch = epochs[0]
            t = epochs - epoch
            name = meta.get("OBJECT_NAME", p.stem)
        else:
            t, states = read_ephemeris_csv(p)
            with open(p) as fh:
                first = fh.readline()
            if "seconds past" not in first:
                raise JobError(f"{p}:1: the first line must name the epoch ('t_s = seconds past ... UTC')")
            epoch = Epoch(first.split("seconds past ")[1].split(" UTC")[0], "UTC")
            name = first.split("ephemeris of ")[1].split(",")[0] if first.startswith("# ephemeris of ") else p.stem
        return SampledTrajectory(np.asarray(t, float), states), epoch, name
    from .simulate import load_simulate_job
    sim = load_simulate_job(p)
    sats = [s for s in sim.satellites if job.satellite in (None, s.name)]
    if not sats:
        raise JobError(f"{p}: no satellite {job.satellite!r} (the job has {', '.join(s.name for s in sim.satellites)})")
    sat = sats[0]
    return Propagator(sim.force_model(sat)).propagate(sat.x0, sim.duration), sim.epoch, sat.name


def _fit_stage(job: TleJob, ctx) -> dict:
    from od.estimation.tlefit import fit_trajectory
    traj, epoch, name = _trajectory(job)
    fit = fit_trajectory(traj, epoch, start=job.start, orbits=job.orbits, step=job.step,
                         fit_bstar=job.bstar is None, bstar=job.bstar or 0.0, satnum=job.satnum, name=name)
    atomic_write_text(ctx.path / "tle.txt", f"{name}\n" + "\n".join(fit.tle.lines()) + "\n")
    out = {"object": name, "tle": fit.tle.lines(), "converged": fit.converged, "message": fit.message,
           "rms_rtn_m": fit.rms_rtn_m.tolist(), "rms_position_m": fit.rms_position_m, "mean_sma_m": fit.mean_sma_m,
           "mean_sma_sigma_m": fit.mean_sma_sigma_m, "iterations": fit.iterations, "wall_s": fit.wall_s,
           "summary": fit.summary()}
    write_json(ctx.path / "fit.json", out)
    return out


def _summary(job, folder) -> int:
    r = folder.results("fit")
    print(r["summary"])
    print(f"wrote {folder.path}/")
    return 0 if r["converged"] else 1


STUDY = Study("tle", "two-line elements: SGP4 mean elements fitted to an ephemeris", load_tle_job,
              (StageSpec("fit", _fit_stage),), summary=_summary, tasks=False, subcommand="fit", positional_job=False,
              inputs=lambda job: [job.source],
              options=(Option(("--ephemeris",), "fit.ephemeris", "ephemeris file: odkit CSV (GCRF, SI) or CCSDS OEM "
                                                                  "(GCRF/EME2000, UTC)"),
                       Option(("--job",), "fit.job", "simulate job (TOML): propagate its satellite and fit"),
                       Option(("--satellite",), "fit.satellite", "satellite name in the job (default: the first)"),
                       Option(("--start",), "fit.start", "fit start, seconds past the ephemeris/job epoch", float),
                       Option(("--orbits",), "fit.orbits", "fit span in revolutions (default 6, as in the GRACE paper)",
                              float),
                       Option(("--step",), "fit.step", "sampling [s] (default 600)", float),
                       Option(("--bstar",), "fit.bstar", "fix B* at this value instead of fitting it", float),
                       Option(("--satnum",), "fit.satnum", "catalogue number (default 99999)", int)))
