"""Dynamics as the third judge of stability: the discrete equilibrium (``studies.discrete_stability``),
perturbed along one of its softest Hessian modes, integrated by the engine with mass-proportional
damping. From an unstable state the deviation grows by orders of magnitude along the unstable mode
(it leaves); from a stable one it stays of the order of the perturbation (it stays). No linearization
enters: the engine integrates the full nonlinear rod from the perturbed state.

"Stays" is not "decays": on the stable n_c = 1 inverted state (O_c = 0.78, 400 vertices) the
deviation after a 10⁻⁴ push along the softest mode is still 0.6–0.8 of it after 10 time units even at
α = 5, while the kinetic energy is ~10⁻⁷ (a slow creep along a nearly neutral direction), so the
verdict only asks whether the state is left.

``judge_state`` puts the three judges side by side for one continuum state: the conjugate-point index,
the converged discrete index, and — where those two disagree, where the discrete Newton did not converge,
or on demand — runs from the discrete equilibrium pushed along its softest Hessian modes in every symmetry
class. Under the n_c-fold symmetry of the creased annulus a mode's class is its Bloch wavenumber j: the
dominant number k of cos kθ / sin kθ waves around the ring (θ = 2πs/l) of its displacement in the
equilibrium's own frame, taken modulo n_c and folded to j = min(k mod n_c, n_c − k mod n_c) (a cos/sin
pair shares one class). The softest two modes of each class are pushed (both members of a degenerate
pair), and every mode with a negative eigenvalue. Where the discrete Newton did not converge there are no
modes to push: the run starts from its last iterate displaced by cos kθ and sin kθ waves (k = 1…n_c) of
the vertices along (d1 + d2)/√2, runs ``duration`` with damping, and the state is left when the
final centreline lies farther than the discovery's deduplication distance (2×10⁻² l, RMS modulo rigid
motion) from the start: it settled elsewhere. A slowly unstable mode (eigenvalue ~10⁻³, e-folding
time ~ α/|λ| in the overdamped limit) need not leave within the run: "stays" is evidence, not proof.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from dersim.initial import edge_tangents
from dersim.model import Model, build_model
from dersim.simulation import Simulation
from scenarios.spec import EffectsSpec, OutputSpec, TimeSpec
from studies.discovery import DiscoverySettings, shape_distance
from studies.discrete_stability import DiscreteStability, discrete_scene, discrete_stability_of


@dataclass
class DynamicVerdict:
    """Largest vertex deviation from the equilibrium (in facet lengths) at the sample times (the run
    stops at the first sample past ``grow`` times the initial deviation), the initial deviation, and
    the verdict: "leaves" (the deviation exceeded ``grow`` times the initial one) or "stays"."""

    times: NDArray
    deviation: NDArray
    initial: float
    verdict: str

    @property
    def growth(self) -> float:
        """Largest deviation over the run relative to the initial one."""
        return float(np.max(self.deviation) / self.initial)


def dynamic_verdict(rs, p: NDArray, eq: DiscreteStability, vertices: int | None = None, mode: int = 0,
                    amplitude: float = 1e-4, duration: float = 5.0, damping: float = 1.0,
                    samples: int = 20, grow: float = 10.0) -> DynamicVerdict:
    """Run the rod of ``rs.scene`` at parameters p from the converged discrete equilibrium ``eq`` (of
    the same ``vertices``) displaced by ``amplitude`` (facet lengths, largest vertex move) along its
    Hessian mode ``mode`` (0: the lowest), at rest, with mass-proportional damping ``damping``
    (1/time), for ``duration`` (nondimensional time)."""
    if not eq.converged or eq.modes is None or eq.d1 is None:
        raise ValueError("dynamic_verdict: the discrete equilibrium did not converge")
    sim = Simulation(_damped_scene(rs, p, vertices, duration, damping))
    phi = eq.modes[:, mode]
    pos = sim.model.positions
    scale = float(np.max(np.linalg.norm(pos(phi.copy()), axis=1)))
    q0 = eq.q.copy()
    sim.model.thetas(q0)[:] = 0.0  # θ measured from the equilibrium's material directors
    x_eq = pos(q0).copy()
    sim.reset_state(q0 + (amplitude / scale) * phi, d1=eq.d1)
    initial = float(np.max(np.linalg.norm(pos(sim.q) - x_eq, axis=1)))
    times, dev = [], []
    for k in range(1, samples + 1):
        sim.run(until=duration * k / samples)
        times.append(sim.t)
        dev.append(float(np.max(np.linalg.norm(pos(sim.q) - x_eq, axis=1))))
        if dev[-1] > grow * initial:
            break  # it has left: the snap that follows is not needed for the verdict
    dev = np.array(dev)
    return DynamicVerdict(np.array(times), dev, initial, "leaves" if dev.max() > grow * initial else "stays")


def _damped_scene(rs, p: NDArray, vertices: int | None, duration: float, damping: float,
                  time: TimeSpec | None = None):
    base = discrete_scene(rs.scene, p, vertices)
    return replace(base, effects=EffectsSpec(enabled=("stretch", "bend", "twist", "damping"), damping_mass=damping),
                   time=replace(time or TimeSpec(dt=1e-3), duration=duration), output=replace(OutputSpec(), logs=()))


SETTLING = TimeSpec(dt=0.01, dt_max=0.05, integrator="implicit_euler", error_tolerance=1e-2)
"""The pattern runs' time stepping (as discovery's settling runs): the verdict asks where the run comes to
rest, not the path it takes."""


def pattern_verdict(rs, p: NDArray, eq: DiscreteStability, n_c: int, k: int, phase: str,
                    vertices: int | None = None, amplitude: float = 1e-3, duration: float = 10.0,
                    damping: float = 1.0) -> dict:
    """Run from the discrete state ``eq`` (converged or not) with its vertices displaced by
    ``amplitude`` (facet lengths) · cos kθ (``phase`` "cos") or sin kθ along (d1 + d2)/√2 of their edge,
    θ = 2πs/l; {"k", "phase", "class", "distance" (final centreline from the start, RMS modulo rigid
    motion, relative to l), "verdict"}: "leaves" past the discovery's deduplication distance."""
    if eq.d1 is None:
        raise ValueError("pattern_verdict: the discrete state has no material directors")
    sim = Simulation(_damped_scene(rs, p, vertices, duration, damping, SETTLING))
    model = sim.model
    q0 = eq.q.copy()
    model.thetas(q0)[:] = 0.0  # θ measured from the state's material directors
    x0 = model.positions(q0).copy()
    t = edge_tangents(model, x0)
    n = (eq.d1 + np.cross(t, eq.d1)) / np.sqrt(2.0)
    theta = 2.0 * np.pi * np.asarray(model.s) / model.length
    wave = np.cos(k * theta) if phase == "cos" else np.sin(k * theta)
    q = q0.copy()
    model.positions(q)[:] += amplitude * wave[:, None] * n[np.arange(model.n_vertices) % model.n_edges]
    sim.reset_state(q, d1=eq.d1)
    sim.run()
    x = model.positions(sim.q)
    dist = shape_distance(x, x0, 1, model.length)
    r = k % max(n_c, 1)
    return {"k": k, "phase": phase, "class": int(min(r, max(n_c, 1) - r)), "distance": dist,
            "verdict": "leaves" if dist > DiscoverySettings().distance_tolerance else "stays"}


