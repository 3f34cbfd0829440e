"""Progress of a long run, on a terminal and off one.

On a terminal it is a tqdm bar.  When stderr is a file or a pipe (CI logs, ``2> log``, a batch job), a bar
would be one endless line of carriage returns, or nothing at all with tqdm's automatic switch-off; a slow run
(Amaranth's simulator: minutes per frame) would then look hung.  So off a terminal this prints one line per
tenth of the work, with the time spent and an estimate of the time left.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """``update_to(done)`` as the work advances; ``close()`` (or leave the with-block) at the end."""

    def __init__(self, total: int, desc: str, unit: str = "", *, file: TextIO | None = None,
                 terminal: bool | None = None, steps: int = 10) -> None:
        self.total = max(int(total), 1)
        self.desc = desc
        self.unit = unit
        self.file = file if file is not None else sys.stderr
        if terminal is None:
            isatty = getattr(self.file, "isatty", None)
            terminal = bool(isatty and isatty())
        self.steps = steps
        self.done = 0
        self._next = 1  # next tenth to report
        self._t0 = time.perf_counter()
        self._bar = None
        if terminal:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=desc, unit=unit or "it", unit_scale=True, file=self.file,
                             leave=False)

    def update_to(self, done: int) -> None:
        done = min(int(done), self.total)
        if self._bar is not None:
            self._bar.update(done - self._bar.n)
        self.done = done
        while self._bar is None and self._next <= self.steps and done * self.steps >= self._next * self.total:
            self._line(self._next * 100 // self.steps)
            self._next += 1

    def _line(self, pct: int) -> None:
        spent = time.perf_counter() - self._t0
        left = spent * (self.total - self.done) / self.done if self.done else float("nan")
        unit = f" {self.unit}" if self.unit else ""
        tail = f", about {left:.0f} s left" if 0 < pct < 100 else ""
        print(f"{self.desc}: {pct:3d} % ({self.done}/{self.total}{unit}) after {spent:.0f} s{tail}",
              file=self.file, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
