"""Self-contact and the rigid plane (docs/contact.md): the barrier's derivatives, invariance, CCD, and
runs in which the capsules and the plane are never crossed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from dersim import finite_diff as fd
from dersim.assembly import Assembly
from dersim.effects import RodArrays, make_effects
from dersim.effects.contact_params import ContactParameters, vertex_positions
from dersim.gaps import ring_min_distance
from dersim.loop_start import triple_loop_positions
from scenarios.build import scene_from_dict

T = 0.01  # capsule diameter of the rigs
D_HAT = 0.05  # activation distance of the rigs


class Rig:
    """An open rod through the given vertices with the listed effects, evaluated at its DoF vector."""

    def __init__(self, x: np.ndarray, names=("contact",), exclusion: float = 0.0, **params):
        x = np.asarray(x, dtype=np.float64)
        self.rod = RodArrays.build(len(x), False, np.linalg.norm(np.diff(x, axis=0), axis=1))
        self.rod.contact = ContactParameters(**dict(dict(thickness=T, activation=D_HAT, stiffness=1.0,
                                                         exclusion=exclusion), **params))
        self.effects = make_effects(list(names), self.rod)
        self.asm = Assembly(self.rod.n_dof, self.effects)
        self.buf = self.asm.new_buffers()
        self.q = np.zeros(self.rod.n_dof)
        for i, xi in enumerate(x):
            self.q[4 * i:4 * i + 3] = xi
        self.contact = next((e for e in self.effects if e.name == "contact"), None)

    def _eval(self, q, hessian):
        self.asm.evaluate(SimpleNamespace(q=wp.array(q, dtype=wp.float64)), None, self.buf, hessian)

    def energy(self, q) -> float:
        self._eval(q, False)
        return float(self.buf.energy.numpy().sum())

    def grad(self, q) -> np.ndarray:
        self._eval(q, False)
        return self.buf.grad.numpy().copy()

    def hess(self, q) -> np.ndarray:
        self._eval(q, True)
        H = self.asm.csr(self.buf).toarray()
        pairs = None if self.contact is None else self.contact.pair_hessian()
        if pairs is not None:
            np.add.at(H, (pairs[0], pairs[1]), pairs[2])
        return H

    def position_mask(self) -> np.ndarray:
        m = np.zeros(self.rod.n_dof)
        m[(4 * np.arange(self.rod.n_vertices)[:, None] + np.arange(3)).ravel()] = 1.0
        return m


def two_segments(a0, a1, b0, b1) -> np.ndarray:
    """Vertices of a 5-edge open rod whose edges 0 and 4 are the segments a0a1 and b0b1 (a near the
    x axis, b on its +y side), joined by edges that leave a1 towards −y and b0 towards +y while rising
    far above them (so the joining edges' closest points to the other segment sit firmly at a1, b0)."""
    a0, a1, b0, b1 = (np.asarray(v, dtype=np.float64) for v in (a0, a1, b0, b1))
    return np.array([a0, a1, a1 + (0.0, -3.0, 3.0), b0 + (0.0, 3.0, 3.0), b0, b1])


CONFIGS = {
    # name: (segments, expected type: which closest-point parameters are free)
    "edge-edge (crossing)": (((-0.5, 0, 0), (0.5, 0, 0), (0.1, -0.5, 0.03), (-0.1, 0.5, 0.032)), (1, 1)),
    "point-edge (T)": (((-0.5, 0, 0), (0.5, 0, 0), (0.1, 0.04, 0.02), (0.15, 0.5, 0.05)), (1, 0)),
    "point-point (end to end)": (((-0.5, 0, 0), (0.5, 0, 0), (0.53, 0.02, 0.01), (0.9, 0.4, 0.1)), (0, 0)),
    "near-parallel edge-edge (1e-3 rad)": (((-0.5, 0, 0), (0.5, 0, 0), (-0.3, -5e-4, 0.03),
                                            (0.7, 5e-4, 0.03)), (1, 1)),
    "near-parallel point-edge (1e-3 rad)": (((-0.5, 0, 0), (0.5, 0, 0), (-0.3, 0.03, 0.0),
                                             (0.7, 0.031, 0.0)), (1, 0)),
    "exactly parallel, overlapping": (((-0.5, 0, 0), (0.5, 0, 0), (-0.3, 0.03, 0.0), (0.7, 0.03, 0.0)),
                                      None),
}


def closest_parameters(x0, x1, x2, x3, n=801):
    """Brute-force (s, u) on a grid: which parameters lie inside (0, 1) (for naming the type)."""
    s = np.linspace(0.0, 1.0, n)
    p = x0 + s[:, None] * (x1 - x0)
    q = x2 + s[:, None] * (x3 - x2)
    d = np.linalg.norm(p[:, None, :] - q[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(d), d.shape)
    return s[i], s[j], d[i, j]


@pytest.mark.parametrize("name", list(CONFIGS))
def test_barrier_gradient_and_hessian_match_finite_differences(name):
    """The exact (unprojected) pair Hessian and the gradient against central differences, with the
    error falling at second order, for each distance type and for near-parallel edges."""
    segs, expected = CONFIGS[name]
    x = two_segments(*segs)
    rig = Rig(x)
    a0, a1, b0, b1 = x[0], x[1], x[4], x[5]
    s, u, d = closest_parameters(a0, a1, b0, b1)
    assert T < d < T + D_HAT, "the rig must be inside the activation distance"
    if expected is not None:
        assert (0.0 < s < 1.0, 0.0 < u < 1.0) == tuple(bool(v) for v in expected)
    rig.contact.project_hessian = False
    assert rig.energy(rig.q) > 0.0
    mask = rig.position_mask()
    # near-parallel edges: the closest points move by δ/θ, so the sweep is shorter (and stops before
    # the round-off floor, ~1e-9 here, where the fitted order means nothing)
    eps0, n_eps = {"near-parallel edge-edge (1e-3 rad)": (1.25e-5, 4)}.get(
        name, (1e-4, 6) if "parallel" in name else (1e-3, 8))
    fd.check_gradient(rig.energy, rig.grad, rig.q, eps0=eps0, n_eps=n_eps, mask=mask, n_dirs=4)
    # at exactly parallel edges the mollified term is m(χ) b(d) ~ θ² (b − b' L|θ|/2): C² with a
    # Hessian that is only Lipschitz, so there its differences converge at first order
    order = 0.9 if name.startswith("exactly parallel") else 1.8
    fd.check_hessian(rig.grad, rig.hess, rig.q, eps0=eps0, n_eps=n_eps, mask=mask, n_dirs=4,
                     min_order=order, rtol=1e-4 if order < 1.8 else 1e-6)


def test_gradient_is_continuous_across_a_distance_type_switch():
    """Sliding the far end of one edge past the end of the other switches point–edge to point–point;
    the gradient changes by O(δ) across the switch (no jump), while the Hessian may jump."""
    steps = [1e-3, 1e-4, 1e-5]
    jumps = []
    for delta in steps:
        grads = []
        for side in (-1.0, 1.0):
            # the closest point of edge b is its start x2; its foot on edge a passes a's end at x = 0.5
            x = two_segments((-0.5, 0, 0), (0.5, 0, 0), (0.5 + side * delta, 0.03, 0.0), (0.6, 0.5, 0.3))
            rig = Rig(x)
            grads.append(rig.grad(rig.q))
        jumps.append(np.linalg.norm(grads[1] - grads[0]) / np.linalg.norm(grads[0]))
    assert jumps[-1] < 1e-3
    order = np.polyfit(np.log(steps), np.log(jumps), 1)[0]
    assert order > 0.9, (jumps, order)


def test_projected_hessian_is_psd_and_exact_where_convex():
    x = two_segments(*CONFIGS["edge-edge (crossing)"][0])
    rig = Rig(x)
    H = rig.hess(rig.q)
    lam = np.linalg.eigvalsh(H)
    assert lam.min() > -1e-10 * lam.max()
    rig.contact.project_hessian = False
    exact = rig.hess(rig.q)
    assert np.linalg.eigvalsh(exact).min() < -1e-6 * lam.max(), "this configuration must be indefinite"
    # the projection only removes the negative part: H − exact is positive semidefinite
    assert np.linalg.eigvalsh(H - exact).min() > -1e-10 * lam.max()


def test_energy_is_invariant_under_rigid_motions():
    rng = np.random.default_rng(3)
    x = two_segments(*CONFIGS["edge-edge (crossing)"][0])
    rig = Rig(x)
    e0, g0 = rig.energy(rig.q), rig.grad(rig.q)
    A = rng.standard_normal((3, 3))
    R, _ = np.linalg.qr(A)
    R *= np.sign(np.linalg.det(R))
    shift = rng.standard_normal(3)
    moved = rig.q.copy()
    for i in range(rig.rod.n_vertices):
        moved[4 * i:4 * i + 3] = R @ x[i] + shift
    assert rig.energy(moved) == pytest.approx(e0, rel=1e-12)
    g1 = rig.grad(moved)
    for i in range(rig.rod.n_vertices):
        np.testing.assert_allclose(g1[4 * i:4 * i + 3], R @ g0[4 * i:4 * i + 3], atol=1e-9 * np.abs(g0).max())
    # translation: the forces sum to zero (momentum); rotation: no net torque
    f = vertex_positions(g0, rig.rod.n_vertices)
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-10 * np.abs(f).max())
    np.testing.assert_allclose(np.cross(x, f).sum(axis=0), 0.0, atol=1e-10 * np.abs(f).max())


def test_pairs_sharing_a_vertex_or_within_the_exclusion_never_interact():
    # a hairpin: edges 0 and 2 lie 1.5 t apart, joined by a short edge 1
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.5 * T, 0.0], [0.0, 1.5 * T, 0.0]])
    apart = Rig(x, exclusion=0.0)  # only what shares a vertex is left out: edges 0 and 2 interact
    assert apart.energy(apart.q) > 0.0
    # every point of edge 2 is within 1 + 1.5 t of edge 0 along the rod
    excluded = Rig(x, exclusion=1.0 + 2.0 * T)
    assert excluded.energy(excluded.q) == 0.0
    # the fold's own neighbours (edges 0, 1 and 1, 2 share a vertex; the vertex 1 and edge 1) never do
    # the edge pair (0, 2) and the point–edge pairs of vertices 0, 1 with edge 2 and 2, 3 with edge 0
    assert len(apart.contact.candidates(x)) == 1 + 4


