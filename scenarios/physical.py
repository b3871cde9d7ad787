"""Scenes in physical units: an SI section (E, ν or G, ρ and dimensions in metres) → the nondimensional
scene the engine runs, and the factors that carry its results back to SI.

A scene is in SI when ``section.youngs_modulus`` is given. With the section's area A, torsion constant J
and second moments (``scenarios.sections``), GJ = G J and ρA, the units are

    length ℓ = L / l,  L the rod length in metres and l its nondimensional length (``rest.count``
               when the rod is a creased annulus, else 1: a facet, or the whole rod, has length 1),
    mass per unit length ρA, hence mass unit ρA ℓ,
    time T = ℓ² √(ρA / GJ),  energy unit GJ/ℓ,  force unit GJ/ℓ²,

so GJ = 1 and the mass per unit length is 1, as in docs/design.md §3. Every given key with a dimension
(its ``units`` in ``scenarios.schema``) is divided by its unit; a key left out takes its
nondimensional default (relative to ℓ and T), except ``effects.gravity``, which defaults to
(0, 0, −9.81) m/s². The section becomes a = EI1/GJ, b = EI2/GJ (from ν = E/(2G) − 1 and the shape),
stretch stiffness EA/GJ·ℓ², density 1, and its dimensions over ℓ. An SI scene and the nondimensional
scene that this produces are the same problem: their runs agree to round-off once scaled.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any

from scenarios.errors import SceneError
from scenarios.schema import SUBTABLES, TABLES, TOP_ARRAYS, check_value
from scenarios.sections import SectionGeometry
from scenarios.units import UnitsSpec

SI_KEYS = ("youngs_modulus", "shear_modulus", "mass_density")
"""The [section] keys of an SI scene (the first one makes a scene SI)."""

NONDIMENSIONAL_ONLY = ("a", "b", "density", "stretch_stiffness")
"""[section] keys that an SI scene derives and may not give."""

STANDARD_GRAVITY = (0.0, 0.0, -9.81)
"""m/s², the SI scene's default ``effects.gravity``."""

_INDEX = re.compile(r"\[\d+\]")


def nondimensionalize(data: dict[str, Any]) -> tuple[dict[str, Any], UnitsSpec]:
    """The nondimensional scene data of ``data`` (a deep copy) and its units; ``data`` itself and
    nondimensional units when it is not an SI scene."""
    section = data.get("section", {})
    if not isinstance(section, dict) or "youngs_modulus" not in section:
        for k in SI_KEYS[1:]:
            if isinstance(section, dict) and k in section:
                raise SceneError(f"section.{k}", section[k], "is used only in an SI section, with "
                                 "section.youngs_modulus")
        return data, UnitsSpec()
    out = copy.deepcopy(data)
    units = _units(out)
    for table, entries in list(out.items()):
        if table in TOP_ARRAYS and isinstance(entries, list):
            out[table] = [_scaled_table(table, e, units) for e in entries]
        elif table in TABLES and isinstance(entries, dict):
            out[table] = _scaled_table(table, entries, units)
    return out, units


def _units(data: dict[str, Any]) -> UnitsSpec:
    """Read and remove the SI section keys; put the nondimensional section in their place."""
    sec = data["section"]
    for k in NONDIMENSIONAL_ONLY:
        if k in sec:
            raise SceneError(f"section.{k}", sec[k], "is nondimensional: an SI section derives it from "
                             "E, ν or G, ρ and the geometry (remove it, or remove youngs_modulus)")
    keys = TABLES["section"]
    youngs = check_value("section.youngs_modulus", keys["youngs_modulus"], sec.pop("youngs_modulus"))
    if "mass_density" not in sec:
        raise SceneError("section.mass_density", None, "is required in an SI section (with "
                         "section.youngs_modulus): a density in (0, inf) kg/m³")
    rho = check_value("section.mass_density", keys["mass_density"], sec.pop("mass_density"))
    if "shear_modulus" in sec:
        if "poisson" in sec:
            raise SceneError("section.shear_modulus", sec["shear_modulus"], "conflicts with "
                             "section.poisson; give one of them")
        shear = check_value("section.shear_modulus", keys["shear_modulus"], sec.pop("shear_modulus"))
        sec["poisson"] = youngs / (2.0 * shear) - 1.0
        if not -1.0 < sec["poisson"] <= 0.5:
            raise SceneError("section.shear_modulus", shear, f"must make ν = E/(2G) − 1 lie in (-1, 0.5] "
                             f"(it is {sec['poisson']:g} with E = {youngs:g})")
    nu = check_value("section.poisson", keys["poisson"], sec.get("poisson", keys["poisson"].default))
    rod = data.setdefault("rod", {})
    if not isinstance(rod, dict) or "length" not in rod:
        raise SceneError("rod.length", None, "is required in an SI scene: the rod's length in metres")
    length_si = check_value("rod.length", TABLES["rod"]["length"], rod["length"])
    geometry = _geometry(sec)
    rest = data.get("rest", {})
    count = rest.get("count", 0) if isinstance(rest, dict) else 0
    ell = length_si / (count if isinstance(count, int) and not isinstance(count, bool) and count > 0
                       else 1.0)
    rho_a = rho * geometry.area
    gj = youngs / (2.0 * (1.0 + nu)) * geometry.torsion_constant
    units = UnitsSpec(system="SI", length=ell, time=ell ** 2 * math.sqrt(rho_a / gj), mass=rho_a * ell)
    sec["stretch_stiffness"] = youngs * geometry.area / gj / units_factor("1/length²", units)
    effects = data.setdefault("effects", {})
    if isinstance(effects, dict):
        effects.setdefault("gravity", list(STANDARD_GRAVITY))
    return units


