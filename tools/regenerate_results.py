"""Produce every shipped result in ``data/results/`` again, from one committed tree.

The shipped results must name a commit whose tree made them (``tests/test_provenance.py``): this
tool checks the commit out into a temporary ``git worktree`` (its own imports: ``PYTHONPATH`` points
at it), warms the compiled kernels there once, then runs each result's commands in it one after
another, so the wall times the reports give are those of an otherwise idle machine.  From each run
it copies into ``data/results/NAME/`` the files already shipped there: the same file set, so the
large outputs a run also writes (``orbit.oem``, ``residuals.csv``, per-task JSON) stay out; a
shipped file a run no longer writes is named, and left as it was.

Run: python tools/regenerate_results.py [--rev REV] [--list] [NAME[:K] ...]   (K: that result's K-th run alone)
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
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "data" / "results"


@dataclass(frozen=True)
class Run:
    """One command of a shipped result: ``od ARGS -o BASE`` writes one study folder in BASE.
    ``rename``: {output file: shipped file} for a run whose outputs share names with another run's
    (only those are copied); None: every shipped file the run wrote, under its own name.
    ``overrides``: job keys laid over the job's ({"table.key": value}) for a variant no option of the
    command sets; ARGS are then (command, job) and ``stage`` the one stage to run (None: all)."""
    args: tuple
    rename: dict | None = None
    overrides: dict | None = None
    stage: str | None = None


@dataclass(frozen=True)
class Shipped:
    """A shipped result: its runs, and ``warm``: commands run first, untimed and not copied, that
    compile the kernels only this result uses (so that its report's times hold no compilation)."""
    name: str
    runs: tuple = field(default_factory=tuple)
    warm: tuple = ()


SHIPPED = (
    Shipped("calibrate", (Run(("calibrate", "data/jobs/default_calibrate.toml")),)),
    Shipped("lageos2-fit", (
        Run(("fit", "data/jobs/lageos2_fit.toml", "--ablation")),
        Run(("fit", "data/jobs/lageos2_fit.toml", "--estimator", "ekf"),
            {"report.md": "report_ekf.md", "cpf_rtn.png": "cpf_rtn_ekf.png", "residuals.png": "residuals_ekf.png"}),
        Run(("fit", "data/jobs/lageos2_fit.toml", "--fit-until", "2016-02-14T03:00",
             "--validate", "data/slr/lageos2-2016/lageos2_20160214.npt"),
            {"report.md": "report_fit_until_validate.md"}))),
    Shipped("grace-b-gps", (Run(("fit", "data/jobs/grace_b_gps_fit.toml", "--ablation")),)),
    Shipped("sentinel3a", (Run(("fit", "data/jobs/sentinel3a_maneuvers.toml")),)),
    Shipped("formation", (Run(("formation", "data/jobs/grace_formation.toml")),)),
    Shipped("grace-table1", (Run(("campaign", "data/jobs/campaign_table1.toml")),)),
    Shipped("grace-detection", (Run(("campaign", "data/jobs/campaign_detection.toml")),)),
    Shipped("calibration-budget", (Run(("campaign", "data/jobs/campaign_budget.toml")),)),
    Shipped("dragfree", (Run(("dragfree", "data/jobs/dragfree.toml", "--mission")),),
            warm=(("dragfree", "data/jobs/dragfree.toml"),)),
    Shipped("grm-study", (
        Run(("grm", "data/jobs/grm_study.toml")),
        Run(("grm", "data/jobs/grm_study.toml"), {"report.md": "truth/report_pec.md",
                                                 "truth/stage.json": "truth/stage_pec.json"},
            overrides={"study.order": 8, "study.corrector": "pec"}, stage="truth")),
        warm=(("grm", "--quick"),)),
)

#: commands run once in the fresh tree before the others, so that no report's time holds the compilation
#: of the kernels every result shares (each result's own are in its ``warm``)
WARM_UP = (("fit", "-q"), ("simulate", "-q"))


def shipped_files(name: str) -> list[str]:
    """The files of ``data/results/NAME`` under version control, relative to that folder."""
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", f"data/results/{name}"], capture_output=True,
                         text=True, check=True).stdout.split()
    return [str(Path(p).relative_to(f"data/results/{name}")) for p in out]


