"""Every report names the commit and the job digest it was produced with; a shipped report's digest
matches its job as shipped, and its commit exists."""
import subprocess
from pathlib import Path

import pytest

from od.apps.study.provenance import job_digest, read_footer
from od.cli import main, studies

ROOT = Path(__file__).resolve().parents[1]


def _commit_exists(commit: str) -> bool:
    base = commit.split("+", 1)[0]
    run = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{base}^{{commit}}"], capture_output=True)
    return run.returncode == 0


def _job_of(footer):
    study = studies()[footer["command"].split()[0]]
    return study.load(ROOT / footer["job"], footer["overrides"] or None)


def test_a_report_ends_with_its_commit_and_job_digest(tmp_path):
    assert main(["fit", "-q", "-o", str(tmp_path)]) == 0
    f = read_footer(tmp_path / "lageos2-2016" / "report.md")
    assert f is not None and f["command"] == "fit" and f["job"] == "data/jobs/lageos2_fit.toml"
    assert f["digest"] == job_digest(_job_of(f))
    if f["commit"] != "unknown":
        assert _commit_exists(f["commit"])


SHIPPED = sorted((ROOT / "data" / "results").glob("*/report.md"))


@pytest.mark.parametrize("report", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_shipped_results_match_their_jobs(report):
    f = read_footer(report)
    if f is None:
        pytest.skip(f"{report.parent.name}: produced before reports named their commit and job digest")
    assert _commit_exists(f["commit"]), f["commit"]
    assert "+changes" not in f["commit"], "a shipped result must come from a committed tree"
    assert f["digest"] == job_digest(_job_of(f)), f"{report.parent.name}: its job changed since it was produced"
