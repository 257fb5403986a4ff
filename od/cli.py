"""The command line, ``od <study> ...`` (and ``python -m od``): built from the table of studies.

Each entry of :func:`studies` is a :class:`od.apps.study.Study`: its command, its job, its stages,
its options.  Every study gets the same arguments (job, ``-o``, ``-q``, ``--redo``, ``--stage``,
``--print-default`` and, when it runs tasks, ``--workers``, ``--serial``, ``--scheduler``) and the
same error handling: bad input ends in one line naming the file and line or the job key, exit 2;
an interrupt says what was kept, exit 130.
"""
from __future__ import annotations

import argparse
import contextlib
import warnings
import sys

import numpy as np


def studies() -> dict:
    """The table of studies: command -> Study."""
    from od.apps.calibration import CALIBRATE, CAMPAIGN
    from od.apps.dragfree import STUDY as dragfree
    from od.apps.fit import STUDY as fit
    from od.apps.formation import STUDY as formation
    from od.apps.grm import STUDY as grm
    from od.apps.simulate import STUDY as simulate
    from od.apps.tle import STUDY as tle
    return {s.name: s for s in (simulate, CALIBRATE, CAMPAIGN, formation, grm, dragfree, fit, tle)}


def build_parser(table=None):
    from od.apps.study.study import add_study_arguments
    p = argparse.ArgumentParser(prog="od", description="Orbit determination toolkit (odkit)")
    p.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    from od import __version__
    p.add_argument("--version", action="version", version=f"odkit {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for study in (table or studies()).values():
        sp = sub.add_parser(study.name, help=study.help, description=study.description or study.help)
        if study.subcommand:
            sp = sp.add_subparsers(dest=f"{study.name}_command", required=True).add_parser(study.subcommand,
                                                                                           help=study.help)
        add_study_arguments(sp, study)
    return p


def _one_line(exc) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if isinstance(exc, OSError) and getattr(exc, "filename", None) and exc.filename not in text:
        text = f"{exc.strerror or type(exc).__name__}: {exc.filename}"
    return text


@contextlib.contextmanager
def _input_warnings(command):
    """Input warnings (an input accepted, but not as it should be) as one line each on stderr, each once."""
    from models.files import InputWarning
    with warnings.catch_warnings():
        warnings.simplefilter("default", InputWarning)
        shown = warnings.showwarning
        said = set()

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, InputWarning):
                print(f"od {command}: warning: {message}", file=sys.stderr)
            elif category.__name__ == "ErfaWarning" and "dubious year" in str(message):
                if "dubious year" not in said:
                    said.add("dubious year")
                    print(f"od {command}: warning: a date beyond the leap-second table (erfa: 'dubious year'): "
                          "UTC-TAI is taken as its last value", file=sys.stderr)
            else:
                shown(message, category, filename, lineno, file, line)
        warnings.showwarning = show
        yield


def main(argv=None) -> int:
    table = studies()
    args = build_parser(table).parse_args(argv)
    from models.forces import ReentryError
    from models.gravity import ICGEMError
    from models.propagation import PropagationError
    from od.apps.study import JobError, TaskError
    from od.apps.study.study import run_command
    try:
        with _input_warnings(args.command):
            return run_command(table[args.command], args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"od {args.command}: interrupted; the stages and task records that had finished are kept, "
              "nothing half-written", file=sys.stderr)
        return 130
    except (JobError, TaskError, ICGEMError, ReentryError, PropagationError, np.linalg.LinAlgError, ValueError,
            RuntimeError, OSError) as exc:
        if args.debug:
            raise
        print(f"od {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:                     # a fault of the toolkit, not of the input
        if args.debug:
            raise
        print(f"od {args.command}: internal error ({type(exc).__name__}: {exc}); run with --debug for the "
              "traceback and report it", file=sys.stderr)
        return 3


if __name__ == "__main__":
    raise SystemExit(main())
