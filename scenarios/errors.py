"""The one error type of the scene layer."""

from __future__ import annotations


class SceneError(ValueError):
    """A scene file, override or factory argument that is not a valid scene.

    ``key`` is the full dotted key (``rest.crease[2].angle_deg``; list indices start at 0), ``value``
    the offending value and ``allowed`` a description of what is accepted; the message names all three.
    """

    def __init__(self, key: str, value: object, allowed: str, source: str = "") -> None:
        self.key = key
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f"{_printable(source)}: " if source else ""
        super().__init__(f"{where}{_printable(key)} = {value!r}: {allowed}")


def _printable(text: str) -> str:
    """``text`` as written when every character prints, else its repr (the message stays one line)."""
    return text if text.isprintable() else repr(text)
