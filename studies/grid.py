"""A study's definition: the scene, the task, fixed overrides and the swept keys (docs/design.md §5).

Swept values are TOML values, as in ``--set``. On the command line ``--grid KEY=V1,V2,…`` splits on
the commas outside brackets and quotes (``--grid 'actuation[0].values=[0,8],[0,10]'`` has two
values). In a sweep file a key's values are a TOML array or ``{ from = A, to = B, num = N }``
(N evenly spaced values, ends included). Grids are Cartesian products in the order the keys are given;
``zip`` pairs the i-th values of every key instead (all keys must have as many values).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from scenarios.errors import SceneError
from scenarios.loader import parse_override
from statics.params import canonical_param

TASKS = ("run", "statics", "check")
MODES = ("product", "zip")


@dataclass(frozen=True)
class Axis:
    """One swept key and its values (parsed TOML values)."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Study:
    """What to sweep. ``options`` are the task's own arguments: statics ``param`` and ``to``;
    check ``rates`` (tuple of ramp rates)."""

    scene: str
    task: str = "run"
    axes: tuple[Axis, ...] = ()
    mode: str = "product"
    fixed: tuple[str, ...] = ()
    options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise SceneError("task", self.task, f"one of {list(TASKS)}")
        if self.mode not in MODES:
            raise SceneError("mode", self.mode, f"one of {list(MODES)}")
        if not self.axes:
            raise SceneError("grid", [], "at least one swept key, e.g. --grid rest.overcurvature=0.5,0.7")
        keys = [a.key for a in self.axes]
        for key in keys:
            if keys.count(key) > 1:
                raise SceneError("grid", key, "is swept twice; give each key once")
        if self.mode == "zip" and len({len(a.values) for a in self.axes}) > 1:
            raise SceneError("grid", {a.key: len(a.values) for a in self.axes},
                             "--zip needs the same number of values for every key")
        if self.task == "statics":
            if not {"param", "to"} <= set(self.options):
                raise SceneError("statics", sorted(self.options), "the statics task needs --param and --to")
            try:
                canonical_param(str(self.options["param"]))
            except ValueError as exc:
                raise SceneError("--param", self.options["param"], str(exc).split(": ", 1)[-1]) from None

    @property
    def task_options(self) -> dict[str, Any]:
        """The options the task uses, with their defaults (part of every task's content hash)."""
        if self.task == "statics":
            return {"param": str(self.options["param"]), "to": float(self.options["to"])}
        if self.task == "check":
            rates = self.options.get("rates")  # None: each scene's own check.rates (part of its hash)
            return {"rates": None if rates is None else [float(r) for r in rates]}
        return {}

    @property
    def keys(self) -> list[str]:
        return [a.key for a in self.axes]

    def points(self) -> list[dict[str, Any]]:
        """Every grid point as {key: value}, in grid order."""
        columns = [a.values for a in self.axes]
        combos = zip(*columns) if self.mode == "zip" else itertools.product(*columns)
        return [dict(zip(self.keys, combo)) for combo in combos]

    def overrides(self, point: dict[str, Any]) -> list[str]:
        """The ``--set`` strings of one grid point: the fixed ones, then the swept ones."""
        return list(self.fixed) + [f"{k}={toml_literal(v)}" for k, v in point.items()]

    def to_dict(self) -> dict[str, Any]:
        return {"scene": self.scene, "task": self.task, "mode": self.mode, "set": list(self.fixed),
                "grid": {a.key: list(a.values) for a in self.axes}, "options": dict(self.options)}


def toml_literal(value: Any) -> str:
    """A TOML value's text (the inverse of ``parse_override``'s value parsing)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return {math.inf: "inf", -math.inf: "-inf"}.get(value, "nan")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    raise SceneError("grid", value, "values are numbers, booleans, strings or lists of them")


def split_values(text: str) -> list[str]:
    """``"1,2,[3,4],\"a,b\""`` → ``["1", "2", "[3,4]", "\"a,b\""]``: commas outside brackets/quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts]


def parse_grid(text: str) -> Axis:
    """One ``--grid KEY=V1,V2,…`` argument."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or "." not in key or not raw.strip():
        raise SceneError("--grid", text, "must look like table.key=v1,v2,…, e.g. rest.overcurvature=0.5,0.7")
    values = []
    for part in split_values(raw):
        if not part:
            raise SceneError(key, raw, "an empty value in the list; separate values with single commas")
        values.append(parse_override(f"{key}={part}")[1])
    return Axis(key, tuple(values))


def load_study_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A sweep file's contents as keyword arguments of :class:`Study` (scene paths made absolute)."""
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError("--file", path, "no such sweep file") from None
    except tomllib.TOMLDecodeError as err:
        raise SceneError("--file", path, f"is not valid TOML: {err}") from None
    known = {"scene", "task", "mode", "set", "grid", "statics", "check"}
    for key in data:
        if key not in known:
            raise SceneError(key, data[key], f"unknown sweep-file key; the keys are {sorted(known)}")
    out: dict[str, Any] = {}
    if "scene" in data:
        scene = str(data["scene"])
        if scene.endswith(".toml") or os.sep in scene:
            scene = os.path.join(os.path.dirname(os.path.abspath(path)), scene)
        out["scene"] = scene
    for key in ("task", "mode"):
        if key in data:
            out[key] = data[key]
    if "set" in data:
        if not isinstance(data["set"], list) or not all(isinstance(s, str) for s in data["set"]):
            raise SceneError("set", data["set"], "a list of \"table.key=value\" strings")
        out["fixed"] = tuple(data["set"])
    out["axes"] = tuple(_file_axis(k, v) for k, v in data.get("grid", {}).items())
    options = dict(data.get("statics", {})) if out.get("task") == "statics" else {}
    if out.get("task") == "check" and "rates" in data.get("check", {}):
        options["rates"] = tuple(float(r) for r in data["check"]["rates"])
    out["options"] = options
    return out


def _file_axis(key: str, spec: Any) -> Axis:
    if isinstance(spec, list) and spec:
        return Axis(key, tuple(spec))
    if isinstance(spec, dict) and set(spec) == {"from", "to", "num"}:
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise SceneError(f"grid.{key}.num", num, "an integer ≥ 1")
        a, b = float(spec["from"]), float(spec["to"])
        return Axis(key, tuple(a + (b - a) * i / (num - 1) if num > 1 else a for i in range(num)))
    raise SceneError(f"grid.{key}", spec, "a non-empty array of values or { from = A, to = B, num = N }")


def study_from_args(scene: str | None, grids: Sequence[str], file: str | None, task: str | None,
                    zipped: bool, fixed: Sequence[str], options: dict[str, Any]) -> Study:
    """The study from the command line; options on the line override the sweep file's."""
    kwargs: dict[str, Any] = load_study_file(file) if file else {"axes": (), "options": {}}
    if scene:
        kwargs["scene"] = scene
    if "scene" not in kwargs:
        raise SceneError("scene", None, "give SCENE (a library name or a scene file) or scene = … in --file")
    kwargs["axes"] = tuple(kwargs["axes"]) + tuple(parse_grid(g) for g in grids)
    if task:
        kwargs["task"] = task
    if zipped:
        kwargs["mode"] = "zip"
    kwargs["fixed"] = tuple(kwargs.get("fixed", ())) + tuple(fixed)
    kwargs["options"] = {**kwargs["options"], **{k: v for k, v in options.items() if v is not None}}
    return Study(**kwargs)
