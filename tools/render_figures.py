"""Render the docs' measured-figure tables from the benchmarks' result files.

A table in a Markdown file is a block between two comments::

    <!-- figures: bench_tle fit_ms cli_fit_ms -->
    ... (rendered: do not edit) ...
    <!-- /figures -->

naming the benchmark and, optionally, which of its figures to show (default: all, in the file's
order).  A block naming ``results/NAME`` shows the figures of the shipped study run in
``data/results/NAME/``, read from its outputs by :func:`od.apps.study.shipped.shipped_figures` beside
the seed's values.  ``python tools/render_figures.py`` rewrites every block of README.md and docs/*.md
from ``benchmarks/results/*.json`` and the shipped runs; ``--check`` only reports the blocks that
differ (the test suite runs it).  Every figure the docs quote as measured comes from such a block.
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))
from results import load  # noqa: E402

from od.apps.study.shipped import shipped_figures  # noqa: E402

BLOCK = re.compile(r"(<!-- figures: ([^>]*?) -->\n)(.*?)(<!-- /figures -->)", re.S)
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _value(f: dict) -> str:
    if "text" in f:
        return f["text"]
    v = f["value"]
    text = f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.3g}"
    return f"{text} {f['unit']}".strip()


def _rows(figs: dict, keys: list, source: str, header: str) -> list:
    """The table's header and one row per figure (``keys``, default all, in the file's order)."""
    missing = [k for k in keys if k not in figs]
    if missing:
        raise KeyError(f"{source} has no figure {', '.join(missing)}")
    return [header, "|---|---|---|"] + [f"| {figs[k]['label'] or k} | {_value(figs[k])} | {figs[k].get('target') or ''} |"
                                        for k in keys or list(figs)]


def render(spec: str, results: dict) -> str:
    """The Markdown of one block: ``spec`` is "benchmark [figure ...]"."""
    name, *keys = spec.split()
    if name.startswith("results/"):
        return _render_shipped(name.removeprefix("results/"), keys)
    if name not in results:
        raise KeyError(f"no results file benchmarks/results/{name}.json (run benchmarks/{name}.py)")
    res = results[name]
    rows = _rows(res["figures"], keys, f"benchmarks/results/{name}.json", "| figure | measured | target |")
    load = ", ".join(f"{x:g}" for x in res["load"])
    rows += ["", f"*Measured by `python benchmarks/{name}.py` at commit `{res['commit'][:12]}"
                 f"{'+changes' if res['commit'].endswith('+changes') else ''}` on {res['date'][:10]} "
                 f"({res['cores']} cores, load {load}).*", ""]
    return "\n".join(rows)


def _render_shipped(name: str, keys: list) -> str:
    res = shipped_figures(name)
    rows = _rows(res["figures"], keys, f"the shipped run data/results/{name}/",
                 "| figure | this run | the seed / the target |")
    made = f" (`{res['command']}`)" if res["command"] else ""
    when = (f"at commit `{res['commit'][:12]}`" if res["commit"]
            else "before reports named their commit (not recorded)")
    rows += ["", f"*From the shipped run in `{res['folder']}`{made}, produced {when}.*", ""]
    return "\n".join(rows)


def rendered(text: str, results: dict) -> str:
    return BLOCK.sub(lambda m: m.group(1) + render(m.group(2), results) + m.group(4), text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="report the blocks that differ; change nothing")
    args = ap.parse_args(argv)
    results = load()
    stale = []
    for p in DOCS:
        text = p.read_text()
        new = rendered(text, results)
        if new != text:
            stale.append(p.relative_to(ROOT))
            if not args.check:
                p.write_text(new)
    for p in stale:
        print(f"{'differs' if args.check else 'rendered'}: {p}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
