"""State labels from geometric invariants that do not change under rigid motion.

Closed rods are named by the one vocabulary both engines share (``scenarios.vocabulary``: circle,
planar, cone, folded, inverted, flower, mixed, loopK, starK), from the vertex positions and the width
direction d2 at the vertices (the mean of the two edges' d2). Open rods: "straight", or "buckled+" /
"buckled-" by the side of the largest deflection from the chord.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dersim.model import Model
from scenarios import vocabulary
from scenarios.vocabulary import PLANAR_TOLERANCE, covering_number, out_of_plane_extent

__all__ = ["covering_number", "out_of_plane_extent", "released_label", "state_label"]

def _vertex_width(model: Model, d2: NDArray[np.float64]) -> NDArray[np.float64]:
    """The width direction at each vertex of a closed rod: the normalized mean of its two edges' d2."""
    w = d2 + np.roll(d2, 1, axis=0)
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def state_label(model: Model, q: NDArray[np.float64], d1: NDArray[np.float64],
                d2: NDArray[np.float64]) -> str:
    """A rigid-motion-invariant label of the configuration q with material directors d1, d2 (E, 3)."""
    x = np.array(model.positions(q))
    scale = model.length
    if model.closed:
        return vocabulary.label(np.asarray(model.s), x, _vertex_width(model, d2), model.length,
                                vocabulary.scene_creases(model.scene))
    chord = x[-1] - x[0]
    chord = chord / np.linalg.norm(chord)
    offsets = (x - x[0]) - np.outer((x - x[0]) @ chord, chord)
    dist = np.linalg.norm(offsets, axis=1)
    k = int(np.argmax(dist))
    if dist[k] < PLANAR_TOLERANCE * scale:
        return "straight"
    return "buckled+" if offsets[k, 2] + offsets[k, 1] >= 0.0 else "buckled-"


def released_label(sim, release_time: float = 5.0, hold_time: float = 5.0) -> str:
    """The label of the state a simulation's current configuration relaxes to when its actuation is
    slowly released (κ20a → 0 linearly over ``release_time``, then held): the identity of an actuated
    state is that of the unactuated equilibrium its branch connects to. Without actuation it is the
    geometric label of the current configuration."""
    import dataclasses

    from dersim.simulation import Simulation
    from scenarios.spec import ScheduleSpec

    kappa = sim.control.kappa20a(sim.t)
    if not np.any(kappa):
        d1, d2 = sim.material_frames()
        return state_label(sim.model, sim.q, d1, d2)
    scene = sim.scene
    actuation = tuple(dataclasses.replace(seg, kappa20a=ScheduleSpec(times=(0.0, release_time),
                                                                      values=(float(k), 0.0)))
                      for seg, k in zip(scene.actuation, kappa))
    time = dataclasses.replace(scene.time, duration=release_time + hold_time, dt_max=0.0)
    initial = dataclasses.replace(scene.initial, shape="circle" if scene.rod.closed else "straight",
                                  perturbation=0.0, twist=0.0)
    released = Simulation(dataclasses.replace(scene, actuation=actuation, time=time, initial=initial,
                                              output=dataclasses.replace(scene.output, logs=())))
    released.reset_state(sim.q, None, sim.system.frames.reference.u.numpy())
    released.run()
    d1, d2 = released.material_frames()
    return state_label(released.model, released.q, d1, d2)