def test_broad_phase_finds_exactly_the_overlapping_boxes():
    from dersim.broadphase import overlapping_pairs

    rng = np.random.default_rng(5)
    for n, spread in ((1, 1.0), (40, 0.3), (300, 2.0)):
        lo = rng.uniform(0.0, spread, (n, 3))
        hi = lo + rng.uniform(0.0, 0.2, (n, 3))
        hi[::7] = lo[::7]  # degenerate boxes (points) too
        found = {tuple(p) for p in overlapping_pairs(lo, hi)}
        brute = {(i, j) for i in range(n) for j in range(i + 1, n)
                 if np.all(lo[i] <= hi[j]) and np.all(lo[j] <= hi[i])}
        assert found == brute


def test_ccd_cuts_a_step_that_would_cross():
    """Edge b moves straight through edge a: the bound stops the step before the capsules touch, and
    the whole bounded motion keeps the gap positive; a parallel sliding step is not cut."""
    x = two_segments((-0.5, 0, 0), (0.5, 0, 0), (0.0, -0.5, 0.1), (0.0, 0.5, 0.1))
    rig = Rig(x)
    dq = np.zeros_like(rig.q)
    for i in (4, 5):
        dq[4 * i + 2] = -0.2  # b from z = 0.1 to z = −0.1: crosses a (at z = 0)
    alpha = rig.contact.step_bound(rig.q, dq)
    crossing = (0.1 - T) / 0.2  # the capsules would touch here
    assert 0.0 < alpha < crossing
    for t in np.linspace(0.0, alpha, 50):
        xb = x[4:6] + t * vertex_positions(dq, rig.rod.n_vertices)[4:6]
        assert closest_parameters(x[0], x[1], xb[0], xb[1], n=201)[2] > T
    # ACCD with s = 0.1 stops where 90 % of the gap is closed: the bound is not needlessly short
    assert alpha > 0.85 * crossing
    slide = np.zeros_like(rig.q)
    for i in (4, 5):
        slide[4 * i] = 0.3
    assert rig.contact.step_bound(rig.q, slide) == 1.0


