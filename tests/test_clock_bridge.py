"""The GPS satellite clocks between their records: the Brownian bridge the fit estimates at knots
(:class:`measurements.modifiers.SatelliteClockBridge`) and the error it leaves between them
(:meth:`measurements.gps.SP3Constellation.clock_sigma`), held to simulated random-walk clocks."""
import numpy as np

from measurements.container import Measurements
from measurements.gps import SP3Constellation
from measurements.modifiers import SatelliteClockBridge
from models.time import Epoch

DT, STEPS, PATHS = 900.0, 90, 20000         # one 15-minute interval in 10 s steps


def _bridges(rng):
    """Random walks over one interval minus the line between its ends: Brownian bridges (PATHS, STEPS+1)."""
    w = np.concatenate([np.zeros((PATHS, 1)), np.cumsum(rng.normal(0.0, 1.0, (PATHS, STEPS)), axis=1)], axis=1)
    f = np.linspace(0.0, 1.0, STEPS + 1)
    return w - f * w[:, -1:], f, float(STEPS)          # q: the increment variance of the whole interval


def _constellation(q_s2):
    """One satellite with clock records every 15 minutes whose second differences give q."""
    rng = np.random.default_rng(5)
    n = 4000
    clock = np.cumsum(rng.normal(0.0, np.sqrt(q_s2), n))
    ts = np.arange(n) * DT
    return SP3Constellation(Epoch("2010-07-27T00:00:00", "GPS"), ts, {"G01": np.zeros((n, 3))}, None,
                            clocks={"G01": clock})


def test_clock_variance_from_the_records():
    q = (2e-10) ** 2
    sp3 = _constellation(q)
    assert abs(sp3.clock_increment_variance()[0] / q - 1.0) < 0.1


def test_knot_covariance_is_the_bridge():
    """The knot values b = L z with z of unit variance have the simulated bridges' covariance."""
    b, f, q = _bridges(np.random.default_rng(1))
    t = np.arange(2) * DT
    m = Measurements(Epoch("2010-07-27T00:00:00", "GPS"), np.array([450.0]), ["gps_phase"], np.zeros(1),
                     np.ones(1), ["S"], ["G01"], [0])
    for knots in (1, 2, 4):
        mod = SatelliteClockBridge(m, t, {"G01": q}, knots=knots)
        k = np.rint(np.arange(1, knots + 1) / (knots + 1) * STEPS).astype(int)
        want = np.cov(b[:, k], rowvar=False).reshape(knots, knots)
        got = q * mod._L @ mod._L.T
        assert np.allclose(got, want, rtol=0.05, atol=0.03 * q)
        assert len(mod.parameters) == knots and all(p.sigma == 1.0 for p in mod.parameters)


def test_error_left_between_knots():
    """clock_sigma(knots=n) is the spread of the bridges about their piecewise-linear interpolation
    through n knots (zero at the records and at the knots); n = 0 is the whole interpolation error."""
    b, f, q = _bridges(np.random.default_rng(2))
    sp3 = _constellation(1.0)
    sp3.C = np.cumsum(np.ones((1, 4000)), axis=1)          # any clocks; q is given below
    sp3.clock_increment_variance = lambda: np.array([q])
    for knots in (0, 2, 5):
        kf = np.linspace(0.0, 1.0, knots + 2)
        kk = np.rint(kf * STEPS).astype(int)
        line = np.stack([np.interp(f, kf, row[kk]) for row in b[:2000]])
        spread = np.std(b[:2000] - line, axis=0)
        model = sp3.clock_sigma(np.zeros(f.size, int), f * DT, knots)
        inner = spread > 0.2 * spread.max()
        assert np.allclose(model[inner], spread[inner], rtol=0.08)
        assert np.all(model[kk] < 1e-9)


def test_bridge_values_and_partials():
    """The modifier's value at a row is linear in its parameters with the partials it returns, zero at
    the records, and only the rows of its interval and satellite see a parameter."""
    t = np.array([0.0, 150.0, 300.0, 450.0, 900.0, 1000.0, 450.0])
    m = Measurements(Epoch("2010-07-27T00:00:00", "GPS"), t, ["gps_phase"] * 6 + ["gps_code"],
                     np.zeros(7), np.ones(7), ["S"] * 7, ["G01"] * 6 + ["G02"], list(range(7)))
    mod = SatelliteClockBridge(m, np.arange(3) * DT, {"G01": 4.0, "G02": 1.0}, knots=2)
    assert [p.name for p in mod.parameters][:2] == ["clk[G01@0.0]", "clk[G01@0.1]"]
    rng = np.random.default_rng(3)
    z = rng.normal(size=len(mod.parameters))
    for p, v in zip(mod.parameters, z):
        p.value = v

    class Ctx:
        measurements = m

    class Pred:
        value = np.zeros(7)

    rows = np.arange(7)
    cols = mod.apply(Ctx, rows, Pred, rows)
    v = mod.values(Ctx, rows)
    assert np.allclose(Pred.value, v)
    assert abs(v[0]) < 1e-12 and abs(v[4]) < 1e-12          # at the records
    lin = np.zeros(7)
    for j, p, d in cols:
        lin[j] += d * p.value
    assert np.allclose(lin, v)
    touched = {p.name for j, p, d in cols if np.any((np.asarray(j) == 6) & (d != 0))}
    assert touched and all(n.startswith("clk[G02@0.") for n in touched)
