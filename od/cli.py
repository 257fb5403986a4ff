"""Command line: ``od simulate [JOB.toml]`` (and ``python -m od``)."""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def _positive(text):
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def _non_negative(text):
    v = float(text)
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return v


def _finite(text):
    v = float(text)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def build_parser():
    p = argparse.ArgumentParser(prog="od", description="Orbit determination toolkit (odkit)")
    p.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="propagate the satellites of a job and write ephemerides and plots")
    s.add_argument("job", nargs="?", help="job file (TOML); default: the embedded GRACE-like pair")
    s.add_argument("-o", "--output", help="base folder for the run folder (default: the job's output_dir, 'runs')")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    s.add_argument("--print-default", action="store_true", help="print the embedded default job and exit")
    c = sub.add_parser("calibrate", help="maneuver calibration: truth, tracking, and the telemetry, operational and precise methods")
    c.add_argument("job", nargs="?", help="calibration job (TOML); default: the 29 September 2004 GRACE case")
    c.add_argument("-o", "--output", help="base folder for the run folder (default: 'runs')")
    c.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    c.add_argument("--seed", type=int, help="the seed of the errors and tracking noise (default: scenario.seed)")
    c.add_argument("--print-default", action="store_true", help="print the embedded default job and exit")
    fo = sub.add_parser("formation", help="the GRACE formation flight-dynamics study (tables, figures, report)")
    fo.add_argument("-o", "--output", help="base folder for the run folder (default: 'runs')")
    fo.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    fo.add_argument("job", nargs="?", help="TOML job with a [formation] table (default: the paper's scenario)")
    fo.add_argument("--print-default", action="store_true", help="print the embedded default job and exit")
    fo.add_argument("--cycle-days", type=_non_negative, default=None,
                    help="days of the full-force-model drift cycle (0: skip; ~1.1 s per simulated day)")
    fo.add_argument("--density-scale", type=_positive, default=None,
                    help="run one drift cycle with this factor on the NRLMSISE-00 density (2.49: the paper's "
                         "2.35e-12 kg/m3 at 500 km; 1: MSIS with the real 2002 flux); default: the job's cycles")
    fo.add_argument("--db-model", choices=("constant", "pitch2"), default=None,
                    help="run one drift cycle with this differential ballistic coefficient: held at its "
                         "260 km value or following the pitch angle as c*pitch^2; default: the job's cycles")
    ca = sub.add_parser("campaign", help="a maneuver-calibration campaign (cases x methods x seeds) on Dask")
    ca.add_argument("job", help="campaign job (TOML) with [campaign] and [[cases]], e.g. data/jobs/campaign_table1.toml")
    ca.add_argument("-o", "--output", help="base folder of the campaign folder (default: the job's output_dir, 'runs')")
    ca.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    ca.add_argument("--workers", type=int, help="local cluster worker processes (default: one per core)")
    ca.add_argument("--serial", action="store_true", help="run the tasks in this process, one after another")
    ca.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g = sub.add_parser("grm", help="the GRM orbit simulation study: truth orbits, nominal fit, SST, gravity recovery")
    g.add_argument("job", nargs="?", help="GRM job (TOML); default: the study's set-up, data/jobs/grm_study.toml")
    g.add_argument("-o", "--output", help="base folder of the study folder (default: the job's output_dir, 'runs')")
    g.add_argument("--stage", choices=("truth", "nominal", "sst", "recovery"), help="run this stage only")
    g.add_argument("--redo", action="store_true", help="run the stage(s) again even if done")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.add_argument("--print-default", action="store_true", help="print the study's default job and exit")
    d = sub.add_parser("dragfree", help="GRM drag-free control: the DISCOS thruster algorithm, the attitude law, the "
                                        "fuel budget, the adaptive switch, the mission integrated directly")
    d.add_argument("job", nargs="?", help="drag-free job (TOML); default: the study's six cases, data/jobs/dragfree.toml")
    d.add_argument("-o", "--output", help="base folder of the run folder (default: the job's output_dir, 'runs')")
    d.add_argument("--mission", action="store_true", help="also integrate the six-month mission directly (~15 min "
                                                            "per activity level, the levels in parallel)")
    d.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    d.add_argument("--print-default", action="store_true", help="print the study's default job and exit")
    ft = sub.add_parser("fit", help="orbit determination from tracking files (ILRS CRD, SINEX stations, CPF a-priori)")
    ft.add_argument("job", nargs="?", help="fit job (TOML); default: LAGEOS-2 from real laser ranges, "
                                           "data/jobs/lageos2_fit.toml")
    ft.add_argument("-o", "--output", help="base folder of the run folder (default: the job's output_dir, 'runs')")
    ft.add_argument("--validate", help="a tracking file whose ranges are predicted from the fitted orbit, not fitted")
    ft.add_argument("--fit-until", help="fit only the ranges before this UTC time (ISO); with --validate on the same "
                                        "file the rest are predicted")
    ft.add_argument("--ablation", action="store_true", help="fit again with each correction switched off in turn")
    ft.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    ft.add_argument("--print-default", action="store_true", help="print the default job and exit")
    tle = sub.add_parser("tle", help="two-line elements")
    tsub = tle.add_subparsers(dest="tle_command", required=True)
    f = tsub.add_parser("fit", help="fit SGP4 mean elements to an ephemeris file or a job's propagation")
    src = f.add_mutually_exclusive_group(required=True)
    src.add_argument("--ephemeris", help="ephemeris file: odkit CSV (GCRF, SI) or CCSDS OEM (GCRF/EME2000, UTC)")
    src.add_argument("--job", help="simulate job (TOML): propagate its satellite and fit")
    f.add_argument("--satellite", help="satellite name in the job (default: the first)")
    f.add_argument("--start", type=_non_negative, default=0.0, help="fit start, seconds past the ephemeris/job epoch")
    f.add_argument("--orbits", type=_positive, default=6.0, help="fit span in revolutions (default 6, as in the GRACE paper)")
    f.add_argument("--step", type=_positive, default=600.0, help="sampling [s] (default 600)")
    f.add_argument("--bstar", type=_finite, default=None, help="fix B* at this value instead of fitting it")
    f.add_argument("--satnum", type=int, default=99999)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from models.forces import ReentryError
    from models.gravity import ICGEMError
    from models.propagation import PropagationError

    from od.apps.jobs import DEFAULT_SIMULATE, JobError
    try:
        if args.command == "simulate":
            if args.print_default:
                print(DEFAULT_SIMULATE.read_text())
                return 0
            from od.apps.simulate import main as simulate_main
            return simulate_main(args)
        if args.command == "formation":
            from od.apps.formation_job import DEFAULT_FORMATION, main as formation_main
            if args.print_default:
                print(DEFAULT_FORMATION.read_text())
                return 0
            return formation_main(args)
        if args.command == "campaign":
            if args.workers is not None and args.workers < 1:
                raise JobError(f"--workers must be at least 1, got {args.workers}")
            from od.apps.calibration.campaign import main as campaign_main
            return campaign_main(args)
        if args.command == "grm":
            from od.apps.grm.job import DEFAULT_GRM
            if args.print_default:
                print(DEFAULT_GRM.read_text())
                return 0
            from od.apps.grm.run import main as grm_main
            return grm_main(args)
        if args.command == "dragfree":
            from od.apps.dragfree.job import DEFAULT_DRAGFREE
            if args.print_default:
                print(DEFAULT_DRAGFREE.read_text())
                return 0
            from od.apps.dragfree.run import main as dragfree_main
            return dragfree_main(args)
        if args.command == "fit":
            from od.apps.fit import DEFAULT_FIT, main as fit_main
            if args.print_default:
                print(DEFAULT_FIT.read_text())
                return 0
            return fit_main(args)
        if args.command == "tle":
            from od.apps.tle import main as tle_main
            return tle_main(args)
        if args.command == "calibrate":
            from od.apps.calibrate import DEFAULT_CALIBRATE, main as calibrate_main
            if args.print_default:
                print(DEFAULT_CALIBRATE.read_text())
                return 0
            return calibrate_main(args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"od {args.command}: interrupted; no results were written", file=sys.stderr)
        return 130
    except (JobError, ICGEMError, ReentryError, PropagationError, np.linalg.LinAlgError, ValueError,
            RuntimeError, OSError) as exc:
        if args.debug:
            raise
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, OSError) and getattr(exc, "filename", None):
            text = f"{exc.strerror or type(exc).__name__}: {exc.filename}"
        print(f"od {args.command}: error: {text}", file=sys.stderr)
        return 2
    except Exception as exc:                     # a fault of the toolkit, not of the input
        if args.debug:
            raise
        print(f"od {args.command}: internal error ({type(exc).__name__}: {exc}); run with --debug for the "
              "traceback and report it", file=sys.stderr)
        return 3
    return 1


if __name__ == "__main__":
    raise SystemExit(main())
