"""The ephemeris fit (the GRM nominal orbits): it fits its own model's ephemeris to the millimetre
and judges its own result: converged only when settled, on a state that is an orbit."""
import numpy as np

from conftest import grace_like_model
from models.elements import perigee_radius
from models.propagation import Propagator
from od.estimation.ephemeris_fit import MIN_PERIGEE, EphemerisFit, EphemerisProblem


def test_the_fit_recovers_the_state_of_its_own_ephemeris():
    model = grace_like_model(degree=8, burns=False, empirical=False, estimate=False)
    x_true = np.array([6.878e6, 0.0, 0.0, 0.0, 1.3e3, 7.5e3])
    truth = Propagator(model, rtol=1e-12, atol=1e-6).propagate(x_true, 3 * 3600.0)
    start = x_true + np.array([200.0, -100.0, 50.0, 0.1, -0.05, 0.02])
    sol = EphemerisFit(EphemerisProblem(model, start, truth, 3 * 3600.0, step=10.0, observation_step=60.0),
                       max_iterations=8).solve()
    assert sol.converged, sol.message
    assert np.linalg.norm(sol.values[:3] - x_true[:3]) < 0.01
    assert sol.iterations[-1]["rms_m"] < 0.01


def test_perigee_of_a_state():
    gm = 3.986004418e14
    r = 7.0e6
    circular = np.array([r, 0, 0, 0, np.sqrt(gm / r), 0])
    assert abs(perigee_radius(circular) - r) < 1.0
    assert perigee_radius(np.array([r, 0, 0, 0, 20e3, 0])) == 0.0                    # escapes
    falling = np.array([r, 0, 0, 0, 1e3, 0])
    assert perigee_radius(falling) < MIN_PERIGEE
