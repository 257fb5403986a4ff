"""``od grm [JOB]``: the GRM study in resumable stages, in one study folder.

The study folder ``<output_dir>/<name>/`` holds one sub-folder per finished stage
(``truth``, ``nominal``, ``sst``, ``recovery``) and ``report.md``.  A stage is written in
a hidden partial folder and renamed into place only when it has finished, so an
interrupted stage leaves nothing under its final name; a rerun skips the stages whose
folder exists and whose job settings are unchanged (``stage.json`` holds their digest) and
resumes with the first missing one.  ``--stage S`` runs one stage; a stage whose inputs
are missing says which stage to run first.  ``--redo`` re-runs the named (or every) stage.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

from models.files import write_json

from ..jobs import JobError
from ..output import sweep_partial_folders
from .job import STAGES, load_grm_job

#: the job tables each stage depends on (a change there makes the stage and the ones after it stale)
STAGE_TABLES = {"truth": ("study", "truth", "satellites"), "nominal": ("nominal",), "sst": ("sst",),
                "recovery": ("recovery",)}


def stage_digest(raw: dict, stage: str) -> str:
    keys = []
    for s in STAGES[:STAGES.index(stage) + 1]:
        keys += STAGE_TABLES[s]
    blob = json.dumps({k: raw.get(k) for k in keys}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class StudyFolder:
    def __init__(self, base: Path, name: str):
        self.path = Path(base) / name

    def stage(self, s: str) -> Path:
        return self.path / s

    def done(self, s: str, digest: str) -> bool:
        info = self.stage(s) / "stage.json"
        if not info.exists():
            return False
        try:
            return json.loads(info.read_text()).get("digest") == digest
        except (OSError, ValueError):
            return False

    def begin(self, s: str) -> Path:
        self.path.mkdir(parents=True, exist_ok=True)
        sweep_partial_folders(self.path)
        part = self.path / f".partial-{s}-{os.getpid()}"
        if part.exists():
            shutil.rmtree(part)
        part.mkdir()
        return part

    def commit(self, s: str, part: Path, digest: str, figures: dict, seconds: float):
        write_json(part / "stage.json", {"stage": s, "digest": digest, "seconds": seconds, "figures": figures})
        final = self.stage(s)
        if final.exists():
            old = self.path / f".old-{s}-{os.getpid()}"
            os.replace(final, old)
            shutil.rmtree(old, ignore_errors=True)
        os.replace(part, final)

    def figures(self, s: str):
        info = self.stage(s) / "stage.json"
        return json.loads(info.read_text())["figures"] if info.exists() else None


def _needs(folder: StudyFolder, stage: str, job):
    """Refuse a stage whose input stages have not run, or ran with other settings than the job's."""
    for before in STAGES[:STAGES.index(stage)]:
        if stage == "sst" and before == "nominal" and not folder.stage(before).exists():
            continue          # SST of the truth alone is possible; nominal minus true needs the nominal stage
        if not (folder.stage(before) / "stage.json").exists():
            raise JobError(f"the {stage} stage needs the {before} stage's output ({folder.stage(before)}); "
                           f"run 'od grm {job.path} --stage {before}' first")
        if not folder.done(before, stage_digest(job.raw, before)):
            raise JobError(f"the {before} stage in {folder.stage(before)} ran with other job settings; "
                           f"run 'od grm {job.path} --stage {before}' again first")


def _peak_memory_mb() -> float:
    """The largest resident set of this process or of any worker process it waited for [MB]."""
    import resource
    return max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0


def run_stage(job, raw, folder: StudyFolder, stage: str, quiet=False) -> dict:
    _needs(folder, stage, job)
    digest = stage_digest(raw, stage)
    part = folder.begin(stage)
    t0 = time.perf_counter()
    try:
        bar = None
        if quiet:
            progress = None
        else:
            from tqdm import tqdm
            bar = tqdm(total=round(job.duration / 86400.0, 2), unit="day", desc=f"grm {stage}", leave=False)

            def progress(t):
                bar.n = round(min(t, job.duration) / 86400.0, 2)
                bar.refresh()
        if stage == "truth":
            from .truth import run_truth
            figures = run_truth(job, part, progress)
            from .truth import load_truth, repeat_figures
            trajs = load_truth(job, part)
            for k, (name, tr) in enumerate(zip([s.name for s in job.satellites], trajs)):
                figures[name].update(repeat_figures(job, tr, k))
            from .figures import truth_figures
            truth_figures(job, trajs, part)
        elif stage == "nominal":
            from .nominal import run_nominal
            figures = run_nominal(job, folder.stage("truth"), part, progress)
        elif stage == "sst":
            from .sst import run_sst
            figures = run_sst(job, folder.stage("truth"), folder.stage("nominal"), part, progress)
        else:
            from .recovery import run_recovery
            figures = run_recovery(job, folder.stage("truth"), folder.stage("nominal"), folder.stage("sst"), part,
                                   progress)
        if bar is not None:
            bar.close()
        seconds = time.perf_counter() - t0
        figures["peak_memory_mb"] = _peak_memory_mb()
        folder.commit(stage, part, digest, figures, seconds)
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)
        raise
    return figures


def main(args) -> int:
    job = load_grm_job(args.job)
    return run_study(job, Path(args.output) if getattr(args, "output", None) else None,
                     getattr(args, "stage", None), bool(getattr(args, "redo", False)), bool(getattr(args, "quiet", False)))


def run_study(job, output=None, stage=None, redo=False, quiet=True) -> int:
    """Run the job's stages (or one ``stage``) in ``output`` (default: the job's output_dir)."""
    raw = job.raw
    base = Path(output) if output is not None else job.output_dir
    folder = StudyFolder(base, job.name)
    wanted = [stage] if stage else list(STAGES)
    for s in wanted:
        digest = stage_digest(raw, s)
        if folder.done(s, digest) and not redo:
            print(f"grm {s}: done already ({folder.stage(s)}), skipped")
            continue
        t0 = time.perf_counter()
        run_stage(job, raw, folder, s, quiet)
        print(f"grm {s}: {time.perf_counter() - t0:.1f} s -> {folder.stage(s)}")
        from .report import write_report
        write_report(job, folder)
    print(f"report: {folder.path / 'report.md'}")
    return 0
