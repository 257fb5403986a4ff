"""Benchmark figures as files: each benchmark records its figures here, and the docs quote them.

:func:`record` writes ``benchmarks/results/<benchmark>.json`` (or into ``$ODKIT_RESULTS``, which
``compare.py`` sets per tree) atomically: the figures, each with its value, unit, label and target,
and where they were measured -- the commit (``+changes`` when the tree differed from it), the date,
the machine's cores and its load.  ``tools/render_figures.py`` renders the docs' tables from these
files; ``tests/test_docs.py`` holds the docs to them.
"""
from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

from od.apps.study.shipped import figure  # the one figure constructor, the shipped runs' too

__all__ = ["figure", "record", "load", "commit", "ROOT", "RESULTS"]

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def commit() -> str:
    """The commit the benchmark ran at; ``+changes`` when code differed from it (prose does not count)."""
    def git(*a):
        return subprocess.run(["git", "-C", str(ROOT), *a], capture_output=True, text=True).stdout.strip()
    head = git("rev-parse", "HEAD") or "unknown"
    changed = [ln for ln in git("status", "--porcelain", "--untracked-files=no").splitlines()
               if not ln[3:].endswith((".md", ".ipynb", ".cff", ".json", ".png"))]
    return head + ("+changes" if changed else "")


def record(benchmark: str, figures: dict, folder: Path | None = None) -> Path:
    """Write the benchmark's figures {key: :func:`figure`} with where they were measured; the path."""
    folder = Path(os.environ.get("ODKIT_RESULTS") or folder or RESULTS)
    folder.mkdir(parents=True, exist_ok=True)
    out = {"benchmark": benchmark, "commit": commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "cores": os.cpu_count(), "load": [round(x, 2) for x in os.getloadavg()], "figures": figures}
    path = folder / f"{benchmark}.json"
    tmp = folder / f".{benchmark}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    os.replace(tmp, path)
    return path


def load(folder: Path | None = None) -> dict:
    """Every recorded benchmark {name: its file's content}."""
    folder = Path(folder or RESULTS)
    return {p.stem: json.loads(p.read_text()) for p in sorted(folder.glob("*.json"))}
