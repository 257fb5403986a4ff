"""GRM study reproduction (Antreasian 1988, sec. 2.5 and 3.5): integrated one-way Doppler SST.

Initial conditions: Table 2.1; constants: Table 2.4 (GM 3.986004404e14, a_e 6378137 m, GHA
100.3399460 deg + 7.2921158553066e-5 rad/s), static field only.  OSU86F is not available: GGM05S
to degree 180 stands in (the data/jobs/grm_true_orbits.toml job).  One day at h = 4 s.
"""
import numpy as np
import pytest

from measurements.geometry import integrated_doppler, isl_instantaneous
from models.files import DATA_DIR
from models.propagation import Propagator
from od.apps.simulate import load_simulate_job as load_job


@pytest.fixture(scope="module")
def grm_day():
    job = load_job(DATA_DIR / "jobs" / "grm_true_orbits.toml")
    trajs = [Propagator(job.force_model(s)).propagate(s.x0, 86400.0) for s in job.satellites]
    t = np.arange(8.0, 86400.0 + 1e-9, 4.0)
    return trajs, t, integrated_doppler(trajs[0], trajs[1], t, 4.0), isl_instantaneous(trajs[0], trajs[1], t)


def test_one_way_doppler_minus_instantaneous_within_the_study_band(grm_day):
    _, _, od, inst = grm_day
    d = od["rate"] - inst["range_rate"]
    assert d.max() < 2.5e-3 and d.min() > -3.5e-3          # study: +2.5 to -3.5 mm/s
    assert d.max() > 1.5e-3 and d.min() < -2.0e-3          # and of the study's size, not trivially small


def test_the_two_one_way_measurements_differ_by_about_100_um_s(grm_day):
    _, _, od, _ = grm_day
    ab = od["rate_A"] - od["rate_B"]
    assert np.abs(ab).max() < 110e-6 and np.abs(ab).max() > 40e-6


def test_every_light_time_solution_converged(grm_day):
    _, t, od, inst = grm_day
    assert od["iterations"] <= 5 and od["residual_m"] < 1e-6
    assert np.all(np.isfinite(od["rate"])) and od["rate"].size == t.size
    assert 0.7 < np.abs(inst["range_rate"]).max() < 0.9           # +-0.8 m/s at the start (Fig. 3.4)
    tof = od["tof_A"]
    assert np.ptp(tof) < 5e-6 and abs(np.mean(tof) - 1e-3) < 3e-6   # ~1 ms with ~microsecond variations
