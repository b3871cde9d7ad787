"""The Control: what a scene drives in time — the actuation κ20a(t), the [[load]] schedules' factors
and the prescribed clamp DoFs.

Nothing here is integrated; the stepper asks for the values at the time it evaluates the energy.
``drive(system, t)`` hands the energy terms their time inputs: the rest curvature of κ20a(t) to the
bending term and the loads' factors to the load effect (a scene without loads sets the rest curvature
only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dersim.model import Model, position_dofs, theta_dof
from dersim.system import RodSystem
from scenarios.schedule import evaluate
from scenarios.spec import Scene


@dataclass
class Control:
    """Time-dependent inputs of one run.

    ``fixed_values0`` (F,) are the initial values of the prescribed DoFs ``model.fixed_dofs``; clamps,
    pins and sliders move what they hold by their shortening (along the rod's initial axis, towards the
    other end) and translation (along their translation axis) schedules; a clamp's rotation schedule
    turns it about the initial axis (added to the clamped edge's twist angle) or, with a rotation
    axis, rigidly about that axis through the end vertex.
    """

    model: Model
    fixed_values0: NDArray[np.float64]
    axis: NDArray[np.float64]

    @classmethod
    def from_initial(cls, model: Model, q0: NDArray[np.float64]) -> "Control":
        x = model.positions(q0)
        chord = x[-1] - x[0]
        norm = float(np.linalg.norm(chord))
        axis = chord / norm if norm > 0.0 and not model.closed else np.array([1.0, 0.0, 0.0])
        return cls(model=model, fixed_values0=q0[model.fixed_dofs].copy(), axis=axis)

    @property
    def scene(self) -> Scene:
        return self.model.scene

    def kappa20a(self, t: float) -> NDArray[np.float64]:
        """κ20a of each actuated segment at time t (radians of added turning per segment)."""
        return np.array([evaluate(seg.kappa20a, t) for seg in self.scene.actuation], dtype=np.float64)

    def rest_kappa(self, t: float) -> NDArray[np.float64]:
        """The discrete rest curvature (S, 2) at time t."""
        return self.model.rest.discrete(self.kappa20a(t))

    def load_factors(self, t: float) -> NDArray[np.float64]:
        """The factor of each [[load]] (force and moment) at time t, (L,)."""
        return np.array([evaluate(load.schedule, t) for load in self.scene.loads], dtype=np.float64)

    @property
    def time_dependent_energy(self) -> bool:
        """Whether the energy at a fixed configuration changes with time (an actuation, or a load whose
        schedule is not constant): what the driven work of a step is booked for."""
        return bool(self.scene.actuation) or any(len(set(load.schedule.values)) > 1
                                                 for load in self.scene.loads)

    def drive(self, system: RodSystem, t: float) -> None:
        """Set the system's time inputs for time t: the rest curvature and the loads' factors."""
        system.set_rest_kappa(self.rest_kappa(t))
        if self.scene.loads:
            system.set_load_factors(self.load_factors(t))

    def fixed_values(self, t: float) -> NDArray[np.float64]:
        """Prescribed values of ``model.fixed_dofs`` at time t."""
        values = self.fixed_values0.copy()
        model = self.model
        index = {int(d): k for k, d in enumerate(model.fixed_dofs)}
        n, n_e = model.n_vertices, model.n_edges
        for clamp in self.scene.boundary.clamps:
            if clamp.end == "start":
                vertices, edge, direction = (0, 1), 0, 1.0
            elif clamp.end == "vertex":  # a pin or slider anywhere: translation only
                vertices, edge, direction = (clamp.vertex,), -1, 0.0
            else:
                vertices, edge, direction = (n - 1, n - 2), n_e - 1, -1.0
            shift = direction * evaluate(clamp.shortening, t) * self.axis
            shift = shift + evaluate(clamp.translation, t) * np.asarray(clamp.translation_axis)
            for v in vertices if clamp.kind == "clamp" else vertices[:1]:  # a pin or slider: the end
                for k, dof in enumerate(position_dofs(v)):
                    if dof in index:  # a slider's free components are not prescribed
                        values[index[dof]] += shift[k]
            if clamp.kind == "clamp" and clamp.rotation_axis is None:
                values[index[theta_dof(edge)]] += evaluate(clamp.rotation, t)
            elif clamp.kind == "clamp":
                self._turn(values, index, vertices, edge, direction, evaluate(clamp.rotation, t),
                           np.asarray(clamp.rotation_axis))
        return values

    def _turn(self, values: NDArray[np.float64], index: dict[int, int], vertices: tuple[int, int],
              edge: int, direction: float, angle: float, axis: NDArray[np.float64]) -> None:
        """Turn a clamp's end edge rigidly by ``angle`` about the unit ``axis`` through its end vertex:
        the inner vertex moves by R(angle) about it, and the edge's twist angle grows by
        (axis·t₀)·angle, the turn of the material frame about the tangent that a rigid rotation about a
        fixed axis makes when the reference frame is parallel-transported along the tangent's path
        (to O(Δangle²) over the steps that take it there)."""
        end, inner = (position_dofs(v) for v in vertices)
        x_end = np.array([self.fixed_values0[index[d]] for d in end])
        arm = np.array([self.fixed_values0[index[d]] for d in inner]) - x_end
        c, s = np.cos(angle), np.sin(angle)
        turned = c * arm + s * np.cross(axis, arm) + (1.0 - c) * np.dot(axis, arm) * axis
        for k, d in enumerate(inner):
            values[index[d]] += turned[k] - arm[k]
        tangent = direction * arm / np.linalg.norm(arm)
        values[index[theta_dof(edge)]] += float(np.dot(axis, tangent)) * angle
