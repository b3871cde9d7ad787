"""A parsed scene file (nested dicts, as ``tomllib`` returns them) → a validated, frozen Scene.

Each table is checked key by key against ``scenarios.schema`` (types, ranges, unknown keys), then the
cross-field physics is checked here: crease centres inside [0, l] and nominal crease regions
(4C + plateau wide) disjoint, actuation segments shorter than the rod and boxcar-like (C at most a
tenth of the segment), initial shapes that fit the topology, clamps only on open rods, consistent
time steps. Every error is a :class:`SceneError` naming the full key.
"""

from __future__ import annotations

import math
import os
from typing import Any

from scenarios.errors import SceneError
from scenarios.physical import nondimensionalize, si_error
from scenarios.schema import SCHEDULE, SUBTABLES, TABLES, TOP_ARRAYS, TOP_TABLES, check_table
from scenarios.sections import stiffness_ratios
from scenarios.spec import (ActuationSpec, BendingSpec, BoundarySpec, CheckSpec, ClampSpec, CreaseSpec,
                            EffectsSpec, InitialSpec, LoadSpec, OutputSpec, RestSpec, RodSpec, Scene, ScheduleSpec,
                            SectionSpec, StiffnessSegmentSpec, TimeSpec)
from scenarios.units import UnitsSpec

PLATEAU_PER_C = 2.0e-4
"""Default plateau l_e − l_b of a crease, in units of its C (the paper's 2×10⁻⁴ C)."""

BOXCAR_C_FRACTION = 0.1
"""An actuation segment's C may be at most this fraction of its length (the boxcar regime)."""


SHAPE_KEYS = {"rectangle": ("width", "width_to_thickness", "thickness", "torsion_lambda"),
              "ellipse": ("width", "width_to_thickness", "thickness"),
              "circle": ("radius",)}
"""The geometry keys of [section] that each shape takes."""


def crease_halfwidth(crease: CreaseSpec) -> float:
    """Half the nominal crease length: 2C + plateau/2 (the region [l_b − 2C, l_e + 2C])."""
    return 2.0 * crease.C + 0.5 * crease.plateau


def scene_from_dict(data: dict[str, Any], name: str = "unnamed", source_dir: str = "",
                    source: str = "") -> Scene:
    """Validate a scene given as nested dicts (TOML structure) and build the frozen Scene.

    ``name`` is the default of ``scene.name``; ``source_dir`` resolves relative paths; ``source`` (a
    file name) prefixes error messages.
    """
    units = UnitsSpec()
    try:
        data, units = nondimensionalize(data)
        return _build(data, name, source_dir, units)
    except SceneError as err:
        if units.system != "nondimensional":
            err = si_error(err, units)
        if source and not err.source:
            raise SceneError(err.key, err.value, err.allowed, source) from None
        raise err from None


def _build(data: dict[str, Any], default_name: str, source_dir: str, units: UnitsSpec) -> Scene:
    for top in data:
        if top not in TOP_TABLES and top not in TOP_ARRAYS:
            raise SceneError(top, data[top], f"unknown table; the tables are "
                             f"{sorted(TOP_TABLES + TOP_ARRAYS)}")
    tables = {t: _table(t, data.get(t, {})) for t in TOP_TABLES}
    meta = tables["scene"]
    rod = _rod(tables["rod"], tables["rest"])
    creases = _creases(tables["rest"], rod)
    overcurvature = tables["rest"].get("overcurvature", 1.0 if rod.closed else 0.0)
    rest = RestSpec(overcurvature=overcurvature, creases=creases,
                    profile=tables["rest"]["profile"], sampling=tables["rest"]["sampling"])
    raw_actuation = data.get("actuation", [])
    if not isinstance(raw_actuation, list):
        raise SceneError("actuation", raw_actuation, "must be an array of tables [[actuation]]")
    actuation = tuple(seg for i, entry in enumerate(raw_actuation)
                      for seg in _actuation(f"actuation[{i}]", entry, rod, creases))
    return Scene(name=meta.get("name", default_name), description=meta["description"], rod=rod,
                 section=_section(tables["section"], data.get("section", {})), rest=rest,
                 actuation=actuation, initial=_initial(tables["initial"], rod, source_dir),
                 effects=_effects(tables["effects"], tables["time"]), boundary=_boundary(tables["boundary"], rod),
                 time=_time(tables["time"]), output=OutputSpec(**tables["output"]),
                 source_dir=source_dir, units=units, loads=_loads(data.get("load", []), rod),
                 bending=_bending(tables["bending"], data.get("bending", {}), rod),
                 check=_check(tables["check"]))


