"""The one progress reporter of the studies: messages and progress bars on the terminal, or silence.

``Progress(quiet=False)``: ``say(text)`` prints a line (above an open bar); ``bar(total, unit,
desc)`` opens a tqdm bar that ``update_to(done)`` moves and ``close()`` ends.  A quiet reporter
keeps silent and costs nothing.

>>> p = Progress(quiet=True)
>>> b = p.bar(10.0, "day", "truth")
>>> b.update_to(5.0); b.close(); p.say("nothing is printed")
"""
from __future__ import annotations

import sys

__all__ = ["Progress", "Bar", "iteration_line"]


class Bar:
    """One progress bar (a silent one when the reporter is quiet)."""

    def __init__(self, total, unit, desc, quiet, stream):
        self._bar = None
        if not quiet:
            from tqdm import tqdm
            self._bar = tqdm(total=round(float(total), 2), unit=unit, desc=desc, leave=False, mininterval=0.5,
                             file=stream, dynamic_ncols=True)

    def update_to(self, done):
        if self._bar is not None:
            self._bar.n = round(min(float(done), self._bar.total), 2)
            self._bar.refresh()

    def close(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class Progress:
    """Messages and bars of one command run (see the module docstring)."""

    def __init__(self, quiet: bool = False, stream=None):
        self.quiet = quiet
        self.stream = stream or sys.stderr
        self._open: list[Bar] = []

    def say(self, text: str):
        if self.quiet:
            return
        if any(b._bar is not None for b in self._open):
            from tqdm import tqdm
            tqdm.write(str(text), file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def __call__(self, text: str):
        self.say(text)

    def bar(self, total, unit: str = "", desc: str = "") -> Bar:
        b = Bar(total, unit, desc, self.quiet, self.stream)
        self._open = [x for x in self._open if x._bar is not None] + [b]
        return b


def iteration_line(say, label: str):
    """A batch's per-iteration progress row (``BatchLeastSquares(progress=...)``) as one line for
    ``say``; None when ``say`` is None (silent)."""
    if say is None:
        return None
    return lambda row: say(f"  {label}: iteration {row['iteration']}: weighted RMS {row['weighted_rms']:.3f}, "
                           f"edited {row['edited']}, {row['wall_s']:.1f} s")
