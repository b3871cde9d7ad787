"""The cyclic symmetry of a discrete closed rod, and its projection: a symmetric run keeps its symmetry.

A closed rod of N vertices whose creases and actuated segments repeat every l/n (the three-crease loop:
n = 3) is mapped onto itself by relabelling the vertices by m = N/n, when the mesh repeats too (N a
multiple of n, every stencil's rest turning, stiffness and length repeated every m stencils). A state
that has the symmetry is mapped onto itself by that relabelling followed by a rigid motion (a proper
rotation R about the symmetry axis and a translation c): x_{i+m} = R x_i + c, d1_{j+m} = R d1_j.

Past a symmetry-breaking branch point the symmetric branch is unstable, and Newton on it is unstable
too: the critical modes' eigenvalues are near 0 there, so any asymmetric error (round-off, the rigid
pins, which are not equivariant) is amplified by 1/λ and Newton drifts to a bifurcating branch or
fails. Projecting every iterate onto the symmetric states (:func:`symmetrize`: the average of its n
relabelled, rigidly fitted copies) removes every component that breaks the symmetry, so the branch is
followed to its own end, where a symmetric ramp must leave. Positions in units of l, directors unit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

SYMMETRY_TOL = 1e-8
"""A state has a rotation when its relabelled, fitted copy lies within this of it (RMS over the vertices
relative to l, and over the directors): a Newton-converged equilibrium (steps ≤ 10⁻¹⁰) is symmetric to
~10⁻¹⁰, a state on a branch that broke the symmetry differs by its amplitude."""


def mesh_rotations(model) -> list[int]:
    """The orders n ≥ 2 (ascending) for which relabelling a closed rod's vertices by N/n maps its mesh
    onto itself: edge lengths, Voronoi lengths, bending stiffness, base rest turning and every actuated
    segment's turning summed (the segments share one κ20a) repeat every N/n stencils, to 10⁻¹² of their
    scale. Empty for an open rod or an unsymmetric mesh."""
    if not model.closed:
        return []
    n_vertices = model.n_vertices
    rest = model.rest
    actuated = (rest.actuation_turning.sum(axis=0) if rest.actuation_turning.size
                else np.zeros(model.n_stencils))
    fields = [model.rest_length, model.voronoi_length, model.bend_stiffness, rest.base_turning, actuated]
    orders = []
    for n in range(2, n_vertices + 1):
        if n_vertices % n:
            continue
        m = n_vertices // n
        if all(np.max(np.abs(np.roll(f, -m, axis=0) - f)) <= 1e-12 * max(np.max(np.abs(f)), 1e-300)
               for f in fields):
            orders.append(n)
    return orders


def rigid_fit(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The proper rotation R and translation c with R y_i + c closest to x_i (least squares; (P, 3) each)."""
    xm, ym = x.mean(axis=0), y.mean(axis=0)
    u, _, vt = np.linalg.svd((y - ym).T @ (x - xm))
    d = np.sign(np.linalg.det(u @ vt))
    rot = (u @ np.diag([1.0, 1.0, d]) @ vt).T
    return rot, xm - rot @ ym


def _copy(x: NDArray, d1: NDArray, shift: int) -> tuple[NDArray, NDArray]:
    """The state relabelled by ``shift`` vertices (vertex i takes vertex i + shift's place) and fitted
    rigidly onto (x, d1)."""
    xr, dr = np.roll(x, -shift, axis=0), np.roll(d1, -shift, axis=0)
    rot, c = rigid_fit(x, xr)
    return xr @ rot.T + c, dr @ rot.T


def state_order(model, x: NDArray[np.float64], d1: NDArray[np.float64], tol: float = SYMMETRY_TOL) -> int:
    """The largest order n of :func:`mesh_rotations` under which the state (vertex positions x (N, 3),
    material directors d1 (E, 3)) is mapped onto itself (its relabelled, fitted copy within ``tol``:
    RMS relative to l over the positions, RMS over the directors); 1 when none."""
    best = 1
    for n in mesh_rotations(model):
        xr, dr = _copy(x, d1, model.n_vertices // n)
        dx = np.sqrt(np.mean(np.sum((xr - x) ** 2, axis=1))) / model.length
        dd = np.sqrt(np.mean(np.sum((dr - d1) ** 2, axis=1)))
        if dx <= tol and dd <= tol:
            best = n
    return best


def symmetrize(x: NDArray[np.float64], d1: NDArray[np.float64], order: int, passes: int = 6
               ) -> tuple[NDArray, NDArray]:
    """The state's projection onto the states with the rotation of ``order`` (relabelling by N/order):
    the average of its ``order`` relabelled copies, each rigidly fitted onto it, repeated (at most
    ``passes`` times) until it stops changing: the fits are made to the unsymmetric state, so one average
    leaves a remainder of second order in its asymmetry, and each pass squares it. A symmetric state
    is returned unchanged (to round-off); the directors are averaged, not re-normalised (the caller
    makes them unit and normal to the edges)."""
    x, d1 = x.copy(), d1.copy()
    if order <= 1:
        return x, d1
    m = x.shape[0] // order
    scale = float(np.max(np.abs(x - x.mean(axis=0))))
    for _ in range(passes):
        copies = [_copy(x, d1, k * m) for k in range(order)]
        xs, ds = np.mean([c[0] for c in copies], axis=0), np.mean([c[1] for c in copies], axis=0)
        change = max(float(np.max(np.abs(xs - x))) / scale, float(np.max(np.abs(ds - d1))))
        x, d1 = xs, ds
        if change <= 1e-14:
            break
    return x, d1


__all__ = ["SYMMETRY_TOL", "mesh_rotations", "rigid_fit", "state_order", "symmetrize"]
