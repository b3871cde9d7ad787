"""When an accepted step is an output frame (``[output]`` stride, every, event_every).

A step's end is a frame when it is the ``stride``-th accepted step since the last stride frame, or the
step that lands on a multiple of ``every`` (simulated time; 0: off): the simulation shortens the step
that would pass the next multiple (``to_next``) so that it lands there, as it does at the end, so the
frames are evenly spaced in simulated time whatever the step size does (a slow ramp with long steps
and a snap with short ones are both visible). With ``every`` set, while an event is under way (the
run's snap detector has seen the kinetic energy rise and not yet settle) the interval is
``event_every`` (default ``every``/10): a denser window around each snap. Frames are step ends, never
interpolated between them: every frame holds the exact state a restart needs.
"""

from __future__ import annotations

import math

from scenarios.spec import OutputSpec

EVENT_DENSITY = 10
"""``event_every`` = ``every`` / EVENT_DENSITY unless the scene gives it."""


class FrameClock:
    """``due(t, steps, event)``: whether the accepted step ending at time t (the ``steps``-th of the run)
    is a frame; ``event``: an event is under way."""

    def __init__(self, output: OutputSpec, t0: float) -> None:
        self.stride = output.stride
        self.every = output.every
        self.event_every = output.event_every or output.every / EVENT_DENSITY
        self._next = self._after(t0, self.every)
        self._next_event = self._after(t0, self.event_every)

    @staticmethod
    def _after(t: float, interval: float) -> float:
        """The first multiple of ``interval`` strictly after t (inf when there is no interval)."""
        if interval <= 0.0:
            return math.inf
        return (math.floor(t / interval * (1.0 + 1e-12) + 1e-12) + 1) * interval

    def to_next(self, t: float, event: bool = False) -> float:
        """Simulated time from t to the next frame time (inf without ``every``)."""
        target = min(self._next, self._next_event) if event and self.every > 0.0 else self._next
        return target - t

    def due(self, t: float, steps: int, event: bool = False) -> bool:
        due = steps % self.stride == 0
        slack = 1e-12 * max(1.0, abs(t))
        if t >= self._next - slack:
            due, self._next = True, self._after(t, self.every)
        if self.every > 0.0 and event and t >= self._next_event - slack:
            due = True
        if t >= self._next_event - slack:
            self._next_event = self._after(t, self.event_every)
        return due