def _check(table: dict[str, Any]) -> CheckSpec:
    rates = table["rates"]
    if len(set(rates)) < 2:
        raise SceneError("check.rates", list(rates), "must hold two or more distinct rates in [0.01, 100]")
    return CheckSpec(rates=tuple(rates))


def _table(name: str, raw: Any) -> dict[str, Any]:
    """Check one top-level table; its arrays of sub-tables are kept raw under their names."""
    if not isinstance(raw, dict):
        raise SceneError(name, raw, "must be a table")
    plain = {k: v for k, v in raw.items() if k not in SUBTABLES.get(name, {})}
    out = check_table(name, TABLES[name], plain)
    for sub in SUBTABLES.get(name, {}):
        if sub in raw:
            if not isinstance(raw[sub], list):
                raise SceneError(f"{name}.{sub}", raw[sub], f"must be an array of tables "
                                 f"[[{name}.{sub}]]")
            out[sub] = raw[sub]
    return out


def _rod(t: dict[str, Any], rest: dict[str, Any]) -> RodSpec:
    length = t.get("length", float(rest["count"]) if rest["count"] > 0 else 1.0)
    return RodSpec(closed=t["closed"], length=length, vertices=t["vertices"], mesh=t["mesh"],
                   grading_ratio=t["grading_ratio"], grading_min_spacing=t["grading_min_spacing"])


def _section(t: dict[str, Any], raw: dict[str, Any]) -> SectionSpec:
    shape = t["shape"]
    width, w_t = _section_geometry(t, raw)
    given = [k for k in ("a", "b") if k in t]
    if len(given) == 1:
        missing = "b" if given == ["a"] else "a"
        raise SceneError(f"section.{missing}", None, f"is required when section.{given[0]} is given "
                         "(give a and b together, or neither to derive them from w/t, ν, λ)")
    if given:
        for k in ("poisson", "torsion_lambda"):
            if k in raw:
                raise SceneError(f"section.{k}", raw[k], "conflicts with section.a and section.b "
                                 "given directly; remove one or the other")
        a, b = t["a"], t["b"]
    else:
        a, b = stiffness_ratios(shape, w_t, t["poisson"], t["torsion_lambda"])
    return SectionSpec(a=a, b=b, width_to_thickness=w_t, width=width, shape=shape,
                       rotational_inertia_given=t.get("rotational_inertia", 0.0),
                       **{k: t[k] for k in ("poisson", "torsion_lambda", "stretch_stiffness", "density")})


def _section_geometry(t: dict[str, Any], raw: dict[str, Any]) -> tuple[float, float]:
    """(width, width / thickness) of the section, each shape taking only its own geometry keys."""
    shape = t["shape"]
    for k in ("width", "width_to_thickness", "thickness", "torsion_lambda", "radius"):
        if k in raw and k not in SHAPE_KEYS[shape]:
            raise SceneError(f"section.{k}", raw[k], f"is not used by section.shape = {shape!r}; its "
                             f"geometry keys are {list(SHAPE_KEYS[shape])}")
    if shape == "circle":
        if "radius" not in t:
            raise SceneError("section.radius", None, "is required with section.shape = 'circle': a "
                             "length in (0, inf)")
        return 2.0 * t["radius"], 1.0
    if "thickness" not in t:
        return t["width"], t["width_to_thickness"]
    if "width_to_thickness" in raw:
        raise SceneError("section.thickness", t["thickness"], "conflicts with "
                         "section.width_to_thickness; give one of them")
    w_t = t["width"] / t["thickness"]
    if not 1.0 <= w_t <= 1e4:
        raise SceneError("section.thickness", t["thickness"], f"must make width / thickness lie in "
                         f"[1, 1e4] (section.width = {t['width']:g})")
    return t["width"], w_t


