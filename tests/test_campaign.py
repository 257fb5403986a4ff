"""`od campaign`: tasks per case, method and seed on the study's runner (worker processes, in-process or
Dask), atomic per-task records with their settings digest, resumable, a failed task reported without
stopping the others, the report rebuilt from the task records."""
import json

import pytest

from od.apps.calibration import CAMPAIGN as CAMPAIGN_STUDY
from od.apps.calibration import campaign as C
from od.apps.study import JobError, Runner, run_study


def run(camp, base, runner=None, redo=False):
    folder = run_study(CAMPAIGN_STUDY, camp, base, runner=runner or Runner(serial=True), redo=redo, log=lambda *a: None)
    return {**folder.results("tasks"), "folder": folder.path}

CAMPAIGN = """
[campaign]
name = "mini"
base = "default_calibrate.toml"
methods = ["telemetry", "operational"]
seeds = [1, 2]

[[cases]]
name = "short-a"
paper = { slr_points = 10, slr_no_calibration_cm = 47.0, slr_calibrated_cm = 0.7 }
scenario = { epoch = "2004-09-29T00:00:00", duration_h = 6.0 }
truth = { degree = 20, order = 20 }
estimation = { degree = 20, order = 20 }
[[cases.burns]]
start = "2004-09-29T03:00:00"
duration = 64.3
thrust = 0.08

[[cases]]
name = "short-b"
scenario = { epoch = "2004-09-29T00:00:00", duration_h = 6.0 }
truth = { degree = 20, order = 20 }
estimation = { degree = 20, order = 20 }
[[cases.burns]]
start = "2004-09-29T02:30:00"
duration = 174.5
thrust = 0.08
"""


@pytest.fixture
def campaign_file(tmp_path):
    p = tmp_path / "mini.toml"
    p.write_text(CAMPAIGN)
    return p


def test_campaign_in_worker_processes_is_resumable(campaign_file, tmp_path):
    camp = C.load_campaign(campaign_file)
    out = run(camp, tmp_path / "runs", Runner(workers=2))
    assert out["ran"] == 8 and not out["failed"] and out["workers"] == 2
    tasks = sorted(p for p in (out["folder"] / "tasks").glob("*.json") if p.name != "stage.json")
    assert len(tasks) == 8
    t = json.loads(tasks[0].read_text())
    assert t["status"] == "done" and t["result"]["burns"][0]["true_dv_cm_s"] > 0
    rows = (out["folder"] / "campaign.csv").read_text().splitlines()
    assert len(rows) == 1 + 8
    report = (out["folder"] / "report.md").read_text()
    assert "| operational |" in report and "Table 1" in report and "47.0" in report
    # the operational calibration of a 6 h arc against the truth: within a few per cent
    for r in rows[1:]:
        cells = dict(zip(rows[0].split(","), r.split(",")))
        if cells["method"] == "operational":
            assert abs(float(cells["error_percent"])) < 10
    assert (out["folder"] / "fig2_calibration_vs_duration.png").exists()
    # an interrupted campaign (no stage record, one task record missing) runs only the missing task
    (out["folder"] / "tasks" / "stage.json").unlink()
    tasks[0].unlink()
    again = run(camp, tmp_path / "runs")
    assert again["ran"] == 1 and again["skipped"] == 7
    # a changed case runs its tasks again; the other case's records are kept
    changed = campaign_file.read_text().replace("duration = 174.5", "duration = 170.0")
    campaign_file.write_text(changed)
    third = run(C.load_campaign(campaign_file), tmp_path / "runs")
    assert third["ran"] == 4 and third["skipped"] == 4


def test_a_failed_task_is_reported_and_the_others_finish(campaign_file, tmp_path, monkeypatch):
    import od.apps.calibration.run as M
    real = M.run_method

    def flaky(name, scen, x0=None, progress=None):
        if name == "operational" and scen.seed == 2:
            raise RuntimeError("simulated worker failure")
        return real(name, scen, x0)
    monkeypatch.setattr(M, "run_method", flaky)
    camp = C.load_campaign(campaign_file)
    camp.order = ["short-a"]
    out = run(camp, tmp_path / "runs")
    assert out["ran"] == 4 and out["failed"] == 1
    assert "simulated worker failure" in out["failures"][0]["error"]
    records = [json.loads(p.read_text()) for p in (out["folder"] / "tasks").glob("*__*.json")]
    assert sorted(r["status"] for r in records) == ["done", "done", "done", "failed"]
    assert "FAILED" in (out["folder"] / "report.md").read_text()
    monkeypatch.setattr(M, "run_method", real)
    retry = run(camp, tmp_path / "runs")
    assert retry["ran"] == 1 and not retry["failed"]                   # only the failed task runs again
    assert "FAILED" not in (out["folder"] / "report.md").read_text()


@pytest.mark.parametrize("edit, message", [
    (('methods = ["telemetry", "operational"]', 'methods = ["telemetry", "astrology"]'), "'campaign.methods\\[1\\]' must be one of"),
    (("seeds = [1, 2]", "seeds = [1, 1]"), "lists a value twice"),
    (('name = "short-b"', 'name = "short-a"'), "repeats an earlier case"),
    (('start = "2004-09-29T02:30:00"', 'start = "2004-09-29T07:30:00"'), "short-b"),
    (('base = "default_calibrate.toml"', 'base = "nowhere.toml"'), "campaign.base"),
    (('[[cases]]\nname = "short-b"', '[[cases]]\nname = "short-b"\ncolour = "red"'), "colour"),
])
def test_campaign_job_errors_name_the_key(tmp_path, edit, message):
    assert edit[0] in CAMPAIGN
    p = tmp_path / "bad.toml"
    p.write_text(CAMPAIGN.replace(*edit, 1))
    with pytest.raises(JobError, match=message):
        C.load_campaign(p)


