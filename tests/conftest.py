import os

import numpy as np
import pytest
from hypothesis import settings

# CI runs the property-based tests on a fixed sequence of cases (reproducible, never flaky); a local run
# explores new random cases each time (and remembers failures in .hypothesis/).
settings.register_profile("ci", derandomize=True, database=None)
if os.environ.get("CI"):
    settings.load_profile("ci")
# every figure a test makes is audited as it is saved (a title, labelled axes, a legend where curves
# are labelled): models.files.figure_problems
os.environ["ODKIT_FIGURE_AUDIT"] = "1"

from models.atmosphere import HarrisPriester
from models.ephemeris import make_ephemeris
from models.forces import (Drag, EarthGravity, EmpiricalAcceleration, FiniteBurn, ForceModel,
                           SolarRadiationPressure, Spacecraft, ThirdBody)
from models.frames import IAU2006Rotation
from models.gravity import load_field
from models.time import Epoch

EPOCH = Epoch("2004-09-29T00:00:00")
GM = 3.986004415e14
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def edited_job(path, text: str, edits: dict | None = None):
    """Write a job's ``text`` to ``path`` with each ``edits`` {old: new} applied (each must be there)."""
    for a, b in (edits or {}).items():
        assert a in text, a
        text = text.replace(a, b)
    path.write_text(text)
    return path


@pytest.fixture(autouse=True)
def _nothing_written_into_the_checkout():
    """A test writes its runs into its own folder: never a runs/ folder in the checkout."""
    before = (ROOT / "runs").exists()
    yield
    assert before or not (ROOT / "runs").exists(), "a test wrote runs/ into the checkout (give it -o tmp_path)"


def grace_like_model(degree=60, burns=True, empirical=True, estimate=True, atmosphere=None):
    """A force model with every component kind; parameters estimated when asked."""
    rot = IAU2006Rotation(EPOCH)
    eph = make_ephemeris("de421", EPOCH)
    sc = Spacecraft(450.0, 1.0, 1.2)
    comps = [EarthGravity(load_field("GGM05S", degree), estimate=[("C", 2, 0), ("S", 16, 15)] if estimate else ()),
             ThirdBody("sun"), ThirdBody("moon"),
             Drag(atmosphere or HarrisPriester(), sc, 2.3, estimate_cd=estimate),
             SolarRadiationPressure(sc, 1.3, estimate_cr=estimate)]
    if empirical:
        emp = EmpiricalAcceleration([(0, 3000), (3000, 6000)], harmonic=True, estimated=estimate)
        for i, p in enumerate(emp.parameters):
            p.value = 1e-8 * (i % 5 - 2)
        comps.append(emp)
    if burns:
        comps.append(FiniteBurn(1000, 1064.3, spacecraft=sc, mode="thrust", thrust=0.08, direction=(0, 1, 0),
                                isp=40.0, estimated=estimate, name="b1"))
        comps.append(FiniteBurn(2000, 2100, mode="dv", dv=(0.001, 0.01, -0.002), estimated=estimate, name="b2"))
        comps.append(FiniteBurn(5000, 5030, mode="dv_along", dv=(0.0, 0.004, 0.0), direction=(0.1, 1.0, 0.0),
                                estimated=estimate, name="b3"))
    if estimate:
        for p in comps[0].parameters:
            p.estimated = True
    return ForceModel(comps, rot, eph, sc)


@pytest.fixture
def model():
    return grace_like_model()


@pytest.fixture(scope="session")
def leo_state():
    from models.elements import kepler_to_cartesian
    return kepler_to_cartesian([6878137.0, 0.001, np.radians(89.0), 0.3, 0.2, 0.1], GM)


def refused_by_fit(tmp_path, capsys, text, want):
    """``od fit`` on the job ``text`` refuses it: exit status 2, one line matching ``want``, no
    traceback, no output folder."""
    import re

    from od.cli import main
    p = tmp_path / "job.toml"
    p.write_text(text)
    out = tmp_path / "out"
    status = main(["fit", str(p), "-o", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert status == 2, err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert re.search(want, err), err
    assert not out.exists()
