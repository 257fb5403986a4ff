"""Campaign throughput: the same small calibration campaign run serially in this process, on two
forked local worker processes, then on a local Dask cluster of 1 and of 2 single-threaded worker
processes (fresh folders each time; the study's one runner behind each).

Four 6 h cases of the embedded calibration job (burns of 24.5, 64.3, 174.5 and 611.2 s, 40x40
truth, 30x30 estimation) x telemetry, operational and precise = 12 tasks.  Prints the wall times
and the speed-up of each cluster over the serial run.  Dask's workers run NumPy's BLAS on one thread
each, where the serial run's BLAS uses every core: the batch fits are BLAS-bound, so on one machine
the cluster's gain is the parallel remainder (truth, tracking, Python) and its isolation, resumability
and reach to a real cluster rather than raw speed.  The full Table 1 campaign
(`od campaign data/jobs/campaign_table1.toml`) prints its own wall time in its report.
Run: python benchmarks/bench_campaign.py
"""
import tempfile
import time
from pathlib import Path

from od.apps.calibration import CAMPAIGN
from od.apps.calibration.campaign import load_campaign
from od.apps.study import Runner, run_study
from results import figure, record

CASES = "".join(f"""
[[cases]]
name = "c{k}"
scenario = {{ epoch = "2004-09-29T00:00:00", duration_h = 6.0 }}
truth = {{ degree = 40, order = 40 }}
estimation = {{ degree = 30, order = 30 }}
[[cases.burns]]
start = "2004-09-29T03:00:00"
duration = {d}
thrust = 0.08
""" for k, d in enumerate((24.5, 64.3, 174.5, 611.2)))
JOB = """
[campaign]
name = "bench"
base = "default_calibrate.toml"
methods = ["telemetry", "operational", "precise"]
seeds = [1]
""" + CASES


def main():
    tmp = Path(tempfile.mkdtemp())
    job = tmp / "bench.toml"
    job.write_text(JOB)
    camp = load_campaign(job)
    times = {}
    runners = (("serial", Runner(serial=True)), ("2 processes", Runner(workers=2)),
               ("1 worker", Runner(workers=1, scheduler="local")), ("2 workers", Runner(workers=2, scheduler="local")))
    for label, runner in runners:
        t0 = time.perf_counter()
        folder = run_study(CAMPAIGN, camp, tmp / label.replace(" ", "_"), runner=runner, log=lambda *a: None)
        times[label] = time.perf_counter() - t0
        out = folder.results("tasks")
        assert not out["failed"], out["failures"]
        print(f"{label:>11s}: {out['ran']} tasks in {times[label]:.1f} s")
    print(f"speed-up over serial: 2 processes {times['serial'] / times['2 processes']:.2f}x, 1 Dask worker "
          f"{times['serial'] / times['1 worker']:.2f}x, 2 workers {times['serial'] / times['2 workers']:.2f}x; "
          f"2 workers over 1: {times['1 worker'] / times['2 workers']:.2f}x")
    figs = {"serial_s": figure(times["serial"], "s", "12 calibration tasks (4 cases x 3 methods, 6 h arcs), serial", "")}
    for label in ("2 processes", "1 worker", "2 workers"):
        key = label.replace(" ", "_")
        what = "two local worker processes" if label == "2 processes" else f"a local Dask cluster of {label}"
        figs[f"{key}_speedup"] = figure(times["serial"] / times[label], "x", f"the same on {what}, over serial", "",
                                        better="higher")
    print(f"wrote {record('bench_campaign', figs)}")


if __name__ == "__main__":
    main()
