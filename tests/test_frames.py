"""Frames: transport, orthonormality, the step-start contract (update vs commit), reference-twist
continuation past ±π and the closed ring's twist seam (total twist 2πn kept through motions)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import warp as wp

from dersim.effects import RodArrays
from dersim.frames import FrameTracker, transport

wp.config.quiet = True


@wp.kernel
def _transport_kernel(u: wp.array(dtype=wp.vec3d), t0: wp.array(dtype=wp.vec3d),
                      t1: wp.array(dtype=wp.vec3d), out: wp.array(dtype=wp.vec3d)):
    i = wp.tid()
    out[i] = transport(u[i], t0[i], t1[i])


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def run_transport(u, t0, t1):
    out = wp.zeros(len(u), dtype=wp.vec3d)
    arrs = [wp.array(a, dtype=wp.vec3d) for a in (u, t0, t1)]
    wp.launch(_transport_kernel, dim=len(u), inputs=arrs, outputs=[out])
    return out.numpy()


def test_transport_is_a_rotation_taking_t0_to_t1_even_near_antiparallel():
    rng = np.random.default_rng(0)
    n = 200
    t0 = unit(rng.standard_normal((n, 3)))
    u = unit(np.cross(t0, rng.standard_normal((n, 3))))
    t1 = unit(rng.standard_normal((n, 3)))
    t1[:50] = unit(-t0[:50] + 10.0 ** rng.uniform(-12, -2, (50, 1)) * rng.standard_normal((50, 3)))
    t1[50] = -t0[50]
    pu = run_transport(u, t0, t1)
    assert np.all(np.isfinite(pu))
    np.testing.assert_allclose(np.linalg.norm(pu, axis=1), 1.0, atol=1e-12)
    assert np.abs(np.sum(pu * t1, axis=1)).max() < 1e-12
    # a rotation: it also carries the binormal t0 × u to t1 × P u
    pv = run_transport(np.cross(t0, u), t0, t1)
    np.testing.assert_allclose(pv, np.cross(t1, pu), atol=1e-10)
    # minimal rotation: the component along the common normal t0 × t1 is unchanged
    b = np.cross(t0[60:], t1[60:])
    np.testing.assert_allclose(np.sum(pu[60:] * b, 1), np.sum(u[60:] * b, 1), atol=1e-12)


def q_of(x, theta, closed):
    N = len(x)
    q = np.zeros(4 * N - (0 if closed else 1))
    for k in range(3):
        q[4 * np.arange(N) + k] = x[:, k]
    q[4 * np.arange(len(theta)) + 3] = theta
    return q


def ring(N, R=1.0):
    s = 2 * np.pi * np.arange(N) / N
    return R * np.stack([np.cos(s), np.sin(s), 0 * s], 1)


def test_frames_orthonormal_and_update_leaves_step_start():
    rng = np.random.default_rng(1)
    N = 9
    rod = RodArrays.build(N, False, rest_length=1.0)
    x = np.cumsum(unit(rng.standard_normal((N, 3)) + [2, 0, 0]), axis=0)
    qa = wp.array(q_of(x, rng.standard_normal(N - 1), False), dtype=wp.float64)
    tr = FrameTracker(rod)
    tr.initialize(qa)
    ref = [a.numpy().copy() for a in (tr.reference.tangent, tr.reference.u, tr.reference.twist)]
    q = qa.numpy()
    q += 0.2 * rng.standard_normal(len(q))
    g = tr.update(qa)
    # copies: on the CPU .numpy() is a zero-copy view that the next update() overwrites
    t, u, v, d1, d2 = (a.numpy().copy() for a in (g.tangent, g.u, g.v, g.d1, g.d2))
    ref_twist = g.ref_twist.numpy().copy()
    for a, b in [(t, u), (t, v), (u, v), (d1, d2), (t, d1), (t, d2)]:
        assert np.abs(np.sum(a * b, 1)).max() < 1e-12
    for a in (t, u, v, d1, d2):
        np.testing.assert_allclose(np.linalg.norm(a, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(d1, d2), t, atol=1e-12)
    for a, r in zip((tr.reference.tangent, tr.reference.u, tr.reference.twist), ref):
        assert np.array_equal(a.numpy(), r)  # update never writes the step start
    tr.commit()
    np.testing.assert_array_equal(tr.reference.tangent.numpy(), t)
    np.testing.assert_array_equal(tr.reference.u.numpy(), u)
    np.testing.assert_array_equal(tr.reference.twist.numpy(), ref_twist)
    # from a committed state, re-evaluating the same q reproduces the frames exactly (line search)
    g2 = tr.update(qa)
    for a, r in zip((g2.tangent, g2.u, g2.v, g2.d1, g2.d2), (t, u, v, d1, d2)):
        np.testing.assert_allclose(a.numpy(), r, rtol=0, atol=1e-15)
    np.testing.assert_allclose(g2.ref_twist.numpy(), ref_twist, rtol=0, atol=1e-15)
    # and a different q does move them: the comparison above sees fresh values, not a stale buffer
    q += 0.05 * rng.standard_normal(len(q))
    g3 = tr.update(qa)
    assert np.abs(g3.u.numpy() - u).max() > 1e-3


def test_reference_twist_accumulates_past_pi():
    """Winding u_f about t_f in small steps makes m_ref grow continuously to 4π (no wrap)."""
    rod = RodArrays.build(3, False, rest_length=1.0)
    x = np.array([[0.0, 0, 0], [1, 0, 0], [1.5, 0.8, 0.1]])
    qa = wp.array(q_of(x, np.zeros(2), False), dtype=wp.float64)
    tr = FrameTracker(rod)
    tr.initialize(qa)
    m0 = tr.reference.twist.numpy()[0]
    steps = 40
    for _ in range(steps):
        t = tr.reference.tangent.numpy()[1]
        u = tr.reference.u.numpy()
        a = 4 * np.pi / steps
        v = np.cross(t, u[1])
        u[1] = np.cos(a) * u[1] + np.sin(a) * v
        tr.reference.u.assign(wp.array(u, dtype=wp.vec3d))
        tr.update(qa)
        tr.commit()
    assert tr.reference.twist.numpy()[0] == pytest.approx(m0 + 4 * np.pi, abs=1e-10)


def total_twist(tr, qa, rod):
    g = tr.update(qa)
    q = qa.numpy()
    th = q[4 * np.arange(rod.n_edges) + 3]
    e, f = rod.stencil_edges[:, 0], rod.stencil_edges[:, 1]
    return float(np.sum(th[f] - th[e] + g.ref_twist.numpy()))


@pytest.mark.parametrize("turns", [1, 2, -3])
def test_closed_ring_keeps_its_turns(turns):
    """A ring whose material frame makes n full turns has total twist 2πn, and keeps it through
    rigid rotations (exactly) and small random motions (up to the small change of writhe)."""
    N = 20
    rod = RodArrays.build(N, True, rest_length=2 * np.sin(np.pi / N))
    x = ring(N)
    mid = 0.5 * (x + np.roll(x, -1, axis=0))
    radial = unit(mid * [1, 1, 0])
    phi = 2 * np.pi * turns * (np.arange(N) + 0.5) / N
    d1 = np.cos(phi)[:, None] * [0, 0, 1.0] + np.sin(phi)[:, None] * radial
    qa = wp.array(q_of(x, np.zeros(N), True), dtype=wp.float64)
    tr = FrameTracker(rod)
    tr.initialize(qa, d1=d1)
    assert total_twist(tr, qa, rod) == pytest.approx(2 * np.pi * turns, abs=1e-10)
    q = qa.numpy()
    xs = np.stack([q[4 * np.arange(N) + k] for k in range(3)], 1)
    for k in range(60):  # rotate rigidly by 3 rad about an in-plane axis, in small steps
        a = 0.05 * (k + 1)
        R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        q[:] = q_of(xs @ R.T, np.zeros(N), True)
        tr.update(qa)
        tr.commit()
    assert total_twist(tr, qa, rod) == pytest.approx(2 * np.pi * turns, abs=1e-8)
    rng = np.random.default_rng(turns + 10)
    for _ in range(30):  # small random motions of positions and angles
        q += 0.01 * rng.standard_normal(len(q))
        tr.update(qa)
        tr.commit()
    assert abs(total_twist(tr, qa, rod) - 2 * np.pi * turns) < 0.5


def test_turns_in_the_thetas_match_a_twisted_d1_field():
    """Twist stored in the θ's (running through 2πn, so the seam's Δθ is ≈ −2πn) gives the same
    per-stencil twists as a reference frame that carries the turns itself."""
    N, n = 16, 2
    rod = RodArrays.build(N, True, rest_length=1.0)
    x = ring(N)
    mid = 0.5 * (x + np.roll(x, -1, axis=0))
    phi = 2 * np.pi * n * (np.arange(N) + 0.5) / N
    d1 = np.cos(phi)[:, None] * [0, 0, 1.0] + np.sin(phi)[:, None] * unit(mid)
    a = FrameTracker(rod)
    qa = wp.array(q_of(x, np.zeros(N), True), dtype=wp.float64)
    ga = a.initialize(qa, d1=d1).ref_twist.numpy().copy()
    b = FrameTracker(rod)
    qb = wp.array(q_of(x, phi - phi[0], True), dtype=wp.float64)
    b.initialize(qb, d1=np.tile([0, 0, 1.0], (N, 1)))
    th = qb.numpy()[4 * np.arange(N) + 3]
    e, f = rod.stencil_edges[:, 0], rod.stencil_edges[:, 1]
    mb = th[f] - th[e] + b.reference.twist.numpy()
    np.testing.assert_allclose(mb, ga, atol=1e-12)
    np.testing.assert_allclose(ga, 2 * np.pi * n / N, atol=1e-12)
    assert math.isclose(mb.sum(), 2 * np.pi * n, abs_tol=1e-10)
