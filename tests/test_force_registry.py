"""Parity tests over the force registry: every compiled force component, through the examples its
class gives (:meth:`models.forces.CompiledComponent.examples`), is checked

* in the compiled kernel against its Python path (acceleration and partials),
* as a compiled term against the same source run by the interpreter (``py_func``),
* in its partials against central differences of its acceleration,

so a new force registered with the kernel gets these tests without writing them."""
import numpy as np
import pytest

from conftest import EPOCH
from models.ephemeris import make_ephemeris
from models.forces import CompiledComponent, ForceModel, Spacecraft, registry
from models.frames import IAU2006Rotation
from models.propagation import CompiledForces

R = np.array([6867000.0, 1000.0, -20000.0])   # 489 km: between Harris-Priester table nodes
V = np.array([10.0, -5.0, 7612.0])
TIMES = (50.0, 250.0, 450.0)                    # the examples act over 0-600 s, burns over 100-400 s
#: (t, r, v) points: the times at R and on the opposite side of the Earth (one of them in sunlight)
POINTS = [(t, s * R, s * V) for t in TIMES for s in (1.0, -1.0)]


def _component_classes():
    out, todo = [], list(CompiledComponent.__subclasses__())
    while todo:
        cls = todo.pop()
        todo += cls.__subclasses__()
        if cls.__module__.startswith("models.forces."):
            out.append(cls)
    return sorted(out, key=lambda c: c.__name__)


CLASSES = _component_classes()


def _spacecraft():
    return Spacecraft(450.0, 1.0, 1.2)


CASES = [(cls, i) for cls in CLASSES for i in range(len(cls.examples(_spacecraft())))]
IDS = [f"{cls.__name__}-{i}" for cls, i in CASES]


#: compiled in different contexts, the same arithmetic differs in the last bits; the Sun's direct and
#: indirect terms cancel to 1e-4 at a low orbit (1.5e-12 seen), the tidal gradient's terms to 1e-6
ACC_REL, PARTIAL_REL = 1e-11, 1e-9


def _close(x, y, rel):
    """Equal to ``rel`` of the largest element (the same arithmetic compiled in different contexts
    differs in the last bits, so the small elements of a matrix are compared against its large ones)."""
    return x.size == 0 or np.abs(x - y).max() <= rel * np.abs(x).max() + 1e-30


def _model(cls, i):
    sc = _spacecraft()
    comp = cls.examples(sc)[i]
    return ForceModel([comp], IAU2006Rotation(EPOCH), make_ephemeris("de421", EPOCH), sc), comp


def test_every_registered_kind_has_component_classes_and_examples():
    kinds = {cls.kind for cls in CLASSES}
    assert kinds == set(registry.KINDS.values())
    for cls in CLASSES:
        assert cls.examples(_spacecraft()), cls.__name__


@pytest.mark.parametrize("cls,i", CASES, ids=IDS)
def test_kernel_matches_the_python_path(cls, i):
    model, comp = _model(cls, i)
    fast = CompiledForces(model, 0.0, 600.0)
    acting = 0
    for t, r, v in POINTS:
        a1, a2 = model.acceleration(t, r, v), fast.acceleration(t, r, v)
        acting += bool(np.abs(a1).max() > 0)
        assert _close(a1, a2, ACC_REL), (comp.name, t, a1, a2)
        for x, y in zip(model.partials(t, r, v), fast.partials(t, r, v)):
            assert x.shape == y.shape
            assert _close(x, y, PARTIAL_REL), (comp.name, t)
    assert acting >= 2, f"{comp.name}: the example acts at {acting} of the points"


TERM_CASES = [(cls, i) for cls, i in CASES if cls.term is not None]


@pytest.mark.parametrize("cls,i", TERM_CASES, ids=[f"{c.__name__}-{i}" for c, i in TERM_CASES])
def test_compiled_term_matches_its_interpreted_version(cls, i):
    model, comp = _model(cls, i)
    t, r, v = max(POINTS, key=lambda p: np.abs(model.acceleration(*p)).max())      # where it acts most
    env = model.environment(t, r, v)
    kind, par, tab = comp.record()
    sun = env.sun if comp.uses_sun else np.zeros(3)
    moon = env.moon if comp.uses_moon else np.zeros(3)
    outs = []
    for fn in (comp.term, comp.term.py_func):
        a, Ar, Av = np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3))
        dp = np.zeros((3, len(comp.parameters)))
        fn(t, t, r, v, env.rot, sun, moon, env.mass, model.rotation.omega, par, tab, True, a, Ar, Av, dp)
        outs.append((a, Ar, Av, dp))
    assert np.abs(outs[0][0]).max() > 0
    for x, y in zip(*outs):
        assert _close(x, y, ACC_REL if x.ndim == 1 else PARTIAL_REL)


def _numeric(model, comp, t, r0, v0):
    env = model.environment(t, r0, v0)

    def acc(r=r0, v=v0):
        return comp.acceleration(model.environment(t, r, v))
    dr, dv = np.empty((3, 3)), np.empty((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        dr[:, k] = (acc(r=r0 + e) - acc(r=r0 - e)) / 2
        e[k] = 1e-3
        dv[:, k] = (acc(v=v0 + e) - acc(v=v0 - e)) / 2e-3
    dp = np.empty((3, len(comp.parameters)))
    for k, p in enumerate(comp.parameters):
        v0 = p.value
        h = 1e-4 if p.name.startswith("gravity.") else 1e-4 * max(abs(v0), 100 * p.scale)
        p.value = v0 + h
        ap = acc()
        p.value = v0 - h
        am = acc()
        p.value = v0
        dp[:, k] = (ap - am) / (2 * h)
    return env, dr, dv, dp


@pytest.mark.parametrize("cls,i", CASES, ids=IDS)
def test_partials_against_central_differences(cls, i):
    model, comp = _model(cls, i)
    for t, r, v in POINTS:
        env, ndr, ndv, ndp = _numeric(model, comp, t, r, v)
        a, dr, dv, dp = comp.partials(env)
        assert np.allclose(a, comp.acceleration(env), rtol=1e-14, atol=0)
        assert np.abs(dr - ndr).max() <= 1e-5 * max(np.abs(ndr).max(), 1e-18) + 1e-16, (comp.name, t, dr, ndr)
        assert np.abs(dv - ndv).max() <= 1e-5 * max(np.abs(ndv).max(), 1e-18) + 1e-16, (comp.name, t, dv, ndv)
        if dp.size:
            scale = np.maximum(np.abs(ndp).max(axis=0), 1e-30)
            assert np.all(np.abs(dp - ndp).max(axis=0) <= 1e-6 * scale + 1e-20), (comp.name, t, dp, ndp)
