"""The compiled fixed-step Adams PECE loop against the readable Python ABM, its Encke references and
rectification, its variational equations against finite differences, and the uniform-grid trajectory."""
import math

import numpy as np
import pytest

from models.forces import EarthGravity, ForceModel
from models.frames import ConstantRateRotation
from models.gravity import coefficient_codes, coefficient_partials_at, load_field
from models.propagation import Propagator, UniformTrajectory
from models.propagation.fixed_abm import run_abm
from models.propagation.references import precessing_ellipse
from models.propagation.kernel import CompiledForces
from models.time import Epoch

X0 = np.array([262.16184162, -150104.5682242, 6515224.696995, -4.81851974e-2, -7816.577574349, -179.5770526472])
REF = np.array([6523600.811305, 0.0, math.pi / 2, math.pi / 2, 0.0, 1.593311064614, 0.0, 0.0, 1.1963632130262e-3, 0.0])


@pytest.fixture(scope="module")
def grm_model():
    field = load_field("GGM05S", 30).with_constants(3.986004404e14, 6378137.0)
    return ForceModel([EarthGravity(field)], ConstantRateRotation(Epoch("1990-01-01T00:00:00"), 100.3399460))


def test_compiled_encke_matches_the_python_multistep_integrator(grm_model):
    """Same PECE scheme, same coefficients: the compiled loop and the readable Python ABM (fast=False) agree
    to the integrator's own round-off, and Encke costs no extra evaluation (2 per step after start-up)."""
    T = 1200.0
    ref = Propagator(grm_model, method="abm", step=4.0, order=10, encke=True, fast=False).propagate(X0, T)
    comp = Propagator(grm_model, method="abm", step=4.0, order=10, encke=True, reference=REF)
    tr = comp.propagate(X0, T)
    assert isinstance(tr, UniformTrajectory) and comp.stats["compiled"]
    t = np.arange(0.0, T + 1e-9, 4.0)
    assert np.abs(tr.state(t)[:, :3] - ref.state(t)[:, :3]).max() < 2e-6
    cowell = Propagator(grm_model, method="abm", step=4.0, order=10).propagate(X0, T)
    assert np.abs(cowell.state(t)[:, :3] - tr.state(t)[:, :3]).max() < 2e-6
    steps, startup = 300, 9
    assert comp.stats["evaluations"] == 1 + startup * 33 + 2 * (steps - startup) == cowell.evaluations


def test_rectification_keeps_the_multistep_history(grm_model):
    """Rectifying every 3 km changes the reference six times in 20 min, costs no evaluation and leaves the
    orbit as it was (the history is re-expressed against the new reference exactly)."""
    fast = CompiledForces(grm_model, 0.0, 1200.0)
    plain = run_abm(fast, X0, 0.0, 4.0, 300, 10, reference=REF)
    rect = run_abm(fast, X0, 0.0, 4.0, 300, 10, reference=REF, rectify_m=3000.0)
    assert rect.rectifications >= 3 and plain.rectifications == 0
    assert rect.evaluations == plain.evaluations
    assert np.abs(rect.x[:, :3] - plain.x[:, :3]).max() < 1e-6


def test_chunks_join_exactly(grm_model):
    fast = CompiledForces(grm_model, 0.0, 800.0)
    one = run_abm(fast, X0, 0.0, 4.0, 200, 10, reference=REF, chunk=1000)
    many = run_abm(fast, X0, 0.0, 4.0, 200, 10, reference=REF, chunk=7)
    assert np.array_equal(one.x, many.x) and np.array_equal(one.t, many.t)


