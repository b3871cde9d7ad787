"""The rod system: frames, the active effects and their fixed-pattern assembly, and the linear solver.

``RodSystem`` is the one object the stepper talks to (``integrator.System``). It owns the Warp arrays
of the configuration, the step-start reference frames (``FrameTracker``), the effects the scene lists
(and only those: an effect that is not listed is never imported, compiled or launched), the CSR pattern
and the solver built once from that pattern.

Arrays returned by ``evaluate`` are views of the system's buffers, valid until the next ``evaluate``.
"""

from __future__ import annotations

from dataclasses import dataclass

import logging

import numpy as np
import warp as wp
from numpy.typing import NDArray

wp.config.log_level = logging.WARNING  # no banner or module-load lines: the CLI prints its own results

from dersim.assembly import Assembly  # noqa: E402
from dersim.effects import RodArrays, make_effects  # noqa: E402
from dersim.frames import FrameTracker  # noqa: E402
from dersim.linsolve import make_solver  # noqa: E402
from dersim.model import Model  # noqa: E402
from dersim.stiffness_profile import moment_law  # noqa: E402

#: Scene effects that are energy terms (damping enters the stepper, not the energy).
ENERGY_EFFECTS = ("stretch", "bend", "twist", "gravity", "contact", "plane", "load")
#: The effects that need the contact constants and the contact solve (docs/contact.md).
CONTACT_EFFECTS = ("contact", "plane")


def rod_arrays(model: Model, q0: NDArray[np.float64] | None = None,
               d1: NDArray[np.float64] | None = None) -> RodArrays:
    """The effects' view of a Model; the loads' moments are anchored to the material frames of the
    initial state (q0, d1: see ``RodSystem``), which a scene with [[load]] moments needs."""
    eff = model.scene.effects
    return RodArrays(
        n_vertices=model.n_vertices, closed=model.closed,
        edge_vertices=model.edge_vertices.astype(np.int32),
        stencil_vertices=model.stencil_vertices.astype(np.int32),
        stencil_edges=model.stencil_edges.astype(np.int32),
        rest_length=model.rest_length, voronoi_length=model.voronoi_length,
        stretch_stiffness=model.stretch_stiffness, bend_stiffness=model.bend_stiffness,
        twist_stiffness=model.twist_stiffness, rest_twist=np.zeros(model.n_stencils),
        vertex_mass=model.vertex_mass,
        gravity=np.asarray(eff.gravity, dtype=np.float64) if "gravity" in eff else None,
        contact=contact_parameters(model) if any(n in eff for n in CONTACT_EFFECTS) else None,
        loads=load_arrays(model, q0, d1) if model.scene.loads else None,
        bend_law=moment_law(model.scene.bending))


def load_arrays(model: Model, q0: NDArray[np.float64] | None, d1: NDArray[np.float64] | None):
    """The [[load]] entries as the load effect reads them (imported only for a scene with loads)."""
    from dersim.effects.load import LoadArrays

    return LoadArrays.build(model.scene.loads, model.n_vertices, model.closed, model.edge_vertices, q0, d1)


def contact_parameters(model: Model):
    """The contact effects' constants from the scene: t = section.thickness, d̂ = the activation
    ratio × t, pairs closer than 2(t + d̂) along the rod excluded."""
    from dersim.effects.contact_params import ContactParameters

    eff, t = model.scene.effects, model.scene.section.thickness
    d_hat = eff.contact_activation * t
    return ContactParameters(thickness=t, activation=d_hat, stiffness=eff.contact_stiffness,
                             exclusion=2.0 * (t + d_hat), plane_normal=tuple(eff.plane_normal),
                             plane_offset=eff.plane_offset)


@dataclass
class SystemEvaluation:
    """ε summed over the active terms, its gradient (n_dof,) and Hessian CSR data (nnz,)."""

    energy: float
    gradient: NDArray[np.float64]
    hessian_data: NDArray[np.float64]


