"""Run benchmarks of an earlier revision and of the working tree in one invocation, side by side.

Each benchmark script of the earlier revision runs from a temporary ``git worktree`` of it (with its
own imports: ``PYTHONPATH`` points at the worktree), then the same script of the working tree,
benchmark by benchmark, so both see the same machine at the same time.  Each run records its figures
(``benchmarks/results.py``) into a folder of its own; where both trees recorded a benchmark, a table
of its figures before and after, with their ratio, follows the two outputs.

``--record``: the working tree's runs also record into ``benchmarks/results/`` (as a benchmark run
alone does), so one invocation gives both the comparison and the figures the docs render.

Run: python benchmarks/compare.py --base REV [--record] [bench_propagation bench_gravity ...]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALL = ["bench_gravity", "bench_propagation", "bench_measurements", "bench_tle", "bench_batch", "bench_isam2"]


def run(tree: Path, name: str, results: Path) -> tuple[str, float]:
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg", ODKIT_RESULTS=str(results))
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / f"{name}.py")], cwd=tree, env=env,
                         capture_output=True, text=True)
    text = out.stdout + (f"\n[exit {out.returncode}]\n{out.stderr[-2000:]}" if out.returncode else "")
    return text, time.perf_counter() - t0


def table(name: str, before: Path, after: Path) -> str:
    """The figures both runs recorded, before and after, with after / before."""
    if not (before.exists() and after.exists()):
        return f"({name}: {'the base revision' if not before.exists() else 'the working tree'} recorded no figures)"
    b, a = (json.loads(p.read_text())["figures"] for p in (before, after))
    rows = [f"| {name} | before | after | after / before |", "|---|---|---|---|"]
    for k, fa in a.items():
        fb = b.get(k)
        unit = fa.get("unit", "")
        ratio = f"{fa['value'] / fb['value']:.2f}" if fb and fb["value"] else ""
        was = f"{fb['value']:.4g} {unit}" if fb else ""
        rows.append(f"| {fa.get('label') or k} | {was} | {fa['value']:.4g} {unit} | {ratio} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the earlier revision (commit, tag or branch)")
    ap.add_argument("--record", action="store_true", help="record the working tree's figures in benchmarks/results/")
    ap.add_argument("benchmarks", nargs="*", default=ALL)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="odkit-base-") as tmp:
        base = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.base], check=True,
                       capture_output=True)
        try:
            for name in args.benchmarks:
                for label, tree, res in ((f"before ({args.base})", base, Path(tmp) / "before"),
                                         ("after (working tree)", ROOT, Path(tmp) / "after")):
                    text, wall = run(tree, name, res)
                    print(f"===== {name} -- {label}: {wall:.1f} s wall")
                    print(text.rstrip())
                    sys.stdout.flush()
                print(table(name, Path(tmp) / "before" / f"{name}.json", Path(tmp) / "after" / f"{name}.json"))
                if args.record and (Path(tmp) / "after" / f"{name}.json").exists():
                    (ROOT / "benchmarks" / "results").mkdir(exist_ok=True)
                    shutil.copyfile(Path(tmp) / "after" / f"{name}.json", ROOT / "benchmarks" / "results" / f"{name}.json")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], capture_output=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
