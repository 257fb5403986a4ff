"""``od campaign JOB.toml``: many calibration cases, methods and seeds as tasks of the study's runner.

A campaign job names a base calibration job and lists cases (``[[cases]]``), each overriding the
base's tables (epoch, burns, satellite, tracking gaps, ...).  One task per case, method and seed:
each builds the scenario of its case and seed (the same truth and data for every method of a case
and seed), runs one method and comes back; its record is written atomically to
``tasks/<case>__<method>__s<seed>.json`` in the campaign folder, with the digest of the case's
settings.  A rerun skips the tasks whose record holds the current digest, so an interrupted
campaign resumes and a changed case runs again; a failed task is recorded (and retried on the
next run) without stopping the others.

The tasks run in local worker processes (one per core; ``--workers``), in this process
(``--serial``) or on Dask (``--scheduler ADDRESS``, or ``local`` for a local cluster).  The campaign
report (``report.md``, ``campaign.csv``, ``table1.csv`` and the figures of seed 001) is rebuilt from
the task records at the end of every run.
"""
from __future__ import annotations

import copy
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from models.files import DATA_DIR

from ..study import Records, Task, settings_digest
from ..study.schema import JobBase, JobError, Key, Table, check_table, check_tables, checked_name, optional, read_toml
from .job import SCHEMA as CALIBRATION_SCHEMA
from .job import BOOTSTRAP_METHODS, ERROR_SOURCES, METHODS, CalibrationJob, calibration_job

__all__ = ["CampaignJob", "load_campaign", "campaign_stage", "campaign_task", "task_name"]

CAMPAIGN_KEYS = {"name": Key(str, required=True), "base": Key(str, required=True),
                 "methods": Key(list, items=str, choices=METHODS, min_length=1, unique=True),
                 "seeds": Key(list, items=int, minimum=0, min_length=1, unique=True), "output_dir": Key(str),
                 "budget": Key(bool), "cases_from": Key(str), "quick": Key(bool)}
QUICK_HOURS = 6.0                  # a quick campaign: each case's arc, centred on its first burn
PAPER_KEYS = {"slr_points": Key(int, minimum=0), "slr_no_calibration_cm": Key((int, float), minimum=0.0),
              "slr_calibrated_cm": Key((int, float), minimum=0.0), "note": Key(str)}
#: a case: its name, the paper's figures, and tables laid over the base calibration job (each key of
#: the calibration job's schema, none required; its burns replace the base job's)
CASE_KEYS = {"name": Key(str, required=True), "paper": Key(dict, table=PAPER_KEYS),
             "burns": Key(list, each=CALIBRATION_SCHEMA["burns"].keys),
             **{t: Key(dict, table=optional(CALIBRATION_SCHEMA[t].keys))
                for t in ("scenario", "satellite", "thrusters", "telemetry", "errors", "truth", "estimation", "baseline",
                          "operational", "tracking")}}
SCHEMA = {"campaign": Table(CAMPAIGN_KEYS, required=True), "cases": Table(CASE_KEYS, array=True)}
#: [errors] keys that set how a source behaves rather than its size: kept with the source they shape
SHAPE_KEYS = {"gps_products": ("gps_error_correlation_s",), "atmosphere": ("density_correlation_h",)}


@dataclass
class CampaignJob(JobBase):
    methods: list = field(default_factory=list)
    seeds: list = field(default_factory=list)
    jobs: dict = field(default_factory=dict)          #: case name -> CalibrationJob
    paper: dict = field(default_factory=dict)
    order: list = field(default_factory=list)
    variants: dict = field(default_factory=dict)


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _base_job(p: Path, name: str) -> Path:
    base = (p.parent / name) if not Path(name).is_absolute() else Path(name)
    if base.exists():
        return base
    alt = DATA_DIR / "jobs" / name
    if not alt.exists():
        raise JobError(f"{p}: 'campaign.base': no calibration job {name!r} next to the campaign or among the "
                       "shipped jobs")
    return alt


def _cases(p, camp, raw):
    cases = list(raw.get("cases", []))
    if "cases_from" in camp:                       # the cases of another campaign job, then this file's
        other = p.parent / camp["cases_from"]
        if not other.exists():
            raise JobError(f"{p}: 'campaign.cases_from': no campaign job {camp['cases_from']!r} next to this one")
        cases = list(read_toml(other).get("cases", [])) + cases
    if not cases:
        raise JobError(f"{p}: a campaign needs one or more [[cases]]")
    return cases


