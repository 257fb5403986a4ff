"""The shape every study has: a job, stages, a report and figures; and the command line built from it.

A :class:`Study` names its job loader, its stages (:class:`StageSpec`: a function of the job and a
:class:`StageContext` that writes into its stage folder and returns the numbers it measured), its
report (rebuilt from the stage records after every stage) and its command-line options, each laid
over one job key (``od calibrate --seed 3`` is ``scenario.seed = 3``), so that a stage's settings
digest covers what the command line changed too.

:func:`run_study` runs the stages in order: a stage whose record holds the digest of the current
settings is skipped (``--redo`` runs it again), a stage whose inputs are missing or were made with
other settings says which stage to run first, and each stage is written atomically
(:class:`~od.apps.study.folder.StudyFolder`).  Work that fans out goes through the study's
:class:`~od.apps.study.runner.Runner`, and messages through its
:class:`~od.apps.study.progress.Progress`.
"""
from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .folder import StageWriter, StudyFolder, settings_digest
from .progress import Progress
from .provenance import stamp_report
from .runner import Runner, interrupts_as_keyboard
from .schema import JobError

__all__ = ["Study", "StageSpec", "StageContext", "Option", "run_study", "add_study_arguments", "run_command",
           "stage_digest"]


@dataclass(frozen=True)
class Option:
    """A command-line option of a study, laid over the job key ``key`` ("table.key"); ``convert``
    turns the option's value into the key's value (a path into a string).  ``preset``: a flag that
    lays several keys at once ({"table.key": value}; ``key`` unused), under any option given beside it."""
    flags: tuple
    key: str
    help: str
    type: Callable | None = None
    action: str | None = None
    choices: tuple | None = None
    metavar: str | None = None
    convert: Callable | None = None
    preset: dict | None = None

    @property
    def dest(self) -> str:
        return self.flags[-1].lstrip("-").replace("-", "_")


@dataclass(frozen=True)
class StageSpec:
    """One stage: ``run(job, ctx) -> results`` (JSON-able numbers for the record and the report).

    ``tables``: the job tables the stage's own settings live in (None: every table); its digest
    covers those of every earlier stage too.  ``needs``: stages whose outputs it reads;
    ``uses``: stages it reads when they are there; ``enabled(job)``: whether the job asks for it;
    ``in_place``: the stage writes task records straight into its folder (kept when interrupted)."""
    name: str
    run: Callable
    tables: tuple | None = None
    needs: tuple = ()
    uses: tuple = ()
    enabled: Callable | None = None
    in_place: bool = False


@dataclass
class StageContext:
    """What a stage works with: its job, its (partial) folder, the study folder with the earlier
    stages, the task runner and the progress reporter."""
    job: object
    stage: StageWriter
    folder: StudyFolder
    runner: Runner
    progress: Progress

    @property
    def path(self) -> Path:
        return self.stage.path

    def input(self, stage: str) -> Path | None:
        """The folder of an earlier stage (None when it has not run)."""
        p = self.folder.stage_path(stage)
        return p if self.folder.record(stage) is not None else None

    def results(self, stage: str) -> dict | None:
        return self.folder.results(stage)


@dataclass(frozen=True)
class Study:
    """A study: see the module docstring.  ``report(job, folder, root)`` writes ``report.md`` (and any
    figure that spans stages) into ``root``; ``summary(job, folder) -> exit status`` prints the
    closing lines; ``tasks``: the study runs tasks (``--workers``, ``--serial``, ``--scheduler``)."""
    name: str
    help: str
    load: Callable
    stages: tuple
    default_job: Path | None = None
    report: Callable | None = None
    summary: Callable | None = None
    options: tuple = ()
    tasks: bool = True
    job_required: bool = False
    description: str = ""
    folder_name: Callable | None = None
    subcommand: str | None = None
    positional_job: bool = True
    inputs: Callable | None = None

    def stage(self, name: str) -> StageSpec:
        return next(s for s in self.stages if s.name == name)

    @property
    def stage_names(self) -> tuple:
        return tuple(s.name for s in self.stages)


def _stamps(paths) -> list:
    """(path, size, modification time) of input files: a changed input file changes the digest."""
    out = []
    for p in paths:
        try:
            st = Path(p).stat()
            out.append((str(p), st.st_size, st.st_mtime_ns))
        except OSError:
            out.append((str(p), None, None))
    return out


def stage_digest(study: Study, job, stage: str) -> str:
    """The settings digest of ``stage``: the job tables of it and of every stage before it, and the
    stamps of the study's input files (``Study.inputs``)."""
    names = study.stage_names
    tables = set()
    stamps = _stamps(study.inputs(job)) if study.inputs is not None else []
    for s in study.stages[:names.index(stage) + 1]:
        if s.tables is None:
            return settings_digest({k: job.raw.get(k) for k in sorted(job.raw)}, stamps)
        tables.update(s.tables)
    return settings_digest({k: job.raw.get(k) for k in sorted(tables)}, stamps)


def _check_inputs(study: Study, job, folder: StudyFolder, spec: StageSpec):
    for before in spec.needs:
        where = folder.stage_path(before)
        cmd = f"od {study.name} {job.path} --stage {before}"
        if folder.record(before) is None:
            raise JobError(f"the {spec.name} stage needs the {before} stage's output ({where}); run '{cmd}' first")
        if not folder.done(before, stage_digest(study, job, before)):
            raise JobError(f"the {before} stage in {where} ran with other job settings; run '{cmd}' again first")
    for before in spec.uses:
        if folder.record(before) is not None and not folder.done(before, stage_digest(study, job, before)):
            raise JobError(f"the {before} stage in {folder.stage_path(before)} ran with other job settings; run "
                           f"'od {study.name} {job.path} --stage {before}' again first")


