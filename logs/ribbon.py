"""Geometry for the view: the strip as a ribbon mesh, and colours by arclength (numpy only)."""
from __future__ import annotations

import numpy as np

from .recorder import RunMeta

BASE = np.array([170, 180, 195, 255], dtype=np.uint8)      # plain facet
CREASE = np.array([230, 60, 40, 255], dtype=np.uint8)      # crease zone
ACTUATED = np.array([40, 120, 230, 255], dtype=np.uint8)   # actuated segment
BOTH = np.array([160, 60, 200, 255], dtype=np.uint8)       # crease inside an actuated segment


def vertex_average(edge_vectors: np.ndarray, closed: bool) -> np.ndarray:
    """(N,3) unit vectors at vertices from (E,3) edge vectors: mean of the adjacent edges.

    Open ends take their single edge; where the two neighbours cancel, the previous edge is used.
    """
    e = np.asarray(edge_vectors, dtype=np.float64)
    if closed:
        prev, nxt = np.roll(e, 1, axis=0), e
    else:
        prev = np.vstack([e[:1], e])
        nxt = np.vstack([e, e[-1:]])
    avg = prev + nxt
    norm = np.linalg.norm(avg, axis=1, keepdims=True)
    bad = norm[:, 0] < 1e-12
    avg[bad], norm[bad] = prev[bad], np.linalg.norm(prev[bad], axis=1, keepdims=True)
    return avg / np.where(norm > 0, norm, 1.0)


def ribbon_vertices(positions: np.ndarray, d2: np.ndarray, width: float, closed: bool) -> np.ndarray:
    """(2N,3): row 2i = x_i + ½w·d2_i, row 2i+1 = x_i − ½w·d2_i (d2 averaged to vertices)."""
    half = 0.5 * width * vertex_average(d2, closed)
    out = np.empty((2 * len(positions), 3))
    out[0::2] = positions + half
    out[1::2] = positions - half
    return out


def ribbon_normals(d1: np.ndarray, closed: bool) -> np.ndarray:
    """(2N,3) vertex normals: d1 averaged to vertices, repeated for both rows."""
    return np.repeat(vertex_average(d1, closed), 2, axis=0)


def ribbon_triangles(n_vertices: int, closed: bool) -> np.ndarray:
    """(2E,3) uint32 triangles joining vertex i to i+1 (and N-1 to 0 when closed)."""
    i = np.arange(n_vertices if closed else n_vertices - 1)
    j = (i + 1) % n_vertices
    a, b, c, d = 2 * i, 2 * i + 1, 2 * j, 2 * j + 1
    tris = np.empty((2 * len(i), 3), dtype=np.uint32)
    tris[0::2] = np.stack([a, b, c], axis=1)
    tris[1::2] = np.stack([c, b, d], axis=1)
    return tris


def _in_interval(s: np.ndarray, lo: float, hi: float, length: float, closed: bool) -> np.ndarray:
    if closed and length > 0:
        return np.mod(s - lo, length) <= (hi - lo)
    return (s >= lo) & (s <= hi)


def vertex_colors(meta: RunMeta) -> np.ndarray:
    """(N,4) uint8 RGBA per vertex: creases red, actuated segments blue, both purple.

    A crease zone is at least 1.5 mean vertex spacings either side of its centre, so even a sharp
    crease colours a few vertices and stands out."""
    s = meta.arclength
    h = max(meta.crease_halfwidth, 1.5 * meta.length / max(meta.n_vertices, 1))
    crease = np.zeros(len(s), dtype=bool)
    for c in meta.crease_centres:
        crease |= _in_interval(s, c - h, c + h, meta.length, meta.closed)
    act = np.zeros(len(s), dtype=bool)
    for lo, hi in meta.actuated_segments:
        act |= _in_interval(s, lo, hi, meta.length, meta.closed)
    col = np.tile(BASE, (len(s), 1))
    col[act] = ACTUATED
    col[crease] = CREASE
    col[crease & act] = BOTH
    return col


def centreline(positions: np.ndarray, closed: bool) -> np.ndarray:
    """The polyline to draw: the vertices, with the first repeated at the end when closed."""
    return np.vstack([positions, positions[:1]]) if closed else np.asarray(positions)
