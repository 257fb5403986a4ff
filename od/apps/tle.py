"""``od tle fit``: SGP4 mean elements fitted to an ephemeris file or to a job's propagation."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from models.propagation import Propagator, SampledTrajectory
from models.time import Epoch
from od.estimation.tlefit import FitError, fit_trajectory

from .jobs import load_job
from .output import read_ephemeris_csv, read_oem

__all__ = ["main"]


def main(args) -> int:
    """`od tle fit`: print the TLE and the fit statistics."""
    if args.ephemeris:
        p = Path(args.ephemeris)
        if p.suffix.lower() == ".oem":
            epochs, states, _meta = read_oem(p)
            epoch = epochs[0]
            t = epochs - epoch
        else:
            t, states = read_ephemeris_csv(p)
            with open(p) as fh:
                first = fh.readline()
            if "seconds past" not in first:
                raise ValueError(f"{p}: first line must name the epoch ('t_s = seconds past ... UTC')")
            epoch = Epoch(first.split("seconds past ")[1].split(" UTC")[0], "UTC")
        traj = SampledTrajectory(np.asarray(t, float), states)
        name = p.stem
    else:
        job = load_job(args.job)
        sats = [s for s in job.satellites if args.satellite in (None, s.name)]
        if not sats:
            raise ValueError(f"no satellite {args.satellite!r} in {args.job}")
        sat = sats[0]
        traj = Propagator(job.force_model(sat)).propagate(sat.x0, job.duration)
        epoch, name = job.epoch, sat.name
    kw = {"fit_bstar": args.bstar is None, "bstar": args.bstar or 0.0, "satnum": args.satnum, "name": name}
    try:
        fit = fit_trajectory(traj, epoch, start=args.start, orbits=args.orbits, step=args.step, **kw)
    except FitError as exc:
        print(f"od tle fit: {exc}")
        if exc.result is not None:
            print(exc.result.summary())
        return 3
    print(fit.summary())
    return 0