def _creases(t: dict[str, Any], rod: RodSpec) -> tuple[CreaseSpec, ...]:
    if t["count"] > 0 and "crease" in t:
        raise SceneError("rest.crease", "[...]", "conflicts with rest.count > 0; give the creases as a "
                         "count or as a list, not both")
    if t["count"] > 0:
        if "angle_deg" not in t:
            raise SceneError("rest.angle_deg", None, "is required with rest.count > 0: a crease angle "
                             "in (0, 360) degrees")
        plateau = t.get("plateau", PLATEAU_PER_C * t["C"])
        n, l = t["count"], rod.length
        creases = tuple(CreaseSpec(centre=(i - 0.5) * l / n, angle=math.radians(t["angle_deg"]),
                                   C=t["C"], plateau=plateau, sign=t["sign"]) for i in range(1, n + 1))
        keys = ["rest.count"] * n
    else:
        creases, keys = (), []
        for i, raw in enumerate(t.get("crease", [])):
            key = f"rest.crease[{i}]"
            c = check_table(key, TABLES["rest.crease"], raw)
            if not 0.0 <= c["centre"] <= rod.length:
                raise SceneError(f"{key}.centre", c["centre"], f"must lie in [0, l] = [0, {rod.length:g}]")
            creases += (CreaseSpec(centre=c["centre"], angle=math.radians(c["angle_deg"]), C=c["C"],
                                   plateau=c.get("plateau", PLATEAU_PER_C * c["C"]), sign=c["sign"]),)
            keys.append(key)
    _check_crease_overlap(creases, keys, rod)
    return creases


def _check_crease_overlap(creases: tuple[CreaseSpec, ...], keys: list[str], rod: RodSpec) -> None:
    order = sorted(range(len(creases)), key=lambda i: creases[i].centre)
    pairs = list(zip(order, order[1:]))
    if rod.closed and len(order) > 1:
        pairs.append((order[-1], order[0]))
    for i, j in pairs:
        gap = (creases[j].centre - creases[i].centre) % rod.length if rod.closed else \
            creases[j].centre - creases[i].centre
        need = crease_halfwidth(creases[i]) + crease_halfwidth(creases[j])
        if gap < need:
            raise SceneError(f"{keys[j]}.centre" if keys[j] != "rest.count" else "rest.count",
                             creases[j].centre, f"its nominal crease region (4C + plateau wide) overlaps "
                             f"that of the crease at s = {creases[i].centre:g}: centres {gap:g} apart, "
                             f"at least {need:g} needed")


LAW_KEYS = ("components", "kappa_y", "alpha")
"""The [bending] keys of the tanh law."""


def _bending(t: dict[str, Any], raw: dict[str, Any], rod: RodSpec) -> BendingSpec:
    """[bending]: the moment law's keys only with law = tanh; B(s) as segments or as a table."""
    tanh = t["law"] == "tanh"
    for k in LAW_KEYS:
        if k in raw and not tanh:
            raise SceneError(f"bending.{k}", raw[k], "is for bending.law = 'tanh' (this law is linear)")
    if tanh and "kappa_y" not in t:
        raise SceneError("bending.kappa_y", None, "is required with bending.law = 'tanh': a curvature "
                         "in (0, inf) 1/length")
    if tanh and not t["components"]:
        raise SceneError("bending.components", [], "must name at least one of ['kappa1', 'kappa2'] "
                         "with bending.law = 'tanh'")
    segments = _stiffness_segments(t.get("segment", []), rod)
    table_s, table_values = _stiffness_table(t, raw, rod)
    if segments and table_s:
        raise SceneError("bending.s", list(table_s), "conflicts with [[bending.segment]]; give B(s) as "
                         "segments or as a table, not both")
    if table_s and "base" in raw:
        raise SceneError("bending.base", raw["base"], "is for [[bending.segment]] (the table gives B "
                         "everywhere)")
    return BendingSpec(law=t["law"], components=t["components"], kappa_y=t.get("kappa_y", 0.0),
                       alpha=t["alpha"], base=t["base"], segments=segments, table_s=table_s,
                       table_values=table_values)