def test_precessing_ellipse_derivatives():
    """Velocity and acceleration of the reference are the time derivatives of its position (central
    differences), with turning node and perigee and an eccentric orbit."""
    el = np.array([7.0e6, 0.05, 1.2, 0.3, 0.7, 0.4, 2e-6, -3e-6, 1.1e-3, 0.0])
    out = np.empty(9)
    op, om = np.empty(9), np.empty(9)
    for t in (0.0, 1234.5, 86400.0):
        precessing_ellipse(el, t, out)
        precessing_ellipse(el, t + 0.5, op)
        precessing_ellipse(el, t - 0.5, om)
        assert np.allclose((op[:3] - om[:3]) / 1.0, out[3:6], rtol=0, atol=2e-3)
        assert np.allclose((op[3:6] - om[3:6]) / 1.0, out[6:9], rtol=0, atol=2e-6)


def test_compiled_coefficient_partials_against_unit_fields():
    f = load_field("GGM05S", 90)
    co = [("C", 2, 0), ("C", 3, 0), ("S", 17, 16), ("C", 49, 49), ("S", 83, 82), ("C", 36, 1)]
    codes = coefficient_codes(co)
    out = np.empty((3, len(co)))
    for r in ([6523000.0, 1.0, 2.0], [100.0, 50.0, 6523000.0], [-3e6, 4e6, -4.2e6]):
        r = np.array(r)
        coefficient_partials_at(r[0], r[1], r[2], f.gm, f.radius, codes, out)
        ref = f.coefficient_partials(r, co)
        assert np.abs(out - ref).max() <= 1e-12 * np.abs(ref).max()


def test_variational_sensitivities_against_finite_differences(grm_model):
    field = grm_model.components[0].field
    co = [("C", 2, 0), ("S", 15, 14)]
    model = ForceModel([EarthGravity(field, estimate=co)], grm_model.rotation)
    params = model.components[0].parameters
    fast = CompiledForces(model, 0.0, 2000.0)
    run = run_abm(fast, X0, 0.0, 4.0, 500, 10, reference=REF, params=params, stride=25)
    for j, dp in enumerate((1e-9, 1e-9)):
        p = params[j]
        v = p.value
        pos = []
        for s in (1, -1):
            p.value = v + s * dp
            pos.append(run_abm(CompiledForces(model, 0.0, 2000.0), X0, 0.0, 4.0, 500, 10, reference=REF, stride=25).x[:, :3])
        p.value = v
        fd = (pos[0] - pos[1]) / (2 * dp)
        assert np.abs(run.X[:, :3, 6 + j] - fd).max() < 1e-6 * np.abs(fd).max()
    for i, d in ((1, 1.0), (4, 1e-3)):
        pos = []
        for s in (1, -1):
            x = X0.copy()
            x[i] += s * d
            pos.append(run_abm(fast, x, 0.0, 4.0, 500, 10, reference=REF, stride=25).x[:, :3])
        fd = (pos[0] - pos[1]) / (2 * d)
        assert np.abs(run.X[:, :3, i] - fd).max() < 1e-6 * np.abs(fd).max()


def test_uniform_trajectory_interpolates_to_micrometres(grm_model):
    """4 s nodes interpolated at the 2 s mid-points against a 2 s integration."""
    fast = CompiledForces(grm_model, 0.0, 2000.0)
    coarse = run_abm(fast, X0, 0.0, 4.0, 500, 10, reference=REF)
    fine = run_abm(fast, X0, 0.0, 2.0, 1000, 10, reference=REF)
    tr = UniformTrajectory(coarse.t, coarse.x, coarse.a)
    mid = fine.t[1::2]
    d = tr.state(mid) - fine.x[1::2]
    assert np.abs(d[:, :3]).max() < 1e-5 and np.abs(d[:, 3:]).max() < 1e-7
    with pytest.raises(ValueError, match="outside the trajectory span"):
        tr.state(-1.0)
    assert np.allclose(UniformTrajectory(coarse.t, coarse.x, coarse.a, margin=0.01).state(-0.001)[:3],
                       coarse.x[0, :3] - 0.001 * coarse.x[0, 3:], atol=1e-5)


