"""Loading scenes: TOML file or library name → overrides → validated Scene; and Scene → JSON-able dict.

Overrides are ``table.key=value`` strings (the command line's ``--set``), applied to the parsed file
before validation so they get the same checks. The value is parsed as a TOML value (``400``, ``true``,
``[0.0, 5.0]``, ``"implicit_euler"``); a bare word that is not valid TOML (the shell has eaten the
quotes) is taken as a string. Entries of arrays of tables are addressed with 0-based indices:
``actuation[0].values=[0, 8]``, ``rest.crease[1].angle_deg=100``,
``boundary.clamp[0].shortening.values=[0, 0.1]``. An override may set any documented key of an
existing table entry, or of a table the file omits; it cannot add array entries.

Scene files are data: nothing in them is evaluated.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import tomllib
from collections.abc import Iterable
from typing import Any

from scenarios.build import crease_halfwidth, scene_from_dict
from scenarios.errors import SceneError
from scenarios.library import library_path, scene_names
from scenarios.schema import FORMAT, SCHEDULE, SUBTABLES, TABLES, TOP_ARRAYS, TOP_TABLES, Key
from scenarios.spec import Scene

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")
_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
MAX_SCENE_BYTES = 1 << 20
"""A scene file is short text; anything larger is refused before parsing (1 MiB)."""


def load_scene(name_or_path: str | os.PathLike[str], overrides: Iterable[str] = ()) -> Scene:
    """A library scene by name, or a scene file by path, with ``overrides`` applied and validated."""
    text = os.fspath(name_or_path)
    if text.endswith(".toml") or os.sep in text or os.path.isfile(text):
        return load_scene_file(text, overrides)
    path = library_path(text)
    if path is None:
        raise SceneError("scene", text, f"is neither a scene file nor a library scene; the library "
                         f"has {list(scene_names())}")
    return load_scene_file(path, overrides)


def load_scene_file(path: str | os.PathLike[str], overrides: Iterable[str] = ()) -> Scene:
    """Parse, override and validate one TOML scene file (format 1)."""
    path = os.fspath(path)
    data = _parse(path)
    data = apply_overrides(data, overrides)
    stem = os.path.splitext(os.path.basename(path))[0]
    return scene_from_dict(data, name=stem, source_dir=os.path.dirname(os.path.abspath(path)),
                           source=path)


def _parse(path: str) -> dict[str, Any]:
    """The file's TOML tables; every way a path can fail to be a scene file is a SceneError."""
    if "\0" in path:
        raise SceneError("scene", path, "a file name cannot contain a NUL character")
    if os.path.isdir(path):
        raise SceneError("scene", path, "is a directory; give a scene .toml file or a library name")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_SCENE_BYTES + 1)
    except FileNotFoundError:
        raise SceneError("scene", path, "no such scene file") from None
    except OSError as err:
        raise SceneError("scene", path, f"cannot be read ({err.strerror or err})") from None
    if len(raw) > MAX_SCENE_BYTES:
        raise SceneError("scene", path, f"is larger than {MAX_SCENE_BYTES // 1024} KiB; a scene file is "
                         "a short TOML text")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SceneError("scene", path, f"is not UTF-8 text (byte {err.start}: {raw[err.start]:#04x}); a "
                         "scene file is TOML") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SceneError("scene", path, f"is not valid TOML: {err}") from None


def parse_override(text: str) -> tuple[str, Any]:
    """``"table.key=value"`` → (``"table.key"``, parsed value)."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or "." not in key:
        raise SceneError("--set", text, "must look like table.key=value, e.g. rod.vertices=400")
    try:
        return key, tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.match(raw):
            return key, raw
        raise SceneError(key, raw, "must be a TOML value (number, true/false, \"string\", [list])"
                         ) from None


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A deep copy of the parsed scene ``data`` with each ``table.key=value`` override set."""
    data = copy.deepcopy(data)
    for text in overrides:
        key, value = parse_override(text)
        node, name = _locate(data, key, value)
        node[name] = value
    return data


def _locate(data: dict[str, Any], key: str, value: Any) -> tuple[dict[str, Any], str]:
    """The dict that holds ``key``'s last part, creating absent tables; refuses unknown keys."""
    parts = []
    for seg in key.split("."):
        m = _SEGMENT.match(seg)
        if not m:
            raise SceneError(key, value, f"{seg!r} is not a key or key[index]")
        parts.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    (top, index), *rest = parts
    if top in TOP_ARRAYS:
        node, schema_name = _entry(data, top, index, key, value), top
    elif top in TOP_TABLES and index is None:
        node, schema_name = data.setdefault(top, {}), top
    else:
        raise SceneError(key, value, f"no table {top!r}; the tables are "
                         f"{sorted(TOP_TABLES)} and the arrays {list(TOP_ARRAYS)}[i]")
    schema: dict[str, Key] = TABLES[schema_name]
    for depth, (name, index) in enumerate(rest):
        last = depth == len(rest) - 1
        subs = SUBTABLES.get(schema_name, {})
        if not last and name in subs and index is not None:
            node, schema_name = _entry(node, name, index, key, value), subs[name]
            schema = TABLES[schema_name]
        elif not last and name in schema and schema[name].kind == "schedule" and index is None:
            node, schema, schema_name = node.setdefault(name, {}), SCHEDULE, ""
        elif last and name in schema and index is None:
            return node, name
        else:
            known = sorted(schema) + [f"{s}[i]" for s in subs]
            raise SceneError(key, value, f"unknown key {name!r}; the keys here are {known}")
    raise SceneError(key, value, "names a table, not a key")


def _entry(node: dict[str, Any], name: str, index: int | None, key: str, value: Any) -> dict[str, Any]:
    entries = node.get(name, [])
    if index is None or not isinstance(entries, list) or index >= len(entries):
        count = len(entries) if isinstance(entries, list) else 0
        raise SceneError(key, value, f"{name} is an array of tables with {count} entries; address one "
                         f"as {name}[i] with 0 ≤ i < {count}")
    return entries[index]


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The Scene's fully resolved parameters as JSON-able data (summary.json, log metadata).

    The keys are the Scene's field names (angles in radians, as in the Scene) plus ``format`` and a
    ``derived`` block (κ10, thickness, each crease's signed turning and nominal half-width, each
    actuation segment's length). Keys are stable; new ones may be added.
    """
    out = _jsonable(dataclasses.asdict(scene))
    out["format"] = FORMAT
    out["derived"] = {
        "kappa10": scene.kappa10,
        "thickness": scene.section.thickness,
        "rotational_inertia": scene.section.rotational_inertia,
        "crease_turning": [c.turning for c in scene.rest.creases],
        "crease_angle_deg": [math.degrees(c.angle) for c in scene.rest.creases],
        "crease_halfwidth": [crease_halfwidth(c) for c in scene.rest.creases],
        "actuation_length": [a.end - a.begin for a in scene.actuation],
    }
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x
