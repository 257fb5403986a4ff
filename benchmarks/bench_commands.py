"""The wall time of each command on its embedded default job (the README's commands table).

Each command runs in a process of its own, as a user runs it (``python -m od ...``, imports and
numba's cached compilation included), writing into a temporary folder.  The commands measured by
other benchmarks are left to them: ``od calibrate`` (``bench_batch.py``), ``od tle fit``
(``bench_tle.py``) and the Sentinel-3A case (``bench_sentinel3a.py``).
Run: python benchmarks/bench_commands.py [NAME ...]
"""
import os
import subprocess
import sys
import tempfile
import time

from results import ROOT, figure, record

#: (key, the command's arguments, what it runs)
COMMANDS = (
    ("fit", ["fit"], "`od fit`: LAGEOS-2 laser ranges (the default job)"),
    ("fit_gps", ["fit", "data/jobs/grace_b_gps_fit.toml"], "`od fit data/jobs/grace_b_gps_fit.toml`: GRACE-B's GPS day"),
    ("simulate", ["simulate"], "`od simulate`: the default scenario"),
    ("formation", ["formation"], "`od formation`: the GRACE formation study"),
    ("campaign_quick", ["campaign", "data/jobs/campaign_table1.toml", "--quick"],
     "`od campaign data/jobs/campaign_table1.toml --quick`: one case, 6 h"),
    ("grm_quick", ["grm", "--quick"], "`od grm --quick`: the GRM study on a quarter of a day"),
    ("dragfree", ["dragfree"], "`od dragfree`: the drag-free cases (no six-month mission)"),
)


def main():
    want = set(sys.argv[1:])
    figs = {}
    env = dict(os.environ, MPLBACKEND="Agg")
    for key, args, label in COMMANDS:
        if want and key not in want:
            continue
        with tempfile.TemporaryDirectory(prefix="odbench-") as out:
            t0 = time.perf_counter()
            run = subprocess.run([sys.executable, "-m", "od", *args, "-q", "-o", out], cwd=ROOT, env=env,
                                 capture_output=True, text=True)
            wall = time.perf_counter() - t0
        if run.returncode != 0:
            print(f"{key}: exit {run.returncode}\n{run.stderr[-2000:]}")
            continue
        print(f"{label}: {wall:.1f} s", flush=True)
        figs[f"{key}_s"] = figure(wall, "s", label, "")
    print(f"wrote {record('bench_commands', figs)}")


if __name__ == "__main__":
    main()
