"""dersim as a library: scenes built in code or read from TOML, a simulation advanced to given times,
its state read and set as arrays (docs/api.md).

Everything here speaks the scene's own units: the nondimensional ones of docs/design.md §3 (GJ = 1,
mass per unit length 1) unless the scene gives its section in SI (``scenarios.units``), in which case
lengths are metres, times seconds, velocities m/s and energies joules.

Frames: d1 is the surface normal (the thickness direction of a strip), d2 = d3 × d1 the width direction,
d3 the edge tangent; twist and spin are right-handed about d3.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dersim.simulation import RunStats
from dersim.simulation import Simulation as _Engine
from scenarios.build import scene_from_dict
from scenarios.loader import load_scene
from scenarios.spec import Scene
from scenarios.units import UnitsSpec

__all__ = ["Simulation", "State", "load_scene", "make_scene"]


def make_scene(**tables: Any) -> Scene:
    """A Scene from tables given in code, with the scene file's structure, validation and errors.

    Each keyword is a table of the scene format (docs/scenes.md): ``rod={"closed": False}``,
    ``section={...}``, ``actuation=[{...}, ...]``, ``boundary={"clamp": [{"end": "start"}]}``, ...;
    ``scene={"name": ..., "description": ...}`` names it (default ``"unnamed"``). Tuples and numpy
    arrays stand for lists and numpy scalars for numbers. Raises ``scenarios.SceneError`` with the
    message a TOML file with the same content would give.
    """
    return scene_from_dict({name: _plain(value) for name, value in tables.items()})


def _plain(value: Any) -> Any:
    """``value`` with the TOML parser's types only: tuples and arrays as lists, numpy scalars as Python."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class State:
    """The rod at time ``t``, in the scene's units.

    positions: (N, 3) vertices; velocities: (N, 3); d1, d2: (E, 3) unit material directors per edge
    (d1 the surface normal, d2 the width direction); tangents: (E, 3) unit edge tangents d3;
    spin: (E,) rate of turn of each edge's material frame about its tangent (radians per time).
    """

    t: float
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    d1: NDArray[np.float64]
    d2: NDArray[np.float64]
    tangents: NDArray[np.float64]
    spin: NDArray[np.float64]


