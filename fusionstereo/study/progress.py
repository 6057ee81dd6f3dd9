"""A progress line on stderr: counts, percentage, ETA and what is running now.

On a terminal the line is redrawn in place; in a log (not a TTY) a line is printed at every
tenth of the work, so CI logs stay short.
"""
from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, total: int, label: str, quiet: bool = False, stream=None):
        self.total, self.label, self.quiet = total, label, quiet
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._next_tenth = 1

    def update(self, n: int = 1, failed: int = 0, now: str = "") -> None:
        self.done += n
        self.failed += failed
        if self.quiet or self.total == 0:
            return
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        width = 24
        fill = int(width * self.done / self.total)
        line = (f"{self.label} [{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} "
                f"{100 * self.done / self.total:3.0f}%  {elapsed:5.0f} s  eta {eta:4.0f} s"
                f"{'  failed ' + str(self.failed) if self.failed else ''}  {now}")
        if self.tty:
            self.stream.write("\r" + line[:150].ljust(150))
            self.stream.flush()
        elif self.done * 10 >= self._next_tenth * self.total or self.done == self.total:
            while self.done * 10 >= self._next_tenth * self.total:
                self._next_tenth += 1
            self.stream.write(line + "\n")
            self.stream.flush()

    def close(self) -> None:
        if self.tty and not self.quiet and self.total:
            self.stream.write("\n")
            self.stream.flush()