def test_budget_campaign_has_one_variant_per_error_source():
    from models.files import DATA_DIR
    camp = C.load_campaign(DATA_DIR / "jobs" / "campaign_budget.toml")
    sources = [camp.variants[n][1] for n in camp.order]
    assert sources[0] == "none" and sources[-1] == "all" and len(sources) == 10
    for name in camp.order:
        base, source = camp.variants[name]
        errors = camp.jobs[name].case.errors
        if source == "none":
            assert errors == {}
        elif source != "all":
            from od.apps.calibration.job import ERROR_SOURCES
            assert set(errors) - set(C.SHAPE_KEYS.get(source, ())) <= set(ERROR_SOURCES[source])


def test_campaign_runs_unchanged_on_a_running_scheduler(campaign_file, tmp_path):
    """--scheduler ADDRESS: the same tasks on a cluster the campaign did not start."""
    from dask.distributed import LocalCluster
    camp = C.load_campaign(campaign_file)
    camp.order, camp.methods, camp.seeds = ["short-a"], ["telemetry"], [1]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = run(camp, tmp_path / "runs", Runner(scheduler=cluster.scheduler_address))
        assert out["ran"] == 1 and not out["failed"] and out["workers"] == 1
        assert len(cluster.scheduler_info["workers"]) == 1               # the cluster outlives the campaign


def test_the_telemetry_scale_factor_comes_from_earlier_burns_in_time():
    """Seed 001 eq. (1): a burn's f is the mean efficiency of the burns before it in time, whatever
    order the job lists the cases in (a 2005 burn must not calibrate a 2002 one)."""
    from types import SimpleNamespace as NS
    from models.time import Epoch
    from od.apps.calibration.campaign_report import campaign_rows

    def job(date):
        return NS(case=NS(epoch=Epoch(date, "UTC"), burns=[NS(name="burn1", duration=60.0, start=3600.0)],
                          telemetry_scale=1.0))
    camp = NS(seeds=[1], order=["2005", "2002", "2003"], methods=["telemetry", "precise"], variants={},
              jobs={"2005": job("2005-06-07T00:00:00"), "2002": job("2002-03-28T00:00:00"),
                    "2003": job("2003-01-30T00:00:00")})
    eff = {"2002": 0.96, "2003": 0.98, "2005": 0.90}           # precise dv / Tsiolkovsky dv

    def task(case, method):
        dv = 1.0 * (eff[case] if method == "precise" else 1.0)
        return {"case": case, "method": method, "seed": 1,
                "result": {"converged": True, "burns": [{"name": "burn1", "dv_cm_s": dv, "sigma_cm_s": 0.01,
                                                         "true_dv_cm_s": eff[case], "error_percent": 0.0}]}}
    rows = campaign_rows(camp, [task(c, m) for c in camp.order for m in camp.methods])
    f = {r["case"]: r["scale_factor"] for r in rows if r["method"] == "telemetry"}
    assert f == {"2002": 1.0, "2003": pytest.approx(0.96), "2005": pytest.approx(0.97)}
    assert [r["case"] for r in rows if r["method"] == "telemetry"] == ["2002", "2003", "2005"]


@pytest.mark.parametrize("server", ["silent", "closed"])
def test_a_scheduler_address_that_does_not_answer_is_refused_within_the_timeout(server):
    """One timeout for the network: a port that accepts the connection and says nothing, and one that
    refuses it, end in a JobError naming the address within the timeout (and a few seconds)."""
    import socket
    import time as _time
    from od.apps.study import JobError
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    if server == "silent":
        sock.listen(4)                       # the kernel accepts; nothing ever answers
    else:
        sock.close()
    t0 = _time.perf_counter()
    with pytest.raises(JobError, match=f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered"):
        Runner(scheduler=f"tcp://127.0.0.1:{port}", timeout=2.0).check_scheduler()
    assert _time.perf_counter() - t0 < 2.0 + 6.0
    sock.close()


@pytest.mark.parametrize("address", ["http://127.0.0.1:8786", "127.0.0.1", "tcp://:8786", "tcp://host:port"])
def test_what_cannot_be_a_scheduler_address_is_refused_before_connecting(address):
    from od.apps.study import JobError
    with pytest.raises(JobError, match="not a Dask scheduler address"):
        Runner(scheduler=address)


def test_the_quick_table1_campaign_writes_every_figure(tmp_path):
    """``od campaign campaign_table1.toml --quick`` to the end, in its worker processes: the report, the
    tables and every figure, each passing the figure audit (the suite sets ODKIT_FIGURE_AUDIT)."""
    import os
    from models.files import DATA_DIR
    from od.cli import main
    assert os.environ.get("ODKIT_FIGURE_AUDIT")
    assert main(["campaign", str(DATA_DIR / "jobs" / "campaign_table1.toml"), "--quick", "-q", "-o",
                 str(tmp_path)]) == 0
    folder = tmp_path / "grace-table1-quick"
    for name in ("report.md", "campaign.csv", "table1.csv", "fig2_calibration_vs_duration.png", "fig3_residuals.png",
                 "fig4_empirical_along_track.png", "fig5_6_orbit_error_rtn.png"):
        assert (folder / name).stat().st_size > 0, name
