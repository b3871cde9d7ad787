"""Synthetic frames (a flat ring rotating about z) for tests and the overhead benchmark."""
from __future__ import annotations

import numpy as np

from .recorder import Frame, RunMeta


def ring_meta(n_vertices: int = 32, n_creases: int = 4, name: str = "synthetic-ring") -> RunMeta:
    """A closed ring of length l = n_creases, creases at s = i - ½, one actuated segment."""
    length = float(n_creases)
    s = np.arange(n_vertices) * (length / n_vertices)
    return RunMeta(scene_name=name, scene={"rod": {"closed": True, "vertices": n_vertices, "length": length},
                                           "rest": {"creases": n_creases}},
                   closed=True, n_vertices=n_vertices, n_edges=n_vertices, width=0.15, arclength=s,
                   length=length, crease_centres=[i + 0.5 for i in range(n_creases)],
                   crease_halfwidth=0.05, actuated_segments=[(0.2, 0.8)], segment_names=["a0"])


def ring_frame(meta: RunMeta, t: float, omega: float = 0.7) -> Frame:
    """The frame at time t: rigid rotation at rate omega, twist 0.1·sin(t) with edge-wise phase."""
    n, R = meta.n_vertices, meta.length / (2 * np.pi)
    phi = 2 * np.pi * np.arange(n) / n + omega * t
    x = R * np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1)
    vx = R * omega * np.stack([-np.sin(phi), np.cos(phi), np.zeros(n)], axis=1)
    phase = np.arange(n) / n
    theta = 0.1 * np.sin(t + phase)
    q = np.empty(4 * n)
    v = np.empty(4 * n)
    q.reshape(n, 4)[:, :3], q[3::4] = x, theta
    v.reshape(n, 4)[:, :3], v[3::4] = vx, 0.1 * np.cos(t + phase)
    mid = phi + np.pi / n
    radial = np.stack([np.cos(mid), np.sin(mid), np.zeros(n)], axis=1)
    z = np.tile([0.0, 0.0, 1.0], (n, 1))
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    tangent = np.cross(z, radial)
    d1 = c * z + s * np.cross(tangent, z)   # twisted about the tangent
    d2 = np.cross(tangent, d1)
    return Frame(t=float(t), q=q, v=v, d1=d1, d2=d2, kappa20a=np.array([0.5 * np.sin(t)]),
                 scalars={"elastic_energy": float(np.sum(theta ** 2)), "kinetic_energy": 0.5 * float(v @ v),
                          "newton_iterations": 3.0, "dt": 1e-3},
                 extra={"a1": np.tile([0.0, 0.0, 1.0], (n, 1)), "ref_twist": np.zeros(n)})


def ring_frames(meta: RunMeta, n_frames: int, dt: float = 0.05):
    for k in range(n_frames):
        yield ring_frame(meta, k * dt)
