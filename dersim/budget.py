"""What a run will cost, estimated before it starts: memory, output size and a rough wall time.

The estimates are linear in the vertex count N and the number of frames, with coefficients measured on
``annulus_1crease_bistable`` (N = 200, 2000, 20 000; one core, both logs):

    peak memory   ≈ 320 MB + 32 kB · N              (process RSS: Python, Warp, the sparse Newton system)
    output        ≈ frames · N · (150 B MCAP + 50 B rerun)   (lossless state + Foxglove channels; view)
    wall time     ≈ steps · 4 Newton iterations · (1 ms + 10 µs · N)

The step count is not known before an adaptive run; it is estimated as duration / dt (the step the run
starts with), which is what a run whose step never grows takes; runs that grow their step take fewer.
``check`` refuses a run whose memory estimate exceeds the memory available on this machine and one
whose initial perturbation is physically absurd, and returns warnings (with the estimates) above the
thresholds below. The numbers are estimates to a factor of about two, not promises.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from scenarios.spec import Scene

MEMORY_BASE = 320e6
MEMORY_PER_VERTEX = 32e3
OUTPUT_PER_VERTEX_FRAME = {"mcap": 200.0, "rrd": 50.0}  # mcap: 150 + the Foxglove ribbon (~50)
ITERATIONS_PER_STEP = 4
SECONDS_PER_ITERATION = (1e-3, 10e-6)
"""(fixed, per vertex) wall seconds of one Newton iteration."""

WARN_OUTPUT = 1e9
WARN_SECONDS = 600.0
WARN_MEMORY_FRACTION = 0.5
MAX_PERTURBATION_FRACTION = 0.1
"""initial.perturbation is at most this fraction of the rod length (a larger displacement of the
lowest modes stretches a near-inextensible rod by tens of percent and forces steps of ~1e-8)."""


class BudgetError(ValueError):
    """A run that cannot fit this machine or is physically absurd (the message has the estimate)."""


@dataclass(frozen=True)
class Estimate:
    """Costs of a run before it starts (bytes, seconds); ``steps``/``frames`` at the initial step."""

    steps: float
    frames: float
    memory_bytes: float
    output_bytes: float
    seconds: float

    def describe(self) -> str:
        return (f"about {_bytes(self.memory_bytes)} of memory, {_bytes(self.output_bytes)} of logs "
                f"({self.frames:.3g} frames) and {_duration(self.seconds)} ({self.steps:.3g} steps at "
                "time.dt; fewer if the step grows)")


def estimate(scene: Scene) -> Estimate:
    """The costs of running ``scene`` (see the module docstring for the model)."""
    n = scene.rod.vertices
    steps = math.ceil(scene.time.duration / scene.time.dt)
    frames = steps / scene.output.stride + 1
    if scene.output.every > 0.0:  # and one per multiple of output.every (dersim.frame_clock)
        frames += scene.time.duration / scene.output.every
        steps += scene.time.duration / scene.output.every  # the steps shortened to land there
    per_frame = sum(OUTPUT_PER_VERTEX_FRAME[k] for k in scene.output.logs) * n
    fixed, per_vertex = SECONDS_PER_ITERATION
    return Estimate(steps=steps, frames=frames, memory_bytes=MEMORY_BASE + MEMORY_PER_VERTEX * n,
                    output_bytes=frames * per_frame,
                    seconds=steps * ITERATIONS_PER_STEP * (fixed + per_vertex * n))


def available_memory() -> float | None:
    """Bytes of memory available to a new process (``MemAvailable``), or None where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def check(scene: Scene, memory: float | None = None) -> list[str]:
    """Refuse what cannot run (``BudgetError``); return one-line warnings for what is merely costly.

    ``memory``: bytes available (default: this machine's, :func:`available_memory`).
    """
    init, length = scene.initial, scene.rod.length
    if init.perturbation > MAX_PERTURBATION_FRACTION * length:
        raise BudgetError(f"initial.perturbation = {init.perturbation:g}: at most "
                          f"{MAX_PERTURBATION_FRACTION:g} × rod.length = {MAX_PERTURBATION_FRACTION * length:g} "
                          "(a larger displacement stretches the rod by tens of percent)")
    est = estimate(scene)
    memory = available_memory() if memory is None else memory
    if memory is not None and est.memory_bytes > memory:
        raise BudgetError(f"rod.vertices = {scene.rod.vertices}: the run needs {_bytes(est.memory_bytes)} of "
                          f"memory, {_bytes(memory)} are available (at most about "
                          f"{int((memory - MEMORY_BASE) / MEMORY_PER_VERTEX):,} vertices fit)")
    cap = scene.output.max_bytes
    warnings = []
    if memory is not None and est.memory_bytes > WARN_MEMORY_FRACTION * memory:
        warnings.append(f"the run needs {_bytes(est.memory_bytes)} of the {_bytes(memory)} of memory available")
    if est.output_bytes > WARN_OUTPUT:
        stop = f"; output.max_bytes = {_bytes(cap)} stops it there" if 0 < cap < est.output_bytes else ""
        warnings.append(f"the logs may reach {_bytes(est.output_bytes)} ({est.frames:.3g} frames of "
                        f"{scene.rod.vertices} vertices; raise output.stride to write fewer){stop}")
    if est.seconds > WARN_SECONDS:
        warnings.append(f"the run may take {_duration(est.seconds)} ({est.steps:.3g} steps at time.dt = "
                        f"{scene.time.dt:g}, {scene.rod.vertices} vertices; fewer if the step grows)")
    return warnings


def _bytes(x: float) -> str:
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if x >= size:
            return f"{x / size:.3g} {unit}"
    return f"{x:.0f} B"


def _duration(s: float) -> str:
    if s >= 3600:
        return f"{s / 3600:.3g} h"
    if s >= 60:
        return f"{s / 60:.3g} min"
    return f"{s:.2g} s"