def test_plane_ccd_and_derivatives():
    rng = np.random.default_rng(0)
    n = 6
    x = np.c_[np.linspace(0.0, 1.0, n), 0.1 * rng.standard_normal(n),
              0.5 * T + D_HAT * (0.1 + 0.8 * rng.random(n))]
    rig = Rig(x, names=("stretch", "plane"), plane_normal=(0.1, 0.2, 1.0), plane_offset=-0.02)
    plane = rig.effects[1]
    assert np.all(plane.gaps(rig.q) > 0.0)
    rig_plane_only = Rig(x, names=("plane",), plane_normal=(0.1, 0.2, 1.0), plane_offset=-0.02)
    mask = rig_plane_only.position_mask()
    fd.check_gradient(rig_plane_only.energy, rig_plane_only.grad, rig_plane_only.q, eps0=1e-4, mask=mask)
    fd.check_hessian(rig_plane_only.grad, rig_plane_only.hess, rig_plane_only.q, eps0=1e-4, mask=mask)
    down = np.zeros_like(rig.q)
    down[4 * np.arange(n) + 2] = -1.0
    alpha = plane.step_bound(rig.q, down)
    assert 0.0 < alpha < 1.0
    assert np.all(plane.gaps(rig.q + alpha * down) > 0.0)
    # the gaps are linear in the step, so the bound is exact: 1 % past the point where 100 % (not 90 %)
    # of the smallest gap closes, a vertex is below the table
    assert plane.gaps(rig.q + 1.01 * (alpha / 0.9) * down).min() < 0.0