def test_public_single_point_call_checks_its_input():
    f = load_field("GGM05S", 20)
    r = np.array([6878137.0, 1e3, 2e3])
    assert np.array_equal(f.acceleration(r), f.acceleration(r[None, :])[0])
    with pytest.raises(ValueError, match="non-finite"):
        f.acceleration(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="inside the Earth"):
        f.acceleration(np.array([1.0, 0.0, 0.0]))


def test_light_time_keeps_its_precision_late_in_a_long_arc():
    """At t = 2.4e6 s, t - tau rounds tau to 0.47 ns (3.6 um at 7.8 km/s); the trajectory takes the light
    time apart (state_before), so every one-way solution closes to round-off."""
    from measurements.geometry import one_way_ranges
    w, R = 1.196e-3, 6.5236e6
    t = 2.4e6 + np.arange(0, 400) * 4.0

    def orbit(phase):
        x = np.zeros((t.size, 6))
        a = np.zeros((t.size, 3))
        th = w * t + phase
        x[:, 0], x[:, 1] = R * np.cos(th), R * np.sin(th)
        x[:, 3], x[:, 4] = -R * w * np.sin(th), R * w * np.cos(th)
        a[:, 0], a[:, 1] = -R * w * w * np.cos(th), -R * w * w * np.sin(th)
        return UniformTrajectory(t, x, a)
    a, b = orbit(0.046), orbit(0.0)
    tr = t[5:-5]
    ra, rb, info = one_way_ranges(a, b, tr)
    res = np.abs(rb - 299792458.0 * info["tof_s"][1])
    assert res.max() < 1e-8
    tau = info["tof_s"][1]
    rounded = np.abs(a.state(tr - tau)[:, :3] - a.state_before(tr, tau)[:, :3]).max()
    assert 1e-7 < rounded < 1e-5                 # what t - tau alone would have cost


def test_pec_halves_the_evaluations_at_the_accuracy_of_pece(grm_model):
    """PEC (order 8): one evaluation a step after start-up; over 6 h at 4 s (30x30) it stays within 0.1 um
    of a 1 s order-12 run and of the study's order-10 PECE (measured 0.03 and 0.02 um; at 360x360 the 4 s
    step itself leaves 1.9 mm either way, benchmarks/bench_grm.py); the compiled PEC loop and the
    readable Python one agree; PEC above order 8 is refused (orders 9 and 10 diverge)."""
    T = 6 * 3600.0
    n = int(T / 4.0)
    fast = CompiledForces(grm_model, 0.0, T)
    pece = run_abm(fast, X0, 0.0, 4.0, n, 10, reference=REF)
    pec = run_abm(fast, X0, 0.0, 4.0, n, 8, reference=REF, corrector="pec")
    fine = run_abm(fast, X0, 0.0, 1.0, 4 * n, 12, reference=REF)
    assert pec.evaluations == 1 + 7 * 33 + (n - 7)
    assert pece.evaluations == 1 + 9 * 33 + 2 * (n - 9)
    d_pec = np.abs(pec.x[:, :3] - fine.x[::4, :3]).max()
    d_pece = np.abs(pece.x[:, :3] - fine.x[::4, :3]).max()
    assert d_pec < 1e-7 and d_pece < 1e-7 and np.abs(pec.x[:, :3] - pece.x[:, :3]).max() < 1e-7
    ref = Propagator(grm_model, method="abm", step=4.0, order=8, encke=True, fast=False, corrector="pec").propagate(X0, 1200.0)
    comp = Propagator(grm_model, method="abm", step=4.0, order=8, encke=True, reference=REF, corrector="pec")
    tr = comp.propagate(X0, 1200.0)
    t = np.arange(0.0, 1200.0 + 1e-9, 4.0)
    assert comp.stats["compiled"] and np.abs(tr.state(t)[:, :3] - ref.state(t)[:, :3]).max() < 2e-6
    for order, corrector in ((10, "pec"), (8, "pce")):
        with pytest.raises(ValueError, match="corrector"):
            Propagator(grm_model, method="abm", step=4.0, order=order, corrector=corrector).propagate(X0, 600.0)