def load_campaign(path, overrides=None) -> CampaignJob:
    """Read and check a campaign job: its [campaign] table, the base job, and every case as a checked
    calibration job (a case's error names the case and the key)."""
    p = Path(path)
    raw = read_toml(p)
    for key, value in (overrides or {}).items():
        raw.setdefault("campaign", {})[key.split(".", 1)[1]] = value
    check_tables(raw, SCHEMA, p)
    camp = raw["campaign"]
    name = checked_name(camp["name"], "campaign.name", p)
    methods = camp.get("methods", ["telemetry", "operational", "precise", "no-calibration"])
    base = read_toml(_base_job(p, camp["base"]))
    jobs, papers, names = {}, {}, []
    cases = _cases(p, camp, raw)
    if camp.get("quick", False):
        name = checked_name(f"{name}-quick", "campaign.name", p)
        cases, camp["seeds"] = [_quick_case(p, cases)], list(camp.get("seeds", [1]))[:1]
    for k, c in enumerate(cases):
        where = f"cases[{k}]"
        if not isinstance(c, dict) or "name" not in c:
            raise JobError(f"{p}: '{where}' needs a name")
        check_table(c, CASE_KEYS, where, p)
        case = checked_name(c["name"], f"{where}.name", p)
        if case in names:
            raise JobError(f"{p}: '{where}.name' {case!r} repeats an earlier case")
        names.append(case)
        papers[case] = dict(c.get("paper", {}))
        job = _merge(base, {kk: vv for kk, vv in c.items() if kk not in ("name", "paper")})
        if "burns" in c:
            job["burns"] = copy.deepcopy(c["burns"])
        job.setdefault("scenario", {})["name"] = case
        job["scenario"]["methods"] = list(methods)
        jobs[case] = calibration_job(job, f"{p} [{where} {case}]")
    variants = {}
    if camp.get("budget", False):
        jobs, names, papers = _budget_variants(jobs, names, papers, p, variants)
    return CampaignJob(p, {**raw, "base_job": base}, name, Path(camp.get("output_dir", "runs")), list(methods),
                       list(camp.get("seeds", [1])), jobs, papers, names, variants)


def _quick_case(p, cases) -> dict:
    """The quick look at a campaign: its first case with one burn, on a 6 h arc centred on that burn."""
    from models.time import Epoch
    case = next((c for c in cases if isinstance(c, dict) and len(c.get("burns", [])) == 1), None)
    if case is None:
        raise JobError(f"{p}: 'campaign.quick' needs a case with one burn")
    case = copy.deepcopy(case)
    try:
        start = Epoch(case["burns"][0]["start"], "UTC")
    except (KeyError, ValueError, TypeError) as exc:
        raise JobError(f"{p}: case {case.get('name')!r}: its burn has no valid 'start' ({exc})") from None
    mjd = float(start.mjd("UTC"))
    epoch = Epoch.from_mjd((int((mjd - QUICK_HOURS / 48.0) * 24.0)) / 24.0)       # on the hour before
    case.setdefault("scenario", {}).update(epoch=epoch.iso("UTC", 0), duration_h=QUICK_HOURS)
    return case


def _budget_variants(jobs, names, papers, p, variants):
    """An error budget: each case once per error source alone, once with all and once with none."""
    out_jobs, out_names, out_papers = {}, [], {}
    for name in names:
        raw = jobs[name].raw
        errors = raw.get("errors", {})
        for source in ("none", *ERROR_SOURCES, "all"):
            if source == "all":
                keep = dict(errors)
            elif source == "none":
                keep = {}
            else:
                keys = ERROR_SOURCES[source] + SHAPE_KEYS.get(source, ())
                keep = {k: v for k, v in errors.items() if k in keys}
                if not any(k in errors for k in ERROR_SOURCES[source]):
                    continue                              # the base job does not have this source
            vname = f"{name}+{source}"
            job = copy.deepcopy(raw)
            job["errors"] = keep
            job["scenario"]["name"] = vname
            job["scenario"]["noise_stream"] = name         # the same errors and noise as the base case
            out_jobs[vname] = calibration_job(job, f"{p} [{vname}]")
            out_names.append(vname)
            out_papers[vname] = papers.get(name, {})
            variants[vname] = (name, source)
    return out_jobs, out_names, out_papers


