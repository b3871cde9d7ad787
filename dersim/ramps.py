"""Slow-ramp experiments: the dynamic snap onset of an actuated scene at a given ramp rate.

A scene's actuation schedules are replaced by a settling hold at κ20a = 0 (``settle`` time units, so
that an initial state mapped from the continuum statics relaxes onto the discrete equilibrium), one
linear ramp of κ20a from 0 to ``kappa_max`` at ``rate`` (radians of added turning per unit time), then
a hold while the rod settles. The snap detector
of ``dersim.events`` reports the onset (where the rod leaves its branch: the elastic-energy maximum
before the kinetic-energy peak) and the settled state. Frames are taken at every accepted step and the
onset is located between steps by dense output (``dersim.events``), so ``RampResult.onset_kappa20a``
is κ20a(t) at the located energy maximum, not at a step. Near a saddle-node the onset lags the static
fold by ∝ rate^{2/3}, so ``extrapolate_onset`` fits κ_onset(r) = κ_0 + c r^{2/3} over several rates and returns κ_0.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dersim.events import SimulationDense, SnapDetector
from dersim.labels import released_label
from dersim.simulation import Simulation
from scenarios.spec import Scene, ScheduleSpec


@dataclass
class RampResult:
    """One ramp run: the first snap's onset κ20a (radians; the elastic-energy maximum before the
    kinetic peak, located between steps) and time, labels, and the settled state."""

    rate: float
    onset_kappa20a: float | None
    onset_t: float | None
    from_label: str
    to_label: str
    settled_elastic: float
    settled_kappa20a: float
    q: NDArray[np.float64]
    steps: int
    rejected: int
    wall_seconds: float
    trace: NDArray[np.float64]  # (frames, 3): κ20a, ε, kinetic


def ramp_scene(scene: Scene, rate: float, kappa_max: float, hold: float, settle: float = 0.0
               ) -> Scene:
    """The scene with every actuated segment held at 0 for ``settle``, driven 0 → kappa_max at
    ``rate``, then held for ``hold``."""
    if not scene.actuation:
        raise ValueError(f"scene {scene.name!r} has no [[actuation]] segment to ramp")
    if rate <= 0.0:
        raise ValueError(f"ramp rate = {rate!r} must be positive")
    t_ramp = abs(kappa_max) / rate
    times = (0.0, settle, settle + t_ramp) if settle > 0.0 else (0.0, t_ramp)
    values = (0.0, 0.0, kappa_max) if settle > 0.0 else (0.0, kappa_max)
    schedule = ScheduleSpec(times=times, values=values)
    actuation = tuple(dataclasses.replace(seg, kappa20a=schedule) for seg in scene.actuation)
    time = dataclasses.replace(scene.time, duration=settle + t_ramp + hold)
    output = dataclasses.replace(scene.output, stride=1, logs=())
    return dataclasses.replace(scene, actuation=actuation, time=time, output=output)


def run_ramp(scene: Scene, rate: float, kappa_max: float, hold: float, settle: float = 5.0
             ) -> RampResult:
    """Run one ramp and return its first snap (None onsets when it never snaps). The detector
    starts watching when the settling hold ends."""
    sim = Simulation(ramp_scene(scene, rate, kappa_max, hold, settle))
    dense = SimulationDense(sim)
    detector = SnapDetector()
    events: list[dict] = []
    trace: list[tuple[float, float, float]] = []

    def observe(s: Simulation) -> None:
        if s.t < settle:
            return
        energies = s.energies()
        kappa = s.control.kappa20a(s.t)
        trace.append((float(kappa[0]), energies["elastic"], energies["kinetic"]))
        event = detector.update(s.t, energies["kinetic"], energies["elastic"], kappa,
                                lambda: released_label(s), dense)
        if event is not None:
            events.append(event)

    sim.on_frame = observe
    stats = sim.run()
    snap = next((e for e in events if e["kind"] == "snap"), None)
    final = released_label(sim) if snap is None else ""
    onset = None if snap is None else np.ravel(snap["kappa20a"])[0]  # every segment shares the ramp
    return RampResult(rate=rate, onset_kappa20a=None if onset is None else float(onset),
                      onset_t=None if snap is None else snap["t"],
                      from_label=snap["from"] if snap else final,
                      to_label=snap["to"] if snap else final,
                      settled_elastic=sim.energies()["elastic"],
                      settled_kappa20a=float(sim.control.kappa20a(sim.t)[0]), q=sim.q.copy(),
                      steps=stats.steps, rejected=stats.rejected, wall_seconds=stats.wall_seconds,
                      trace=np.array(trace))


def extrapolate_onset(rates: NDArray[np.float64], onsets: NDArray[np.float64]
                      ) -> tuple[float, float]:
    """Least-squares κ_0, c of κ_onset = κ_0 + c r^{2/3} (the slow passage through a saddle-node)."""
    r = np.asarray(rates, dtype=np.float64)
    k = np.asarray(onsets, dtype=np.float64)
    A = np.stack([np.ones_like(r), r ** (2.0 / 3.0)], axis=1)
    (k0, c), *_ = np.linalg.lstsq(A, k, rcond=None)
    return float(k0), float(c)
