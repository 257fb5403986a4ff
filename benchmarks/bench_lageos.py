"""LAGEOS-2 from real laser ranges (11-14 February 2016): the fit and its variants.

The job's fit (batch, a bias per station) and the same ranges with a bias per pass, with
once-per-rev empirical accelerations, and with the EKF+RTS instead of the batch; each with its
post-fit RMS, Cr and the orbit against the CPF prediction.  The held-out test: the ranges before
14 February 03:00 fitted, the 25 after predicted (`--fit-until ... --validate`), for the job's fit and
the one with empirical accelerations.  Targets: <= 2 cm post-fit (a careful Orekit fit 2.3 cm), the
held-out passes <= 5 cm (Orekit 6.1 cm).
Run: python benchmarks/bench_lageos.py
"""
import tempfile
import time
from pathlib import Path

from models.files import DATA_DIR
from od.apps.fit import STUDY, load_any_fit_job
from od.apps.study import run_study
from results import figure, record

JOB = DATA_DIR / "jobs" / "lageos2_fit.toml"
HOLD = {"fit.fit_until": "2016-02-14T03:00", "fit.validate": str(DATA_DIR / "slr" / "lageos2-2016" / "lageos2_20160214.npt")}
VARIANTS = (("batch", "the job's fit (batch, a bias per station)", {}),
            ("pass_bias", "a bias per pass", {"measurement.bias": "pass"}),
            ("empirical", "once-per-rev empirical accelerations", {"force_model.empirical": "once-per-rev"}),
            ("ekf", "the EKF+RTS instead of the batch", {"fit.estimator": "ekf"}))


def _run(overrides):
    job = load_any_fit_job(JOB, overrides)
    t0 = time.perf_counter()
    folder = run_study(STUDY, job, Path(tempfile.mkdtemp(prefix="odbench-")), log=lambda *a: None)
    return folder.results("fit"), time.perf_counter() - t0


def main():
    figs = {}
    for key, label, over in VARIANTS:
        out, wall = _run(over)
        r, cr = out["residuals"], out["parameters"]["srp.Cr"]
        st = ", ".join(f"{s} {v['rms_m'] * 100:.2f}" for s, v in r["stations"].items())
        print(f"{label}: {r['count']} ranges, RMS {r['rms_m'] * 100:.2f} cm ({st} cm), Cr {cr['value']:.3f} +- "
              f"{cr['sigma']:.3f}, CPF 3D {out['cpf']['rms_3d_m']:.2f} m; {wall:.1f} s", flush=True)
        figs[f"{key}_rms_cm"] = figure(r["rms_m"] * 100, "cm", f"{label}: post-fit RMS, per station; Cr; the orbit "
                                       "against the CPF (3D RMS)", "<= 2 cm (Orekit careful 2.3 cm)" if key == "batch"
                                       else "", text=f"{r['rms_m'] * 100:.2f} cm ({st} cm); Cr {cr['value']:.3f} +- "
                                       f"{cr['sigma']:.3f}; {out['cpf']['rms_3d_m']:.2f} m")
        if key in ("batch", "empirical"):
            held, _ = _run({**over, **HOLD})
            v = held["validation"]
            print(f"  held out: {v['count']} ranges predicted to {v['rms_m'] * 100:.2f} cm", flush=True)
            figs[f"{key}_held_out_cm"] = figure(v["rms_m"] * 100, "cm", f"... {v['count']} held-out ranges predicted "
                                                "(fitted until 14 Feb 03:00), RMS", "<= 5 cm (Orekit careful 6.1 cm)")
    print(f"wrote {record('bench_lageos', figs)}")


if __name__ == "__main__":
    main()