def mode_class(model: Model, eq: DiscreteStability, phi: NDArray, n_c: int) -> tuple[int, int]:
    """(k, j) of the Hessian mode ``phi`` (all DoFs) at the discrete equilibrium ``eq``: k the dominant
    wavenumber (waves per circumference) of its vertex displacements in the local frame (d1, d2, t of
    the vertex's edge) and of its edge twists (times the edge length), j its symmetry class under the
    n_c-fold cyclic symmetry (see the module docstring)."""
    x = model.positions(eq.q.copy())
    t = edge_tangents(model, x)
    d1 = eq.d1 if eq.d1 is not None else np.zeros_like(t)
    d2 = np.cross(t, d1)
    dx = model.positions(phi.copy())
    fields = np.stack([np.sum(dx * d1, axis=1), np.sum(dx * d2, axis=1), np.sum(dx * t, axis=1),
                       model.thetas(phi.copy()) * model.rest_length], axis=1)
    power = np.sum(np.abs(np.fft.rfft(fields, axis=0)) ** 2, axis=1)
    k = int(np.argmax(power))
    r = k % max(n_c, 1)
    return k, int(min(r, max(n_c, 1) - r))


def pushed_modes(model: Model, eq: DiscreteStability, n_c: int, per_class: int = 2) -> list[dict]:
    """The modes to push: per symmetry class the ``per_class`` softest among ``eq.modes``, and every mode
    with a negative eigenvalue, as {"mode", "eigenvalue", "k", "class"} in ascending eigenvalue."""
    chosen: list[dict] = []
    count: dict[int, int] = {}
    for m in range(eq.modes.shape[1]):
        k, j = mode_class(model, eq, eq.modes[:, m], n_c)
        lam = float(eq.eigenvalues[m])
        if lam < 0.0 or count.get(j, 0) < per_class:
            chosen.append({"mode": m, "eigenvalue": lam, "k": k, "class": j})
            count[j] = count.get(j, 0) + 1
    return chosen


