"""Continuation in any real-valued scene key: the continuum problem rebuilt from the scene file at each
value of the key.

``dersim statics SCENE --param rest.crease[0].angle_deg --to 100`` continues the scene's equilibria in
that key, in the key's own units (here degrees): at each value v the scene is loaded again with the
overrides and ``KEY=v`` (so v gets the scene file's checks and its range), and the problem's inputs (l,
a, b, every crease's angle, centre, C and plateau, O_c, each actuated segment and κ20a at t = 0) are
taken from that scene. ``KeyedRod`` is the closed rod whose parameter vector gains the key's value as a
fourth entry; O_c, γ and κ20a in p are then held at the start's values and not read. A key that changes
none of those inputs (``rod.vertices``, ``time.dt``), or changes the rod length (which fixes the
collocation mesh), or is not a real number, is refused with one line naming it.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from scenarios.errors import SceneError
from scenarios.library import library_path
from scenarios.loader import apply_overrides, load_scene
from scenarios.schema import SUBTABLES, TABLES, TOP_ARRAYS
from scenarios.spec import Scene
from statics.rest import rest_curvature
from statics.rod import PARAMS, ClosedRod, RodAux


KINDS = {"int": "an integer key", "bool": "a true/false key", "str": "a text key", "name": "a text key",
         "choice": "a text key", "floats": "a list of numbers (a schedule's values: continue kappa20a)",
         "choices": "a list key", "sign": "a sign (±1)", "schedule": "a schedule table"}
"""How a key that cannot be continued is described in its error."""


@dataclass(frozen=True)
class SceneKey:
    """A scene key to continue in: its name, its value in the scene, and the scene at any value."""

    key: str
    value: float
    build: Callable[[float], Scene]


def scene_key(source: str, overrides: list[str], key: str, to: float | None = None) -> SceneKey:
    """The ``SceneKey`` of ``key`` in the scene ``source`` (library name or file) with ``overrides``.

    Raises ValueError naming the key (and value) when it is not a real-valued key of the scene file,
    does not enter the continuum problem, changes the rod length, or when ``to`` is outside its range.
    """
    raw = apply_overrides(_raw(source), overrides)
    schema_key = _schema_key(key)
    if schema_key is None or schema_key.kind != "float":
        kind = "an unknown key" if schema_key is None else KINDS.get(schema_key.kind, "not a real number")
        raise ValueError(f"--param {key!r}: {kind}; continuation needs a real-valued scene key "
                         f"(such as rest.overcurvature, section.width_to_thickness, rest.crease[0].angle_deg)")
    def build(v: float) -> Scene:
        return load_scene(source, list(overrides) + [f"{key}={float(v)!r}"])

    value = _lookup(raw, key)
    try:
        if to is not None:
            build(to)
        if value is None:
            value = schema_key.default
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"--param {key!r}: the scene file leaves it to its default ({value!r}); give "
                             f"the starting value with --set {key}=VALUE")
        value = float(value)
        base = build(value)
        other = build(to if to is not None and to != value else value * (1.0 + 1e-3) + 1e-3)
    except SceneError as err:
        raise ValueError(str(err)) from None
    if not base.rod.closed:
        raise ValueError(f"--param {key!r}: scene keys are continued on closed rods only")
    if other.rod.length != base.rod.length:
        raise ValueError(f"--param {key!r}: it changes the rod length, which fixes the collocation mesh")
    if continuum_inputs(other) == continuum_inputs(base):
        raise ValueError(f"--param {key!r}: it does not enter the continuum problem (l, a, b, the rest "
                         "curvature and the actuation at t = 0 do not change with it)")
    return SceneKey(key, value, build)


def continuum_inputs(scene: Scene) -> tuple:
    """Everything of ``scene`` that the continuum problem reads, as a comparable tuple."""
    rest = rest_curvature(scene)
    return (scene.rod.length, scene.section.a, scene.section.b, rest.kappa10, rest.crease_profiles,
            rest.turnings, rest.actuation_profiles, rest.kappa20a)


def _raw(source: str) -> dict[str, Any]:
    path = source if (source.endswith(".toml") or os.sep in source or os.path.isfile(source)) \
        else library_path(source)
    if path is None:
        load_scene(source)  # the loader's own one-line error for an unknown scene
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def _segments(key: str) -> list[tuple[str, int | None]]:
    out = []
    for seg in key.split("."):
        name, _, rest = seg.partition("[")
        out.append((name, int(rest.rstrip("]")) if rest.rstrip("]").isdigit() else None))
    return out


def _schema_key(key: str):
    """The schema's ``Key`` for a dotted key (array indices ignored), or None."""
    parts = _segments(key)
    if len(parts) < 2:
        return None
    table = parts[0][0]
    if table not in TABLES or (table in TOP_ARRAYS) != (parts[0][1] is not None):
        return None
    for name, index in parts[1:-1]:
        sub = SUBTABLES.get(table, {}).get(name)
        if sub is None or index is None:
            return None
        table = sub
    return TABLES[table].get(parts[-1][0]) if parts[-1][1] is None else None


def _lookup(raw: dict[str, Any], key: str) -> Any:
    """The key's value in the parsed file, or None where the file leaves it to its default."""
    node: Any = raw
    for name, index in _segments(key):
        if not isinstance(node, dict) or name not in node:
            return None
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or index >= len(node):
                return None
            node = node[index]
    return node


class _RodAt(ClosedRod):
    """The rod of one scene on fixed collocation points, with its own rest curvature crease by crease
    (the p it is called with is not read)."""

    def __init__(self, scene: Scene, s: NDArray):
        super().__init__(scene)
        self.own_aux = self.prepare(s)
        self.own = self.scene_params()
        self.turn = np.array([math.pi - c.angle for c in scene.rest.creases])

    def kappa0(self, p: NDArray, aux: RodAux) -> tuple[float, NDArray]:
        k20 = self.turn @ self.own_aux.crease if len(self.turn) else 0.0
        return 2.0 * math.pi * self.own[0] / self.l, k20 + self.own[2] * self.own_aux.actuation


class KeyedRod(ClosedRod):
    """The closed rod (S4, S7) with p = (O_c, γ, κ20a, v): the scene at the key's value v = p[3]."""

    def __init__(self, scene: Scene, key: SceneKey, cache_size: int = 8):
        super().__init__(scene)
        self.key = key
        self.param_names = PARAMS + (key.key,)
        self._cache: OrderedDict[float, _RodAt] = OrderedDict()
        self._size = cache_size
        self._s: NDArray | None = None

    def scene_params(self) -> NDArray:
        return np.append(super().scene_params(), self.key.value)

    def prepare(self, s: NDArray) -> RodAux:
        self._s = np.asarray(s, dtype=float)
        return super().prepare(s)

    def at(self, p: NDArray) -> ClosedRod:
        v = float(p[3])
        rod = self._cache.pop(v, None)
        if rod is None:
            try:
                rod = _RodAt(self.key.build(v), self._s)
            except SceneError as err:
                raise RuntimeError(f"{self.key.key} = {v}: {err}") from None
        self._cache[v] = rod
        while len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return rod

    def kappa0(self, p, aux):
        return self.at(p).kappa0(p, aux)

    def strains(self, Y, p, aux):
        return self.at(p).strains(Y, p, aux)

    def rhs(self, s, Y, z, p, aux):
        return self.at(p).rhs(s, Y, z, p, aux)

    def rhs_jac(self, s, Y, z, p, aux):
        return self.at(p).rhs_jac(s, Y, z, p, aux)

