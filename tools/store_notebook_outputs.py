"""Execute every notebook in ``notebooks/`` and store it with its outputs (figures, tables, printed
figures), so that a reader browsing the repository sees them.  Each runs in a temporary folder, as
the test suite runs it; a notebook that fails is left unchanged and named.

    .venv/bin/python tools/store_notebook_outputs.py [NAME.ipynb ...]
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from models.files import atomic_write_text

ROOT = Path(__file__).resolve().parents[1]


def store(path: Path) -> float:
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": tmp}}).execute()
    for cell in nb.cells:                        # no kernel timing metadata: diffs show outputs only
        cell.get("metadata", {}).pop("execution", None)
    atomic_write_text(path, nbformat.writes(nb) + "\n")
    return time.perf_counter() - t0


def main(names) -> int:
    paths = [ROOT / "notebooks" / n for n in names] if names else sorted((ROOT / "notebooks").glob("*.ipynb"))
    failed = []
    for p in paths:
        try:
            print(f"{p.name}: {store(p):.0f} s", flush=True)
        except Exception as exc:                 # noqa: BLE001 (report the notebook and go on)
            failed.append(p.name)
            print(f"{p.name}: failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
