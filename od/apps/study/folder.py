"""The study folder: atomic stage folders with a settings digest, and task records.

``<base>/<name>/`` holds one sub-folder per finished stage (``truth``, ``nominal``, ...) and the
report.  A stage is written in a hidden partial folder (``.partial-<stage>-<pid>-<n>``) and renamed
into place only when it has finished, with its record ``stage.json``: the stage, the digest of the
job settings it ran with, its status, wall time and results (the numbers the report quotes).  So an
interrupted stage leaves nothing under its final name, and a rerun skips the stages whose record
holds the same digest.  A study with one stage is its own stage: the whole folder is the partial one
until it has finished.  Partial folders that a killed run left behind (their process gone) are
swept at the next start.

Work that fans out into many tasks keeps one record per task (:class:`Records`): each an atomic
JSON file with the task's own digest, so an interrupted campaign resumes with the tasks it has not
finished, and a task whose settings changed runs again.

Two runs that finish at once do not lose each other's results: the rename into place is serialised
by a lock on the base folder, and the name of every partial and temporary file is unique.

>>> import tempfile
>>> base = Path(tempfile.mkdtemp())
>>> folder = StudyFolder(base, "demo", stages=("a", "b"))
>>> with folder.writing("a", "d1") as stage:
...     _ = (stage.path / "x.txt").write_text("1")
...     stage.results = {"value": 1}
>>> folder.done("a", "d1"), folder.done("a", "d2"), folder.results("a")
(True, False, {'value': 1})
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import itertools
import json
import os
import shutil
import time
from pathlib import Path

from models.files import write_json

from .schema import JobError, checked_name

__all__ = ["StudyFolder", "StageWriter", "Records", "settings_digest", "sweep_partial_folders", "read_record"]

RECORD = "stage.json"
_COUNTER = itertools.count(1)


def settings_digest(*parts) -> str:
    """A short digest of job settings (tables, overrides): equal settings give equal digests."""
    blob = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_partial_folders(base) -> list:
    """Remove the ``.partial-*-<pid>-<n>`` folders under ``base`` whose process no longer runs; returns them."""
    base = Path(base)
    removed = []
    if not base.is_dir():
        return removed
    for p in base.glob(".partial-*"):
        parts = p.name.rsplit("-", 2)
        pid = parts[-2] if len(parts) == 3 and parts[-1].isdigit() else parts[-1]
        if p.is_dir() and pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def peak_memory_mb() -> float:
    """The largest resident set of this process or of any worker process it waited for [MB]."""
    import resource
    return max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0


def read_record(path) -> dict | None:
    """A record (``stage.json`` or a task record), or None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


