"""Progress of the studies' commands (statics, check, sweep, atlas, bench) in the one style of
``dersim.progress``: a tqdm bar on a terminal, a line per tenth (and per message) otherwise.

- ``SweepProgress``: tasks done out of the sweep's total, with the reused and failed counts.
- ``StaticsProgress``: points computed on the current branch, the branch in words, the parameter in
  the user's units (crease angle in degrees) and the special points found so far.
- ``StepProgress``: the steps of a longer study (check's runs, atlas's crease counts, bench's studies),
  each message printed above the bar.
"""

from __future__ import annotations

import math

from dersim.progress import ProgressBar
from statics.continuation import branch_name_parts

PARAMETER_UNITS = {"crease_angle": ("γ", "°"), "gamma": ("γ", "°"), "overcurvature": ("O_c", ""),
                   "kappa20a": ("κ20a", ""), "delta": ("δ", "")}
"""How the statics' continuation parameters are shown: symbol and unit (angles are shown in degrees)."""


def parameter_in_user_units(param: str, value: float) -> str:
    """``"γ = 120.5°"``, ``"O_c = 0.7"``: a continuation parameter as the user gave it (the crease angle
    is continued in radians and shown in degrees)."""
    symbol, unit = PARAMETER_UNITS.get(param, (param, ""))
    if unit == "°":
        value = math.degrees(value)
    return f"{symbol} = {value:.6g}{unit}"


def branch_in_words(name: str) -> str:
    """A branch name of the statics (``"inverted:gamma"``, ``"circle:bp0+"``) in words: ``"inverted
    (through the crease angle)"``, ``"circle, switched at its branch point 1 (+ side)"``."""
    base, steps = branch_name_parts(name)
    words = [base]
    for step in steps:
        if isinstance(step, tuple):
            words.append(f"switched at its branch point {step[0] + 1} ({step[1]} side)")
        elif step in PARAMETER_UNITS:
            words.append(f"through {PARAMETER_UNITS[step][0]}")
        else:
            words.append(step)
    return ", ".join(words)


class SweepProgress:
    """Call with the sweep's counts {"total", "done", "reused", "failed"} after every task."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.bar: ProgressBar | None = None
        self._failed = 0

    def __call__(self, counts: dict[str, int]) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            self.bar = ProgressBar(counts["total"], "sweep", unit="task")
        if counts["failed"] > self._failed:
            self.bar.message(f"sweep: {counts['failed']} task(s) failed so far")
            self._failed = counts["failed"]
        self.bar.update_to(counts["done"], reused=counts["reused"], failed=counts["failed"])
        if counts["done"] >= counts["total"]:
            self.bar.close()


class StaticsProgress:
    """The continuation's progress: called with messages (printed above the bar) and, by the
    continuer at every new point, ``point(branch, param, value, points, specials)``."""

    def __init__(self, enabled: bool = True) -> None:
        self.bar = ProgressBar(None, "statics", unit="points", enabled=enabled)
        self._branch: str | None = None
        self._done = self._last_points = 0

    def __call__(self, message: str) -> None:
        self.bar.message(message)

    def point(self, branch: str, param: str, value: float, points: int, specials: int) -> None:
        if branch != self._branch:
            if self._branch is not None:
                self._done += self._last_points
            self._branch = branch
        self._last_points = points
        self.bar.update_to(self._done + points, branch=branch_in_words(branch),
                           at=parameter_in_user_units(param, value), special=specials)

    def close(self) -> None:
        self.bar.close()


class StepProgress:
    """A study of ``total`` steps: ``step(message)`` after each, ``message(text)`` for a line."""

    def __init__(self, total: int | None, desc: str, unit: str = "step", enabled: bool = True) -> None:
        self.bar = ProgressBar(total, desc, unit=unit, enabled=enabled)
        self.done = 0

    def __call__(self, text: str) -> None:
        self.message(text)

    def message(self, text: str) -> None:
        self.bar.message(text)

    def step(self, text: str | None = None) -> None:
        self.done += 1
        if text:
            self.bar.message(text)
        self.bar.update_to(self.done)

    def close(self) -> None:
        self.bar.close()