def task_name(case, method, seed):
    return checked_name(f"{case}__{method}__s{seed}", "task", "campaign")


def _series(res):
    """The orbit error around the burns (every 2 min) and the empirical accelerations, for the figures."""
    out = {}
    if "t" in res.extra:
        t, d = res.extra["t"], res.extra["d_rtn"]
        k = slice(None, None, 4)
        out["t"], out["d_rtn"] = t[k].tolist(), d[k].tolist()
    if "emp_T" in res.extra:
        out["emp_T"] = res.extra["emp_T"].tolist()
        out["intervals"] = [list(iv) for iv in res.extra["intervals"]]
    if "solution" in res.extra and hasattr(res.extra["solution"], "statistics"):
        st = res.extra["solution"].statistics()
        out["residual_rms"] = {k: v.get("rms") for k, v in st.items() if isinstance(v, dict)}
    return out


def campaign_task(job: CalibrationJob, method: str, seed: int, progress=None) -> dict:
    """One task (runs in a worker): the scenario of (case, seed) and one method; its record.  A failure
    comes back as a failed record, never as an exception."""
    from .run import run_method, scenario_for, summary
    t0 = time.perf_counter()
    case = job.case
    try:
        scen, x0 = scenario_for(job, seed)
        res = run_method(method, scen, x0 if method in BOOTSTRAP_METHODS else None)
        rep = summary(scen, {method: res})
        return {"status": "done", "case": case.name, "method": method, "seed": seed,
                "wall_s": time.perf_counter() - t0, "burns_truth": rep["burns"], "result": rep["methods"][method],
                "errors_drawn": rep["errors"]["drawn"], "durations_s": [b.duration for b in case.burns],
                "series": _series(res)}
    except Exception as exc:            # a task's failure is recorded; the campaign goes on
        return {"status": "failed", "case": case.name, "method": method, "seed": seed,
                "wall_s": time.perf_counter() - t0, "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=6)}


def campaign_stage(camp: CampaignJob, ctx) -> dict:
    """Run the campaign's tasks whose records are missing or stale; record each as it finishes."""
    records = Records(ctx.path)
    todo, skipped = [], 0
    weight = {"precise": 3, "no-calibration": 3, "precise-ekf": 3, "detection": 3, "operational": 1, "telemetry": 0}
    for name in camp.order:                 # case, seed, method: a process builds each scenario once
        job = camp.jobs[name]
        for seed in camp.seeds:
            for method in camp.methods:
                key, digest = task_name(name, method, seed), settings_digest(job.digest, method, seed)
                if records.get(key, digest) is not None:
                    skipped += 1
                else:
                    todo.append((Task(key, campaign_task, (job, method, seed), weight=weight.get(method, 1)), digest))
    digests = {t.key: d for t, d in todo}
    ctx.progress.say(f"campaign {camp.name}: {len(todo)} tasks to run, {skipped} already done -> {ctx.path}")
    failed = []

    def record(task, result):
        if isinstance(result, dict):
            records.put(task.key, digests[task.key], result)
        else:                                   # the worker itself died
            result = {"status": "failed", "case": task.args[0].case.name, "method": task.args[1],
                      "seed": task.args[2], "error": result.error}
            records.put(task.key, digests[task.key], result)
        if result.get("status") != "done":
            failed.append(result)
            ctx.progress.say(f"task {result['case']} {result['method']} seed {result['seed']} FAILED: "
                             f"{result.get('error')}")
    t0 = time.perf_counter()
    ctx.runner.run([t for t, _ in todo], ctx.progress, unit="task", desc="campaign", on_error="return",
                   on_result=record)
    if failed:                                  # the stage is not done: a rerun retries the failed tasks
        ctx.stage.status, ctx.stage.message = "failed", f"{len(failed)} task(s) failed"
    return {"ran": len(todo), "skipped": skipped, "failed": len(failed), "wall_s": time.perf_counter() - t0,
            "workers": ctx.runner.used_workers, "serial": ctx.runner.backend == "inline",
            "failures": [{k: f.get(k) for k in ("case", "method", "seed", "error")} for f in failed]}
