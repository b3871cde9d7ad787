"""The library of named scenes: every ``scenarios/library/NAME.toml`` is the scene NAME.

Paper cases (creased annuli, switching) and validation cases (buckling, vibration, a free ring). The
one-line description is the file's ``scene.description``.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import NamedTuple

LIBRARY_DIR = Path(__file__).resolve().parent / "library"


class SceneEntry(NamedTuple):
    """A library scene: its name, file and one-line description."""

    name: str
    path: Path
    description: str


def scene_names() -> tuple[str, ...]:
    """The library's scene names, sorted."""
    return tuple(sorted(p.stem for p in LIBRARY_DIR.glob("*.toml")))


def library_path(name: str) -> Path | None:
    """The file of library scene ``name``, or None when there is no such scene."""
    path = LIBRARY_DIR / f"{name}.toml"
    return path if name in scene_names() else None


def list_scenes() -> tuple[SceneEntry, ...]:
    """Every library scene with its one-line description, sorted by name."""
    entries = []
    for name in scene_names():
        path = LIBRARY_DIR / f"{name}.toml"
        with open(path, "rb") as f:
            description = tomllib.load(f).get("scene", {}).get("description", "")
        entries.append(SceneEntry(name, path, str(description)))
    return tuple(entries)