def _stiffness_segments(raw: list[Any], rod: RodSpec) -> tuple[StiffnessSegmentSpec, ...]:
    segments, keys = [], []
    for i, entry in enumerate(raw):
        key = f"bending.segment[{i}]"
        c = check_table(key, TABLES["bending.segment"], entry)
        _check_span(key, c["begin"], c["end"], rod)
        segments.append(StiffnessSegmentSpec(begin=c["begin"], end=c["end"], C=c["C"], value=c["value"]))
        keys.append(key)
    order = sorted(range(len(segments)), key=lambda i: segments[i].begin)
    pairs = list(zip(order, order[1:])) + ([(order[-1], order[0])] if rod.closed and len(order) > 1
                                          else [])
    for i, j in pairs:
        shift = rod.length if segments[j].begin < segments[i].begin else 0.0
        if segments[j].begin + shift < segments[i].end:
            raise SceneError(f"{keys[j]}.begin", segments[j].begin, f"must not lie inside the plateau "
                             f"[{segments[i].begin:g}, {segments[i].end:g}] of {keys[i]} (plateaus "
                             "are disjoint)")
    return tuple(segments)


def _stiffness_table(t: dict[str, Any], raw: dict[str, Any], rod: RodSpec
                     ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    if ("s" in t) != ("values" in t):
        given, missing = ("s", "values") if "s" in t else ("values", "s")
        raise SceneError(f"bending.{missing}", None, f"is required with bending.{given} (the table "
                         "form of B(s) takes knots s and values)")
    if "s" not in t:
        return (), ()
    s, values = t["s"], t["values"]
    if len(s) < 2 or len(values) != len(s):
        raise SceneError("bending.values", list(values), f"must have as many entries as bending.s "
                         f"({len(s)}, at least 2)")
    for i in range(1, len(s)):
        if s[i] <= s[i - 1]:
            raise SceneError(f"bending.s[{i}]", s[i], f"must exceed the previous knot {s[i - 1]:g} "
                             "(knots strictly increasing)")
    tol = 1e-12 * rod.length
    if abs(s[0]) > tol or abs(s[-1] - rod.length) > tol:
        raise SceneError("bending.s", list(s), f"must run from 0 to l = {rod.length:g}")
    if rod.closed and values[-1] != values[0]:
        raise SceneError("bending.values", list(values), "must end where it starts on a closed rod "
                         "(B(l) = B(0): the profile is periodic)")
    return s, values


def _schedule(key: str, t: dict[str, Any]) -> ScheduleSpec:
    times, values = t["times"], t["values"]
    if len(values) != len(times):
        raise SceneError(f"{key}.values", list(values), f"must have as many entries as {key}.times "
                         f"({len(times)})")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise SceneError(f"{key}.times[{i}]", times[i], f"must exceed the previous knot time "
                             f"{times[i - 1]:g} (times strictly increasing)")
    span = times[-1] - times[0]
    if 0.0 < t["period"] < span:
        raise SceneError(f"{key}.period", t["period"], f"must be 0 or at least times[-1] − times[0] = "
                         f"{span:g}")
    return ScheduleSpec(times=times, values=values, smooth=t["smooth"], period=t["period"])


def _actuation(key: str, raw: Any, rod: RodSpec, creases: tuple[CreaseSpec, ...]
               ) -> list[ActuationSpec]:
    t = check_table(key, TABLES["actuation"], raw)
    sched = _schedule(key, {k: t[k] for k in SCHEDULE})
    explicit = [k for k in ("begin", "end") if k in t]
    helper = [k for k in ("segments", "length") if k in t]
    if explicit and helper:
        raise SceneError(f"{key}.{helper[0]}", t[helper[0]], f"conflicts with {key}.{explicit[0]}: give "
                         "begin and end, or segments and length, not both")
    if helper:
        for k in ("segments", "length"):
            if k not in t:
                raise SceneError(f"{key}.{k}", None, "is required in the helper form (segments, length)")
        spans = segments_between_creases(key, t["segments"], t["length"], rod, creases)
    else:
        for k in ("begin", "end"):
            if k not in t:
                raise SceneError(f"{key}.{k}", None, "is required (or use the helper form segments, "
                                 "length)")
        spans = [(t["begin"], t["end"])]
    out = []
    for begin, end in spans:
        _check_span(key, begin, end, rod)
        if t["C"] > BOXCAR_C_FRACTION * (end - begin):
            raise SceneError(f"{key}.C", t["C"], f"must be at most {BOXCAR_C_FRACTION:g} × (end − begin) "
                             f"= {BOXCAR_C_FRACTION * (end - begin):g} (the boxcar regime C ≪ l_e − l_b)")
        out.append(ActuationSpec(begin=begin, end=end, C=t["C"], kappa20a=sched))
    return out


def _check_span(key: str, begin: float, end: float, rod: RodSpec) -> None:
    l = rod.length
    if not end > begin:
        raise SceneError(f"{key}.end", end, f"must exceed {key}.begin = {begin:g}")
    if not 0.0 <= begin < l:
        raise SceneError(f"{key}.begin", begin, f"must lie in [0, l) = [0, {l:g})")
    if rod.closed and not end - begin < l:
        raise SceneError(f"{key}.end", end, f"end − begin must be below l = {l:g} (a closed rod's "
                         "segment may wrap past s = l but not cover the whole ring)")
    if not rod.closed and end > l:
        raise SceneError(f"{key}.end", end, f"must be at most l = {l:g} on an open rod")


def segments_between_creases(key: str, n_a: int, l_a: float, rod: RodSpec,
                             creases: tuple[CreaseSpec, ...]) -> list[tuple[float, float]]:
    """n_a segments of length l_a centred in every k-th gap between adjacent creases (k = gaps / n_a),
    starting with the gap that holds s = 0 on a closed rod (the one opposite a single crease)."""
    centres = sorted(c.centre for c in creases)
    halves = [crease_halfwidth(c) for c in sorted(creases, key=lambda c: c.centre)]
    if rod.closed and centres:
        gaps = [(centres[-1], centres[0] + rod.length, halves[-1], halves[0])]
        gaps += [(centres[i], centres[i + 1], halves[i], halves[i + 1]) for i in range(len(centres) - 1)]
    else:
        gaps = [(centres[i], centres[i + 1], halves[i], halves[i + 1]) for i in range(len(centres) - 1)]
    if not gaps or len(gaps) % n_a:
        raise SceneError(f"{key}.segments", n_a, f"must divide the number of gaps between adjacent "
                         f"creases ({len(gaps)})")
    spans = []
    for lo, hi, h_lo, h_hi in gaps[:: len(gaps) // n_a]:
        mid = 0.5 * (lo + hi)
        if 0.5 * l_a > 0.5 * (hi - lo) - max(h_lo, h_hi):
            raise SceneError(f"{key}.length", l_a, f"must be at most {hi - lo - 2 * max(h_lo, h_hi):g} "
                             "so the segment stays clear of the nominal crease regions")
        begin = (mid - 0.5 * l_a) % rod.length if rod.closed else mid - 0.5 * l_a
        spans.append((begin, begin + l_a))
    return spans


def _initial(t: dict[str, Any], rod: RodSpec, source_dir: str) -> InitialSpec:
    shape = t.get("shape", "circle" if rod.closed else "straight")
    allowed = ("circle", "static", "file") if rod.closed else ("straight", "file")
    if shape not in allowed:
        kind = "closed" if rod.closed else "open"
        raise SceneError("initial.shape", shape, f"must be one of {list(allowed)} for a {kind} rod")
    if shape == "static" and not t["state"]:
        raise SceneError("initial.state", t["state"], "is required with shape = static: the name of a "
                         "static equilibrium such as folded or inverted")
    if shape != "static" and t["state"]:
        raise SceneError("initial.state", t["state"], "is used only with initial.shape = static")
    path = t["path"]
    if shape == "file":
        if not path.endswith(".npz"):
            raise SceneError("initial.path", path, "must name a saved state .npz file")
        path = os.path.normpath(os.path.join(source_dir, path))
        if not os.path.isfile(path):
            raise SceneError("initial.path", t["path"], f"must be an existing file (looked for {path})")
    elif path:
        raise SceneError("initial.path", path, "is used only with initial.shape = file")
    if rod.closed and t["twist"] != 0.0:
        raise SceneError("initial.twist", t["twist"], "must be 0 on a closed rod: its total twist is a "
                         "whole number of turns (give initial.twist_turns, an integer)")
    if not rod.closed and t["twist_turns"] != 0:
        raise SceneError("initial.twist_turns", t["twist_turns"], "must be 0 on an open rod (give its "
                         "total twist in radians as initial.twist)")
    if shape == "file" and (t["twist"] != 0.0 or t["twist_turns"] != 0):
        key = "initial.twist" if t["twist"] != 0.0 else "initial.twist_turns"
        raise SceneError(key, t[key.split(".")[1]], "must be 0 with initial.shape = file (the saved "
                         "state holds its own twist)")
    return InitialSpec(shape=shape, state=t["state"], path=path, perturbation=t["perturbation"],
                       seed=t["seed"], twist=t["twist"], relax=t["relax"], twist_turns=t["twist_turns"])


def _effects(t: dict[str, Any], time: dict[str, Any]) -> EffectsSpec:
    if "damping" in t["enabled"] and t["damping_mass"] == 0.0 and t["damping_stiffness"] == 0.0:
        raise SceneError("effects.damping_mass", 0.0, "damping is enabled: damping_mass or "
                         "damping_stiffness must be positive")
    contact = [n for n in ("contact", "plane") if n in t["enabled"]]
    if contact and time["integrator"] == "implicit_midpoint":
        raise SceneError("time.integrator", "implicit_midpoint", f"{contact[0]} is enabled: the barrier "
                         "acts at the step's end point; use implicit_euler or generalized_alpha")
    if "plane" in t["enabled"] and not any(t["plane_normal"]):
        raise SceneError("effects.plane_normal", list(t["plane_normal"]), "must be a nonzero vector")
    return EffectsSpec(**t)


def _boundary(t: dict[str, Any], rod: RodSpec) -> BoundarySpec:
    raw = t.get("clamp", [])
    if raw and rod.closed:
        raise SceneError("boundary.clamp", "[...]", "clamps are for open rods (rod.closed = false)")
    if t["pin_rigid_modes"] and not rod.closed:
        raise SceneError("boundary.pin_rigid_modes", True, "is for closed rods; clamp an open rod")
    clamps: list[ClampSpec] = []
    for i, entry in enumerate(raw):
        key = f"boundary.clamp[{i}]"
        c = check_table(key, TABLES["boundary.clamp"], entry)
        vertex = _support_vertex(key, c, entry, rod)
        if vertex is not None and any(other.vertex == vertex for other in clamps):
            raise SceneError(f"{key}.vertex", c["vertex"], "each vertex may be held once")
        if vertex is None and any(other.end == c["end"] for other in clamps):
            raise SceneError(f"{key}.end", c["end"], "each end may be clamped once")
        if (c["kind"] == "slider") != bool(c["free"]):
            raise SceneError(f"{key}.free", list(c["free"]), "must name a slider's free components: "
                             "one or two of x, y, z" if c["kind"] == "slider" else
                             f"is for kind = 'slider' (this is a {c['kind']})")
        if len(c["free"]) == 3:
            raise SceneError(f"{key}.free", list(c["free"]), "must leave at least one component held "
                             "(a slider free in x, y and z holds nothing)")
        for k in ("rotation_axis", "translation_axis"):
            if k in c and not any(c[k]):
                raise SceneError(f"{key}.{k}", list(c[k]), "must be a nonzero vector")
        if c["kind"] != "clamp" and "rotation_axis" in entry:
            raise SceneError(f"{key}.rotation_axis", entry["rotation_axis"], f"is for kind = 'clamp' "
                             f"(a {c['kind']} leaves the rotations free)")
        if c["kind"] != "clamp" and "rotation" in entry:
            raise SceneError(f"{key}.rotation", entry["rotation"], f"is for kind = 'clamp' (a "
                             f"{c['kind']} leaves the rotations free)")
        clamps.append(ClampSpec(end=c.get("end", "vertex"),
                                shortening=_schedule(f"{key}.shortening", c["shortening"]),
                                rotation=_schedule(f"{key}.rotation", c["rotation"]), kind=c["kind"],
                                free=c["free"], rotation_axis=_unit(c.get("rotation_axis")),
                                translation=_schedule(f"{key}.translation", c["translation"]),
                                translation_axis=_unit(c["translation_axis"]),
                                vertex=-1 if vertex is None else vertex))
    return BoundarySpec(clamps=tuple(clamps), pin_rigid_modes=t["pin_rigid_modes"])


def _support_vertex(key: str, c: dict[str, Any], entry: dict[str, Any], rod: RodSpec) -> int | None:
    """The vertex an interior support holds (0 … N − 1), or None for a support on an end."""
    if "vertex" not in c:
        if "end" not in c:
            raise SceneError(f"{key}.end", None, "is required: one of ['start', 'end'] (or give vertex "
                             "for a pin or slider anywhere)")
        return None
    for k in ("end", "shortening", "rotation"):
        if k in entry:
            raise SceneError(f"{key}.{k}", entry[k], "is not used with vertex (a support on a vertex "
                             "moves by translation only)")
    if c["kind"] == "clamp":
        raise SceneError(f"{key}.vertex", c["vertex"], "holds a pin or a slider: set kind = 'pin' or "
                         "'slider' (a clamp holds an end)")
    n = rod.vertices
    if not -n <= c["vertex"] < n:
        raise SceneError(f"{key}.vertex", c["vertex"], f"must lie in [-{n}, {n - 1}] (the rod has {n} "
                         "vertices)")
    return c["vertex"] % n


def _unit(v: tuple[float, ...] | None) -> tuple[float, ...] | None:
    if v is None:
        return None
    norm = math.sqrt(sum(x * x for x in v))
    return tuple(x / norm for x in v)


def _loads(raw: Any, rod: RodSpec) -> tuple[LoadSpec, ...]:
    if not isinstance(raw, list):
        raise SceneError("load", raw, "must be an array of tables [[load]]")
    loads = []
    for i, entry in enumerate(raw):
        t = check_table(f"load[{i}]", TABLES["load"], entry)
        n = rod.vertices
        if not -n <= t["vertex"] < n:
            raise SceneError(f"load[{i}].vertex", t["vertex"], f"must lie in [-{n}, {n - 1}] (the rod has "
                             f"{n} vertices)")
        loads.append(LoadSpec(vertex=t["vertex"] % n, force=t["force"], torque=t["torque"],
                              schedule=_schedule(f"load[{i}]", {k: t[k] for k in SCHEDULE})))
    return tuple(loads)


def _time(t: dict[str, Any]) -> TimeSpec:
    if t["dt"] > t["duration"]:
        raise SceneError("time.dt", t["dt"], f"must be at most time.duration = {t['duration']:g}")
    if t["dt_min"] > t["dt"]:
        raise SceneError("time.dt_min", t["dt_min"], f"must be at most time.dt = {t['dt']:g}")
    if 0.0 < t["dt_max"] < t["dt"]:
        raise SceneError("time.dt_max", t["dt_max"], f"must be 0 (no limit) or at least time.dt = "
                         f"{t['dt']:g}")
    return TimeSpec(**t)