@contextlib.contextmanager
def _locked(base: Path):
    """Hold a lock on the base folder itself while a stage is renamed into place (no lock file)."""
    base.mkdir(parents=True, exist_ok=True)
    fd = os.open(base, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _missing(folder: Path) -> list:
    """The folders of ``folder``'s path that do not exist yet, innermost first."""
    out = []
    while not folder.exists():
        out.append(folder)
        if folder.parent == folder:
            break
        folder = folder.parent
    return out


def _remove_empty(folders):
    """Remove the folders a failed stage created, if they are still empty (nothing left behind)."""
    for f in folders:
        try:
            f.rmdir()
        except OSError:
            break


def _replace_folder(part: Path, final: Path):
    """Rename ``part`` to ``final``, replacing a folder already there (under the lock)."""
    with _locked(final.parent):
        old = None
        if final.exists():
            old = final.parent / f".old-{final.name}-{os.getpid()}-{next(_COUNTER)}"
            os.replace(final, old)
        os.replace(part, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


class StageWriter:
    """The partial folder of a stage being written: ``path``; set ``results`` (JSON-able numbers) and
    ``status`` ("done", or "failed" with ``message``) before the block ends."""

    def __init__(self, path: Path, stage: str, digest: str):
        self.path = path
        self.stage = stage
        self.digest = digest
        self.results: dict = {}
        self.status = "done"
        self.message = ""
        self.started = time.perf_counter()

    def file(self, name, suffix="", what="name") -> Path:
        """A path inside the stage for a name taken from a job (a satellite name), refused if unsafe."""
        return self.path / (checked_name(name, what, "job") + suffix)

    def record(self) -> dict:
        return {"stage": self.stage, "digest": self.digest, "status": self.status, "message": self.message,
                "seconds": time.perf_counter() - self.started, "peak_memory_mb": peak_memory_mb(),
                "results": self.results}


class StudyFolder:
    """``<base>/<name>/``: the stages of one study run (see the module docstring).

    ``stages``: the study's stage names; with one stage the folder itself is that stage, unless the
    stage is written in place (``in_place``: a stage of task records, kept across interruptions)."""

    def __init__(self, base, name: str, stages=("run",), in_place=()):
        self.base = Path(base)
        self.name = checked_name(name, "study name", "job")
        self.path = self.base / self.name
        self.stages = tuple(stages)
        self.in_place = tuple(in_place)
        self.single = len(self.stages) == 1 and not self.in_place

    def stage_path(self, stage: str) -> Path:
        return self.path if self.single else self.path / stage

    def record(self, stage: str) -> dict | None:
        return read_record(self.stage_path(stage) / RECORD)

    def done(self, stage: str, digest: str) -> bool:
        rec = self.record(stage)
        return bool(rec) and rec.get("digest") == digest and rec.get("status") == "done"

    def results(self, stage: str) -> dict | None:
        rec = self.record(stage)
        return rec.get("results") if rec else None

    @contextlib.contextmanager
    def writing(self, stage: str, digest: str):
        """Write ``stage`` into a partial folder; renamed into place with its record when the block
        ends normally, removed when it raises (or is interrupted).  A stage written in place keeps
        what it wrote (its records, each atomic) and gets its record only when it ends normally."""
        if stage in self.in_place:
            path = self.stage_path(stage)
            try:
                path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise JobError(f"cannot create the stage folder {path}: {exc.strerror}") from None
            (path / RECORD).unlink(missing_ok=True)
            writer = StageWriter(path, stage, digest)
            yield writer
            write_json(path / RECORD, writer.record())
            return
        parent = self.base if self.single else self.path
        created = _missing(parent)
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise JobError(f"cannot create the study folder {parent}: {exc.strerror}") from None
        sweep_partial_folders(parent)
        part = parent / f".partial-{self.name if self.single else stage}-{os.getpid()}-{next(_COUNTER)}"
        part.mkdir()
        writer = StageWriter(part, stage, digest)
        done = False
        try:
            yield writer
            write_json(part / RECORD, writer.record())
            _replace_folder(part, self.stage_path(stage))
            done = True
        finally:
            if part.exists():
                shutil.rmtree(part, ignore_errors=True)
            if not done:
                _remove_empty(created)
        writer.path = self.stage_path(stage)

    def records(self, name: str) -> "Records":
        """The task records kept in the sub-folder ``name`` (kept across runs, one file per task)."""
        return Records(self.path / name)


class Records:
    """One atomic JSON record per task, with the task's settings digest (see the module docstring)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def _path(self, key: str) -> Path:
        return self.folder / (checked_name(key, "task", "job") + ".json")

    def get(self, key: str, digest: str) -> dict | None:
        """The finished record of ``key`` made with ``digest``, else None (missing, failed or stale)."""
        rec = read_record(self._path(key))
        if rec and rec.get("digest") == digest and rec.get("status") == "done":
            return rec
        return None

    def put(self, key: str, digest: str, record: dict):
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json(self._path(key), {**record, "digest": digest})

    def all(self) -> list:
        """Every record in the folder (finished or failed), in name order."""
        if not self.folder.is_dir():
            return []
        out = []
        for p in sorted(self.folder.glob("*.json")):
            rec = read_record(p)
            if rec is not None:
                out.append(rec)
        return out
