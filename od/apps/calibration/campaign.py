"""`od campaign JOB.toml`: many calibration cases, methods and seeds as Dask tasks.

A campaign job names a base calibration job and lists cases (``[[cases]]``), each overriding the
base's tables (epoch, burns, satellite, tracking gaps, ...).  One task per case, method and seed:
each rebuilds its scenario from the seed (the same truth and data for every method of a case and
seed), runs one method and writes its result atomically to ``tasks/<case>__<method>__s<seed>.json``
in the campaign folder.  A rerun skips the tasks whose result is there, so an interrupted campaign
resumes; a failed task is recorded (and retried on the next run) without stopping the others.

The tasks run on a local Dask cluster (one single-threaded worker process per core) or, with
``--scheduler ADDRESS``, on a running cluster unchanged; ``--serial`` runs them in this process.
The campaign report (``report.md``, ``campaign.csv``, ``table1.csv`` and the figures of seed 001)
is rebuilt from the task files at the end of every run.
"""
from __future__ import annotations

import copy
import os
import time
import traceback
from pathlib import Path

from models.files import safe_filename, write_json

from ..jobs import JobError, check_table, checked_name, read_toml
from .job import BOOTSTRAP_METHODS, ERROR_SOURCES, METHODS, check_calibration_job

CAMPAIGN_SCHEMA = {"name": (str, True), "base": (str, True), "methods": (list, False), "seeds": (list, False),
                   "output_dir": (str, False), "budget": (bool, False), "cases_from": (str, False)}
#: [errors] keys that set how a source behaves rather than its size: kept with the source they shape
SHAPE_KEYS = {"gps_products": ("gps_error_correlation_s",), "atmosphere": ("density_correlation_h",)}
CASE_KEYS = {"name", "paper", "scenario", "satellite", "burns", "thrusters", "telemetry", "errors", "truth",
             "estimation", "baseline", "operational", "tracking"}
PAPER_KEYS = {"slr_points": (int, False), "slr_no_calibration_cm": ((int, float), False),
              "slr_calibrated_cm": ((int, float), False), "note": (str, False)}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_campaign(path) -> dict:
    """Read and check a campaign job: its [campaign] table, the base job, and every case as a checked
    calibration job (a case's error names the case and the key)."""
    p = Path(path)
    raw = read_toml(p)
    unknown = set(raw) - {"campaign", "cases"}
    if unknown:
        raise JobError(f"{p}: unknown section(s) {sorted(unknown)}; a campaign has [campaign] and [[cases]]")
    if "campaign" not in raw:
        raise JobError(f"{p}: missing section [campaign]")
    camp = raw["campaign"]
    check_table(camp, CAMPAIGN_SCHEMA, "campaign", p)
    checked_name(camp["name"], "campaign.name", p)
    methods = camp.get("methods", ["telemetry", "operational", "precise", "no-calibration"])
    for m in methods:
        if m not in METHODS:
            raise JobError(f"{p}: 'campaign.methods': unknown method {m!r}; known: {', '.join(METHODS)}")
    seeds = camp.get("seeds", [1])
    if not seeds or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise JobError(f"{p}: 'campaign.seeds' must be a list of integers, got {seeds!r}")
    base_path = (p.parent / camp["base"]) if not Path(camp["base"]).is_absolute() else Path(camp["base"])
    if not base_path.exists():
        from models.files import DATA_DIR
        alt = DATA_DIR / "jobs" / camp["base"]
        if not alt.exists():
            raise JobError(f"{p}: 'campaign.base': no calibration job {camp['base']!r} next to the campaign "
                           f"or among the shipped jobs")
        base_path = alt
    base = read_toml(base_path)
    cases = list(raw.get("cases", []))
    if "cases_from" in camp:                       # the cases of another campaign job, then this file's
        other = p.parent / camp["cases_from"]
        if not other.exists():
            raise JobError(f"{p}: 'campaign.cases_from': no campaign job {camp['cases_from']!r} next to this one")
        cases = list(read_toml(other).get("cases", [])) + cases
    if not isinstance(cases, list) or not cases:
        raise JobError(f"{p}: a campaign needs one or more [[cases]]")
    jobs, papers, names = {}, {}, []
    for k, c in enumerate(cases):
        where = f"cases[{k}]"
        if not isinstance(c, dict) or "name" not in c:
            raise JobError(f"{p}: '{where}' needs a name")
        bad = set(c) - CASE_KEYS
        if bad:
            raise JobError(f"{p}: unknown key(s) {sorted(bad)} in '{where}' ({c['name']}); allowed: "
                           f"{', '.join(sorted(CASE_KEYS))}")
        name = checked_name(c["name"], f"{where}.name", p)
        if name in names:
            raise JobError(f"{p}: '{where}.name' {name!r} repeats an earlier case")
        names.append(name)
        papers[name] = dict(c.get("paper", {}))
        check_table(papers[name], PAPER_KEYS, f"{where}.paper", p)
        over = {kk: vv for kk, vv in c.items() if kk not in ("name", "paper")}
        job = _merge(base, over)
        if "burns" in c:
            job["burns"] = copy.deepcopy(c["burns"])
        job.setdefault("scenario", {})["name"] = name
        job["scenario"]["methods"] = list(methods)
        try:
            jobs[name] = check_calibration_job(job, f"{p} [{where} {name}]")
        except JobError as exc:
            raise JobError(str(exc)) from None
    variants = {}
    if camp.get("budget", False):
        jobs, names, papers = _budget_variants(jobs, names, papers, p, variants)
    return {"path": str(p), "name": camp["name"], "methods": list(methods), "seeds": list(seeds),
            "output_dir": camp.get("output_dir", "runs"), "jobs": jobs, "paper": papers, "order": names,
            "variants": variants}


