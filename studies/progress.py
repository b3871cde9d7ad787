"""The sweep's progress on stderr: counts, failures, rate and ETA; redrawn on a terminal, a line per
10 % (and per failure) otherwise."""

from __future__ import annotations

import sys
import time


class SweepProgress:
    """Call with the sweep's counts {"total", "done", "reused", "failed"} after every task."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self._tty = sys.stderr.isatty()
        self._t0: float | None = None
        self._start_done = 0
        self._next_decile = 0.1
        self._failed = 0

    def __call__(self, counts: dict[str, int]) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if self._t0 is None:
            self._t0, self._start_done = now, counts["done"]
        total, done = counts["total"], counts["done"]
        ran = done - self._start_done
        rate = ran / (now - self._t0) if ran and now > self._t0 else 0.0
        eta = f"{(total - done) / rate:.0f} s" if rate > 0 else "?"
        frac = done / total if total else 1.0
        text = (f"{done}/{total} tasks ({counts['reused']} reused, {counts['failed']} failed)  "
                f"{60 * rate:.1f} tasks/min  ETA {eta}")
        if self._tty:
            sys.stderr.write(f"\r[{'#' * int(30 * frac):<30}] {text}")
            if done >= total:
                sys.stderr.write("\n")
        elif frac >= self._next_decile or done >= total or counts["failed"] > self._failed:
            self._next_decile = int(frac * 10 + 1e-9) / 10 + 0.1
            sys.stderr.write(text + "\n")
        self._failed = counts["failed"]
        sys.stderr.flush()
