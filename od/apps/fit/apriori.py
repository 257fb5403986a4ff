"""The a-priori state of a fit: from a CPF prediction, a TLE, or the job's explicit state."""
from __future__ import annotations

import numpy as np

from measurements.ilrs import read_cpf
from models.constants import OMEGA_ERA

from ..study.schema import JobError

__all__ = ["apriori_state"]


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
        w = np.array([0.0, 0.0, OMEGA_ERA])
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
