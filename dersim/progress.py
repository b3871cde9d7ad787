"""One progress style for every command (run, statics, check, bench, sweep, atlas): a tqdm bar on
stderr when stderr is a terminal, plain lines otherwise.

On a terminal the bar is redrawn in place (at most every 0.2 s) with the quantity it counts, its total,
the rate, the elapsed time and the ETA, and a postfix of named values (κ20a, the current state, …);
messages are printed above it without breaking it. When stderr is not a terminal (a log file, a pipe,
CI) nothing is redrawn: no carriage returns or cursor codes reach the log, only one line per tenth of
the total (and every message), so a log stays readable.
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO, Any


BAR_FORMAT = "{desc}: {percentage:3.0f}%|{bar}| {n:.4g}/{total:.4g} {unit} [{elapsed}<{remaining}{postfix}]"
COUNT_FORMAT = "{desc}: {n:.4g} {unit} [{elapsed}{postfix}]"
"""tqdm's layouts: a bar with its ETA when the total is known, a count when it is not."""


def is_terminal(stream: IO[str] | None = None) -> bool:
    """Whether ``stream`` (default stderr) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def terminal_size(stream: IO[str]) -> tuple[int, int]:
    """The terminal's (columns, lines), 0 where unknown (a fresh pseudo-terminal reports 0 × 0, which
    would make tqdm draw nothing)."""
    try:
        size = os.get_terminal_size(stream.fileno())
    except (AttributeError, OSError, ValueError):
        return 0, 0
    return size.columns, size.lines


def format_value(value: Any) -> str:
    """A postfix value as a person reads it: floats to 4 significant digits."""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


class ProgressBar:
    """Progress of one task over ``total`` units (``None``: unknown; the bar then counts up).

    ``update_to(value, **postfix)`` sets the position (in the task's own units: simulated time, points,
    tasks) and the named values shown after the bar; ``message(text)`` prints a line; ``close()`` ends
    the bar. ``enabled=False`` prints nothing at all (``--quiet``)."""

    def __init__(self, total: float | None, desc: str, unit: str = "it", enabled: bool = True,
                 stream: IO[str] | None = None) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.enabled = enabled
        self.stream = sys.stderr if stream is None else stream
        self.value = 0.0
        self.postfix: dict[str, Any] = {}
        self._next_tenth = 0.1
        self._last_draw = 0.0
        self._bar = None
        if enabled and is_terminal(self.stream):
            from tqdm import tqdm

            width, height = terminal_size(self.stream)
            self._bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream, mininterval=0.2,
                             ncols=width or 100, nrows=height or 24, dynamic_ncols=bool(width), leave=True,
                             bar_format=BAR_FORMAT if total else COUNT_FORMAT)

    @property
    def on_terminal(self) -> bool:
        """Whether a redrawn bar is shown (an enabled bar on a terminal)."""
        return self._bar is not None

    def update_to(self, value: float, **postfix: Any) -> None:
        if not self.enabled:
            return
        self.value = float(value)
        self.postfix.update(postfix)
        if self._bar is not None:
            self._bar.n = min(self.value, self.total) if self.total else self.value
            self._bar.set_postfix_str(self._postfix_text(), refresh=False)
            if self._due():
                self._bar.refresh()
            return
        if self.total and self.value >= self._next_tenth * self.total - 1e-12 * self.total:
            self._next_tenth = int(10 * self.value / self.total + 1e-9) / 10 + 0.1
            self._line(f"{self.desc}: {100 * min(1.0, self.value / self.total):.0f}%  "
                       f"{format_value(self.value)}/{format_value(float(self.total))} {self.unit}"
                       + (f"  {self._postfix_text()}" if self.postfix else ""))

    def message(self, text: str) -> None:
        """A line of text (above the bar on a terminal)."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            self._line(text)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.n = min(self.value, self.total) if self.total else self.value
            self._bar.set_postfix_str(self._postfix_text(), refresh=False)
            self._bar.close()
            self._bar = None

    def _due(self) -> bool:
        now = time.monotonic()
        if now - self._last_draw >= 0.2:
            self._last_draw = now
            return True
        return False

    def _postfix_text(self) -> str:
        return ", ".join(f"{k} {format_value(v)}" for k, v in self.postfix.items())

    def _line(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()

    def __enter__(self) -> "ProgressBar":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
