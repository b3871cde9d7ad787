"""Discrete continuation in κ20a: the discrete rod's own loss of stability along a branch.

A slow ramp of the dynamic engine can only leave where the *discrete* equilibrium loses stability, and
that point moves with the mesh. This locates it quasi-statically at the mesh of a given scene:

* **continuation**: the rod with its six rigid modes pinned and the elastic terms only, κ20a stepped
  by ``step`` (radians) towards ``to``, Newton on ∇ε = 0 over the free DoFs from the previous
  equilibrium (frames committed after every Newton step);
* **stability**: λ_min, the lowest eigenvalue of the free-DoF Hessian (shift-invert at 0), positive on
  a stable equilibrium; the loss is a fold (the equilibrium ceases to exist: bisected on whether
  Newton from the last equilibrium finds one) or a sign change of λ_min on a continuing branch
  (Illinois method, Newton from the nearer bracket end), to a bracket of relative width ``rtol``;
* **past a crossing** (:func:`locate_discrete_specials`) the same branch, now unstable, is continued
  to its fold: a symmetric ramp that keeps its symmetry leaves there, not at the crossing.

:func:`mesh_order` gives the observed order p of three losses at meshes refined by 2 each time and the
Richardson extrapolation κ∞ = κ_3 + (κ_3 − κ_2)/(2^p − 1), to set against the continuum special point.
``dersim check`` reports the loss at its own mesh; ``studies.discrete_loss`` follows it over meshes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.linalg import eigsh, splu

from dersim.convergence import extrapolate, observed_order
from dersim.equilibrium import rigid_pins, static_scene
from dersim.initial import edge_tangents, orthonormalize
from dersim.model import build_model
from dersim.system import RodSystem
from scenarios.spec import ScheduleSpec, Scene
from studies.discrete_symmetry import state_order, symmetrize


@dataclass
class DiscreteLoss:
    """The discrete loss of stability at ``vertices``: its kind and κ20a (radians), the bracket it was refined to, the discrete ε there, and every (κ20a, λ_min)
    evaluated (λ_min in the Hessian's units: nondimensional energy per DoF unit squared)."""

    vertices: int
    kind: str  # "fold" (no equilibrium beyond) or "crossing" (λ_min changes sign on a continuing branch)
    kappa20a: float
    bracket: tuple[float, float]
    energy: float
    evaluations: list[tuple[float, float]] = field(default_factory=list)
    wall_seconds: float = 0.0
    symmetry_order: int = 1  # the rotation imposed on every Newton iterate (``studies.discrete_symmetry``)


class DiscreteBranch:
    """Discrete equilibria of ``scene``'s rod in κ20a (every actuated segment alike), its rigid modes
    pinned, elastic terms only. With ``order`` > 1 every Newton iterate is projected onto the states with
    the rotation of that order (``studies.discrete_symmetry``): the branch keeps the symmetry the start
    has, as a symmetric ramp does, past the branch points where that symmetry breaks."""

    def __init__(self, scene: Scene, q: NDArray[np.float64], d1: NDArray[np.float64]) -> None:
        held = tuple(dataclasses.replace(a, kappa20a=ScheduleSpec(times=(0.0,), values=(0.0,)))
                     for a in scene.actuation)
        scene = static_scene(dataclasses.replace(scene, actuation=held))
        scene = dataclasses.replace(scene, effects=dataclasses.replace(
            scene.effects, enabled=tuple(e for e in scene.effects.enabled if e in ("stretch", "bend", "twist"))))
        self.model = build_model(scene)
        q, d1 = _edge0_along_x(self.model, q, d1)
        self.system = RodSystem(self.model, q, d1)
        self.free = np.setdiff1d(np.arange(self.model.n_dof), rigid_pins(self.model))
        self.q, self.u = q, self.system.frames.reference.u.numpy().copy()
        self.order = 1

    def symmetry_of(self, q: NDArray, u: NDArray) -> int:
        """The order of the rotation the state q (reference directors u) has (1: none)."""
        self.system.reinitialize(q, u)
        d1, _ = self.system.material_frames(q)
        return state_order(self.model, self.model.positions(q), d1)

    def _project(self, q: NDArray) -> NDArray:
        """q projected onto the states with the rotation of ``order`` (twist angles 0 from the averaged
        material directors, placed back on the rigid pins); the frames reinitialised there."""
        d1, _ = self.system.material_frames(q)
        x, d1 = symmetrize(self.model.positions(q), d1, self.order)
        sym = np.zeros_like(q)
        self.model.positions(sym)[:] = x
        sym, d1 = _edge0_along_x(self.model, sym, orthonormalize(d1, edge_tangents(self.model, x)))
        self.system.reinitialize(sym, d1)
        return sym

    def _set(self, kappa: float) -> None:
        self.system.set_rest_kappa(self.model.rest.discrete(np.full(len(self.model.scene.actuation), kappa)))

    def _hessian(self, q: NDArray) -> tuple[NDArray, sp.csc_matrix]:
        ev = self.system.evaluate(q, True)
        n = self.model.n_dof
        H = sp.csr_matrix((ev.hessian_data.copy(), self.system.indices, self.system.indptr), shape=(n, n))
        return ev.gradient[self.free].copy(), H[self.free][:, self.free].tocsc()

    def solve(self, kappa: float, q: NDArray, u: NDArray, tol: float = 1e-10, max_iter: int = 30
              ) -> tuple[NDArray, NDArray]:
        """The equilibrium (q, its reference directors) at κ20a = ``kappa`` by Newton from q with
        reference directors u (steps halved while the simplified correction does not shrink:
        Deuflhard's natural monotonicity test; with ``order`` > 1 projected Newton,
        :meth:`_solve_symmetric`); ValueError if none."""
        self._set(kappa)
        self.system.reinitialize(q, u)
        if self.order > 1:
            return self._solve_symmetric(kappa, q, tol, max_iter)
        q = q.copy()
        for _ in range(max_iter):
            g, H = self._hessian(q)
            lu = splu(H)
            dq = lu.solve(-g)
            if np.max(np.abs(dq)) < tol * max(1.0, float(np.max(np.abs(q)))):
                return q, self.system.frames.reference.u.numpy().copy()
            lam, norm = 1.0, float(np.linalg.norm(dq))
            while True:
                trial = q.copy()
                trial[self.free] += lam * dq
                bar = lu.solve(-self.system.evaluate(trial, False).gradient[self.free])
                if np.linalg.norm(bar) <= (1.0 - 0.25 * lam) * norm or lam < 1e-3:
                    break
                lam *= 0.5
            if lam < 1e-3:
                break
            q = trial
            self.system.commit(q)
        raise ValueError(f"no discrete equilibrium at κ20a = {kappa:.7g} near the previous one")

    def _projected(self, q: NDArray, dq: NDArray) -> tuple[NDArray, float]:
        """q + dq (dq on the free DoFs) projected (:meth:`_project`; the frames left there), and the size
        of the projected change from q: the largest change of a position (in units of l) or of a
        material director. The frames must be those of q on entry."""
        x0, d0 = self.model.positions(q).copy(), self.system.material_frames(q)[0]
        trial = q.copy()
        trial[self.free] += dq
        trial = self._project(trial)
        size = max(float(np.max(np.abs(self.model.positions(trial) - x0))) / self.model.length,
                   float(np.max(np.abs(self.system.frames.reference.u.numpy() - d0))))
        return trial, size

    def _solve_symmetric(self, kappa: float, q: NDArray, tol: float, max_iter: int) -> tuple[NDArray, NDArray]:
        """Newton with every iterate projected onto the symmetric states (:meth:`_project`), and its
        steps measured after the projection (:meth:`_projected`): near a branch point that breaks the
        symmetry the raw Newton step carries the asymmetric round-off amplified by 1/λ of the critical
        modes, which the projection removes. Steps halved while the projected simplified correction
        does not shrink (Deuflhard's natural monotonicity test, as :meth:`solve`); converged when the
        projected step is below ``tol``. Returns q and its reference directors (E, 3); ValueError if
        Newton fails."""
        q = self._project(q)
        for _ in range(max_iter):
            u0 = self.system.frames.reference.u.numpy().copy()
            g, H = self._hessian(q)
            lu = splu(H)
            dq = lu.solve(-g)
            full, norm = self._projected(q, dq)
            if norm < tol:
                return full, self.system.frames.reference.u.numpy().copy()
            lam = 1.0
            while True:
                self.system.reinitialize(q, u0)
                trial, _ = self._projected(q, lam * dq)
                u_trial = self.system.frames.reference.u.numpy().copy()
                bar = lu.solve(-self.system.evaluate(trial, False).gradient[self.free])
                _, bar_size = self._projected(trial, bar)
                self.system.reinitialize(trial, u_trial)
                if bar_size <= (1.0 - 0.25 * lam) * norm or lam < 1e-3:
                    break
                lam *= 0.5
            if lam < 1e-3:
                break
            q = trial
        raise ValueError(f"no symmetric discrete equilibrium at κ20a = {kappa:.7g} near the previous one")

    def lowest_eigenvalue(self, kappa: float, q: NDArray) -> float:
        """λ_min of the free-DoF Hessian of the equilibrium q at κ20a = ``kappa``."""
        self._set(kappa)
        _, H = self._hessian(q)
        H = 0.5 * (H + H.T)
        return float(np.min(eigsh(H, k=3, sigma=0.0, which="LM", return_eigenvectors=False)))

    def energy(self, kappa: float, q: NDArray) -> float:
        """ε (bend + twist) at q, κ20a = ``kappa``."""
        self._set(kappa)
        terms = self.system.energy_terms(q)
        return terms.get("bend", 0.0) + terms.get("twist", 0.0)


def _edge0_along_x(model, q: NDArray, d1: NDArray) -> tuple[NDArray, NDArray]:
    """The state rigidly rotated so that its first edge runs along +x (where the rigid-mode pins of
    ``dersim.model.rigid_pin_dofs`` assume it)."""
    x = model.positions(q)
    t = x[1] - x[0]
    t = t / np.linalg.norm(t)
    axis = np.cross(t, [1.0, 0.0, 0.0])
    s, c = float(np.linalg.norm(axis)), float(t[0])
    if s < 1e-12:
        R = np.eye(3) if c > 0.0 else np.diag([-1.0, -1.0, 1.0])
    else:
        k = axis / s
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        R = np.eye(3) + s * K + (1.0 - c) * (K @ K)
    q = q.copy()
    model.positions(q)[:] = (x - x[0]) @ R.T
    return q, np.asarray(d1) @ R.T


def locate_discrete_loss(branch: DiscreteBranch, kappa0: float, to: float, step: float = 0.02,
                         rtol: float = 1e-6, say=None) -> DiscreteLoss:
    """Continue the discrete equilibrium from (κ20a = ``kappa0``, the branch's q) towards ``to`` in
    steps of ``step`` to its first loss of stability: a **fold** where the equilibrium ceases to exist
    (Newton from the last one fails however short the step, down to ``rtol`` relative; λ_min → 0
    there), or a **crossing** where λ_min changes sign on a continuing branch
    (refined by the Illinois method). ValueError when the start is unstable or neither happens up to
    ``to``."""
    return locate_discrete_specials(branch, kappa0, to, step, rtol, say, past_crossing=False)[0]


def locate_discrete_specials(branch: DiscreteBranch, kappa0: float, to: float, step: float = 0.02,
                             rtol: float = 1e-6, say=None, past_crossing: bool = True) -> list[DiscreteLoss]:
    """The discrete branch's special points from (``kappa0``, the branch's q) towards ``to``: its first
    loss of stability (as :func:`locate_discrete_loss`) and, when that is a crossing and
    ``past_crossing``, the fold the same (now unstable) branch comes to after it (continued from the
    crossing's far side; a symmetric start stays symmetric to round-off, so past a symmetry-breaking
    branch point this is the symmetric branch's fold). A crossing with no fold before ``to`` comes
    alone. ValueError when the start is unstable or no loss of stability happens up to ``to``."""
    say = say or (lambda msg: None)
    t0 = time.perf_counter()
    evaluations: list[tuple[float, float]] = []
    n = branch.model.n_vertices
    direction = math.copysign(1.0, to - kappa0)

    def measure(kappa: float, state: tuple[NDArray, NDArray]) -> tuple[float, float, tuple[NDArray, NDArray]]:
        state = branch.solve(kappa, *state)
        lam = branch.lowest_eigenvalue(kappa, state[0])
        evaluations.append((kappa, lam))
        return kappa, lam, state

    def done(kind: str, k_loss: float, a, b_kappa: float) -> DiscreteLoss:
        return DiscreteLoss(vertices=n, kind=kind, kappa20a=float(k_loss), bracket=(a[0], b_kappa),
                            energy=branch.energy(a[0], a[2][0]), evaluations=list(evaluations),
                            wall_seconds=time.perf_counter() - t0, symmetry_order=branch.order)

    def march(a, watch_crossing: bool):
        """From point a in steps towards ``to``: ("fold", loss) or ("crossing", a, b) with λ_min(a) > 0 ≥
        λ_min(b); None when ``to`` is reached first."""
        h = step
        while True:
            k = a[0] + direction * h
            if (k - to) * direction > 0.0:
                return None
            try:
                b = measure(k, a[2])
            except ValueError:  # too far for Newton from the last equilibrium, or past a fold: shorter
                h *= 0.5
                if h < rtol * abs(k):
                    say(f"{n} vertices: no equilibrium beyond κ20a = {a[0]:.7g} (λ_min = {a[1]:.3g}): a fold")
                    return ("fold", done("fold", a[0] + direction * h, a, a[0] + direction * 2.0 * h))
                continue
            if watch_crossing and b[1] <= 0.0:
                return ("crossing", a, b)
            a, h = b, min(step, 2.0 * h)

    a = measure(kappa0, (branch.q, branch.u))
    # the start's own rotation is kept all along (a symmetric ramp keeps it): past a branch point that
    # breaks it, plain Newton drifts off the unstable symmetric branch, which then seems to end early
    branch.order = branch.symmetry_of(*a[2])
    if branch.order > 1:
        say(f"{n} vertices: the start has the rotation of order {branch.order}; it is imposed on every iterate")
    if a[1] <= 0.0:
        raise ValueError(f"the discrete state at {n} vertices is unstable at κ20a = {kappa0:.6g} "
                         f"(λ_min = {a[1]:.3g})")
    found = march(a, True)
    if found is None:
        raise ValueError(f"λ_min stays positive at {n} vertices from κ20a = {kappa0:.6g} to {to:.6g}: "
                         "no discrete loss of stability")
    if found[0] == "fold":
        return [found[1]]
    a, b = found[1], found[2]
    say(f"{n} vertices: λ_min changes sign between κ20a = {a[0]:.6g} and {b[0]:.6g}")
    far_side = b
    fa, fb, side = a[1], b[1], 0
    while abs(b[0] - a[0]) > rtol * abs(b[0]):  # (the bracket is reported, however far it got)
        # Illinois: regula falsi that halves the weight of an end kept twice in a row
        k = (fa * b[0] - fb * a[0]) / (fa - fb)
        near, far = (a, b) if abs(k - a[0]) < abs(k - b[0]) else (b, a)
        try:
            c = measure(k, near[2])
        except ValueError:  # Newton at a nearly singular Hessian: try from the other end, else stop here
            try:
                c = measure(k, far[2])
            except ValueError:
                say(f"{n} vertices: no equilibrium found at κ20a = {k:.7g} inside the bracket; stopping there")
                break
        if c[1] > 0.0:
            a, fa = c, c[1]
            fb, side = (0.5 * fb if side == 1 else fb), 1
        else:
            b, fb = c, c[1]
            fa, side = (0.5 * fa if side == -1 else fa), -1
    crossing = done("crossing", a[0] - a[1] * (b[0] - a[0]) / (b[1] - a[1]), a, b[0])
    if not past_crossing:
        return [crossing]
    beyond = march(far_side, False)
    return [crossing] if beyond is None else [crossing, beyond[1]]


def mesh_order(kappas: list[float], ratio: float = 2.0) -> dict:
    """Observed order and Richardson extrapolation (``dersim.convergence``) of the last three values, at
    meshes refined by ``ratio``; both None when they do not converge monotonically."""
    k1, k2, k3 = kappas[-3:]
    d12, d23 = k1 - k2, k2 - k3
    if d12 == 0.0 or d23 == 0.0 or d12 / d23 <= 0.0:
        return {"order": None, "extrapolated": None, "note": "not monotone in the mesh"}
    order = observed_order(k1, k2, k3, ratio)
    if order <= 0.0:
        return {"order": order, "extrapolated": None, "note": "the differences do not shrink"}
    return {"order": order, "extrapolated": extrapolate(k2, k3, order, ratio)}
