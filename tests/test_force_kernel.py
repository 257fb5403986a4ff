"""The compiled kernel against the components' Python path at random parameter values and at the edges,
and parameter observation (each term against its interpreted version: ``test_force_registry``)."""
import numpy as np
import pytest

from conftest import EPOCH, grace_like_model
from models.atmosphere import HarrisPriester
from models.forces import (Drag, FiniteBurn, ForceModel, PointMass, SolarRadiationPressure,
                           Spacecraft, ThirdBody, shadow_function)
from models.frames import IAU2006Rotation
from models.ephemeris import make_ephemeris
from models.propagation import CompiledForces

R = np.array([6867000.0, 1000.0, -20000.0])
V = np.array([10.0, -5.0, 7612.0])
TIMES = [0.0, 1030.0, 2050.0, 4500.0, 5010.0]


def _compare(model, t, r=R, v=V, tol=1e-9):
    fast = CompiledForces(model, 0.0, 86400.0)
    a1, a2 = model.acceleration(t, r, v), fast.acceleration(t, r, v)
    assert np.abs(a1 - a2).max() <= 1e-14 * np.abs(a1).max()
    for x, y in zip(model.partials(t, r, v), fast.partials(t, r, v)):
        assert x.shape == y.shape
        assert np.abs(x - y).max() <= tol * np.abs(x).max() + 1e-20
    return fast


@pytest.mark.parametrize("seed", range(4))
def test_kernel_matches_components_at_random_parameter_values(seed):
    rng = np.random.default_rng(seed)
    model = grace_like_model(degree=30)
    for p in model.parameters():
        if p.name == "drag.Cd":
            p.value = rng.uniform(0.0, 4.0)
        elif p.name == "srp.Cr":
            p.value = rng.uniform(0.0, 2.0)
        elif p.name.startswith("emp["):
            p.value = rng.normal(0.0, 3e-8)
        elif p.name.endswith(".F"):
            p.value = rng.uniform(0.0, 0.2)
        elif ".dv" in p.name:
            p.value = rng.normal(0.0, 0.01)
    for t in TIMES + [rng.uniform(0, 6000)]:
        _compare(model, t)


def _edge_model(cd=2.3, cr=1.3, thrust=0.08, dv=(0.0, 0.01, 0.0)):
    rot = IAU2006Rotation(EPOCH)
    eph = make_ephemeris("de421", EPOCH)
    sc = Spacecraft(450.0, 1.0, 1.2)
    comps = [PointMass(3.986004415e14), ThirdBody("sun"), Drag(HarrisPriester(), sc, cd, estimate_cd=True),
             SolarRadiationPressure(sc, cr, estimate_cr=True),
             FiniteBurn(1000, 1064.3, spacecraft=sc, mode="thrust", thrust=thrust, isp=40.0, estimated=True, name="b1"),
             FiniteBurn(2000, 2100, mode="dv", dv=dv, estimated=True, name="b2")]
    return ForceModel(comps, rot, eph, sc)


def _close(x, y, rel=1e-5):
    return np.abs(x - y).max() <= rel * np.linalg.norm(y)


def _central(model, name, t, h, r=R):
    """Central difference, one-sided at a bound (a parameter holds its value inside its bounds)."""
    p = next(q for q in model.parameters() if q.name == name)
    v0 = p.value
    lo = v0 - h if v0 - h >= p.minimum else v0
    p.value = v0 + h
    ap = model.acceleration(t, r, V)
    p.value = lo
    am = model.acceleration(t, r, V)
    p.value = v0
    return (ap - am) / (v0 + h - lo)


def test_drag_partial_at_cd_zero_is_the_drag_per_unit_cd():
    model = _edge_model(cd=0.0)
    fast = _compare(model, 50.0)
    names = [p.name for p in model.estimated_parameters()]
    col = names.index("drag.Cd")
    expected = _central(model, "drag.Cd", 50.0, 0.1)          # linear in Cd: a large step is exact
    for Ap in (model.partials(50.0, R, V)[3], fast.partials(50.0, R, V)[3]):
        assert np.linalg.norm(Ap[:, col]) > 1e-8          # not zero: the batch stays regular at Cd = 0
        assert _close(Ap[:, col], expected)


def test_srp_partial_at_cr_zero():
    model = _edge_model(cr=0.0)
    sun = model.ephemeris.sun(50.0)
    r = 6.9e6 * sun / np.linalg.norm(sun)                    # sunlit
    fast = _compare(model, 50.0, r=r)
    col = [p.name for p in model.estimated_parameters()].index("srp.Cr")
    expected = _central(model, "srp.Cr", 50.0, 0.1, r=r)
    assert np.linalg.norm(expected) > 1e-8
    for Ap in (model.partials(50.0, r, V)[3], fast.partials(50.0, r, V)[3]):
        assert _close(Ap[:, col], expected)


def test_zero_thrust_and_zero_dv_burns_still_have_their_partials():
    model = _edge_model(thrust=0.0, dv=(0.0, 0.0, 0.0))
    names = [p.name for p in model.estimated_parameters()]
    for t, name, h in ((1030.0, "b1.F", 1e-3), (2050.0, "b2.dv1", 1e-4)):
        fast = _compare(model, t)
        expected = _central(model, name, t, h)
        assert np.linalg.norm(expected) > 1e-7
        for Ap in (model.partials(t, R, V)[3], fast.partials(t, R, V)[3]):
            assert _close(Ap[:, names.index(name)], expected)


def test_zero_length_burn_is_refused():
    with pytest.raises(ValueError, match="must be after start"):
        FiniteBurn(1000.0, 1000.0, mode="dv", dv=(0, 0.01, 0))


def test_shadow_inside_and_at_the_boundary():
    model = _edge_model()
    sun = model.ephemeris.sun(50.0)
    u = sun / np.linalg.norm(sun)
    perp = np.cross(u, [0, 0, 1.0])
    perp /= np.linalg.norm(perp)
    # umbra: behind the Earth
    r_umbra = -6.9e6 * u
    env = model.environment(50.0, r_umbra, V)
    srp_comp = model.component(SolarRadiationPressure)
    assert np.all(srp_comp.acceleration(env) == 0.0)
    _compare(model, 50.0, r=r_umbra)
    # the penumbra boundary, located by bisection on the shadow function
    lo, hi = np.radians(90.0), np.radians(120.0)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        nu = shadow_function(6.9e6 * (np.cos(mid) * u + np.sin(mid) * perp), sun)
        lo, hi = (mid, hi) if nu == 1.0 else (lo, mid)
    for ang in (lo, hi, 0.5 * (lo + hi) + 1e-4):
        _compare(model, 50.0, r=6.9e6 * (np.cos(ang) * u + np.sin(ang) * perp))


def test_kernel_hears_parameter_changes():
    model = _edge_model()
    fast = CompiledForces(model, 0.0, 86400.0)
    a0 = fast.acceleration(50.0, R, V)
    cd = next(p for p in model.parameters() if p.name == "drag.Cd")
    cd.value = 4.6
    a1 = fast.acceleration(50.0, R, V)
    assert np.allclose(a1, model.acceleration(50.0, R, V), rtol=1e-14, atol=0)
    assert np.abs(a1 - a0).max() > 1e-9
