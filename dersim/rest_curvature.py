"""Per-vertex rest curvature from the continuous κ10, κ20 and actuation fields (docs/design.md §3).

The rest curvature of stencil c is first an integrated turning angle ψ_c = (ψ1, ψ2): the exact integral
of (κ10, κ20 + Σ_j κ20a_j Δ_j) over the vertex's Voronoi cell [s_c − |ē_e|/2, s_c + |ē_f|/2]. It is then
mapped to the discrete curvature measure of the curvature binormal, whose magnitude for a turning by φ
is 2 tan(φ/2): κ̄ = 2 tan(|ψ|/2) ψ/|ψ|. A rod built with these rest values turns by exactly |ψ_c| at
vertex c, so a crease of angle γ keeps its turning π − γ on any mesh coarser than the crease.

``sampling = "pointwise"`` is the comparison case: ψ_c = κ(s_c)·l̄_c.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from scenarios.delta import DeltaProfile, make_profile, periodic_cell_integral
from scenarios.spec import Scene


@dataclass(frozen=True)
class RestCurvature:
    """The rest-curvature fields on the stencils of one mesh.

    ``base_turning`` (S, 2): integrated (ψ1, ψ2) from κ10 and the creases (radians).
    ``actuation_turning`` (n_segments, S): integrated Δ of each actuated segment per unit κ20a. Δ has
    unit mass, so κ20a is the segment's total added turning (radians) and the curvature it adds inside
    the segment is κ20a/(l_e − l_b).
    """

    base_turning: NDArray[np.float64]
    actuation_turning: NDArray[np.float64]

    def turning(self, kappa20a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Integrated turning (S, 2) for the actuation values κ20a (n_segments,), radians."""
        psi = self.base_turning.copy()
        if self.actuation_turning.size:
            psi[:, 1] += np.asarray(kappa20a, dtype=np.float64) @ self.actuation_turning
        return psi

    def discrete(self, kappa20a: NDArray[np.float64]) -> NDArray[np.float64]:
        """The discrete rest curvature κ̄ (S, 2) = 2 tan(|ψ|/2) ψ/|ψ|."""
        return turning_to_discrete(self.turning(kappa20a))


def turning_to_discrete(psi: NDArray[np.float64]) -> NDArray[np.float64]:
    """Map integrated turning vectors (…, 2) to the discrete curvature measure 2 tan(|ψ|/2) ψ̂."""
    mag = np.linalg.norm(psi, axis=-1, keepdims=True)
    if np.any(mag >= np.pi):
        raise ValueError(f"rest turning of {float(mag.max()):.6g} rad at one vertex is not below π: "
                         "refine the mesh or blunt the crease")
    scale = np.where(mag > 1e-300, 2.0 * np.tan(0.5 * mag) / np.where(mag > 0, mag, 1.0), 1.0)
    return psi * scale


def cell_bounds(s: NDArray[np.float64], rest_length: NDArray[np.float64], centre: NDArray[np.int64],
                prev_edge: NDArray[np.int64], next_edge: NDArray[np.int64]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Voronoi cell [lo, hi] of each stencil vertex in arclength (may extend below 0 or above l)."""
    lo = s[centre] - 0.5 * rest_length[prev_edge]
    hi = s[centre] + 0.5 * rest_length[next_edge]
    return lo, hi


def build_rest_curvature(scene: Scene, lo: NDArray[np.float64], hi: NDArray[np.float64],
                         s_centre: NDArray[np.float64]) -> RestCurvature:
    """Integrate the scene's κ10, creases and actuation segments over the cells [lo, hi]."""
    rest = scene.rest
    length = scene.rod.length
    closed = scene.rod.closed
    pointwise = rest.sampling == "pointwise"
    cell = hi - lo
    psi = np.zeros((lo.size, 2))
    psi[:, 0] = scene.kappa10 * cell
    for crease in rest.creases:
        profile = make_profile(rest.profile, crease.centre, crease.C, crease.plateau)
        psi[:, 1] += crease.turning * _integrate(profile, lo, hi, s_centre, length, closed, pointwise)
    act = np.zeros((len(scene.actuation), lo.size))
    for j, seg in enumerate(scene.actuation):
        width = seg.end - seg.begin
        profile = DeltaProfile(0.5 * (seg.begin + seg.end), seg.C, width)
        act[j] = _integrate(profile, lo, hi, s_centre, length, closed, pointwise)
    return RestCurvature(psi, act)


def _integrate(profile, lo, hi, s_centre, length, closed, pointwise) -> NDArray[np.float64]:
    if pointwise:
        if closed:
            dens = sum(profile.density(s_centre - k * length) for k in (-1, 0, 1))
        else:
            dens = profile.density(s_centre)
        return dens * (hi - lo)
    if closed:
        return periodic_cell_integral(profile, lo, hi, length)
    return profile.cell_integral(lo, hi)