class Simulation:
    """One scene's discrete rod, started from its ``[initial]`` state at t = 0.

    ``scene``: a Scene (``make_scene``, ``load_scene``) or a library name or scene-file path, with
    ``overrides`` (``"table.key=value"`` strings, as on the command line) applied to a name or path.
    A scene with ``initial.shape = "static"`` needs the statics registered (``import studies.starts``).
    """

    def __init__(self, scene: Scene | str | os.PathLike[str], overrides: Iterable[str] = ()) -> None:
        if not isinstance(scene, Scene):
            scene = load_scene(scene, overrides)
        elif tuple(overrides):
            raise ValueError("Simulation: overrides apply to a scene name or path; give a Scene "
                             "without them (build it with the values you want)")
        self._units: UnitsSpec = scene.units
        self._engine = _Engine(scene)

    @property
    def scene(self) -> Scene:
        """The validated scene (its numbers as the engine uses them, nondimensional)."""
        return self._engine.scene

    @property
    def t(self) -> float:
        """The current time (scene units)."""
        return self._engine.t * self._units.time

    @property
    def stats(self) -> RunStats:
        """Steps taken and rejected, Newton iterations, wall seconds of the last advance."""
        return self._engine.stats

    def advance_to(self, t: float) -> State:
        """Integrate to time ``t`` (scene units, at least the current time) with the scene's
        integrator and step control, the last step landing on ``t``; return the state there.
        Raises ``dersim.simulation.SimulationError`` when no step down to ``time.dt_min`` succeeds."""
        target = _finite("advance_to: t", t) / self._units.time
        now = self._engine.t
        if target < now * (1.0 - 1e-12) - 1e-300:
            raise ValueError(f"advance_to: t = {t!r} is before the current time {self.t!r}; time only "
                             "runs forward (set_state replaces the state at the current time)")
        if target > now * (1.0 + 1e-12):
            self._engine.run(until=target)
            self._engine.t = target  # run() stops within 1e-12 relative of it
        return self.state()

    def frames(self, times: Iterable[float]) -> Iterator[State]:
        """The state at each of ``times`` (non-decreasing, from the current time on), advancing to each."""
        previous = -math.inf
        for k, t in enumerate(times):
            t = _finite(f"frames: times[{k}]", t)
            if t < previous:
                raise ValueError(f"frames: times[{k}] = {t!r} is before times[{k - 1}] = {previous!r}; "
                                 "times must be non-decreasing")
            previous = t
            yield self.advance_to(t)

    def state(self) -> State:
        """Positions, velocities, directors and spins now (copies, scene units)."""
        eng, u = self._engine, self._units
        model = eng.model
        d1, d2 = eng.material_frames()
        return State(t=self.t, positions=model.positions(eng.q).copy() * u.length,
                     velocities=model.positions(eng.v).copy() * u.velocity,
                     d1=d1, d2=d2, tangents=np.cross(d1, d2), spin=model.thetas(eng.v).copy() / u.time)

    def set_state(self, positions: ArrayLike, directors: ArrayLike | None = None,
                  twist: ArrayLike | None = None, velocities: ArrayLike | None = None,
                  spin: ArrayLike | None = None) -> None:
        """Replace the state at the current time (scene units).

        positions: (N, 3). directors: (E, 3) the material d1 of each edge (made ⟂ its tangent); by
        default the current d1, parallel-transported from each edge's old tangent to its new one.
        twist: (E,) radians by which each edge's frame is then turned about its tangent (default 0).
        velocities: (N, 3) and spin: (E,), default 0. Clamps and pins are re-anchored where the new
        positions put them (their schedules then move them from there).
        """
        eng, u = self._engine, self._units
        model = eng.model
        n, e = model.n_vertices, model.n_edges
        x = _array("set_state: positions", positions, (n, 3)) / u.length
        q = np.zeros(model.n_dof)
        model.positions(q)[:] = x
        tangents = _unit_rows(x[model.edge_vertices[:, 1]] - x[model.edge_vertices[:, 0]],
                              "set_state: positions", "two neighbouring vertices coincide")
        if directors is None:
            d1_now, d2_now = eng.material_frames()
            d1 = _transport(d1_now, np.cross(d1_now, d2_now), tangents)
        else:
            d1 = _array("set_state: directors", directors, (e, 3))
            d1 = d1 - np.sum(d1 * tangents, axis=1, keepdims=True) * tangents
            d1 = _unit_rows(d1, "set_state: directors", "a director is parallel to its edge")
        if twist is not None:
            model.thetas(q)[:] = _array("set_state: twist", twist, (e,))
        v = np.zeros(model.n_dof)
        if velocities is not None:
            model.positions(v)[:] = _array("set_state: velocities", velocities, (n, 3)) / u.velocity
        if spin is not None:
            model.thetas(v)[:] = _array("set_state: spin", spin, (e,)) * u.time
        eng.reset_state(q, v, d1)

    def energies(self) -> dict[str, float]:
        """Energy per active term now (scene units): stretch, bend, twist, gravity as enabled;
        ``elastic`` = bend + twist (the paper's ε) and ``kinetic``."""
        return {k: v * self._units.energy for k, v in self._engine.energies().items()}


def _finite(what: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
            or not math.isfinite(float(value)):
        raise ValueError(f"{what} = {value!r}: must be a finite number")
    return float(value)


def _array(what: str, value: ArrayLike, shape: tuple[int, ...]) -> NDArray[np.float64]:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: must be an array of numbers of shape {shape}") from None
    if a.shape != shape:
        raise ValueError(f"{what} has shape {a.shape}: this rod needs {shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: entry {np.argwhere(~np.isfinite(a))[0].tolist()} is not finite")
    return a


def _unit_rows(a: NDArray[np.float64], what: str, why: str) -> NDArray[np.float64]:
    norm = np.linalg.norm(a, axis=1, keepdims=True)
    small = norm[:, 0] <= 1e-12 * max(1.0, float(norm.max(initial=0.0)))
    if np.any(small):
        raise ValueError(f"{what}: {why} (edge {int(np.argmax(small))})")
    return a / norm


def _transport(d: NDArray[np.float64], t0: NDArray[np.float64], t1: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """Each d_j ⟂ t0_j parallel-transported onto t1_j (the rotation about t0 × t1); where t1 ≈ −t0 the
    axis is undetermined and d_j is only projected."""
    b = np.cross(t0, t1)
    c = np.sum(t0 * t1, axis=1, keepdims=True)
    safe = c[:, 0] > -1.0 + 1e-9
    out = d - np.sum(d * t1, axis=1, keepdims=True) * t1
    cs = c[safe]
    out[safe] = (cs * d[safe] + np.cross(b[safe], d[safe])
                 + np.sum(b[safe] * d[safe], axis=1, keepdims=True) * b[safe] / (1.0 + cs))
    return _unit_rows(out, "set_state: positions", "an edge reversed its direction with no directors "
                      "given")
