"""Progress of long work on stderr, for people and for logs.

On a terminal a tqdm bar (count, rate, time left, the current step); otherwise plain
lines without carriage returns, so that a log file gets readable lines, not one line
rewritten thousands of times: every step while there are at most :data:`EVERY_STEP` of
them, else the first, each tenth of the total and the last, and at least every
:data:`QUIET_SECONDS` seconds.

    progress = Progress(9, what="build", unit="unit")
    progress("building kane_spinup_kane")      # one step done or begun, with a message
    progress.update(3, failed=1)               # three steps at once, a counter shown
    progress.done()
"""

from __future__ import annotations

import sys
import time
from typing import Any

EVERY_STEP = 100  # plain lines: one per step up to this many steps
QUIET_SECONDS = 10.0  # plain lines: at least one this often while steps arrive


class Progress:
    """A progress display on stderr; ``enabled=False`` shows nothing (``fmubeam -q``)."""

    def __init__(
        self, total: int | None = None, enabled: bool = True, what: str = "", unit: str = "step"
    ) -> None:
        self.total, self.enabled, self.what, self.unit = total, enabled, what, unit
        self.count = 0
        self.counters: dict[str, Any] = {}
        self.started = self.last = time.perf_counter()
        self.tenth = 0
        self._bar = None
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, desc=what or None, unit=unit, file=sys.stderr, dynamic_ncols=True
            )

    def __call__(self, message: str) -> None:
        """One step, described by ``message`` (what is being done)."""
        self.update(1, message=message)

    def update(self, steps: int = 1, message: str | None = None, **counters: Any) -> None:
        """``steps`` more steps done; ``counters`` (e.g. ``failed=2``) are shown beside."""
        self.count += steps
        self.counters.update(counters)
        if not self.enabled:
            return
        if self._bar is not None:
            if message is not None:
                self._bar.set_description_str(message, refresh=False)
            if self.counters:
                self._bar.set_postfix(self.counters, refresh=False)
            self._bar.update(steps)
        elif self._line_due():
            self._write_line(message)

    def _line_due(self) -> bool:
        now = time.perf_counter()
        if self.total is None or self.total <= EVERY_STEP or self.count >= self.total:
            return True
        tenth = 10 * self.count // self.total
        if tenth > self.tenth or now - self.last >= QUIET_SECONDS:
            self.tenth = tenth
            return True
        return False

    def _write_line(self, message: str | None) -> None:
        self.last = time.perf_counter()
        step = f"{self.count}/{self.total}" if self.total else f"{self.count}"
        counters = "".join(f", {name} {value}" for name, value in self.counters.items())
        head = f"{self.what}: " if self.what else ""
        text = f" {message}" if message else ""
        elapsed = self.last - self.started
        sys.stderr.write(f"{head}[{step} {self.unit}s{counters}, {elapsed:.1f} s]{text}\n")
        sys.stderr.flush()

    def done(self) -> None:
        """Close the bar (the plain lines need no closing)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
