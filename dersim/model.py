"""The discrete model: topology, rest quantities, stiffness, inertia and constraints of one rod.

A ``Model`` is static: it is built once from a Scene and never changes during a run (time-dependent
rest curvature lives in the ``Control``). DoF layout (interleaved): vertex i position at q[4i:4i+3],
edge j twist angle θ_j at q[4j+3]. An open rod has N vertices and E = N − 1 edges (n_dof = 4N − 1); a
closed rod has E = N edges, edge N − 1 joining vertex N − 1 to vertex 0 (n_dof = 4N).

Bend/twist stencils sit at the vertices with two edges: c = 1..N−2 on an open rod, every vertex on a
closed one; stencil c has edges e = (c−1 → c) and f = (c → c+1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dersim.mesh import edge_lengths, graded_mesh, uniform_mesh
from dersim.rest_curvature import RestCurvature, build_rest_curvature, cell_bounds
from dersim.stiffness_profile import cell_stiffness
from scenarios.spec import Scene


@dataclass(frozen=True)
class Model:
    """Everything about the rod that does not change in time. All arrays are float64 / int64 numpy.

    s: (N,) vertex arclengths; rest_length: (E,) |ē_j|; edge_vertices: (E, 2);
    stencil_vertices: (S, 3) as (prev, centre, next); stencil_edges: (S, 2) as (e, f);
    voronoi_length: (S,) l̄_c = (|ē_e| + |ē_f|)/2; bend_stiffness: (S, 2) as B_c (a, b), B_c the
    [bending] profile's harmonic mean over the cell (``dersim.stiffness_profile``; 1 without one);
    twist_stiffness: (S,) GJ (= 1); stretch_stiffness: (E,) EA; vertex_mass: (N,);
    edge_inertia: (E,) rotational inertia of each edge about its axis; mass_diagonal: (n_dof,);
    rest: the rest-curvature fields; fixed_dofs: (F,) indices held by clamps, pins, sliders or
    rigid-mode pins; effects: the energy terms simulated ("load" added when the scene has [[load]],
    whose forces and moments ``dersim.effects.load.LoadArrays`` reads from ``scene.loads``).
    """

    scene: Scene
    closed: bool
    s: NDArray[np.float64]
    rest_length: NDArray[np.float64]
    edge_vertices: NDArray[np.int64]
    stencil_vertices: NDArray[np.int64]
    stencil_edges: NDArray[np.int64]
    voronoi_length: NDArray[np.float64]
    bend_stiffness: NDArray[np.float64]
    twist_stiffness: NDArray[np.float64]
    stretch_stiffness: NDArray[np.float64]
    vertex_mass: NDArray[np.float64]
    edge_inertia: NDArray[np.float64]
    mass_diagonal: NDArray[np.float64]
    rest: RestCurvature
    fixed_dofs: NDArray[np.int64]
    effects: tuple[str, ...]

    @property
    def n_vertices(self) -> int:
        return int(self.s.size)

    @property
    def n_edges(self) -> int:
        return int(self.rest_length.size)

    @property
    def n_stencils(self) -> int:
        return int(self.voronoi_length.size)

    @property
    def n_dof(self) -> int:
        return 4 * self.n_vertices if self.closed else 4 * self.n_vertices - 1

    @property
    def length(self) -> float:
        return float(self.rest_length.sum())

    def positions(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Vertex positions (N, 3) as a view into q."""
        n = self.n_vertices
        return np.lib.stride_tricks.as_strided(q, shape=(n, 3), strides=(4 * q.itemsize, q.itemsize))

    def thetas(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Edge twist angles (E,) as a view into q."""
        return q[3::4][: self.n_edges]


def position_dofs(vertex: int) -> list[int]:
    return [4 * vertex, 4 * vertex + 1, 4 * vertex + 2]


def theta_dof(edge: int) -> int:
    return 4 * edge + 3


def make_mesh(scene: Scene) -> NDArray[np.float64]:
    """Vertex arclengths for the scene's [rod] table."""
    rod = scene.rod
    if rod.mesh == "uniform":
        return uniform_mesh(rod.length, rod.vertices, rod.closed)
    features = [c.centre for c in scene.rest.creases]
    for seg in scene.actuation:
        features += [seg.begin, seg.end]
    n_edges = rod.vertices if rod.closed else rod.vertices - 1
    h_min = rod.grading_min_spacing or 0.25 * rod.length / n_edges
    return graded_mesh(rod.length, rod.vertices, rod.closed, features, h_min, rod.grading_ratio)


def build_model(scene: Scene) -> Model:
    """Discretize a Scene into a Model (mesh, rest curvature, stiffness, inertia, constraints)."""
    closed = scene.rod.closed
    s = make_mesh(scene)
    n = s.size
    rest_length = edge_lengths(s, scene.rod.length, closed)
    n_edges = rest_length.size
    edge_vertices = np.stack([np.arange(n_edges), (np.arange(n_edges) + 1) % n], axis=1)
    centres = np.arange(n) if closed else np.arange(1, n - 1)
    prev_v, next_v = (centres - 1) % n, (centres + 1) % n
    stencil_vertices = np.stack([prev_v, centres, next_v], axis=1)
    e_edges = (centres - 1) % n_edges
    f_edges = centres % n_edges
    stencil_edges = np.stack([e_edges, f_edges], axis=1)
    voronoi = 0.5 * (rest_length[e_edges] + rest_length[f_edges])
    lo, hi = cell_bounds(s, rest_length, centres, e_edges, f_edges)
    rest = build_rest_curvature(scene, lo, hi, s[centres])

    sec = scene.section
    n_s = centres.size
    bend_stiffness = np.tile([sec.a, sec.b], (n_s, 1)).astype(np.float64)
    if not scene.bending.uniform:
        bend_stiffness *= cell_stiffness(scene.bending, lo, hi, scene.rod.length, closed)[:, None]
    twist_stiffness = np.ones(n_s)
    stretch_stiffness = np.full(n_edges, sec.stretch_stiffness)
    vertex_mass = np.zeros(n)
    np.add.at(vertex_mass, edge_vertices[:, 0], 0.5 * rest_length)
    np.add.at(vertex_mass, edge_vertices[:, 1], 0.5 * rest_length)
    vertex_mass *= sec.density
    edge_inertia = sec.rotational_inertia * rest_length
    n_dof = 4 * n if closed else 4 * n - 1
    mass_diagonal = np.zeros(n_dof)
    for k in range(3):
        mass_diagonal[k::4][:n] = vertex_mass
    mass_diagonal[3::4][:n_edges] = edge_inertia

    return Model(scene=scene, closed=closed, s=s, rest_length=rest_length,
                 edge_vertices=edge_vertices, stencil_vertices=stencil_vertices,
                 stencil_edges=stencil_edges, voronoi_length=voronoi, bend_stiffness=bend_stiffness,
                 twist_stiffness=twist_stiffness, stretch_stiffness=stretch_stiffness,
                 vertex_mass=vertex_mass, edge_inertia=edge_inertia, mass_diagonal=mass_diagonal,
                 rest=rest, fixed_dofs=_fixed_dofs(scene, n, n_edges),
                 effects=tuple(scene.effects.enabled) + (("load",) if scene.loads else ()))


def _fixed_dofs(scene: Scene, n: int, n_edges: int) -> NDArray[np.int64]:
    """DoFs held by clamps, pins and sliders (open rods) or the rigid-mode pins (closed rods)."""
    fixed: list[int] = []
    for clamp in scene.boundary.clamps:
        end, inner, edge = {"start": (0, 1, 0), "end": (n - 1, n - 2, n_edges - 1),
                            "vertex": (clamp.vertex, -1, -1)}[clamp.end]
        if clamp.kind == "clamp":
            fixed += position_dofs(end) + position_dofs(inner) + [theta_dof(edge)]
        else:
            fixed += [d for k, d in enumerate(position_dofs(end)) if "xyz"[k] not in clamp.free]
    if scene.rod.closed and scene.boundary.pin_rigid_modes:
        fixed += rigid_pin_dofs()
    return np.unique(np.asarray(fixed, dtype=np.int64))


def rigid_pin_dofs() -> list[int]:
    """The six DoFs that remove a closed rod's rigid modes: vertex 0 (3), vertex 1 across the first
    edge (2; the first edge starts along +x in the clamp frame) and θ_0 (1)."""
    return position_dofs(0) + [4 * 1 + 1, 4 * 1 + 2] + [theta_dof(0)]
