"""Measurement modifiers on the bare models: values against the combined models, partials against
central differences, parameter columns in the Problem's design matrix."""
import numpy as np
import pytest

from conftest import GM, grace_like_model
from measurements.geometry import slr_range
from measurements.gps import almanac_constellation
from measurements.registry import model_for
from measurements.simulator import simulate
from models.elements import kepler_to_cartesian
from models.propagation import Propagator
from od.estimation import Problem

T = 4 * 3600.0
X0 = kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)


@pytest.fixture(scope="module")
def case():
    model = grace_like_model(degree=10, burns=False, empirical=False, estimate=False)
    traj = Propagator(model).propagate(X0, T, variational=True)
    meas, _ = simulate({"S": traj}, model.rotation, {}, seed=3)
    return model, traj, meas


def test_troposphere_and_bias_modifiers_rebuild_the_slr_model(case):
    model, traj, meas = case
    pb = Problem(model, X0, meas, gps=almanac_constellation(model.rotation), slr_bias_sigma=0.1,
                 kinds=("slr_range",))
    m = pb.measurements
    st = m.other[0]
    pb.bias.by_station[st].value = 0.123
    rows = np.nonzero(m.other == st)[0]
    value, A = pb.predict(traj, rows)
    ref = slr_range(traj, pb.stations[st], model.rotation, m.t[rows], bias=0.123)
    assert np.allclose(value, ref["value"], rtol=0, atol=1e-9)
    col = pb.names.index(f"slr_bias[{st}]")
    assert np.all(A[:, col] == 1.0)
    others = [pb.names.index(n) for n in pb.names if n.startswith("slr_bias[") and n != f"slr_bias[{st}]"]
    assert np.all(A[:, others] == 0.0)


def test_antenna_offset_partials_against_central_differences(case):
    model, traj, meas = case
    gps = almanac_constellation(model.rotation)
    pb = Problem(model, X0, meas, gps=gps, kinds=("gps_code",), antenna_rtn=(0.1, 0.4, -0.2))
    rows = np.arange(40)
    mod = pb.antenna
    pred = model_for("gps_code").predict(pb, traj, pb.measurements.t[rows], rows)
    cols = mod.apply(pb, rows, pred, np.arange(rows.size))
    for (j, p, d), k in zip(cols, range(3)):
        h = 0.05
        v0 = p.value
        p.value = v0 + h
        up = model_for("gps_code").predict(pb, traj, pb.measurements.t[rows], rows).value
        p.value = v0 - h
        dn = model_for("gps_code").predict(pb, traj, pb.measurements.t[rows], rows).value
        p.value = v0
        assert np.allclose(d, (up - dn) / (2 * h), rtol=0, atol=1e-6), p.name


def test_phase_ambiguity_columns_are_one_per_arc(case):
    model, traj, meas = case
    pb = Problem(model, X0, meas, gps=almanac_constellation(model.rotation), kinds=("gps_code", "gps_phase"))
    m = pb.measurements
    rows = np.arange(min(400, len(m)))
    _, A = pb.predict(traj, rows)
    amb = [i for i, n in enumerate(pb.names) if n.startswith("amb[")]
    phase = m.kind[rows] == "gps_phase"
    assert np.all(A[np.ix_(~phase, amb)] == 0.0)
    assert np.all(A[np.ix_(phase, amb)].sum(axis=1) == 1.0)
    for i in np.nonzero(phase)[0][:20]:
        assert A[i, pb.names.index(f"amb[{int(m.arc[rows[i]])}]")] == 1.0