def _geometry(sec: dict[str, Any]) -> SectionGeometry:
    """The section's shape and dimensions in metres, checked (the loader checks them again, scaled)."""
    keys = TABLES["section"]
    shape = check_value("section.shape", keys["shape"], sec.get("shape", "rectangle"))
    if shape == "circle":
        if "radius" not in sec:
            raise SceneError("section.radius", None, "is required with section.shape = 'circle': a "
                             "length in (0, inf) metres")
        d = 2.0 * check_value("section.radius", keys["radius"], sec["radius"])
        return SectionGeometry("circle", d, d)
    if "width" not in sec:
        raise SceneError("section.width", None, f"is required in an SI section of shape {shape!r}: a "
                         "length in (0, inf) metres")
    width = check_value("section.width", keys["width"], sec["width"])
    if "thickness" in sec:
        thickness = check_value("section.thickness", keys["thickness"], sec["thickness"])
    else:
        thickness = width / check_value("section.width_to_thickness", keys["width_to_thickness"],
                                        sec.get("width_to_thickness", keys["width_to_thickness"].default))
    lam = check_value("section.torsion_lambda", keys["torsion_lambda"],
                      sec.get("torsion_lambda", keys["torsion_lambda"].default))
    return SectionGeometry(shape, width, thickness, lam)


def units_factor(units_text: str, units: UnitsSpec) -> float:
    """The size of one nondimensional unit of ``units_text`` (a key's ``units``) in SI."""
    ell, time, mass = units.length, units.time, units.mass
    factors = {"": 1.0, "radians": 1.0, "degrees": 1.0, "turns": 1.0, "bytes": 1.0, "thickness": 1.0,
               "length": ell, "1/length": 1.0 / ell, "time": time, "1/time": 1.0 / time, "length/time²": ell / time ** 2,
               "1/length²": 1.0 / ell ** 2, "mass·length": mass * ell, "force": mass * ell / time ** 2,
               "force·length": mass * ell ** 2 / time ** 2}
    if units_text not in factors:
        raise AssertionError(f"no SI conversion for the units {units_text!r}")
    return factors[units_text]


def key_units(path: str) -> str | None:
    """The ``units`` of the scene key at ``path`` (``time.dt``, ``actuation[0].times[1]``,
    ``boundary.clamp[0].shortening.values``), or None when the path names no key."""
    parts = _INDEX.sub("", path).split(".")
    schema, table = TABLES.get(parts[0]), parts[0]
    for depth, name in enumerate(parts[1:], start=1):
        if schema is None:
            return None
        sub = SUBTABLES.get(table, {}).get(name)
        if sub is not None:
            schema, table = TABLES[sub], sub
            continue
        key = schema.get(name)
        if key is None:
            return None
        if key.kind != "schedule" or depth == len(parts) - 1:
            return key.units
        rest = parts[depth + 1:]
        return {"times": "time", "values": key.units}.get(rest[0]) if len(rest) == 1 else None
    return None


def _scaled_table(table: str, raw: Any, units: UnitsSpec) -> Any:
    """``raw`` with every dimensional value divided by its unit; values of the wrong type are left for
    the loader to refuse."""
    if not isinstance(raw, dict):
        return raw
    schema = TABLES[table]
    out = {}
    for name, value in raw.items():
        if name in SUBTABLES.get(table, {}) and isinstance(value, list):
            out[name] = [_scaled_table(SUBTABLES[table][name], e, units) for e in value]
        elif name in schema and schema[name].kind == "schedule" and isinstance(value, dict):
            out[name] = {k: _scaled(v, "time" if k == "times" else schema[name].units, units)
                         if k in ("times", "values") else v for k, v in value.items()}
        elif name in schema and not (table == "section" and name == "stretch_stiffness"):
            out[name] = _scaled(value, schema[name].units, units)
        else:
            out[name] = value
    return out


def _scaled(value: Any, units_text: str, units: UnitsSpec) -> Any:
    factor = units_factor(units_text, units)
    if factor == 1.0:
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return value / factor
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                       for v in value):
        return [v / factor for v in value]
    return value


def si_value(path: str, value: Any, units: UnitsSpec) -> Any:
    """A nondimensional ``value`` of the key at ``path`` in the SI units the scene was given in."""
    text = key_units(path)
    if text is None:
        return value
    factor = units_factor(text, units)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return value * factor
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return [v * factor for v in value]
    return value


def si_error(err: SceneError, units: UnitsSpec) -> SceneError:
    """``err`` of the nondimensionalized scene, its value back in SI and its check's units said."""
    return SceneError(err.key, si_value(err.key, err.value, units),
                      f"{err.allowed} (an SI scene is checked in its nondimensional units: length "
                      f"{units.length:.6g} m, time {units.time:.6g} s)", err.source)
