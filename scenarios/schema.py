"""The scene file's keys (format 1): type, default, allowed range, units and meaning of every key.

This is the one place where defaults live; ``docs/scenes.md`` documents the same keys and a test keeps
the two in step. A default is a value, ``REQUIRED`` (the key must be given) or ``DERIVED`` (computed
from other keys by the loader, as the key's doc says). Array-of-tables entries are checked with the
schema named by the table (``rest.crease``, ``bending.segment``, ``actuation``, ``boundary.clamp``);
schedule-valued keys are inline tables checked with ``SCHEDULE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from scenarios.errors import SceneError

FORMAT = 1
REQUIRED = "<required>"
DERIVED = "<derived>"
NAME_CHARS = set("abcdefghijklmnopqrstuvwxyz0123456789_-")


@dataclass(frozen=True)
class Key:
    """One key. ``kind``: float, int, bool, str, name, choice, floats (fixed ``size`` or any), choices
    (a list of distinct ``choices``), sign (+1 or −1), schedule (an inline table). Numeric ranges are [low, high] with
    ``open_low``/``open_high`` making an end exclusive; ``None`` is unbounded (finite always)."""

    kind: str
    default: Any
    doc: str
    units: str = ""
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple[str, ...] = ()
    size: int | None = None

    def allowed(self) -> str:
        """The allowed values in words (used in error messages and docs)."""
        if self.kind in ("choice", "choices"):
            what = "one of" if self.kind == "choice" else "a list of distinct values from"
            return f"{what} {list(self.choices)}"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "sign":
            return "1 or -1"
        if self.kind == "str":
            return "a string"
        if self.kind == "name":
            return "a non-empty string of a-z, 0-9, '_', '-'"
        if self.kind == "schedule":
            return "an inline table {times = [...], values = [...], smooth, period}"
        base = {"float": "a finite number", "int": "an integer",
                "floats": f"a list of {self.size or 'one or more'} finite numbers"}[self.kind]
        if self.low is None and self.high is None:
            return base
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        left = "(" if self.open_low or self.low is None else "["
        right = ")" if self.open_high or self.high is None else "]"
        return f"{base} in {left}{lo}, {hi}{right}"


def _in_range(key: Key, x: float) -> bool:
    if not math.isfinite(x):
        return False
    if key.low is not None and (x < key.low or (key.open_low and x == key.low)):
        return False
    return not (key.high is not None and (x > key.high or (key.open_high and x == key.high)))


def check_value(path: str, key: Key, value: Any) -> Any:
    """``value`` checked against ``key`` and normalized (ints to floats, lists to tuples); raises
    :class:`SceneError` naming ``path``."""
    def fail() -> SceneError:
        return SceneError(path, value, f"must be {key.allowed()}")

    is_number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if key.kind == "float":
        if not is_number or not _in_range(key, float(value)):
            raise fail()
        return float(value)
    if key.kind == "int":
        if not isinstance(value, int) or isinstance(value, bool) or not _in_range(key, value):
            raise fail()
        return value
    if key.kind == "sign":
        if not isinstance(value, int) or isinstance(value, bool) or value not in (1, -1):
            raise fail()
        return value
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise fail()
        return value
    if key.kind in ("str", "name", "choice"):
        if not isinstance(value, str):
            raise fail()
        if key.kind == "name" and not (value and set(value) <= NAME_CHARS):
            raise fail()
        if key.kind == "choice" and value not in key.choices:
            raise fail()
        return value
    if key.kind == "floats":
        if not isinstance(value, list) or not value or (key.size and len(value) != key.size):
            raise fail()
        for i, x in enumerate(value):
            if not isinstance(x, (int, float)) or isinstance(x, bool) or not _in_range(key, float(x)):
                raise SceneError(f"{path}[{i}]", x, f"must be {key.allowed()}")
        return tuple(float(x) for x in value)
    if key.kind == "choices":
        if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
            raise fail()
        for i, x in enumerate(value):
            if x not in key.choices or x in value[:i]:
                raise SceneError(f"{path}[{i}]", x, f"must be {key.allowed()}")
        return tuple(value)
    if key.kind == "schedule":
        if not isinstance(value, dict):
            raise fail()
        return check_table(path, SCHEDULE, value)
    raise AssertionError(f"unknown key kind {key.kind!r}")


def check_table(path: str, schema: dict[str, Key], table: Any) -> dict[str, Any]:
    """Every key of ``table`` checked, unknown keys refused, missing ones filled with their defaults
    (``DERIVED`` ones are left for the loader, absent from the result)."""
    if not isinstance(table, dict):
        raise SceneError(path, table, "must be a table")
    for name in table:
        if name not in schema:
            raise SceneError(f"{path}.{name}", table[name],
                             f"unknown key; the keys of [{path}] are {sorted(schema)}")
    out: dict[str, Any] = {}
    for name, key in schema.items():
        if name in table:
            out[name] = check_value(f"{path}.{name}", key, table[name])
        elif key.default is REQUIRED:
            raise SceneError(f"{path}.{name}", None, f"is required: {key.allowed()}")
        elif key.kind == "schedule":
            out[name] = check_table(f"{path}.{name}", SCHEDULE, {})
        elif key.default is not DERIVED:
            out[name] = key.default
    return out


SCHEDULE = {
    "times": Key("floats", (0.0,), "knot times, strictly increasing", "time"),
    "values": Key("floats", (0.0,), "knot values, as many as times", "units of the driven quantity"),
    "smooth": Key("bool", False, "C¹ smoothstep between knots instead of linear"),
    "period": Key("float", 0.0, "repeat the pattern with this period (0: no repeat); must be at least "
                  "times[-1] − times[0]", "time", low=0.0),
}

TABLES: dict[str, dict[str, Key]] = {
    "scene": {
        "name": Key("name", DERIVED, "scene name; default: the file's stem"),
        "description": Key("str", "", "one-line description"),
        "format": Key("int", FORMAT, "scene file format version", low=FORMAT, high=FORMAT),
    },
    "rod": {
        "closed": Key("bool", True, "closed ring (true) or open rod (false)"),
        "length": Key("float", DERIVED, "rod length l; default: the crease count n with rest.count = n, "
                      "else 1", "length", low=0.0, open_low=True, high=1e6),
        "vertices": Key("int", 200, "number of vertices N (closed: N edges, open: N − 1)",
                        low=3, high=1_000_000),
        "mesh": Key("choice", "uniform", "vertex spacing", choices=("uniform", "graded")),
        "grading_ratio": Key("float", 1.2, "graded mesh: largest ratio of neighbouring edge lengths",
                             low=1.0, open_low=True, high=10.0),
        "grading_min_spacing": Key("float", 0.0, "graded mesh: spacing at creases and actuation "
                                   "boundaries (0: the mesher chooses)", "length", low=0.0),
    },
    "section": {
        "a": Key("float", DERIVED, "in-plane (geodesic) bending stiffness EI1/GJ, pairs with κ1; give "
                 "a and b together or neither; default (1+ν)/(6λ)(w/t)²", low=0.0, open_low=True),
        "b": Key("float", DERIVED, "out-of-plane (crease, actuation) bending stiffness EI2/GJ, pairs "
                 "with κ2; default (1+ν)/(6λ)", low=0.0, open_low=True),
        "shape": Key("choice", "rectangle", "cross-section: rectangle w × t (a strip), ellipse with axes w "
                      "(along d2) and t (along d1), circle of radius r",
                      choices=("rectangle", "ellipse", "circle")),
        "width_to_thickness": Key("float", 20.0, "aspect ratio w/t of the rectangle or ellipse (not with "
                                  "thickness)", low=1.0, high=1e4),
        "thickness": Key("float", DERIVED, "rectangle, ellipse: thickness t along d1 (not with "
                          "width_to_thickness); default width / width_to_thickness", "length",
                          low=0.0, open_low=True),
        "radius": Key("float", DERIVED, "circle: radius r (required with shape = circle; its width and "
                       "thickness are 2r)", "length", low=0.0, open_low=True),
        "rotational_inertia": Key("float", DERIVED, "mass moment of inertia about the centreline per "
                                   "unit length; default density·(w² + t²)/12 (rectangle), "
                                   "density·(w² + t²)/16 (ellipse), density·r²/2 (circle)",
                                   "mass·length", low=0.0, open_low=True),
        "poisson": Key("float", 0.33, "Poisson's ratio ν (not with a, b given)", low=-1.0,
                       open_low=True, high=0.5),
        "torsion_lambda": Key("float", 0.3228, "rectangle: torsion factor λ, GJ = λ G w t³ (not with a, b "
                              "given)",
                              low=0.0, open_low=True, high=1.0 / 3.0),
        "width": Key("float", 0.05, "rectangle, ellipse: width w along d2 (rendering, rotational "
                      "inertia, contact)", "length",
                     low=0.0, open_low=True),
        "stretch_stiffness": Key("float", 1.0e6, "axial stiffness EA/GJ; near-inextensible (the "
                                 "statics are inextensible: 10⁴ shifts ε by 0.2 %, 10⁶ by 10⁻⁵)",
                                 "1/length²", low=0.0, open_low=True),
        "density": Key("float", 1.0, "mass per unit length relative to the unit", low=0.0,
                       open_low=True),
        "youngs_modulus": Key("float", DERIVED, "Young's modulus E; given, the scene is in SI (lengths in "
                               "m, times in s: docs/scenes.md, Physical units)", "Pa", low=0.0,
                               open_low=True),
        "shear_modulus": Key("float", DERIVED, "SI: shear modulus G (not with poisson); default "
                              "E/(2(1+ν))", "Pa", low=0.0, open_low=True),
        "mass_density": Key("float", DERIVED, "SI: mass density ρ; required with youngs_modulus",
                             "kg/m³", low=0.0, open_low=True),
    },
    "bending": {
        "law": Key("choice", "linear", "moment law M = B(s)·(a or b)·f(κ) of the pointwise elastic "
                   "curvature κ: linear f = κ, or tanh f = κ_y tanh(κ/κ_y) + α κ (SI §6)",
                   choices=("linear", "tanh")),
        "components": Key("choices", ("kappa1", "kappa2"), "law = tanh: the curvatures that follow it "
                          "(the others stay linear)", choices=("kappa1", "kappa2")),
        "kappa_y": Key("float", DERIVED, "law = tanh: the curvature κ_y at which the moment levels off; "
                       "required with law = tanh", "1/length", low=0.0, open_low=True),
        "alpha": Key("float", 0.05, "law = tanh: the hardening slope α (stiffness (1 + α)·(a or b) at "
                     "small κ)", low=0.0, high=1e3),
        "base": Key("float", 1.0, "B(s) outside the [[bending.segment]] plateaus (S12: w_c/w)",
                    low=0.0, open_low=True, high=1e6),
        "s": Key("floats", DERIVED, "table form of B(s): knots from 0 to l, strictly increasing (not "
                 "with [[bending.segment]])", "length"),
        "values": Key("floats", DERIVED, "table form of B(s): B at the knots, linear between",
                      low=0.0, open_low=True, high=1e6),
    },
    "bending.segment": {
        "begin": Key("float", REQUIRED, "plateau start l_b", "length"),
        "end": Key("float", REQUIRED, "plateau end l_e > begin; may exceed l on closed rods", "length"),
        "value": Key("float", 1.0, "B on the plateau", low=0.0, open_low=True, high=1e6),
        "C": Key("float", REQUIRED, "Δ width C of the plateau's edges", "length", low=0.0, open_low=True),
    },
    "rest": {
        "overcurvature": Key("float", DERIVED, "O_c; κ10 = 2π O_c / l; default 1 on a closed rod (its "
                             "circle is stress free), 0 on an open one (straight at rest)",
                             low=0.0, high=1e3),
        "count": Key("int", 0, "n equal creases at s = (i − ½) l/n, i = 1..n (not with [[rest.crease]])",
                     low=0, high=10_000),
        "angle_deg": Key("float", DERIVED, "crease angle γ of the counted creases (180: flat); "
                         "required with count > 0", "degrees", low=0.0, high=360.0, open_low=True,
                         open_high=True),
        "C": Key("float", 0.002, "Δ width C of the counted creases", "length", low=0.0, open_low=True),
        "plateau": Key("float", DERIVED, "l_e − l_b of the counted creases; default 2×10⁻⁴ C", "length",
                       low=0.0),
        "sign": Key("sign", 1, "bending direction of the counted creases"),
        "profile": Key("choice", "delta", "crease profile: Δ of eq. (1) or SI §5's δ1, δ2, δ3 with "
                       "matched widths", choices=("delta", "delta1", "delta2", "delta3")),
        "sampling": Key("choice", "integrated", "rest curvature per vertex: exact cell integral or "
                        "pointwise (comparison case)", choices=("integrated", "pointwise")),
    },
    "rest.crease": {
        "centre": Key("float", REQUIRED, "crease centre (l_b + l_e)/2, inside [0, l]", "length"),
        "angle_deg": Key("float", REQUIRED, "crease angle γ (180: flat)", "degrees", low=0.0,
                         high=360.0, open_low=True, open_high=True),
        "C": Key("float", 0.002, "Δ width C", "length", low=0.0, open_low=True),
        "plateau": Key("float", DERIVED, "l_e − l_b; default 2×10⁻⁴ C", "length", low=0.0),
        "sign": Key("sign", 1, "bending direction ±1"),
    },
    "actuation": {
        "begin": Key("float", DERIVED, "segment start l_b (explicit form, with end)", "length"),
        "end": Key("float", DERIVED, "segment end l_e > begin; may exceed l on closed rods", "length"),
        "segments": Key("int", DERIVED, "helper form: number n_a of segments between creases",
                        low=1, high=10_000),
        "length": Key("float", DERIVED, "helper form: segment length l_a", "length", low=0.0,
                      open_low=True),
        "between": Key("choice", "creases", "helper form: what the segments sit between",
                       choices=("creases",)),
        "C": Key("float", 0.001, "Δ width C of the boxcar, at most a tenth of the segment length",
                 "length", low=0.0, open_low=True),
        "times": Key("floats", (0.0,), "κ20a schedule knot times, strictly increasing", "time"),
        "values": Key("floats", (0.0,), "κ20a at the knots: the segment's added turning ∫κ ds",
                      "radians"),
        "smooth": Key("bool", False, "C¹ smoothstep between knots instead of linear"),
        "period": Key("float", 0.0, "repeat the schedule with this period (0: no repeat)", "time",
                      low=0.0),
    },
    "initial": {
        "shape": Key("choice", DERIVED, "initial centreline; default circle (closed) or straight (open)",
                     choices=("circle", "straight", "static", "file")),
        "state": Key("str", "", "shape = static: the named equilibrium (e.g. folded, inverted)"),
        "path": Key("str", "", "shape = file: saved state .npz, relative to the scene file"),
        "perturbation": Key("float", 0.0, "amplitude of a seeded random displacement", "length",
                            low=0.0),
        "seed": Key("int", 0, "seed of the perturbation", low=0, high=2 ** 63 - 1),
        "twist": Key("float", 0.0, "open rods: total twist added linearly along the rod (closed rods: "
                     "use twist_turns)", "radians"),
        "twist_turns": Key("int", 0, "closed rods: whole turns of the material frame about the tangent "
                           "once around the ring, uniform in arclength", "turns", low=-10_000,
                           high=10_000),
        "relax": Key("bool", True, "shape = static: relax the continuum state onto the discrete "
                     "equilibrium (Newton on ε) before the run, so it starts at rest"),
    },
    "effects": {
        "enabled": Key("choices", ("stretch", "bend", "twist"), "the simulated effects",
                       choices=("stretch", "bend", "twist", "damping", "gravity", "contact", "plane")),
        "damping_mass": Key("float", 0.0, "Rayleigh mass coefficient α", "1/time", low=0.0),
        "damping_stiffness": Key("float", 0.0, "Rayleigh stiffness coefficient β", "time", low=0.0),
        "gravity": Key("floats", (0.0, 0.0, -9.81), "gravitational acceleration", "length/time²",
                       size=3),
        "contact_activation": Key("float", 0.5, "contact, plane: the barrier's activation distance d̂ "
                                  "as a multiple of the thickness t (docs/contact.md)", "thickness",
                                  low=0.0, open_low=True, high=10.0),
        "contact_stiffness": Key("float", 1.0, "contact, plane: the barrier's stiffness κ (a pair "
                                 "adds κ ℓ ψ(gap/d̂))", "force", low=0.0, open_low=True),
        "plane_normal": Key("floats", (0.0, 0.0, 1.0), "plane: normal of the rigid plane, towards the "
                            "rod's side (normalised; not zero)", size=3),
        "plane_offset": Key("float", 0.0, "plane: the plane is n·x = plane_offset (n the unit normal)",
                            "length"),
    },
    "boundary": {
        "pin_rigid_modes": Key("bool", False, "closed rods: pin the six rigid modes"),
    },
    "boundary.clamp": {
        "end": Key("choice", DERIVED, "which end is held; required unless vertex is given",
                    choices=("start", "end")),
        "vertex": Key("int", DERIVED, "pin, slider: hold this vertex instead of an end (0 … N − 1, "
                       "negative counts from the end); not with end, shortening or rotation",
                       low=-1_000_000, high=1_000_000),
        "shortening": Key("schedule", {}, "inward displacement of this end along the initial axis",
                          "length"),
        "rotation": Key("schedule", {}, "rotation of this clamp about rotation_axis (right-handed)",
                         "radians"),
        "rotation_axis": Key("floats", DERIVED, "clamp: the axis (world, through the end vertex; "
                              "normalised, not zero) of rotation; default the rod's initial axis, about "
                              "which the end edge turns in place", size=3),
        "translation": Key("schedule", {}, "displacement of what this support holds along "
                            "translation_axis (added to shortening)", "length"),
        "translation_axis": Key("floats", (1.0, 0.0, 0.0), "direction of translation (world; "
                                 "normalised, not zero)", size=3),
        "kind": Key("choice", "clamp", "clamp: the end vertex, its neighbour and the end edge's twist "
                     "held; pin: the end vertex held, rotations free; slider: the end vertex held but "
                     "for the components in free", choices=("clamp", "pin", "slider")),
        "free": Key("choices", (), "slider: the end vertex's position components left free (world "
                     "axes)", choices=("x", "y", "z")),
    },
    "load": {
        "vertex": Key("int", REQUIRED, "the loaded vertex, 0 … N − 1; negative counts from the end "
                       "(−1 the last)", low=-1_000_000, high=1_000_000),
        "force": Key("floats", (0.0, 0.0, 0.0), "point force on it (world axes), times the schedule",
                      "force", size=3),
        "torque": Key("floats", (0.0, 0.0, 0.0), "point moment on it (world axes, right-handed), times "
                       "the schedule; acts on the material frame of the adjacent edge(s)", "force·length",
                       size=3),
        "times": Key("floats", (0.0,), "schedule knot times, strictly increasing", "time"),
        "values": Key("floats", (1.0,), "the factor on force and torque at the knots", ""),
        "smooth": Key("bool", False, "C¹ smoothstep between knots instead of linear"),
        "period": Key("float", 0.0, "repeat the schedule with this period (0: no repeat)", "time",
                      low=0.0),
    },
    "time": {
        "duration": Key("float", 1.0, "simulated time", "time", low=0.0, open_low=True),
        "dt": Key("float", 1.0e-3, "(initial) time step, at most duration", "time", low=0.0,
                  open_low=True),
        "integrator": Key("choice", "implicit_midpoint", "time integrator",
                          choices=("implicit_euler", "implicit_midpoint", "generalized_alpha")),
        "rho_inf": Key("float", 0.8, "generalized-α spectral radius at infinity (1: no numerical "
                       "dissipation, 0: the most); other integrators ignore it", low=0.0, high=1.0),
        "adaptive": Key("bool", True, "halve rejected steps and grow them back"),
        "dt_min": Key("float", 1.0e-8, "smallest step, at most dt", "time", low=0.0, open_low=True),
        "dt_max": Key("float", 0.0, "largest step (0: no limit), else at least dt", "time", low=0.0),
        "newton_tolerance": Key("float", 1.0e-8, "Newton residual tolerance", low=0.0, open_low=True,
                                high=1.0, open_high=True),
        "newton_max_iterations": Key("int", 25, "Newton iterations per step", low=1, high=1000),
        "error_tolerance": Key("float", 1.0e-3, "adaptive step: largest estimated local error of the "
                               "vertex positions per step (same meaning for every integrator)",
                               "length", low=0.0, open_low=True),
    },
    "check": {
        "rates": Key("floats", (1.0, 0.5, 0.25, 0.125, 0.0625), "`dersim check`: the κ20a ramp rates of "
                     "the delay law, two or more distinct (the command's --rates overrides them)",
                     "1/time", low=0.01, high=100.0),
    },
    "output": {
        "stride": Key("int", 10, "every stride-th accepted step is a frame", low=1),
        "logs": Key("choices", ("mcap", "rrd"), "log files written (may be empty)",
                    choices=("mcap", "rrd")),
        "max_bytes": Key("int", 5_000_000_000, "the run stops cleanly (summary status \"stopped\") once "
                         "its logs reach this size (0: no limit)", "bytes", low=0),
        "every": Key("float", 0.0, "also a frame at each multiple of this simulated time, a step "
                     "shortened to land there (0: the stride alone)", "time", low=0.0),
        "event_every": Key("float", 0.0, "with every: the frame interval while a snap is under way "
                           "(0: every/10)", "time", low=0.0),
    },
}

SUBTABLES: dict[str, dict[str, str]] = {"rest": {"crease": "rest.crease"},
                                         "bending": {"segment": "bending.segment"},
                                         "boundary": {"clamp": "boundary.clamp"}}
"""Arrays of tables inside a table: [[rest.crease]], [[bending.segment]] and [[boundary.clamp]]."""

TOP_ARRAYS = ("actuation", "load")
"""Arrays of tables at the top level: [[actuation]] and [[load]]."""

TOP_TABLES = tuple(name for name in TABLES if "." not in name and name not in TOP_ARRAYS)
"""The plain top-level tables, in file order."""
