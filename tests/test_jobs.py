"""Job files, the simulate command, and the study folder's atomic outputs."""
import json
import re

import numpy as np
import pytest

from od.cli import main
from od.apps.simulate import DEFAULT_SIMULATE, STUDY as SIMULATE, load_simulate_job as load_job
from od.apps.study import JobError, StudyFolder, run_study
from od.apps.study.ephemeris_files import read_ephemeris_csv, read_oem, write_ephemeris_csv, write_oem
from models.time import Epoch
from strict_ccsds import ndm_parse, orekit_parse

SHORT = DEFAULT_SIMULATE.read_text().replace("duration_h = 24.0", "duration_h = 1.0").replace(
    "degree = 120", "degree = 20").replace("order = 120", "order = 20")


def write(tmp_path, text, name="job.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_default_job_is_valid():
    job = load_job(None)
    assert [s.name for s in job.satellites] == ["GRACE-A", "GRACE-B"]
    a, b = (s.x0 for s in job.satellites)
    assert abs(np.linalg.norm(a[:3] - b[:3]) - 220e3) < 1e3          # 220 km apart
    assert job.duration == 86400.0


@pytest.mark.parametrize("edit, message", [
    (("[frames]", "[frames]\nearth_rotaton = 'gmst'"), "unknown key 'frames.earth_rotaton'"),
    (("[integrator]", "[integrat]"), "unknown table '[integrat]'"),
    (("a_km = 6878.137", "a = 6878.137"), "a is in metres"),
    (("mass = 450.0", "mass = '450'"), "'satellites[0].mass' must be a number, got str"),
    (("mass = 450.0", "mass = 0.045"), "the mass is in kg"),
    (("rtol = 1e-12", "rtol = nan"), "'integrator.rtol' must be a finite number"),
    (("epoch = \"2004-09-29T00:00:00\"", "epoch = \"2004-29-09\""), "scenario.epoch"),
    (("degree = 120", "degree = 400"), "synthetic=True"),
    (("i_deg = 89.0", "i_deg = 89.0\nincl = 3"), "unknown key 'satellites[0].keplerian.incl'"),
    (("atmosphere = \"harris-priester\"", "atmosphere = \"jacchia-1900\""), "force_model.atmosphere"),
])
def test_job_errors_name_the_key(tmp_path, edit, message):
    text = DEFAULT_SIMULATE.read_text().replace(edit[0], edit[1], 1)
    p = write(tmp_path, text)
    with pytest.raises(JobError, match=re.escape(message)):
        job = load_job(p)
        job.force_model(job.satellites[0])


def test_cartesian_units_are_checked(tmp_path):
    text = SHORT.split("[[satellites]]")[0] + """
[[satellites]]
name = "X"
mass = 100.0
[satellites.cartesian]
r = [6878.137, 0.0, 0.0]
v = [0.0, 7.6, 0.0]
"""
    with pytest.raises(JobError, match="r is in metres"):
        load_job(write(tmp_path, text))


def test_parameter_tables_reach_the_model_as_parameters(tmp_path):
    """A job's {value, estimate, sigma, minimum, maximum} table is the Parameter the force model holds."""
    from models.forces import Drag
    text = SHORT.replace("cd = 2.3", "cd = { value = 2.1, estimate = true, sigma = 0.5, minimum = 1.0, maximum = 3.0 }", 1)
    job = load_job(write(tmp_path, text))
    cd = job.force_model(job.satellites[0]).component(Drag).cd
    assert (cd.value, cd.estimated, cd.sigma, cd.minimum, cd.maximum) == (2.1, True, 0.5, 1.0, 3.0)
    cd.value = 5.0                                   # an estimate is held within the job's bounds
    assert cd.value == 3.0
    bad = SHORT.replace("cd = 2.3", "cd = { value = 3.5, maximum = 3.0 }", 1)
    with pytest.raises(JobError, match=r"satellites\[0\]\.cd.*outside its bounds"):
        load_job(write(tmp_path, bad))


def test_not_toml(tmp_path):
    with pytest.raises(JobError, match="not valid TOML"):
        load_job(write(tmp_path, "[scenario\nname="))


def test_simulate_short_job_end_to_end(tmp_path, capsys):
    p = write(tmp_path, SHORT)
    rc = main(["simulate", str(p), "-q", "-o", str(tmp_path / "runs")])
    assert rc == 0
    out = capsys.readouterr().out
    folder = tmp_path / "runs" / "grace-like-pair"
    assert str(folder) in out and [x.name for x in (tmp_path / "runs").iterdir()] == ["grace-like-pair"]
    names = sorted(x.name for x in folder.iterdir())
    assert names == ["GRACE-A.csv", "GRACE-A.oem", "GRACE-B.csv", "GRACE-B.oem", "measurements.csv",
                     "measurements.parquet", "separation.png", "stage.json", "summary.json", "tracking.png"]
    from measurements.container import Measurements
    meas = Measurements.from_csv(folder / "measurements.csv")
    assert set(meas.kind) == {"gps_code", "gps_phase", "slr_range", "kband_range", "isl_range_rate"}
    assert Measurements.from_parquet(folder / "measurements.parquet") == meas
    t, x = read_ephemeris_csv(folder / "GRACE-A.csv")
    assert len(t) == 361 and x.shape == (361, 6)
    ep, x2, meta = read_oem(folder / "GRACE-A.oem")
    assert meta["REF_FRAME"] == "GCRF" and np.allclose(x2, x, atol=1e-3)
    for name in ("GRACE-A.oem", "GRACE-B.oem"):
        ndm_parse(folder / name)
        orekit_parse(folder / name, "oem")
    summary = json.loads((folder / "summary.json").read_text())
    assert 219.0 < summary["separation_km"]["first"] < 221.0
    # the state written is the propagated state: compare with an independent propagation
    job = load_job(p)
    sat = job.satellites[0]
    traj = job.propagator(job.force_model(sat)).propagate(sat.x0, 3600.0)
    assert np.linalg.norm(traj.state(3600.0)[:3] - x[-1, :3]) < 1e-3


def test_tracking_section_errors_name_the_key(tmp_path):
    p = write(tmp_path, SHORT.replace("[tracking.gps]", "[tracking.gps]\nsigma = 1.0"))
    with pytest.raises(JobError, match=re.escape("unknown key 'tracking.gps.sigma'")):
        load_job(p)


def test_cli_reports_job_errors(tmp_path, capsys):
    p = write(tmp_path, SHORT.replace("[frames]", "[frames]\nbogus = 1"))
    assert main(["simulate", str(p), "-q", "-o", str(tmp_path)]) == 2
    assert "unknown key 'frames.bogus'" in capsys.readouterr().err


def test_interrupted_run_leaves_no_results(tmp_path, monkeypatch):
    job = load_job(write(tmp_path, SHORT))
    import od.apps.simulate.run as sim

    def boom(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(sim, "write_oem", boom)
    with pytest.raises(KeyboardInterrupt):
        run_study(SIMULATE, job, tmp_path / "runs")
    # the folders the run created are gone again, and nothing else was written
    assert not (tmp_path / "runs").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["job.toml"]


def test_a_rerun_with_the_same_settings_is_skipped_and_a_changed_job_reruns(tmp_path, capsys):
    p = write(tmp_path, SHORT.replace("duration_h = 1.0", "duration_h = 0.2"))
    assert main(["simulate", str(p), "-q", "-o", str(tmp_path / "runs")]) == 0
    record = tmp_path / "runs" / "grace-like-pair" / "stage.json"
    first = json.loads(record.read_text())
    assert main(["simulate", str(p), "-q", "-o", str(tmp_path / "runs")]) == 0
    assert "skipped" in capsys.readouterr().out and json.loads(record.read_text()) == first
    p.write_text(p.read_text().replace("output_step = 10.0", "output_step = 20.0"))
    assert main(["simulate", str(p), "-q", "-o", str(tmp_path / "runs")]) == 0
    again = json.loads(record.read_text())
    assert again["digest"] != first["digest"] and again["results"]["output_step_s"] == 20.0


def test_stage_folder_is_renamed_only_on_success(tmp_path):
    folder = StudyFolder(tmp_path, "x", ("a",))
    with folder.writing("a", "d") as stage:
        (stage.path / "a.txt").write_text("1")
        assert stage.path.name.startswith(".partial-")
    assert (tmp_path / "x" / "a.txt").exists() and folder.done("a", "d")
    with pytest.raises(RuntimeError):
        with folder.writing("a", "e") as stage:
            (stage.path / "b.txt").write_text("2")
            raise RuntimeError("fails")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"] and folder.done("a", "d")


def test_ephemeris_readers_name_bad_lines(tmp_path):
    e = Epoch("2004-09-29T00:00:00")
    states = np.array([[7e6, 0, 0, 0, 7.5e3, 0], [7e6, 1, 0, 0, 7.5e3, 0]], float)
    write_ephemeris_csv(tmp_path / "a.csv", e, [0.0, 10.0], states, "A")
    text = (tmp_path / "a.csv").read_text().replace(",1.000000,", ",1.0x,")
    (tmp_path / "b.csv").write_text(text)
    with pytest.raises(ValueError, match=r"b.csv:4: non-numeric"):
        read_ephemeris_csv(tmp_path / "b.csv")
    write_oem(tmp_path / "a.oem", e, [0.0, 10.0], states, "A")
    ep, x, _ = read_oem(tmp_path / "a.oem")
    assert np.allclose(x, states, atol=1e-6) and abs(ep[1] - e - 10.0) < 1e-6


def test_example_jobs_are_valid():
    from models.files import DATA_DIR
    from od.apps.formation import load_formation_job
    for path in sorted((DATA_DIR / "jobs").glob("*.toml")):
        if path.name == "grace_formation.toml":            # an `od formation` job: its own schema
            job = load_formation_job(path)
            assert [c["db_model"] for c in job.cycles] == ["constant", "pitch2"]
            assert job.raw == load_formation_job().raw      # the file is the embedded default
            continue
        if path.name == "default_calibrate.toml":          # an `od calibrate` job
            from od.apps.calibration import load_calibration_job
            assert load_calibration_job(path).case.burns[0].duration == 64.3
            continue
        if path.name == "grm_study.toml":                  # an `od grm` job
            from od.apps.grm.job import load_grm_job
            assert load_grm_job(path).n_steps == 691200
            continue
        if path.name == "grace_b_gps_fit.toml":            # an `od fit` job, the GPS case
            from od.apps.fit import GpsFitJob, load_any_fit_job
            job = load_any_fit_job(path)
            assert isinstance(job, GpsFitJob) and job.sat["mass"] == 480.0 and len(job.orbits) == 3
            continue
        if path.name == "lageos2_fit.toml":                # an `od fit` job
            from od.apps.fit import load_fit_job
            assert load_fit_job(path).sat["mass"] == 405.38
            continue
        if path.name == "sentinel3a_burn4.toml":           # an `od fit` job: the arc across a Sentinel-3A burn
            from od.apps.fit import load_fit_job
            job = load_fit_job(path)
            assert [b["name"] for b in job.burns] == ["burn4"] and job.burns[0]["duration_s"] == 13.25
            continue
        if path.name == "sentinel3a_maneuvers.toml":       # an `od fit` job: the laser ranges of Sentinel-3A
            from od.apps.fit import load_fit_job
            job = load_fit_job(path)
            assert job.sat["mass"] == 1150.0 and job.apriori["phase_search_s"] == 300.0
            assert [b["name"] for b in job.burns] == ["burn1", "burn2", "burn3", "burn4"]
            assert job.calibration["holdout_every"] == 3 and job.detection["window_days"] == 2.0
            continue
        if path.name == "dragfree.toml":                   # an `od dragfree` job
            from od.apps.dragfree.job import load_dragfree_job
            assert len(load_dragfree_job(path).cases()) == 6
            continue
        if path.name.startswith("campaign_"):              # an `od campaign` job: every case checked
            from od.apps.calibration.campaign import load_campaign
            camp = load_campaign(path)
            assert camp.order and all(camp.jobs[n].case for n in camp.order)
            if path.name == "campaign_table1.toml":
                assert len(camp.order) == 9 and len(camp.jobs["2002-03-28-gap"].case.burns) == 2
            continue
        job = load_job(path)
        for sat in job.satellites:
            model = job.force_model(sat)
            assert np.isfinite(model.acceleration(0.0, sat.x0[:3], sat.x0[3:])).all()


def test_grm_job_uses_the_study_constants():
    from models.files import DATA_DIR
    from models.forces import EarthGravity
    job = load_job(DATA_DIR / "jobs" / "grm_true_orbits.toml")
    model = job.force_model(job.satellites[0])
    grav = next(c for c in model.components if isinstance(c, EarthGravity))
    assert grav.field.gm == 3.986004404e14 and grav.field.radius == 6378137.0
    m = model.rotation.matrix(0.0)
    assert abs(np.degrees(np.arctan2(m[0, 1], m[0, 0])) - 100.3399460) < 1e-9
    x0 = job.satellites[0].x0
    assert np.allclose(x0[:3], [262.16184162, -150104.5682242, 6515224.696995])


@pytest.mark.parametrize("edit, key", [
    (('name = "grace-like-pair"', 'name = "../../x"'), "scenario.name"),
    (('name = "GRACE-A"', 'name = "../../../x"'), "satellites[0].name"),
    (('name = "GRACE-A"', 'name = "/tmp/evil"'), "satellites[0].name"),
    (('name = "GRACE-A"', 'name = ".hidden"'), "satellites[0].name"),
])
def test_names_that_would_leave_the_run_folder_are_refused(tmp_path, edit, key, capsys):
    text = SHORT.replace(edit[0], edit[1], 1)
    p = write(tmp_path, text)
    with pytest.raises(JobError, match=re.escape(key)):
        load_job(p)
    out = tmp_path / "out"
    assert main(["simulate", str(p), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert key in err and "Traceback" not in err
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == ["job.toml"]


def test_stale_partial_folders_of_dead_runs_are_swept(tmp_path):
    import os
    import subprocess
    import sys
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()                    # a pid that no longer runs
    stale = tmp_path / f".partial-old-{dead}-1"
    stale.mkdir()
    (stale / "half.csv").write_text("1,2\n")
    mine = tmp_path / f".partial-mine-{os.getpid()}-1"
    mine.mkdir()
    with StudyFolder(tmp_path, "new", ("a",)).writing("a", "d"):
        pass
    assert not stale.exists() and mine.exists()


def test_sigterm_during_a_run_leaves_no_partial_folder(tmp_path):
    import os
    import signal

    from od.apps.study.runner import interrupts_as_keyboard
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        with interrupts_as_keyboard(), StudyFolder(tmp_path, "run", ("a",)).writing("a", "d") as stage:
            (stage.path / "a.txt").write_text("x")
            os.kill(os.getpid(), signal.SIGTERM)
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) == before              # the handler is restored


def test_quick_variants_lay_their_presets_and_stay_runnable():
    """`od grm --quick` and `od campaign --quick`: the presets a newcomer's first minute runs (the full
    runs are the benchmarks'); an explicit option still overrides the preset."""
    from od.apps.calibration import CAMPAIGN
    from od.apps.calibration.campaign import load_campaign
    from od.apps.grm import QUICK, STUDY as GRM
    from od.apps.grm.job import load_grm_job
    from od.apps.study.study import overrides_of
    from od.cli import build_parser
    from models.files import DATA_DIR
    args = build_parser().parse_args(["grm", "--quick"])
    assert overrides_of(GRM, args) == QUICK
    job = load_grm_job(overrides=QUICK)
    assert job.name == "grm-quick" and job.n_steps == 5400
    args = build_parser().parse_args(["campaign", "--quick", str(DATA_DIR / "jobs" / "campaign_table1.toml")])
    camp = load_campaign(args.job, overrides_of(CAMPAIGN, args))
    assert camp.name == "grace-table1-quick" and len(camp.order) == 1 and camp.seeds == [1]
    case = camp.jobs[camp.order[0]].case
    burn = case.burns[0]
    assert case.duration == 6 * 3600.0 and 2 * 3600.0 < burn.start < 4 * 3600.0
