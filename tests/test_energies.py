"""Energy kernels: gradients and Hessians against finite differences, per term and in total; symmetry,
rigid-motion invariance, the stress-free rest state, the CSR pattern, and effects-not-listed-cost-nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import warp as wp
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dersim import finite_diff as fd
from dersim.assembly import Assembly
from dersim.effects import RodArrays, make_effects
from dersim.frames import FrameTracker

wp.config.quiet = True
ALL = ["stretch", "bend", "twist", "gravity"]


class Rig:
    """A rod, its frames, effects and buffers; q is a numpy view of the Warp DoF array."""

    def __init__(self, rod, q, names=ALL, rest_kappa=None, d1=None):
        self.rod = rod
        self.qa = wp.array(q, dtype=wp.float64)
        self.q = self.qa.numpy()  # shares memory with qa on the CPU
        self.tracker = FrameTracker(rod)
        self.tracker.initialize(self.qa, d1=d1)
        self.effects = make_effects(names, rod)
        self.asm = Assembly(rod.n_dof, self.effects)
        self.buf = self.asm.new_buffers()
        self.kappa = None if rest_kappa is None else wp.array(rest_kappa, dtype=wp.vec2d)

    def eval(self, hessian=False, names=None):
        effs = None if names is None else [e for e in self.effects if e.name in names]
        self.asm.evaluate(self.tracker.update(self.qa), self.kappa, self.buf, hessian, effs)
        return self.buf

    def energy(self, names=None):
        e = self.eval(names=names).energy.numpy()
        return float(sum(e[i] for i, ef in enumerate(self.effects) if names is None or ef.name in names))

    def grad(self, names=None):
        return self.eval(names=names).grad.numpy().copy()

    def hess(self, names=None):
        return self.asm.csr(self.eval(True, names)).toarray()


def positions_to_q(rod, x, theta):
    q = np.zeros(rod.n_dof)
    for k in range(3):
        q[4 * np.arange(rod.n_vertices) + k] = x[:, k]
    q[4 * np.arange(rod.n_edges) + 3] = theta
    return q


def random_rig(closed, seed=1, N=8):
    """Bent, twisted, anisotropic (a ≠ b), nonzero rest curvature, frames moved once from their
    initialization and committed (so the reference twists are continued values)."""
    rng = np.random.default_rng(seed)
    E = N if closed else N - 1
    rod = RodArrays.build(N, closed, rest_length=0.4 + 0.2 * rng.random(E), bend_stiffness=(3.0, 0.7),
                          stretch_stiffness=5.0, twist_stiffness=1.3, rest_twist=0.1,
                          gravity=(0.1, -0.3, -1.0))
    s = 2 * np.pi * np.arange(N) / N if closed else np.linspace(0.0, 3.0, N)
    x = np.stack([np.cos(s), np.sin(s), 0.3 * np.sin(2 * s)], 1) + 0.05 * rng.standard_normal((N, 3))
    q = positions_to_q(rod, x, 0.5 * rng.standard_normal(E))
    rig = Rig(rod, q, rest_kappa=0.3 * rng.standard_normal((rod.n_stencils, 2)))
    rig.q += 0.05 * rng.standard_normal(len(rig.q))
    rig.tracker.update(rig.qa)
    rig.tracker.commit()
    return rig


@pytest.fixture(scope="module", params=[False, True], ids=["open", "closed"])
def rig(request):
    return random_rig(request.param)


@pytest.mark.parametrize("term", ALL + ["total"])
def test_gradient_and_hessian_fd(rig, term):
    names = None if term == "total" else [term]
    r = fd.check_gradient(lambda q: rig.energy(names), lambda q: rig.grad(names), rig.q, n_dirs=3)
    assert r.best < 1e-6
    r = fd.check_hessian(lambda q: rig.grad(names), lambda q: rig.hess(names), rig.q, n_dirs=3)
    assert r.best < 1e-6
    fd.check_second_variation(lambda q: rig.energy(names), lambda q: rig.hess(names), rig.q, n_dirs=2)


@pytest.mark.parametrize("term", ["bend", "twist", "total"])
def test_exact_away_from_step_start(rig, term):
    """With frames transported from a step start that differs from q (a Newton iterate), gradient
    and Hessian are still the exact derivatives of the energy being evaluated; the classic
    frame-updated DER derivatives (``exact=False``) are not."""
    names = None if term == "total" else [term]
    q0 = rig.q.copy()
    rng = np.random.default_rng(7)
    try:
        rig.q += 0.1 * rng.standard_normal(len(rig.q))
        fd.check_gradient(lambda q: rig.energy(names), lambda q: rig.grad(names), rig.q)
        fd.check_hessian(lambda q: rig.grad(names), lambda q: rig.hess(names), rig.q)
        g, H = rig.grad(names), rig.hess(names)
        rig.tracker.exact = False
        try:
            assert np.linalg.norm(rig.grad(names) - g) > 1e-4 * np.linalg.norm(g)
            assert np.abs(rig.hess(names) - H).max() > 1e-4 * np.abs(H).max()
        finally:
            rig.tracker.exact = True
    finally:
        rig.q[:] = q0


@pytest.mark.parametrize("term", ["stretch", "bend", "twist"])
def test_every_hessian_entry_fd(rig, term):
    """Entry by entry (so every block of the stencil Hessian): H vs central differences of the
    gradient along each DoF, at a configuration away from the step start."""
    q0 = rig.q.copy()
    try:
        rig.q += 0.03 * np.random.default_rng(11).standard_normal(len(q0))
        H = rig.hess([term])

        def gradient_at(x):
            rig.q[:] = x
            return rig.grad([term])

        J = fd.gradient_jacobian(gradient_at, rig.q.copy())
        assert np.abs(J - H).max() < 1e-6 * np.abs(H).max()
    finally:
        rig.q[:] = q0


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), closed=st.booleans())
@example(seed=18850, closed=False)  # a direction nearly orthogonal to the gradient (test below)
def test_total_derivatives_fd_random_rods(seed, closed):
    rig = random_rig(closed, seed=seed, N=6)
    fd.check_gradient(lambda q: rig.energy(), lambda q: rig.grad(), rig.q, n_dirs=2, rng=seed)
    fd.check_hessian(lambda q: rig.grad(), lambda q: rig.hess(), rig.q, n_dirs=2, rng=seed)


def test_fd_check_along_a_direction_nearly_orthogonal_to_the_gradient():
    """The random rod of seed 18850 (open): the check's second direction δ is nearly orthogonal to
    the gradient (observed |g·δ| = 0.0085, |g| = 21.9) while E‴ along δ is about −102, so the central
    difference's truncation error E‴ε²/6, relative to g·δ, is 0.198 at ε = 1e-2 and still 1.2e-5 at
    the sweep's last ε (7.8e-5), falling at order 2.00: a correct gradient the ε² term hides. Its
    Richardson extrapolation (error O(ε⁴)) resolves the gradient to 1e-8 of g·δ (observed 4e-10),
    and a gradient off by 2·rtol of g·δ along δ (and not along the first direction) is still refused."""
    seed = 18850
    rig = random_rig(False, seed=seed, N=6)
    g = rig.grad()
    d0, d = fd._directions(len(rig.q), 2, np.random.default_rng(seed), None)  # the check's draws
    assert abs(g @ d) < 1e-3 * np.linalg.norm(g)
    r = fd.check_gradient(lambda q: rig.energy(), lambda q: rig.grad(), rig.q, n_dirs=2, rng=seed)
    assert r.rel_err[1].min() > 1e-6 and r.order[1] > 1.95  # central differences alone: truncation
    assert r.best < 1e-8
    u = d - (d0 @ d) * d0  # a bias seen along δ only, not along the first direction
    bias = 2e-6 * (g @ d) * u / (u @ d)
    with pytest.raises(AssertionError, match="best relative error"):
        fd.check_gradient(lambda q: rig.energy(), lambda q: rig.grad() + bias, rig.q, n_dirs=2, rng=seed)


def test_hessian_symmetric_and_terms_sum(rig):
    H = rig.hess()
    assert np.abs(H - H.T).max() <= 1e-12 * np.abs(H).max()
    parts = [rig.hess([n]) for n in ALL]
    assert np.allclose(sum(parts), H, rtol=0, atol=1e-12 * np.abs(H).max())
    g = rig.grad()
    assert np.allclose(sum(rig.grad([n]) for n in ALL), g, rtol=0, atol=1e-12 * np.abs(g).max())
    # each effect evaluated on its own gives the energy it contributes to the joint evaluation
    total = rig.energy()
    alone = [rig.energy([n]) for n in ALL]
    assert all(e != 0.0 for e in alone)
    assert sum(alone) == pytest.approx(total, rel=1e-13)


def rotation(rng):
    a = rng.standard_normal(3)
    a /= np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    ang = 2.3
    return np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K


def test_rigid_motion_invariance(rig):
    """Rotating and translating the rod together with its reference frames (θ unchanged) leaves
    the elastic energy unchanged and rotates the elastic forces."""
    elastic = ["stretch", "bend", "twist"]
    rng = np.random.default_rng(3)
    R, c = rotation(rng), rng.standard_normal(3)
    e0, g0 = rig.energy(elastic), rig.grad(elastic)
    rod, tr = rig.rod, rig.tracker
    x = np.stack([rig.q[4 * np.arange(rod.n_vertices) + k] for k in range(3)], 1)
    theta = rig.q[4 * np.arange(rod.n_edges) + 3].copy()
    ref = [tr.reference.tangent.numpy().copy(), tr.reference.u.numpy().copy()]
    q2 = positions_to_q(rod, x @ R.T + c, theta)
    rig2 = Rig(rod, q2, elastic, rest_kappa=rig.kappa.numpy())
    rig2.tracker.reference.tangent.assign(wp.array(ref[0] @ R.T, dtype=wp.vec3d))
    rig2.tracker.reference.u.assign(wp.array(ref[1] @ R.T, dtype=wp.vec3d))
    rig2.tracker.reference.twist.assign(tr.reference.twist)
    assert rig2.energy() == pytest.approx(e0, rel=1e-11)
    g2 = rig2.grad()
    idx = 4 * np.arange(rod.n_vertices)[:, None] + np.arange(3)
    np.testing.assert_allclose(g2[idx], g0[idx] @ R.T, atol=1e-10 * np.abs(g0).max())
    th = 4 * np.arange(rod.n_edges) + 3
    np.testing.assert_allclose(g2[th], g0[th], atol=1e-10 * np.abs(g0).max())


@pytest.mark.parametrize("closed", [False, True], ids=["open", "closed"])
def test_rest_state_has_zero_energy_and_force(closed):
    """A planar circle (or arc) with κ̄1 = 2 tan(ψ/2), κ̄2 = 0, twist-free, d1 along the plane's
    normal: ε = 0 and ∇ε = 0."""
    N, R = 12, 1.3
    psi = 2 * np.pi / N
    E = N if closed else N - 1
    rod = RodArrays.build(N, closed, rest_length=2 * R * np.sin(psi / 2), bend_stiffness=(40.0, 0.5),
                          stretch_stiffness=100.0)
    s = psi * np.arange(N)
    x = R * np.stack([np.cos(s), np.sin(s), 0 * s], 1)
    k0 = np.tile([2 * np.tan(psi / 2), 0.0], (rod.n_stencils, 1))
    rig = Rig(rod, positions_to_q(rod, x, np.zeros(E)), ["stretch", "bend", "twist"], k0,
              d1=np.tile([0.0, 0.0, 1.0], (E, 1)))
    buf = rig.eval(hessian=True)
    assert np.abs(buf.energy.numpy()).max() < 1e-24
    assert np.abs(buf.grad.numpy()).max() < 1e-12
    # the rest state is a minimum: the Hessian is positive semidefinite (up to rigid modes)
    w = np.linalg.eigvalsh(rig.asm.csr(buf).toarray())
    assert w.min() > -1e-9 * w.max()


def test_pattern_and_zero_copy(rig):
    asm = rig.asm
    assert asm.indptr[-1] == asm.nnz and np.all(np.diff(asm.indptr) > 0)
    for r in range(asm.n_dof):
        cols = asm.indices[asm.indptr[r]:asm.indptr[r + 1]]
        assert np.all(np.diff(cols) > 0)
    assert np.all(asm.indices[asm.diagonal] == np.arange(asm.n_dof))
    buf = rig.eval(hessian=True)
    H = asm.csr(buf)
    assert np.shares_memory(H.data, buf.hess.numpy())
    for eff in rig.effects:
        if eff.positions is not None:
            pos = eff.positions.numpy()
            dofs = eff.dof_stencils()
            assert np.all(asm.indices[pos] == dofs[:, None, :])


LAZY_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import warp as wp
    wp.config.quiet = True
    launched = []
    _launch = wp.launch
    def counting_launch(kernel, *a, **k):
        launched.append(kernel.module.name)
        return _launch(kernel, *a, **k)
    wp.launch = counting_launch
    from dersim.assembly import Assembly
    from dersim.effects import RodArrays, make_effects
    from dersim.frames import FrameTracker
    rod = RodArrays.build(6, True, rest_length=1.0)
    q = np.zeros(rod.n_dof)
    s = 2 * np.pi * np.arange(6) / 6
    for k, c in enumerate([np.cos(s), np.sin(s)]):
        q[4 * np.arange(6) + k] = c
    qa = wp.array(q, dtype=wp.float64)
    tr = FrameTracker(rod)
    tr.initialize(qa)
    asm = Assembly(rod.n_dof, make_effects(["stretch"], rod))
    buf = asm.new_buffers()
    asm.evaluate(tr.update(qa), None, buf, True)
    import warp._src.context as ctx
    modules = getattr(ctx, "user_modules", None)
    loaded = None if modules is None else sorted(m.name for m in modules.values() if m.execs)
    mods = [m for m in sys.modules if m.startswith("dersim.effects.")]
    print(json.dumps({"launched": sorted(set(launched)), "imported": sorted(mods), "loaded": loaded}))
""")