def run_study(study: Study, job, base=None, stage: str | None = None, redo: bool = False,
              progress: Progress | None = None, runner: Runner | None = None, log=print) -> StudyFolder:
    """Run the study's stages (or the one ``stage``) in ``base`` (default: the job's output folder)."""
    progress = progress or Progress(quiet=True)
    runner = runner or Runner(serial=True)
    name = study.folder_name(job) if study.folder_name else job.name
    folder = StudyFolder(Path(base) if base is not None else job.output_dir, name, study.stage_names,
                         [s.name for s in study.stages if s.in_place])
    if stage is not None and stage not in study.stage_names:
        raise JobError(f"no stage {stage!r} in od {study.name}; its stages: {', '.join(study.stage_names)}")
    wanted = [stage] if stage else [s.name for s in study.stages if s.enabled is None or s.enabled(job)]
    label = study.name if study.subcommand is None else f"{study.name} {study.subcommand}"
    for name in wanted:
        spec = study.stage(name)
        digest = stage_digest(study, job, name)
        where = folder.stage_path(name)
        tag = f"od {label}" if folder.single else f"{label} {name}"
        if folder.done(name, digest) and not redo:
            log(f"{tag}: done already with these settings ({where}), skipped; --redo runs it again")
            continue
        _check_inputs(study, job, folder, spec)
        t0 = time.perf_counter()
        with folder.writing(name, digest) as w:
            if runner.backend == "dask" and runner.scheduler == "local":
                runner.scratch = w.path / ".dask-scratch"
            ctx = StageContext(job, w, folder, runner, progress)
            w.results = spec.run(job, ctx) or {}
            if folder.single and study.report is not None:
                study.report(job, folder, w.path)
            stamp_report(w.path / "report.md", job, label)
        log(f"{tag}: {time.perf_counter() - t0:.1f} s -> {where}")
        if not folder.single and study.report is not None:
            study.report(job, folder, folder.path)
            stamp_report(folder.path / "report.md", job, label)
    return folder


# ------------------------------------------------------------------------------ the command line
def _positive_int(text):
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return v


def add_study_arguments(p: argparse.ArgumentParser, study: Study):
    """The arguments every study has, then the study's own options."""
    if not study.positional_job:
        p.set_defaults(job=None)
    elif study.default_job is not None or not study.job_required:
        p.add_argument("job", nargs="?", help=f"job file (TOML); default: {study.default_job.name}"
                       if study.default_job is not None else "job file (TOML)")
    else:
        p.add_argument("job", help="job file (TOML)")
    p.add_argument("-o", "--output", help="base folder of the study folder (default: the job's output_dir, 'runs')")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p.add_argument("--redo", action="store_true", help="run the stage(s) again even if done with these settings")
    if len(study.stages) > 1:
        p.add_argument("--stage", choices=study.stage_names, help="run this stage only")
    if study.default_job is not None:
        p.add_argument("--print-default", action="store_true", help="print the default job and exit")
    if study.tasks:
        p.add_argument("--workers", type=_positive_int, help="worker processes (default: one per core)")
        p.add_argument("--serial", action="store_true", help="run every task in this process, one after another")
        p.add_argument("--scheduler", help="a Dask scheduler's address (tcp://host:port) for the tasks, or 'local' "
                                           "for a local Dask cluster")
    for opt in study.options:
        kw = {"help": opt.help, "dest": opt.dest}
        if opt.action:
            kw["action"] = opt.action
        else:
            kw.update(type=opt.type, default=None)
            if opt.choices:
                kw["choices"] = opt.choices
            if opt.metavar:
                kw["metavar"] = opt.metavar
        p.add_argument(*opt.flags, **kw)


def overrides_of(study: Study, args) -> dict:
    out = {}
    for opt in study.options:                      # presets first: an explicit option overrides them
        if opt.preset and getattr(args, opt.dest, False):
            out.update(opt.preset)
    for opt in study.options:
        v = getattr(args, opt.dest, None)
        if v is None or v is False or opt.preset:
            continue
        if isinstance(v, float) and not math.isfinite(v):
            raise JobError(f"{opt.flags[-1]} must be a finite number, got {v}")
        out[opt.key] = opt.convert(v) if opt.convert else v
    return out


def run_command(study: Study, args) -> int:
    """``od <study> ...``: load the job with the options laid over it, run the stages, summarise."""
    if getattr(args, "print_default", False):
        print(Path(study.default_job).read_text(), end="")
        return 0
    overrides = overrides_of(study, args)
    try:
        job = study.load(args.job, overrides)
    except JobError as exc:                 # a refused option value: name the option the user typed
        opt = next((o for o in study.options if o.key in overrides and f"'{o.key}'" in str(exc)), None)
        if opt is None:
            raise
        raise JobError(f"{exc} (the option {opt.flags[-1]})") from None
    job.overrides = overrides               # what the command line laid over the file (the report's provenance)
    progress = Progress(quiet=args.quiet)
    runner = Runner(getattr(args, "workers", None), getattr(args, "scheduler", None),
                    getattr(args, "serial", False)) if study.tasks else Runner(serial=True)
    runner.check_scheduler()                # before any folder is made: a wrong address leaves nothing behind
    with interrupts_as_keyboard():          # SIGTERM ends the run as Ctrl-C does: partial folders go
        folder = run_study(study, job, args.output, getattr(args, "stage", None), args.redo, progress, runner)
    if study.summary is not None:
        return int(study.summary(job, folder) or 0)
    print(f"od {study.name}: wrote {folder.path}/")
    return 0
