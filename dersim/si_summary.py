"""The ``si`` block of ``summary.json``: a run's times, energies and speeds in SI units.

The engine, and the summary's top-level numbers, are nondimensional (GJ = 1, mass per unit length 1;
docs/design.md §3). A scene given in SI (``section.youngs_modulus``; ``scenarios.physical``) carries
the factors back in ``Scene.units``: a value in SI is its nondimensional value times the factor of
its dimension. A nondimensional scene has no SI values: its block is ``None``.
"""

from __future__ import annotations

from typing import Any

from scenarios.units import UnitsSpec


def si_block(units: UnitsSpec, summary: dict[str, Any]) -> dict[str, Any] | None:
    """The SI values of a summary's nondimensional ones (``dersim.run.summarize``'s keys), or None for
    a nondimensional scene.

    ``factors``: metres, seconds, kilograms, joules and m/s per nondimensional unit of length, time,
    mass, energy and velocity. ``t_final`` (s), ``final_elastic_energy``, ``final_kinetic_energy`` and
    each of ``final_energy_terms`` (J), ``event_times`` (s, the ``t`` of each of ``events``, in order).
    ``final_max_speed`` has no SI value: it mixes vertex speeds and twist rates.
    """
    if units.system != "SI":
        return None
    return {
        "factors": {"length": units.length, "time": units.time, "mass": units.mass,
                    "energy": units.energy, "velocity": units.velocity},
        "t_final": summary["t_final"] * units.time,
        "final_elastic_energy": summary["final_elastic_energy"] * units.energy,
        "final_kinetic_energy": summary["final_kinetic_energy"] * units.energy,
        "final_energy_terms": {k: v * units.energy for k, v in summary["final_energy_terms"].items()},
        "event_times": [event["t"] * units.time for event in summary["events"]],
    }