# --- runs -------------------------------------------------------------------------------------------
def crossing_run_scene(integrator: str, dt: float) -> dict:
    return {
        "rod": {"closed": False, "length": 3.0, "vertices": 4},
        "section": {"a": 1.0, "b": 1.0, "stretch_stiffness": 1e3, "width": 0.2},
        "rest": {"overcurvature": 0.0}, "initial": {"shape": "straight"},
        "effects": {"enabled": ["stretch", "contact"]},
        "time": {"duration": 0.2, "dt": dt, "integrator": integrator, "rho_inf": 1.0,
                 "adaptive": False},
        "output": {"logs": [], "stride": 1}}


def run_crossing(integrator: str, dt: float):
    """Edges 0 and 2 of a 3-edge rod (unit edges, at rest length) cross 0.05 apart and are pushed
    into each other at relative speed 1; returns (centreline distance, mechanical energy) at every
    step and the thickness t."""
    from dersim.simulation import Simulation

    sim = Simulation(scene_from_dict(crossing_run_scene(integrator, dt), name="crossing"))
    h = 0.05
    c = 0.5 - np.sqrt(0.75 - h * h)  # |x1 x2| = 1
    x = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [c, -0.5, h], [c, 0.5, h]])
    q = sim.q.copy()
    v = np.zeros_like(q)
    for i in range(4):
        q[4 * i:4 * i + 3] = x[i]
        v[4 * i + 2] = 0.5 if i < 2 else -0.5
    sim.reset_state(q, v)
    record = []

    def frame(s):
        xs = vertex_positions(s.q, 4)
        record.append((closest_parameters(xs[0], xs[1], xs[2], xs[3], n=401)[2], s.mechanical_energy()))

    sim.on_frame = frame
    sim.run()
    return np.array(record), sim.model.scene.section.thickness


