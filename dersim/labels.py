"""State labels from geometric invariants that do not change under rigid motion.

Closed rods:
  "loopK"     the centreline covers a circle K ≥ 2 times (winding number about its centroid in the
              best-fit plane);
  "circle"    singly covered and planar (out-of-plane extent below 10⁻³ l);
  "folded"    singly covered, spatial, creased, and the facets bend about d2 (κ2 integrated away from
              the creases) with the same sign as the creases' turning: the strip folds along its creases;
  "inverted"  as folded but the facets bend against the creases;
  "spatial"   singly covered, non-planar, without creases.
Open rods: "straight", or "buckled+" / "buckled-" by the side of the largest deflection from the chord.

The folded/inverted split follows the paper's one-crease annulus: from a perturbed circle at
O_c = 0.7, γ = 90° the dynamics settles into one of two stable states, the lower-energy one with facets
bent along the crease (folded, ε ≈ 5.17) and the other against it (inverted, ε ≈ 13.2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dersim.model import Model

PLANAR_TOLERANCE = 1e-3


def best_fit_plane(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Centroid and the right-singular vectors (rows: in-plane u, in-plane v, normal) of points (N, 3)."""
    centroid = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - centroid, full_matrices=False)
    return centroid, vt


def covering_number(x: NDArray[np.float64]) -> int:
    """Winding number of a closed polygon about its centroid, projected on its best-fit plane."""
    centroid, vt = best_fit_plane(x)
    p = (x - centroid) @ vt[:2].T
    angle = np.arctan2(p[:, 1], p[:, 0])
    step = np.diff(np.concatenate([angle, angle[:1]]))
    step = (step + np.pi) % (2.0 * np.pi) - np.pi
    return abs(int(round(step.sum() / (2.0 * np.pi))))


def out_of_plane_extent(x: NDArray[np.float64]) -> float:
    """Largest distance of a vertex from the best-fit plane."""
    centroid, vt = best_fit_plane(x)
    return float(np.max(np.abs((x - centroid) @ vt[2])))


def material_curvature(model: Model, q: NDArray[np.float64], d1: NDArray[np.float64],
                       d2: NDArray[np.float64]) -> NDArray[np.float64]:
    """Integrated (κ1, κ2) per stencil (S, 2) from positions and the material directors (E, 3)."""
    x = np.asarray(model.positions(q))
    e_edges, f_edges = model.stencil_edges[:, 0], model.stencil_edges[:, 1]
    ev = x[model.edge_vertices[:, 1]] - x[model.edge_vertices[:, 0]]
    t = ev / np.linalg.norm(ev, axis=1, keepdims=True)
    te, tf = t[e_edges], t[f_edges]
    kb = 2.0 * np.cross(te, tf) / (1.0 + np.sum(te * tf, axis=1))[:, None]
    k1 = 0.5 * np.sum(kb * (d1[e_edges] + d1[f_edges]), axis=1)
    k2 = 0.5 * np.sum(kb * (d2[e_edges] + d2[f_edges]), axis=1)
    return np.stack([k1, k2], axis=1)


def facet_bending_sign(model: Model, q: NDArray[np.float64], d1: NDArray[np.float64],
                       d2: NDArray[np.float64]) -> int:
    """Sign of ∫κ2 over the passive facets relative to the sign of the creases' total turning; 0
    without creases. Passive: farther than 2C + plateau/2 + 1.5 cells from every crease centre and
    outside every actuated segment (so the label does not follow the actuation itself); when the
    actuation covers all facets, every stencil away from the creases counts."""
    creases = model.scene.rest.creases
    if not creases:
        return 0
    length = model.scene.rod.length
    s_c = model.s[model.stencil_vertices[:, 1]]
    near = np.zeros(s_c.shape, dtype=bool)
    for crease in creases:
        d = np.abs(s_c - crease.centre)
        if model.closed:
            d = np.minimum(d, length - d)
        near |= d <= 2.0 * crease.C + 0.5 * crease.plateau + 1.5 * model.rest_length.max()
    actuated = np.zeros(s_c.shape, dtype=bool)
    for seg in model.scene.actuation:
        for shift in ((-length, 0.0, length) if model.closed else (0.0,)):
            actuated |= (s_c + shift >= seg.begin) & (s_c + shift <= seg.end)
    passive = ~near & ~actuated
    if not np.any(passive):
        passive = ~near
    k2 = material_curvature(model, q, d1, d2)[:, 1]
    crease_sign = np.sign(sum(c.turning for c in creases))
    return int(np.sign(k2[passive].sum()) * crease_sign)


def state_label(model: Model, q: NDArray[np.float64], d1: NDArray[np.float64],
                d2: NDArray[np.float64]) -> str:
    """A rigid-motion-invariant label of the configuration q with material directors d1, d2 (E, 3)."""
    x = np.array(model.positions(q))
    scale = model.length
    if model.closed:
        covers = covering_number(x)
        if covers >= 2:
            return f"loop{covers}"
        if out_of_plane_extent(x) < PLANAR_TOLERANCE * scale:
            return "circle"
        side = facet_bending_sign(model, q, d1, d2)
        return {1: "folded", -1: "inverted"}.get(side, "spatial")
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