#: a variant with job overrides, run through the study's API in the tree (the CLI's workers, one per core)
_WITH_OVERRIDES = """import json, sys
from pathlib import Path
from od.apps.study import Runner, run_study
from od.cli import studies
command, job, overrides, stage, base = sys.argv[1:6]
study = studies()[command]
loaded = study.load(Path(job), json.loads(overrides))
loaded.overrides = json.loads(overrides)            # named in the report's provenance line, as the CLI's are
run_study(study, loaded, Path(base), stage=stage or None, runner=Runner(), log=lambda *a: None)
"""


def run_od(tree: Path, args: tuple, base: Path, log, overrides=None, stage=None) -> tuple[Path | None, float]:
    """``od ARGS -o BASE`` in ``tree`` (with ``overrides``: the study's API on ARGS = (command, job)):
    (the study folder it wrote, wall seconds); None on failure."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    base.mkdir(parents=True, exist_ok=True)
    if overrides is None:
        cmd = [sys.executable, "-m", "od", *args, "-q", "-o", str(base)]
    else:
        cmd = [sys.executable, "-c", _WITH_OVERRIDES, *args, json.dumps(overrides), stage or "", str(base)]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    folders = [p for p in base.iterdir() if p.is_dir()]
    if out.returncode != 0 or len(folders) != 1:
        log(f"  od {' '.join(args)}: exit {out.returncode}, {len(folders)} folders\n{out.stderr[-3000:]}")
        return None, wall
    return folders[0], wall


def regenerate(item: Shipped, tree: Path, scratch: Path, log, only: int | None = None) -> dict:
    """Run ``item``'s commands (or its run ``only``) in ``tree`` and copy the shipped file set into
    data/results."""
    wanted = set(shipped_files(item.name))
    copied, walls = set(), []
    for k, w in enumerate(item.warm):
        run_od(tree, w, scratch / item.name / f"warm{k}", log)
    for i, r in enumerate(item.runs):
        if only is not None and i != only:
            continue
        folder, wall = run_od(tree, r.args, scratch / item.name / str(i), log, r.overrides, r.stage)
        walls.append(round(wall, 1))
        log(f"  od {' '.join(r.args)}: {wall:.0f} s")
        if folder is None:
            return {"name": item.name, "ok": False, "wall_s": walls}
        pairs = r.rename.items() if r.rename else ((f, f) for f in wanted - copied)
        for src, dst in pairs:
            if dst in wanted and (folder / src).is_file():
                target = RESULTS / item.name / dst
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(folder / src, target)
                copied.add(dst)
    missing = sorted(wanted - copied) if only is None else []
    if missing:
        log(f"  {item.name}: not written by the runs, left as shipped: {', '.join(missing)}")
    return {"name": item.name, "ok": True, "wall_s": walls, "copied": len(copied), "missing": missing}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD", help="the committed revision to run (default HEAD)")
    ap.add_argument("--list", action="store_true", help="list the shipped results and their commands")
    ap.add_argument("names", nargs="*", help="the results to produce (default: all)")
    args = ap.parse_args(argv)
    known = {s.name: s for s in SHIPPED}
    if args.list:
        for s in SHIPPED:
            print(f"{s.name}: " + "; ".join("od " + " ".join(r.args) + (f" with {json.dumps(r.overrides)}, stage "
                                                                         f"{r.stage or 'all'}" if r.overrides else "")
                                            for r in s.runs))
        return 0
    picks = [(n.split(":")[0], n.split(":")[1] if ":" in n else None) for n in args.names]
    unknown = [n for n, k in picks if n not in known or (k is not None and not (k.isdigit() and int(k) < len(known[n].runs)))]
    if unknown:
        print(f"regenerate_results: unknown result or run {', '.join(unknown)}; known: {', '.join(known)}", file=sys.stderr)
        return 2
    chosen = [(known[n], None if k is None else int(k)) for n, k in picks] or [(s, None) for s in SHIPPED]

    def log(msg):
        print(msg, flush=True)

    summary = []
    with tempfile.TemporaryDirectory(prefix="odkit-regen-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), args.rev], check=True,
                       capture_output=True)
        try:
            rev = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                 text=True).stdout.strip()
            log(f"regenerating {len(chosen)} shipped result(s) at {rev}")
            for w in WARM_UP:
                run_od(tree, w, Path(tmp) / "warm" / w[0], log)
            for item, only in chosen:
                log(f"{item.name}:")
                summary.append(regenerate(item, tree, Path(tmp) / "runs", log, only))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
            subprocess.run(["git", "-C", str(ROOT), "worktree", "prune"], capture_output=True)
    print(json.dumps(summary, indent=1))
    return 0 if all(s["ok"] for s in summary) else 1


if __name__ == "__main__":
    raise SystemExit(main())
