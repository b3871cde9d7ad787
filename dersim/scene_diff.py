"""What differs between a recorded scene and a given one (``dersim run --resume``).

Both are resolved scenes as ``scenarios.loader.scene_to_dict`` writes them. Scene keys are only ever
added, and a recording made before a key existed lacks it. Such a run had the behaviour from before
the key, which is the key's default (the ``scenarios.spec`` dataclass field's default, in the same
resolved form) for every key but those in :data:`BEFORE_THE_KEY`; a key absent from the recording
whose given value is that value is no difference. The ``derived`` block holds values computed from
the other keys, which are compared themselves, so a derived entry absent from the recording is no
difference either.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from typing import Any

from scenarios.spec import Scene

_NO_DEFAULT = object()
DERIVED_BLOCK = "derived"
BEFORE_THE_KEY: dict[str, Any] = {"initial.relax": False}
"""Keys whose default is not what a run recorded before them did, with what it did: static starts
were not relaxed onto the discrete equilibrium before ``initial.relax`` (default true)."""


def scene_differences(recorded: object, given: object, key: str = "", spec: Any = Scene) -> list[str]:
    """``"key: recorded → given"`` for every leaf where two resolved scenes (``scene_to_dict``) differ.

    A key absent from ``recorded`` reads ``"key: (absent) → given"`` unless ``given`` equals the value
    the recording ran with: the key's default, or its entry in :data:`BEFORE_THE_KEY`. ``spec`` is the
    dataclass (or ``tuple[Spec, ...]`` type) describing ``recorded`` at ``key``; None where none does.
    """
    if isinstance(recorded, dict) and isinstance(given, dict):
        fields = _fields(spec) if dataclasses.is_dataclass(spec) else {}
        out = []
        for k in sorted(set(recorded) | set(given), key=str):
            sub = f"{key}.{k}" if key else str(k)
            default, sub_spec = fields.get(k, (_NO_DEFAULT, None))
            default = BEFORE_THE_KEY.get(sub, default)
            if k not in recorded:
                if not (key == DERIVED_BLOCK or (default is not _NO_DEFAULT and default == given[k])):
                    out.append(f"{sub}: (absent) → {given[k]!r}")
            elif k not in given:
                out.append(f"{sub}: {recorded[k]!r} → (absent)")
            else:
                out += scene_differences(recorded[k], given[k], sub, sub_spec)
        return out
    if (isinstance(recorded, (list, tuple)) and isinstance(given, (list, tuple))
            and len(recorded) == len(given)):
        item = _item_spec(spec)
        return [d for i, (a, b) in enumerate(zip(recorded, given))
                for d in scene_differences(a, b, f"{key}[{i}]", item)]
    return [] if recorded == given else [f"{key}: {recorded!r} → {given!r}"]


@functools.cache
def _fields(cls: type) -> dict[str, tuple[Any, Any]]:
    """{field name: (its default in resolved form or ``_NO_DEFAULT``, its type)} of a spec dataclass."""
    hints = typing.get_type_hints(cls)
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = _resolved(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = _resolved(f.default_factory())
        else:
            default = _NO_DEFAULT
        out[f.name] = (default, hints[f.name])
    return out


def _item_spec(spec: Any) -> Any:
    """The element dataclass of a ``tuple[Spec, ...]`` type, else None."""
    if typing.get_origin(spec) is tuple:
        args = typing.get_args(spec)
        if args and dataclasses.is_dataclass(args[0]):
            return args[0]
    return None


def _resolved(value: Any) -> Any:
    """A default as ``scene_to_dict`` writes values: dataclasses as dicts, tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = dataclasses.asdict(value)
    if isinstance(value, dict):
        return {k: _resolved(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_resolved(v) for v in value]
    return value