def test_two_crossing_segments_pushed_together_never_penetrate_and_conserve_energy():
    record, t = run_crossing("generalized_alpha", 1e-3)
    distance, energy = record[:, 0], record[:, 1]
    assert distance.min() >= (1.0 - 1e-3) * t
    assert distance.min() < t * (1.0 + 0.5), "the segments must actually come into contact"
    assert distance[-1] > distance.min() + 0.5 * t, "they must bounce back"
    assert abs(energy[-1] - energy[0]) < 2e-3 * energy[0]


def test_strip_dropped_on_the_plane_comes_to_rest_on_it():
    from dersim.simulation import Simulation

    sc = scene_from_dict({
        "rod": {"closed": False, "length": 1.0, "vertices": 21},
        "section": {"a": 50.0, "b": 1.0, "stretch_stiffness": 1e4, "width": 0.05},
        "rest": {"overcurvature": 0.0}, "initial": {"shape": "straight"},
        "effects": {"enabled": ["stretch", "bend", "twist", "gravity", "plane"], "plane_offset": -0.02},
        "time": {"duration": 0.4, "dt": 1e-3, "integrator": "implicit_euler", "adaptive": False},
        "output": {"logs": []}}, name="drop")
    gaps = []
    sim = Simulation(sc, on_frame=lambda s: gaps.append(plane.gaps(s.q).min()))
    plane = next(e for e in sim.system.effects if e.name == "plane")
    d_hat = plane.params.activation
    sim.run()
    t = sc.section.thickness
    assert min(gaps) > 0.0  # never below the table: centreline ≥ t/2 above it
    final = plane.gaps(sim.q)
    assert np.all((final > 0.0) & (final < d_hat)), "every vertex rests within d̂ of the table"
    drop = 0.02 + 0.0 - 0.5 * t  # initial gap (the strip starts at z = 0, the table at z = −0.02)
    assert sim.kinetic_energy() < 1e-8 * 9.81 * drop


def test_contact_refuses_the_midpoint_rule_and_an_overlapping_start():
    from scenarios import SceneError
    from dersim.simulation import Simulation

    with pytest.raises(SceneError, match="time.integrator.*implicit_midpoint.*contact"):
        scene_from_dict(dict(crossing_run_scene("implicit_midpoint", 1e-3)), name="x")
    sc = crossing_run_scene("implicit_euler", 1e-3)
    sc["effects"] = {"enabled": ["stretch", "plane"], "plane_offset": 0.0}
    with pytest.raises(ValueError, match="plane: the initial state overlaps"):
        Simulation(scene_from_dict(sc, name="x"))


LAZY_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from scenarios.build import scene_from_dict
    from dersim.simulation import Simulation
    sc = scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": 8},
                          "rest": {"overcurvature": 0.0}, "initial": {"shape": "straight"},
                          "effects": {"enabled": ["stretch", "bend", "twist"]},
                          "time": {"duration": 0.01, "dt": 1e-3, "integrator": "generalized_alpha",
                                   "adaptive": False}, "output": {"logs": []}}, name="plain")
    sim = Simulation(sc)
    sim.run()
    q = sim.q
    mods = sorted(m for m in sys.modules if m.startswith("dersim.") and
                  any(k in m for k in ("contact", "ccd", "broadphase")))
    print(json.dumps({"imported": mods, "coupling": sim.system.contact is None,
                      "bound": sim.system.step_bound(q, np.ones_like(q))}))