def _budget_variants(jobs, names, papers, p, variants):
    """An error budget: each case once per error source alone, once with all and once with none."""
    out_jobs, out_names, out_papers = {}, [], {}
    for name in names:
        raw = {k: v for k, v in jobs[name].items() if not k.startswith("_")}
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
            out_jobs[vname] = check_calibration_job(job, f"{p} [{vname}]")
            out_names.append(vname)
            out_papers[vname] = papers.get(name, {})
            variants[vname] = (name, source)
    return out_jobs, out_names, out_papers


def task_name(case, method, seed):
    return safe_filename(f"{case}__{method}__s{seed}", "task")


def run_task(job: dict, method: str, seed: int, out_file: str) -> dict:
    """One task (runs in a worker): the scenario of (case, seed), one method, the result written
    atomically.  Never raises: a failure is returned (and written under ``failed/``)."""
    from .methods import bootstrap_state
    from .run import run_method, summary
    from .scenario import make_scenario
    t0 = time.perf_counter()
    case = job["_case"]
    try:
        sc = make_scenario(job, seed)
        x0 = bootstrap_state(sc) if method in BOOTSTRAP_METHODS else None
        res = run_method(method, sc, x0)
        rep = summary(sc, {method: res})
        out = {"status": "done", "case": case.name, "method": method, "seed": seed,
               "wall_s": time.perf_counter() - t0, "burns_truth": rep["burns"], "result": rep["methods"][method],
               "errors_drawn": rep["errors"]["drawn"], "durations_s": [b.duration for b in case.burns],
               "series": _series(res)}
        write_json(out_file, out)
        return out
    except Exception as exc:            # a task's failure is reported; the campaign goes on
        out = {"status": "failed", "case": case.name, "method": method, "seed": seed,
               "wall_s": time.perf_counter() - t0, "error": f"{type(exc).__name__}: {exc}",
               "traceback": traceback.format_exc(limit=6)}
        failed = Path(out_file).parent.parent / "failed" / Path(out_file).name
        failed.parent.mkdir(exist_ok=True)
        write_json(failed, out)
        return out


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


def run_campaign(camp: dict, out_base=None, scheduler=None, workers=None, serial=False, progress=True,
                 log=print) -> dict:
    """Run the campaign's missing tasks and rebuild its report; returns {"folder", "ran", "skipped",
    "failed", "wall_s", "workers"}."""
    folder = Path(out_base or camp["output_dir"]) / camp["name"]
    (folder / "tasks").mkdir(parents=True, exist_ok=True)
    todo, skipped = [], 0
    for name in camp["order"]:
        for method in camp["methods"]:
            for seed in camp["seeds"]:
                f = folder / "tasks" / (task_name(name, method, seed) + ".json")
                if f.exists():
                    skipped += 1
                else:
                    todo.append((name, method, seed, str(f)))
    # the heavy tasks first, so the short ones fill the gaps at the end
    weight = {"precise": 3, "no-calibration": 3, "precise-ekf": 3, "operational": 1, "telemetry": 0}
    todo.sort(key=lambda x: -weight.get(x[1], 1))
    log(f"campaign {camp['name']}: {len(todo)} tasks to run, {skipped} already done -> {folder}")
    t0 = time.perf_counter()
    results, n_workers = [], 1
    bar = _bar(len(todo), progress)
    if todo and serial:
        for name, method, seed, f in todo:
            results.append(run_task(camp["jobs"][name], method, seed, f))
            _tick(bar, results[-1], log)
    elif todo:
        from dask.distributed import Client, LocalCluster, as_completed
        cluster = None
        if scheduler:
            client = Client(scheduler)
        else:
            n = workers or os.cpu_count() or 1
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=40)
            client = Client(cluster)
        try:
            n_workers = len(client.scheduler_info()["workers"])
            futures = [client.submit(run_task, camp["jobs"][name], method, seed, f, key=Path(f).stem, pure=False)
                       for name, method, seed, f in todo]
            for fut in as_completed(futures):
                try:
                    r = fut.result()
                except Exception as exc:      # the worker itself died: recorded, the others go on
                    r = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "case": fut.key}
                results.append(r)
                _tick(bar, r, log)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0
    failed = [r for r in results if r.get("status") != "done"]
    from .campaign_report import write_campaign_report
    write_campaign_report(camp, folder, {"wall_s": wall, "workers": n_workers, "ran": len(results),
                                         "skipped": skipped, "failed": len(failed), "serial": bool(serial)})
    return {"folder": folder, "ran": len(results), "skipped": skipped, "failed": failed, "wall_s": wall,
            "workers": n_workers}


def _bar(n, progress):
    if not progress or not n:
        return None
    from tqdm import tqdm
    return tqdm(total=n, unit="task", desc="campaign")


def _tick(bar, r, log):
    if bar is not None:
        bar.update(1)
    if r.get("status") != "done":
        msg = f"task {r.get('case')} {r.get('method', '')} seed {r.get('seed', '')} FAILED: {r.get('error')}"
        (bar.write if bar is not None else log)(msg)


def main(args) -> int:
    camp = load_campaign(args.job)
    out = run_campaign(camp, args.output, args.scheduler, args.workers, args.serial, progress=not args.quiet)
    print(f"od campaign: {camp['name']}: {out['ran']} tasks run ({len(out['failed'])} failed), {out['skipped']} "
          f"skipped, in {out['wall_s']:.1f} s on {out['workers']} worker(s)")
    for r in out["failed"]:
        print(f"  FAILED {r.get('case')} {r.get('method', '')} seed {r.get('seed', '')}: {r.get('error')}")
    print(f"wrote {out['folder']}/report.md")
    return 1 if out["failed"] else 0
