"""Where a result comes from: the toolkit's version and commit, and the digest of the job it was run
with.  Every ``report.md`` a study writes ends with this line, so that a shipped result can be held
to the job that made it (``tests/test_provenance.py``) and a figure to the commit it describes.
"""
from __future__ import annotations

import json
import subprocess
from functools import lru_cache
from pathlib import Path

from models.files import toolkit_version

from .folder import settings_digest

__all__ = ["job_digest", "commit", "footer", "stamp_report", "read_footer", "FOOTER_PREFIX"]

FOOTER_PREFIX = "Produced by odkit"
SOURCE = Path(__file__).resolve().parents[3]


def job_digest(job) -> str:
    """The digest of a job's settings as loaded (its tables after overrides and defaults)."""
    return settings_digest(job.raw)


@lru_cache(maxsize=1)
def commit() -> str:
    """The source tree's commit (with '+changes' when code, job or data files differ from it), or
    'unknown' outside git."""
    try:
        head = subprocess.run(["git", "-C", str(SOURCE), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return "unknown"
        # prose and notebooks do not change a result: only code, jobs and data make the tree differ
        dirty = subprocess.run(["git", "-C", str(SOURCE), "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":(exclude)*.md", ":(exclude)*.ipynb", ":(exclude)*.cff"],
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _shown(path) -> str:
    """A job's path as a user of the source tree types it (relative to the tree when inside it)."""
    p = Path(path).resolve()
    try:
        return str(p.relative_to(SOURCE))
    except ValueError:
        return str(path)


def footer(job, command: str) -> str:
    """``Produced by odkit V at commit C: od COMMAND JOB [OVERRIDES] (job digest D).``"""
    over = getattr(job, "overrides", None) or {}
    extra = f" {json.dumps(over, sort_keys=True, default=str)}" if over else ""
    return (f"{FOOTER_PREFIX} {toolkit_version()} at commit {commit()}: od {command} {_shown(job.path)}{extra} "
            f"(job digest {job_digest(job)}).")


def stamp_report(path: Path, job, command: str):
    """End ``report.md`` with the provenance line (replacing an earlier one); written atomically."""
    from models.files import atomic_write_text
    path = Path(path)
    if not path.exists():
        return
    lines = [ln for ln in path.read_text().rstrip("\n").split("\n") if not ln.startswith(FOOTER_PREFIX)]
    while lines and not lines[-1].strip():
        lines.pop()
    atomic_write_text(path, "\n".join(lines) + "\n\n" + footer(job, command) + "\n")


def read_footer(path: Path) -> dict | None:
    """{'version', 'commit', 'command', 'job', 'overrides', 'digest'} of a report's provenance line; None
    when it has none."""
    import re
    for ln in reversed(Path(path).read_text().splitlines()):
        m = re.match(rf"{FOOTER_PREFIX} (\S+) at commit (\S+): od (.+?) (\S+\.toml)( \{{.*\}})? "
                     r"\(job digest ([0-9a-f]+)\)\.$", ln)
        if m:
            v, c, cmd, job, over, d = m.groups()
            return {"version": v, "commit": c, "command": cmd, "job": job,
                    "overrides": json.loads(over) if over else {}, "digest": d}
    return None
