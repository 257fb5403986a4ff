"""The GRM ground-track repeat (Table 3.3) with the study's reference orbits and with references
designed for the substitute field: ``od grm --stage truth`` then ``--stage design`` on the study's
job (32 days, 360x360, both satellites side by side), as a user runs them.  The study's Table 2.1
states were designed for OSU86F; the design stage redesigns them for GGM05S + Kaula.
Run: python benchmarks/bench_grm_design.py   (about 10 minutes on 2 cores)
"""
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results import ROOT, figure, record

STUDY = {"GRM-1": (1.78, 0.233), "GRM-2": (2.524, 0.33072)}     # Table 3.3: ground-track [km], time [s] errors


def main():
    with tempfile.TemporaryDirectory(prefix="odbench-") as out:
        walls = {}
        for stage in ("truth", "design"):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "od", "grm", str(ROOT / "data" / "jobs" / "grm_study.toml"),
                            "--stage", stage, "-q", "-o", out], cwd=ROOT, check=True)
            walls[stage] = time.perf_counter() - t0
        res = {s: json.loads((Path(out) / "grm-study" / s / "stage.json").read_text())["results"]
               for s in ("truth", "design")}
    figs = {}
    for name, (km, s) in STUDY.items():
        t, d = res["truth"][name], res["design"][name]
        print(f"{name}: the study's references {t['groundtrack_error_km']:.2f} km / {t['time_error_s']:.2f} s; "
              f"designed ({d['velocity_change_mm_s']:+.3f} mm/s) {d['groundtrack_error_km']:.2f} km / "
              f"{d['time_error_s']:.3f} s; study {km} km / {s} s")
        figs[f"{name}_study_refs_km"] = figure(t["groundtrack_error_km"], "km", f"{name}: 32-day ground-track / time "
                                               "error, the study's Table 2.1 states (designed for OSU86F)",
                                               f"study {km} km / {s} s",
                                               text=f"{t['groundtrack_error_km']:.1f} km / {t['time_error_s']:.2f} s")
        figs[f"{name}_designed_km"] = figure(d["groundtrack_error_km"], "km", f"{name}: the same with the states "
                                             f"designed for this field (velocity {d['velocity_change_mm_s']:+.3f} mm/s)",
                                             f"study {km} km / {s} s",
                                             text=f"{d['groundtrack_error_km']:.2f} km / {d['time_error_s']:.3f} s")
    figs["wall_min"] = figure((walls["truth"] + walls["design"]) / 60, "min", "the truth and design stages", "")
    print(f"wrote {record('bench_grm_design', figs)}")


if __name__ == "__main__":
    main()
