"""``od tle fit``: SGP4 mean elements fitted to an ephemeris file or to a simulate job's propagation.

The options are the job (``fit.ephemeris`` or ``fit.job``, the span, the sampling, B*); the study
folder ``runs/<object>-tle/`` holds ``tle.txt`` (the two-line elements with the object's name), the same
elements as CCSDS OMM in KVN (``elements.omm``) and XML (``elements.xml``) -- the only form for a
catalogue number above 339,999, which no TLE can hold -- and
``fit.json`` (the elements, the fit's RTN RMS, the mean semi-major axis, the iterations).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.files import atomic_write_text, write_json
from models.propagation import Propagator, SampledTrajectory
from models.omm import write_omm_kvn, write_omm_xml
from models.tle import TLEError

from .study import NUMBER, JobBase, JobError, Key, Option, StageSpec, Study, Table, checked_name
from .study.ephemeris_files import read_ephemeris_table, read_oem
from .study.schema import check_tables

__all__ = ["STUDY", "TleJob", "load_tle_job"]

SCHEMA = {"fit": Table({"ephemeris": Key(str), "job": Key(str), "satellite": Key(str),
                        "start": Key(NUMBER, minimum=0.0, unit="s"), "orbits": Key(NUMBER, above=0.0, maximum=1000.0),
                        "step": Key(NUMBER, above=0.0, maximum=86400.0, unit="s"),
                        "bstar": Key(NUMBER, minimum=-1.0, maximum=1.0, unit="1/earth radii"),
                        "satnum": Key(int, minimum=0, maximum=999_999_999), "output_dir": Key(str)}, required=True)}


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


def _trajectory(job: TleJob, notes: list):
    """(trajectory, epoch, object name) of the job's source; what could not be checked in the file is
    appended to ``notes``."""
    p = job.source
    if not job.from_job:
        if p.suffix.lower() == ".oem":
            epochs, states, meta = read_oem(p)
            epoch = epochs[0]
            t = epochs - epoch
            name = meta.get("OBJECT_NAME", p.stem)
        else:
            table = read_ephemeris_table(p)
            epoch, t, states, name = table["epoch"], table["t"], table["states"], table["name"]
            notes.extend(table["notes"])
        return SampledTrajectory(np.asarray(t, float), states), epoch, name
    from .simulate import load_simulate_job
    sim = load_simulate_job(p)
    sats = [s for s in sim.satellites if job.satellite in (None, s.name)]
    if not sats:
        raise JobError(f"{p}: no satellite {job.satellite!r} (the job has {', '.join(s.name for s in sim.satellites)})")
    sat = sats[0]
    return Propagator(sim.force_model(sat)).propagate(sat.x0, sim.duration), sim.epoch, sat.name


BSTAR_TO_BALLISTIC = 12.741621        # Cd A / m [m^2/kg] per unit of B* [1/earth radii] (2 / rho0, rho0 = 0.15696615)
MAX_BALLISTIC = 0.13                   # m^2/kg: above what a satellite's Cd A / m reaches (B* 0.01)


def bstar_warning(bstar: float) -> str | None:
    """A warning when B* implies a ballistic coefficient no satellite has (B* then absorbs other forces,
    or the orbit is too high for drag to determine it); None when it is plausible."""
    b = abs(bstar) * BSTAR_TO_BALLISTIC
    if b <= MAX_BALLISTIC:
        return None
    return (f"B* = {bstar:.4g} 1/earth radii means Cd A/m = {b:.2f} m^2/kg, above any satellite's "
            f"({MAX_BALLISTIC} m^2/kg): B* is absorbing other forces, or drag is too weak to determine it; "
            "fix it with --bstar (e.g. 0 for a high orbit)")


def _fit_stage(job: TleJob, ctx) -> dict:
    from od.estimation.tlefit import fit_trajectory
    notes = []
    traj, epoch, name = _trajectory(job, notes)
    fit = fit_trajectory(traj, epoch, start=job.start, orbits=job.orbits, step=job.step,
                         fit_bstar=job.bstar is None, bstar=job.bstar or 0.0, satnum=job.satnum, name=name)
    warn = bstar_warning(fit.tle.bstar)
    if warn:
        notes.append(warn)
    note = f"od tle fit: SGP4 elements fitted to {job.source.name}"
    write_omm_kvn(ctx.path / "elements.omm", fit.tle, comments=[note])
    write_omm_xml(ctx.path / "elements.xml", fit.tle, comments=[note])
    try:
        lines = list(fit.tle.lines())
    except TLEError as exc:              # a catalogue number past Alpha-5 (339999): the OMM holds it
        lines = []
        ctx.progress.say(f"od tle fit: no tle.txt ({exc}); the elements are in elements.omm and elements.xml")
    if lines:
        atomic_write_text(ctx.path / "tle.txt", f"{name}\n" + "\n".join(lines) + "\n")
    out = {"object": name, "tle": lines, "omm": ["elements.omm", "elements.xml"], "warnings": notes, "converged": fit.converged, "message": fit.message,
           "rms_rtn_m": fit.rms_rtn_m.tolist(), "rms_position_m": fit.rms_position_m, "mean_sma_m": fit.mean_sma_m,
           "mean_sma_sigma_m": fit.mean_sma_sigma_m, "iterations": fit.iterations, "wall_s": fit.wall_s,
           "summary": fit.summary()}
    write_json(ctx.path / "fit.json", out)
    return out


def _summary(job, folder) -> int:
    r = folder.results("fit")
    for n in r.get("warnings", []):
        print(f"od tle fit: warning: {n}")
    print(r["summary"])
    print(f"wrote {folder.path}/")
    return 0 if r["converged"] else 1


STUDY = Study("tle", "two-line elements: SGP4 mean elements fitted to an ephemeris", load_tle_job,
              (StageSpec("fit", _fit_stage),), summary=_summary, tasks=False, subcommand="fit", positional_job=False,
              inputs=lambda job: [job.source],
              options=(Option(("--ephemeris",), "fit.ephemeris", "ephemeris file: CSV (the toolkit's, or a foreign one with "
                                                                  "utc and x_m.. or x_km.. columns) or CCSDS OEM "
                                                                  "(GCRF/EME2000, UTC)"),
                       Option(("--job",), "fit.job", "simulate job (TOML): propagate its satellite and fit"),
                       Option(("--satellite",), "fit.satellite", "satellite name in the job (default: the first)"),
                       Option(("--start",), "fit.start", "fit start, seconds past the ephemeris/job epoch", float),
                       Option(("--orbits",), "fit.orbits", "fit span in revolutions (default 6, as in the GRACE paper)",
                              float),
                       Option(("--step",), "fit.step", "sampling [s] (default 600)", float),
                       Option(("--bstar",), "fit.bstar", "fix B* at this value instead of fitting it", float),
                       Option(("--satnum",), "fit.satnum", "catalogue number (default 99999; above 339999 only the OMM holds it)", int)))