class RodSystem:
    """Energy, gradient and Hessian of a Model's active effects on a fixed CSR pattern.

    ``q0`` (n_dof,) and ``d1`` (E, 3) give the initial configuration and the director field from
    which the edges' twist angles are measured.
    """

    def __init__(self, model: Model, q0: NDArray[np.float64], d1: NDArray[np.float64],
                 solver: str = "auto", capture: bool = True) -> None:
        self.model = model
        self.rod = rod_arrays(model, q0, d1)
        names = [n for n in model.effects if n in ENERGY_EFFECTS]
        self.effects = make_effects(names, self.rod)
        self._loads = next((e for e in self.effects if e.name == "load"), None)
        self.assembly = Assembly(model.n_dof, self.effects)
        self.buffers = self.assembly.new_buffers()
        self.frames = FrameTracker(self.rod)
        self._q = wp.zeros(model.n_dof, dtype=wp.float64)
        self._q_host = self._q.numpy()
        self.reinitialize(q0, d1)
        self._rest_kappa = wp.zeros(model.n_stencils, dtype=wp.vec2d)
        self._rest_host = self._rest_kappa.numpy().reshape(model.n_stencils, 2) if model.n_stencils \
            else np.zeros((0, 2))
        self.n_dof = model.n_dof
        self.indptr = self.assembly.indptr
        self.indices = self.assembly.indices
        self.diagonal_index = self.assembly.diagonal.astype(np.int64)
        self._solver = make_solver(self.indptr, self.indices, self.n_dof, model.n_vertices,
                                   model.closed, solver)
        self._energy = self.buffers.energy.numpy()
        self._grad = self.buffers.grad.numpy()
        self._hess = self.buffers.hess.numpy()
        launchers = self.assembly.launchers()
        self._captured = [x for x in launchers if x.capturable]
        self._launched = [x for x in launchers if not x.capturable]
        self._capture = bool(capture) and self.frames.device.is_cpu
        self._graphs: dict[tuple, tuple] = {}
        self.contact = None
        if self.rod.contact is not None:
            from dersim.contact_solve import ContactCoupling

            self.contact = ContactCoupling(self.effects, self.n_dof, self.indptr, self.indices,
                                           self.diagonal_index)
            self.contact.check_open(self.evaluate, q0)

    # -- the System protocol -----------------------------------------------------------------------
    def set_rest_kappa(self, rest_kappa: NDArray[np.float64]) -> None:
        """Set the discrete rest curvature (S, 2) used by the bending term."""
        self._rest_host[:] = rest_kappa

    def set_load_factors(self, factors: NDArray[np.float64]) -> None:
        """Set the [[load]] schedules' factors (L,) at the time of the next evaluations (the load effect's
        time input, as the rest curvature is the bending term's)."""
        if self._loads is not None:
            self._loads.set_factors(factors)

    def evaluate(self, q: NDArray[np.float64], hessian: bool) -> SystemEvaluation:
        """Energy, gradient and (when ``hessian``) Hessian at q, frames transported from the step start."""
        self._q_host[:] = q
        self.assembly.zero(self.buffers)
        if self._capture:
            wp.capture_launch(self._graph(hessian))
            geometry = self.frames.geometry
        else:
            geometry = self._frames_and_captured(hessian)
        for launcher in self._launched:
            launcher.accumulate(geometry, self._rest_kappa, self.buffers, hessian)
        return SystemEvaluation(float(self._energy.sum()), self._grad, self._hess)

    def _frames_and_captured(self, hessian: bool | None):
        """The frames' update and the capturable launchers' kernels, with or without the Hessian, or
        (``hessian`` None) the frames only: what a recorded graph replays."""
        geometry = self.frames.update(self._q)
        if hessian is not None:
            for launcher in self._captured:
                launcher.accumulate(geometry, self._rest_kappa, self.buffers, hessian)
        return geometry

    def _graph(self, hessian: bool | None):
        """The recorded launch sequence of :meth:`_frames_and_captured` (Warp's CPU graph capture: one
        call replays every kernel without Python's per-launch argument packing). A graph holds the
        arrays' addresses, so it is keyed by the step-start frames' arrays, which a caller may replace;
        every other array it reads lives as long as this system."""
        ref = self.frames.reference
        key = (None if hessian is None else bool(hessian), self.frames.exact, id(ref.tangent), id(ref.u),
               id(ref.twist))
        hit = self._graphs.get(key)
        if hit is None:
            self._frames_and_captured(hessian)  # modules loaded and launches recorded before the capture
            with wp.ScopedCapture(device=self.frames.device) as capture:
                self._frames_and_captured(hessian)
            hit = self._graphs[key] = (capture.graph, ref.tangent, ref.u, ref.twist)  # ids kept unique
            self.assembly.zero(self.buffers)
        return hit[0]

    def solve_pd(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """Positive-definite solve on the fixed pattern (None when the matrix is not PD), plus the
        active contact pairs' Hessian blocks of the last evaluation when contact is simulated.
        ``diagonal`` (n_dof,), when given, is added to the matrix's diagonal; ``data`` is not changed."""
        if self.contact is not None:
            return self.contact.solve_pd(self._solver, data, rhs, diagonal)
        return self._solver.solve_pd(data, rhs, diagonal)

    def step_bound(self, q: NDArray[np.float64], dq: NDArray[np.float64]) -> float:
        """The largest fraction ≤ 1 of the step dq from q that keeps every contact gap open
        (continuous collision detection; 1 without contact)."""
        return 1.0 if self.contact is None else self.contact.step_bound(q, dq)

    def commit(self, q: NDArray[np.float64]) -> None:
        """Transport the frames to the accepted configuration q and make them the new step start."""
        self._q_host[:] = q
        if self._capture:
            wp.capture_launch(self._graph(None))
        else:
            self._frames_and_captured(None)
        self.frames.commit()

    def reinitialize(self, q: NDArray[np.float64], d1: NDArray[np.float64]) -> None:
        """Fresh reference frames at q from the director field d1 (E, 3)."""
        self._q_host[:] = q
        self.frames.initialize(self._q, d1)

    # -- diagnostics -------------------------------------------------------------------------------
    def energy_terms(self, q: NDArray[np.float64]) -> dict[str, float]:
        """Energy of each active term at q (no Hessian)."""
        self.evaluate(q, False)
        return self.assembly.energies(self.buffers)

    def material_frames(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Material directors d1, d2 (E, 3) at q."""
        self._q_host[:] = q
        g = self.frames.update(self._q)
        return g.d1.numpy().copy(), g.d2.numpy().copy()

    def restart_arrays(self) -> dict[str, NDArray[np.float64]]:
        """What a lossless restart needs beyond q and v: the step-start reference frames."""
        ref = self.frames.reference
        return {"ref_tangent": ref.tangent.numpy().copy(), "ref_u": ref.u.numpy().copy(),
                "ref_twist": ref.twist.numpy().copy()}
