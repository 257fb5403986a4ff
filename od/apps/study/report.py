"""The one report writer: every study's ``report.md``, built from its stage records.

A :class:`Report` collects Markdown blocks -- headings, paragraphs, bullet lists, tables and
figures -- and is written atomically.  Studies build their sections from the numbers the stages
recorded, never from the work itself, so a report can be rebuilt at any time.

>>> r = Report("Demo")
>>> r.table(["case", "RMS [cm]"], [["a", "1.20"], ["b", "0.80"]])
>>> print(r.text())
# Demo
<BLANKLINE>
| case | RMS [cm] |
|---|---|
| a | 1.20 |
| b | 0.80 |
<BLANKLINE>
"""
from __future__ import annotations

from models.files import atomic_write_text

__all__ = ["Report"]


def _row(cells) -> str:
    return "|" + "|".join(f" {c} " if str(c) else " " for c in cells) + "|"


class Report:
    def __init__(self, title: str | None = None):
        self._lines: list[str] = []
        if title:
            self.heading(title, 1)

    def heading(self, text: str, level: int = 2):
        self._lines += [f"{'#' * level} {text}", ""]

    def para(self, text: str):
        if text:
            self._lines += [text, ""]

    def bullets(self, items):
        items = [str(i) for i in items]
        if items:
            self._lines += [f"- {i}" for i in items] + [""]

    def table(self, headers, rows):
        self._lines += [_row(headers), "|" + "---|" * len(headers)]
        self._lines += [_row(r) for r in rows]
        self._lines.append("")

    def figure(self, path: str, alt: str = ""):
        self._lines += [f"![{alt or path}]({path})", ""]

    def lines(self, lines):
        """Blocks already written as Markdown lines (a study's section)."""
        self._lines += list(lines)

    def text(self) -> str:
        out = list(self._lines)
        while out and out[-1] == "":
            out.pop()
        return "\n".join(out) + "\n"

    def write(self, path):
        atomic_write_text(path, self.text())
