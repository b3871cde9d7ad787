"""Initial states: circle, straight rod, a cached static equilibrium, or a saved state.

Twist: an open rod's ``initial.twist`` goes into the twist angles θ_j (linear in arclength). A closed
rod's ``initial.twist_turns`` = n goes into the director field instead: d1 is turned by 2πn·s/l about
the tangent, so every stencil's reference twist, the seam between the last and the first edge included,
is the same 2πn/N-sized angle and the N of them sum to 2πn. A ramp in θ cannot do this: θ_0 and θ_{N−1}
are neighbours, so the seam would take the opposite twist and the total would be zero. Carried by the
directors, the turns survive any re-initialisation of the reference frames from them.

Every initial state gives q (positions and twist angles), v, and a director field ``d1`` per edge that
seeds the reference frames (θ is measured from it). The paper's clamp frame is used throughout: at s = 0
the tangent d3 is +x, the surface normal d1 is +z and the width direction d2 = d3 × d1 is −y; a circle
curves towards +y in the xy-plane.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from dersim.equilibrium import relax_state
from dersim.errors import InitialStateError
from dersim.model import Model
from scenarios.spec import Scene


@dataclass
class InitialState:
    """q, v: (n_dof,); d1: (E, 3) unit directors ⟂ each edge from which θ is measured."""

    q: NDArray[np.float64]
    v: NDArray[np.float64]
    d1: NDArray[np.float64]


def circle_positions(s: NDArray[np.float64], length: float) -> NDArray[np.float64]:
    """Vertices on the circle of circumference l: x = R sin(2πs/l), y = R(1 − cos(2πs/l)), z = 0."""
    radius = length / (2.0 * np.pi)
    phi = 2.0 * np.pi * s / length
    return np.stack([radius * np.sin(phi), radius * (1.0 - np.cos(phi)), np.zeros_like(s)], axis=1)


def straight_positions(s: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([s, np.zeros_like(s), np.zeros_like(s)], axis=1)


def edge_tangents(model: Model, x: NDArray[np.float64]) -> NDArray[np.float64]:
    e = x[model.edge_vertices[:, 1]] - x[model.edge_vertices[:, 0]]
    return e / np.linalg.norm(e, axis=1, keepdims=True)


def orthonormalize(d1: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Project directors onto the planes normal to the tangents and normalise."""
    d = d1 - np.sum(d1 * t, axis=1, keepdims=True) * t
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def rotate_about(d: NDArray[np.float64], t: NDArray[np.float64], angle: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """Each director d_j ⟂ t_j turned by angle_j (radians, right-handed about t_j): cos·d + sin·(t × d)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return c * d + s * np.cross(t, d)


def build_initial_state(model: Model, scene: Scene) -> InitialState:
    """The scene's [initial] state on the model's mesh, with perturbation and initial twist applied."""
    init = scene.initial
    n_e = model.n_edges
    q = np.zeros(model.n_dof)
    if init.shape == "circle":
        x = circle_positions(model.s, scene.rod.length)
        d1 = np.tile([0.0, 0.0, 1.0], (n_e, 1))
    elif init.shape == "straight":
        x = straight_positions(model.s)
        d1 = np.tile([0.0, 0.0, 1.0], (n_e, 1))
    elif init.shape == "static":
        x, d1 = _static_state(model, scene)
    elif init.shape == "file":
        return _file_state(model, scene)
    else:
        raise InitialStateError(f"initial.shape = {init.shape!r} is not one of circle, straight, static, file")
    if init.perturbation > 0.0 and not (init.shape == "static" and init.relax):
        x = x + _smooth_perturbation(model, scene, init.perturbation, init.seed)
    model.positions(q)[:] = x
    t = edge_tangents(model, x)
    d1 = orthonormalize(d1, t)
    s_mid = model.s[model.edge_vertices[:, 0]] + 0.5 * model.rest_length
    if init.twist != 0.0:
        model.thetas(q)[:] = init.twist * s_mid / scene.rod.length
    if init.twist_turns != 0:
        d1 = rotate_about(d1, t, 2.0 * np.pi * init.twist_turns * s_mid / scene.rod.length)
    if init.shape == "static" and init.relax:
        q, d1 = relax_state(model, q, d1)
        if init.perturbation > 0.0:
            model.positions(q)[:] += _smooth_perturbation(model, scene, init.perturbation, init.seed)
    return InitialState(q=q, v=np.zeros(model.n_dof), d1=d1)


def _smooth_perturbation(model: Model, scene: Scene, amplitude: float, seed: int) -> NDArray[np.float64]:
    """A seeded sum of the four lowest Fourier modes in each direction, max displacement = amplitude;
    zero at clamped ends (the window s(l − s) for open rods)."""
    rng = np.random.default_rng(seed)
    phase = 2.0 * np.pi * model.s / scene.rod.length
    disp = np.zeros((model.n_vertices, 3))
    for k in range(1, 5):
        coeff = rng.normal(size=(2, 3)) / k
        disp += np.outer(np.cos(k * phase), coeff[0]) + np.outer(np.sin(k * phase), coeff[1])
    if not scene.rod.closed:
        window = model.s * (scene.rod.length - model.s)
        disp *= (window / window.max())[:, None]
    return amplitude * disp / np.max(np.abs(disp))


StaticShape = Callable[[Model, Scene], tuple[NDArray[np.float64], NDArray[np.float64]]]
"""(model, scene) → (positions (N, 3) at the vertices, d1 (E, 3) at the edge midpoints) of the scene's
named static state; raises ValueError when the state cannot be had."""

_static_shape: StaticShape | None = None


def register_static_shape(provider: StaticShape) -> None:
    """Install the source of ``[initial] shape = "static"`` states. The engine does not compute
    continuum equilibria itself; the layer above both engines (``studies.starts``, imported by the
    command line, the studies and the tests) registers the statics' cached states here."""
    global _static_shape
    _static_shape = provider


def _static_state(model: Model, scene: Scene) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    if _static_shape is None:
        raise InitialStateError(f"initial.shape = 'static' (state {scene.initial.state!r}) needs the continuum "
                                "statics: import studies.starts to register them (the dersim command does)")
    try:
        return _static_shape(model, scene)
    except ValueError as exc:
        raise InitialStateError(str(exc)) from None


def _file_state(model: Model, scene: Scene) -> InitialState:
    path = Path(scene.source_dir or ".") / scene.initial.path
    try:
        with np.load(path, allow_pickle=False) as data:
            q = np.asarray(data["q"], dtype=np.float64)
            v = np.asarray(data["v"], dtype=np.float64) if "v" in data else np.zeros_like(q)
            d1 = np.asarray(data["d1"], dtype=np.float64)
    except (OSError, KeyError, ValueError) as exc:
        raise InitialStateError(f"initial.path = {str(path)!r} is not a readable saved state with arrays "
                                f"q, d1 (and optionally v): {exc}") from None
    if q.shape != (model.n_dof,) or d1.shape != (model.n_edges, 3):
        raise InitialStateError(f"initial.path = {str(path)!r} holds q of shape {q.shape} and d1 of shape "
                                f"{d1.shape}; this scene needs ({model.n_dof},) and ({model.n_edges}, 3)")
    return InitialState(q=q, v=v, d1=d1)