def test_effects_not_listed_cost_nothing():
    """Only the listed effect's Warp module is imported, compiled and launched."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", LAZY_SCRIPT], capture_output=True, text=True, env=env,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))), timeout=120)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(res["launched"]) == {"dersim.frames", "dersim.effects.stretch"}
    for name in ("bend", "twist", "gravity"):
        assert f"dersim.effects.{name}" not in res["imported"]
    if res["loaded"] is not None:
        assert not any(m.startswith("dersim.effects.") and not m.endswith("stretch")
                       for m in res["loaded"])


def test_fd_utility_catches_errors_and_restores_dofs():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((6, 6))
    A = A @ A.T
    E = lambda q: 0.5 * q @ A @ q + np.sin(q).sum()  # noqa: E731
    G = lambda q: A @ q + np.cos(q)  # noqa: E731
    H = lambda q: A - np.diag(np.sin(q))  # noqa: E731
    q = rng.standard_normal(6)
    q0 = q.copy()
    r = fd.check_gradient(E, G, q)
    assert r.best < 1e-8 and min(r.order) > 1.9
    fd.check_hessian(G, H, q)
    with pytest.raises(AssertionError):
        fd.check_gradient(E, lambda q: 1.001 * G(q), q)
    with pytest.raises(AssertionError):
        fd.check_hessian(G, lambda q: A, q)
    assert np.array_equal(q, q0)
