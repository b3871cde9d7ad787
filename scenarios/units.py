"""The units a scene was given in: scale factors from the engine's nondimensional numbers back to them.

The engine always works in the nondimensional units of docs/design.md §3 (GJ = 1, mass per unit length
1, the scene's length unit). A scene given in those units has every factor 1. A value in the scene's
units is its nondimensional value times the factor of its dimension.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class UnitsSpec:
    """``length`` (m per unit length), ``time`` (s per unit time), ``mass`` (kg per unit mass) of a
    scene given in SI; all 1 with ``system = "nondimensional"``."""

    system: str = "nondimensional"
    length: float = 1.0
    time: float = 1.0
    mass: float = 1.0

    @property
    def velocity(self) -> float:
        return self.length / self.time

    @property
    def energy(self) -> float:
        return self.mass * self.length ** 2 / self.time ** 2

    @property
    def force(self) -> float:
        return self.mass * self.length / self.time ** 2
