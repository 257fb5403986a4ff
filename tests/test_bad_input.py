"""Bad job files and options, command by command: exit status 2, one line naming the key or option,
no traceback, nothing written."""
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from models.files import DATA_DIR
from od.apps.simulate import DEFAULT_SIMULATE
from od.cli import main

SIMULATE = DEFAULT_SIMULATE.read_text().replace("duration_h = 24.0", "duration_h = 1.0").replace(
    "degree = 120", "degree = 20").replace("order = 120", "order = 20")
CALIBRATE = (DATA_DIR / "jobs" / "default_calibrate.toml").read_text()
FORMATION = (DATA_DIR / "jobs" / "grace_formation.toml").read_text()
BURN = '\n[[satellites.burns]]\nstart = 600.0\nduration = 60.0\nmode = "thrust"\nthrust = 0.08\nisp = 40.0\n'

CASES = [
    # (command, job text or None, extra args, the key or words the message must name)
    ("simulate", SIMULATE.replace('method = "dop853"', 'method = "rkf45"\nstep = 0.0', 1), [], "integrator.step"),
    ("simulate", SIMULATE.replace('method = "dop853"', 'method = "rkf45"\nstep = 1e6', 1), [],
     "twentieth of the orbital period"),
    ("simulate", SIMULATE.replace("rate = 30.0", "rate = 0.0", 1), [], "tracking.gps.rate"),
    ("simulate", SIMULATE.replace("sigma = 0.01", "sigma = -0.01", 1), [], "tracking.slr.sigma"),
    ("simulate", SIMULATE.replace("cd = 2.3", "cd = -2.3", 1), [], "satellites[0].cd"),
    ("simulate", SIMULATE.replace("drag_area = 1.0", "drag_area = -1.0", 1), [], "satellites[0].drag_area"),
    ("simulate", SIMULATE.replace("i_deg = 89.0", "i_deg = nan", 1), [], "satellites[0].keplerian.i_deg"),
    ("simulate", SIMULATE.replace("degree = 20", "degree = 10.5", 1), [], "force_model.degree"),
    ("simulate", SIMULATE.replace('epoch = "2004-09-29T00:00:00"', 'epoch = "2004-09-31T00:00:00"', 1), [],
     "scenario.epoch"),
    ("simulate", SIMULATE.replace('name = "grace-like-pair"', 'name = "../../x"', 1), [], "scenario.name"),
    ("simulate", b"\x00\xff\xfe binary", [], "not a UTF-8"),
    ("calibrate", CALIBRATE.replace("shadow = true", "shadw = false", 1), [], "truth.shadw"),
    ("calibrate", CALIBRATE.replace("degree = 120", 'degree = "10"', 1), [], "truth.degree"),
    ("calibrate", CALIBRATE.replace("isp = 70.0", "isp = 0.0", 1), [], "thrusters.isp"),
    ("calibrate", CALIBRATE.replace("thrust = 0.08", "thrust = -0.08", 1), [], "burns[0].thrust"),
    ("calibrate", CALIBRATE.replace('name = "calibration-2004-09-29"', 'name = "/tmp/x"', 1), [], "scenario.name"),
    ("calibrate", CALIBRATE.replace('epoch = "2004-09-29T00:00:00"', 'epoch = "2004-02-30T00:00:00"', 1), [],
     "2004-02 has 29 days"),
    ("formation", FORMATION.replace("cycle_days = 240", "cycle_days = nan", 1), [], "formation.cycle_days"),
    ("formation", None, ["--cycle-days", "inf"], "--cycle-days"),
    ("formation", None, ["--density-scale", "-1"], "--density-scale"),
    ("tle", SIMULATE, ["--orbits", "-1"], "--orbits"),
    ("tle", SIMULATE, ["--bstar", "nan"], "--bstar"),
    ("tle", SIMULATE, ["--step", "0"], "--step"),
    ("tle", None, ["--ephemeris", "no/such/file.oem"], "no/such/file.oem"),
]


def _burn_case(text, edit):
    return text.replace("[satellites.keplerian]", BURN.replace("thrust = 0.08", edit) + "[satellites.keplerian]", 1)


CASES += [
    ("simulate", _burn_case(SIMULATE, "thrust = -0.08"), [], "burns[0]"),
    ("simulate", _burn_case(SIMULATE, "thrust = 0.08").replace("start = 600.0", "start = 7200.0", 1), [],
     "outside the arc"),
]


@pytest.mark.parametrize("command, job, extra, key", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_bad_input_is_refused_cleanly(tmp_path, capsys, command, job, extra, key):
    args = []
    if job is not None:
        p = tmp_path / "job.toml"
        p.write_bytes(job if isinstance(job, bytes) else job.encode())
        args = ["--job", str(p)] if command == "tle" else [str(p)]
    out = tmp_path / "out"
    argv = ["tle", "fit"] + args + extra if command == "tle" else [command] + args + extra + ["-o", str(out), "-q"]
    try:
        status = main(argv)
    except SystemExit as exc:                 # argparse refuses a bad option value with exit status 2
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, (status, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    if extra and extra[0] != "--ephemeris":                 # argparse: its usage, then one line naming the option
        assert key in lines[-1], err
    else:
        assert len(lines) == 1, err
    assert re.search(re.escape(key), err), err
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == (["job.toml"] if job is not None else [])


JOB_JUNK = ["nan", "inf", "-inf", "1e999", '"text"', "[]", "{}", "true", "-1", "0", "1e300", '"../../x"']


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(op=st.sampled_from(["truncate_file", "duplicate_line", "replace_value", "drop_line", "garble_line"]),
       i=st.integers(0, 10_000), junk=st.sampled_from(JOB_JUNK))
def test_fuzzed_job_files_raise_a_job_error_or_load_identically(tmp_path, op, i, junk):
    """A corrupted job: a JobError naming the file, or a job whose tables are the original's -- or one
    whose changed value is itself a valid setting (a different but legal number)."""
    from od.apps.simulate import load_simulate_job as load_job
    from od.apps.study import JobError
    import tomllib
    lines = SIMULATE.split("\n")
    body = [k for k, x in enumerate(lines) if "=" in x and not x.lstrip().startswith("#")]
    k = body[i % len(body)]
    if op == "truncate_file":
        lines = lines[:k]
    elif op == "duplicate_line":
        lines.insert(k, lines[k])
    elif op == "drop_line":
        del lines[k]
    elif op == "garble_line":
        lines[k] = lines[k][: len(lines[k]) // 2]
    else:
        key = lines[k].split("=")[0]
        lines[k] = f"{key}= {junk}"
    p = tmp_path / "job.toml"
    p.write_text("\n".join(lines))
    try:
        job = load_job(p)
        for sat in job.satellites:
            job.force_model(sat)
    except JobError as exc:
        assert str(p) in str(exc)
        return
    except Exception as exc:                                       # anything else is a finding
        raise AssertionError(f"{op} {i} {junk}: {type(exc).__name__}: {exc}") from None
    original = tomllib.loads(SIMULATE)
    if job.raw != original:
        # accepted only as a legal job: every satellite propagates to a finite state over a minute
        from models.propagation import Propagator
        for sat in job.satellites:
            x = Propagator(job.force_model(sat)).propagate(sat.x0, 60.0).final_state
            assert np.all(np.isfinite(x)), (op, i, junk)
