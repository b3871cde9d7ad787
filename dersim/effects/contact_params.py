"""Parameters of the contact effects (host side, no Warp): what ``dersim.system.rod_arrays`` reads
from the scene's ``[effects]`` table for ``contact`` and ``plane`` (docs/contact.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactParameters:
    """The capsule model's constants (nondimensional units of docs/design.md §3).

    thickness: t, the capsule diameter (length): centrelines closer than t overlap.
    activation: d̂, the gap below which the barrier acts (length, > 0).
    stiffness: κ, the barrier's scale (force = energy/length); a pair adds κ ℓ ψ(gap).
    exclusion: pairs of edges closer than this along the rod (rest arclength between them) never
        contact (length; it excludes at least the edges that share a vertex).
    plane_normal: unit normal n of the rigid plane (points to the side the rod lives on); normalised
        here.
    plane_offset: the plane is n·x = plane_offset (length).
    """

    thickness: float
    activation: float
    stiffness: float
    exclusion: float
    plane_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    plane_offset: float = 0.0

    def __post_init__(self) -> None:
        n = np.asarray(self.plane_normal, dtype=np.float64)
        norm = float(np.linalg.norm(n))
        if norm > 0.0:  # a zero normal is refused by the plane effect, the only one that reads it
            object.__setattr__(self, "plane_normal", tuple(float(v) for v in n / norm))
        for key, value in (("thickness", self.thickness), ("activation", self.activation),
                           ("stiffness", self.stiffness)):
            if not value > 0.0:
                raise ValueError(f"contact {key} = {value!r}: must be positive")


def vertex_positions(q: np.ndarray, n_vertices: int) -> np.ndarray:
    """The (N, 3) vertex positions of a DoF vector (layout of docs/design.md §3: x_i = q[4i:4i+3])."""
    return q[4 * np.arange(n_vertices)[:, None] + np.arange(3)]