def judge_state(rs, X: NDArray, p: NDArray, continuum_index: int, n_c: int, vertices: int | None = None,
                dynamics: str = "disputed") -> dict:
    """The three judges of the continuum state X of ``rs`` at parameters p: {"continuum_index",
    "discrete_index", "discrete_converged", "discrete_reason" (why it did not converge; empty when it
    did), "vertices", "eigenvalues" (lowest, of the free-DoF Hessian), "agree"
    (the discrete Newton converged and both indices are equal), "dynamics" (one entry per pushed mode:
    mode, eigenvalue, k, class, verdict, growth; where the discrete Newton did not converge one entry per
    wave pushed (``pattern_verdict``); empty when not run), "dynamic_index" (runs that left; None when
    not run), "stable", "decided_by"}. ``dynamics``: "disputed" runs the dynamic
    judge only where the static two do not agree, "always" everywhere, "never" nowhere. "stable" is the
    static judges' common verdict where they agree, else the dynamics' (no pushed mode leaves); with no
    agreement and no dynamics it is the continuum's, and "decided_by" says which. ``vertices`` None: the
    scene's vertex count rounded up to a multiple of ``n_c``, so that the discrete rod has the state's
    rotation symmetry (the bridge's symmetric Newton needs it: on the six-crease folded branch at 200
    vertices the saddles at O_c = 1.5 and 3.0 do not converge, at 204 they do, with the continuum's
    indices 2 and 3)."""
    if dynamics not in ("disputed", "always", "never"):
        raise ValueError(f"dynamics = {dynamics!r}: allowed are 'disputed', 'always', 'never'")
    if vertices is None:
        vertices = -(-rs.scene.rod.vertices // n_c) * n_c
    eq = discrete_stability_of(rs, X, p, vertices, n_eigs=2 * n_c + 4)
    agree = bool(eq.converged and eq.index == continuum_index)
    out = {"continuum_index": int(continuum_index), "discrete_index": int(eq.index),
           "discrete_converged": bool(eq.converged), "discrete_reason": eq.reason, "vertices": int(vertices),
           "eigenvalues": [float(v) for v in eq.eigenvalues],
           "agree": agree, "dynamics": [], "dynamic_index": None}
    run = dynamics == "always" or (dynamics == "disputed" and not agree)
    if run and eq.converged:
        model = build_model(discrete_scene(rs.scene, p, vertices))
        for m in pushed_modes(model, eq, n_c):
            v = dynamic_verdict(rs, p, eq, vertices, mode=m["mode"])
            out["dynamics"].append(m | {"verdict": v.verdict, "growth": v.growth})
    elif run:
        out["dynamics"] = [pattern_verdict(rs, p, eq, n_c, k, phase, vertices)
                           for k in range(1, n_c + 1) for phase in ("cos", "sin")]
    if out["dynamics"]:
        out["dynamic_index"] = sum(d["verdict"] == "leaves" for d in out["dynamics"])
    if agree:
        out["stable"], out["decided_by"] = continuum_index == 0, "agree"
    elif out["dynamic_index"] is not None:
        out["stable"], out["decided_by"] = out["dynamic_index"] == 0, "dynamics"
    else:
        out["stable"], out["decided_by"] = continuum_index == 0, "continuum (dynamics not run)"
    return out


def check_judge(rs, X: NDArray, p: NDArray, continuum_index: int) -> dict:
    """``judge_state`` with the dynamics always run, at the scene's own mesh (rounded up to a multiple of
    the crease count) and crease count (the judge ``dersim check --judge-dynamics`` applies to the
    landing and the released states)."""
    return judge_state(rs, X, p, int(continuum_index), max(len(rs.scene.rest.creases), 1), dynamics="always")
