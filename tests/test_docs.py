"""The documentation's code runs as written: the API tour of docs/guide.md, from a folder that is not
the repository's, prints what the guide says it prints."""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tour():
    text = (ROOT / "docs" / "guide.md").read_text()
    section = text.split("## A short tour of the API", 1)[1].split("\n## ", 1)[0]
    code = re.findall(r"```python\n(.*?)```", section, re.S)
    printed = re.findall(r"It prints:\n\n```\n(.*?)```", section, re.S)
    return code, printed[0].splitlines()


def test_the_api_tour_runs_from_any_folder_and_prints_what_the_guide_shows(tmp_path):
    code, want = _tour()
    assert len(code) == 2
    run = subprocess.run([sys.executable, "-c", "\n".join(code)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    got = run.stdout.splitlines()
    assert got == want, "\n".join(got)
    assert not any(tmp_path.iterdir())                  # nothing written in the working folder


def test_links_resolve_and_nothing_points_outside_a_clone():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for page in pages:
        text = page.read_text()
        assert "../shared" not in text, page.name          # a fresh clone has no ../shared
        for target in re.findall(r"\]\(([^)#\s]+)\)", text):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name}: broken link {target}"


def test_the_docs_measured_tables_are_rendered_from_the_benchmarks_results():
    """Every measured-figure table of the docs is the rendering of a benchmark's results file (edit
    by running the benchmark, then tools/render_figures.py), and every results file names a commit
    of this repository."""
    import importlib.util
    import json
    import subprocess
    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("render_figures", root / "tools" / "render_figures.py")
    rf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rf)
    results = rf.load()
    blocks = 0
    for p in rf.DOCS:
        text = p.read_text()
        blocks += len(rf.BLOCK.findall(text))
        assert rf.rendered(text, results) == text, f"{p.name}: a figures block differs from the results files " \
                                                   "(python tools/render_figures.py)"
    assert blocks >= 4
    for path in sorted((root / "benchmarks" / "results").glob("*.json")):
        commit = json.loads(path.read_text())["commit"].removesuffix("+changes")
        known = subprocess.run(["git", "-C", str(root), "cat-file", "-e", f"{commit}^{{commit}}"], capture_output=True)
        assert known.returncode == 0, f"{path.name}: commit {commit} is not in this repository"


def test_the_shipped_runs_figures_come_from_their_outputs(tmp_path):
    """A shipped run's figures are read from its own files (change the file, the figure follows), every
    shipped run with an extractor is quoted by some page, and each names the commit its report footer
    gives."""
    import json
    import shutil

    from od.apps.study.provenance import read_footer
    from od.apps.study.shipped import RESULTS, SHIPPED, shipped_figures
    pages = "\n".join(p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))])
    for name in SHIPPED:
        assert f"<!-- figures: results/{name}" in pages, f"no page quotes data/results/{name}/"
        got = shipped_figures(name)
        foot = read_footer(RESULTS / name / "report.md")
        assert got["commit"] == (foot["commit"] if foot else None)
        assert got["figures"] and all("label" in f and "value" in f for f in got["figures"].values())
    shutil.copytree(RESULTS / "dragfree", tmp_path / "dragfree")
    path = tmp_path / "dragfree" / "results.json"
    data = json.loads(path.read_text())
    data["cases"]["low-95pct-constant"]["fuel_kg"] = 0.123
    path.write_text(json.dumps(data))
    assert shipped_figures("dragfree", root=tmp_path)["figures"]["fuel_low"]["value"] == 0.123
    assert shipped_figures("dragfree")["figures"]["fuel_low"]["value"] != 0.123


def test_no_measured_table_is_typed():
    """A table of measured figures lives only inside a rendered block: outside the blocks no table
    has a 'measured' column (a typed one would drift from the code unnoticed)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("render_figures", ROOT / "tools" / "render_figures.py")
    rf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rf)
    for p in rf.DOCS:
        outside = re.sub(r"<!-- figures: .*?<!-- /figures -->", "", p.read_text(), flags=re.S)
        headers = [ln for ln in outside.splitlines() if ln.startswith("|") and re.search(r"\|\s*measured\b", ln)]
        assert not headers, f"{p.name}: a typed table of measured figures: {headers[0]}"