""")


def test_a_scene_without_contact_imports_and_runs_nothing_of_it():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", LAZY_SCRIPT], capture_output=True, text=True, env=env,
                         cwd=root, timeout=300)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res == {"imported": [], "coupling": True, "bound": 1.0}


# --- looped states (slow) ---------------------------------------------------------------------------
def triple_loop(contact: bool):
    """O_c = 3, uncreased, w/t = 20, N = 60: started with its three layers 2t apart (the (3, 1) torus
    curve of ``dersim.loop_start``), relaxed (damped)
    for 2 time units; the smallest distance between edges ≥ 3 apart at every step, and the end state."""
    from dersim.simulation import Simulation

    sc = scene_from_dict({
        "rod": {"closed": True, "vertices": 60}, "rest": {"overcurvature": 3.0},
        "initial": {"shape": "circle"},
        "effects": {"enabled": ["stretch", "bend", "twist", "damping"] + (["contact"] if contact else []),
                    "damping_mass": 2.0},
        "time": {"duration": 2.0, "dt": 0.01, "integrator": "implicit_euler", "dt_max": 0.05},
        "output": {"logs": [], "stride": 1}}, name="triple_loop")
    t = sc.section.thickness
    distances = []
    sim = Simulation(sc, on_frame=lambda s: distances.append(ring_min_distance(s.model.positions(s.q), 3)))
    q = np.zeros(sim.model.n_dof)
    sim.model.positions(q)[:] = triple_loop_positions(sim.model.s, sc.rod.length, 2.0 * t)
    sim.reset_state(q, d1=np.tile([0.0, 0.0, 1.0], (sim.model.n_edges, 1)))
    sim.run()
    return t, np.array(distances), sim


def test_triple_loop_settles_with_its_layers_at_least_t_apart():
    """Without contact the layers of the O_c = 3 loop collapse onto each other (distance → 0, the
    zero-thickness triply covered circle); with contact they come to rest on each other and at no step
    closer than t."""
    t, free, _ = triple_loop(False)
    assert free[-1] < 0.01 * t
    t, held, sim = triple_loop(True)
    assert held.min() >= (1.0 - 1e-3) * t
    assert held[-1] < t + sim.system.rod.contact.activation, "the layers must end in contact"
    assert sim.kinetic_energy() < 1e-4


def writhing_ring(contact: bool):
    """An isotropic (a = b) ring of length 1 with two turns of twist at 0.3 of
    Michell's threshold, started planar with a 10⁻³ out-of-plane bump and lightly damped."""
    from dersim.simulation import Simulation

    a = 0.3 * 2 / np.sqrt(3.0)
    sc = scene_from_dict({
        "rod": {"closed": True, "length": 1.0, "vertices": 60},
        "section": {"a": a, "b": a, "stretch_stiffness": 1e4, "width": 0.1, "width_to_thickness": 5.0},
        "rest": {"overcurvature": 0.0}, "initial": {"twist_turns": 2},
        "effects": {"enabled": ["stretch", "bend", "twist", "damping"] + (["contact"] if contact else []),
                    "damping_mass": 0.5},
        "time": {"duration": 3.0, "dt": 1e-3, "integrator": "implicit_euler", "dt_max": 0.02},
        "output": {"logs": [], "stride": 1}}, name="writhing_ring")
    distances = []
    sim = Simulation(sc, on_frame=lambda s: distances.append(ring_min_distance(s.model.positions(s.q), 4)))
    q = sim.q.copy()
    phase = 2.0 * np.pi * sim.model.s
    sim.model.positions(q)[:, 2] += 1e-3 * (np.cos(2 * phase) + np.sin(3 * phase))
    sim.reset_state(q)
    sim.run()
    x = sim.model.positions(sim.q)
    nonplanarity = float(np.linalg.svd(x - x.mean(axis=0), compute_uv=False)[-1] / np.sqrt(len(x)))
    return sc.section.thickness, np.array(distances), nonplanarity, sim.energies()


def test_buckling_twisted_ring_no_longer_passes_through_itself():
    """Without contact the buckling ring passes through itself (its edges come far closer than t),
    unwinds and ends as a planar untwisted circle; with contact its edges never come closer than t and
    it stays writhed, keeping its twist."""
    t, free, free_np, free_e = writhing_ring(False)
    assert free.min() < 0.1 * t and free_np < 1e-6 and free_e["twist"] < 1e-6
    t, held, held_np, held_e = writhing_ring(True)
    assert held.min() >= (1.0 - 1e-3) * t
    assert held_np > 0.1 * t and held_e["twist"] > 0.1
