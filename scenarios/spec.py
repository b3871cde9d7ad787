"""The Scene: a frozen, validated description of one simulation or continuation problem.

Units are the paper's nondimensional ones (docs/design.md §3): GJ = 1, a = EI1/GJ, b = EI2/GJ, mass per unit
length 1 (times ``section.density``), a facet of a creased annulus has length 1. Angles are in radians
inside the Scene (the scene file takes degrees where it says so). Arclength s runs over [0, l]; on a
closed rod s = 0 is the middle of a facet (the paper's clamp), so crease i of an n_c-crease annulus sits
at s = i − ½.

Nothing here knows about Warp, kernels or integrators; ``dersim.model`` builds the discrete model from a
Scene, and ``statics`` builds the continuum problem from the same Scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from scenarios.units import UnitsSpec

MeshKind = Literal["uniform", "graded"]
ProfileKind = Literal["delta", "delta1", "delta2", "delta3"]
SamplingKind = Literal["integrated", "pointwise"]
InitialShape = Literal["circle", "straight", "static", "file"]
IntegratorKind = Literal["implicit_euler", "implicit_midpoint", "generalized_alpha"]


@dataclass(frozen=True)
class RodSpec:
    """Topology and mesh. ``length`` is l; ``vertices`` is N (a closed rod has N edges, an open one N − 1).

    ``mesh = "graded"`` refines towards every crease and actuation boundary: the spacing near a feature is
    ``grading_min_spacing`` and grows geometrically by at most ``grading_ratio`` per edge; a vertex sits
    exactly on every crease centre.
    """

    closed: bool = True
    length: float = 1.0
    vertices: int = 200
    mesh: MeshKind = "uniform"
    grading_ratio: float = 1.2
    grading_min_spacing: float = 0.0


@dataclass(frozen=True)
class SectionSpec:
    """Cross-section stiffness and inertia (nondimensional, GJ = 1).

    a (in-plane, geodesic, stiff) pairs with κ1; b (out-of-plane, crease and actuation direction, soft)
    pairs with κ2. Either given directly or from the ``shape`` (``scenarios.sections``): for the
    rectangle a = (1+ν)/(6λ)(w/t)², b = (1+ν)/(6λ). ``width`` is the extent along d2 in units of length
    (rendering, rotational inertia, contact), ``thickness`` = width / (w/t) the extent along d1 (a
    circle of radius r has both 2r). ``stretch_stiffness`` is EA/GJ (large: near-inextensible).
    ``density`` scales the mass per unit length (1 by default). ``rotational_inertia_given`` > 0
    replaces the shape's rotational inertia.
    """

    a: float
    b: float
    width_to_thickness: float = 20.0
    poisson: float = 0.33
    torsion_lambda: float = 0.3228
    width: float = 0.05
    stretch_stiffness: float = 1.0e6
    density: float = 1.0
    shape: str = "rectangle"
    rotational_inertia_given: float = 0.0

    @property
    def thickness(self) -> float:
        return self.width / self.width_to_thickness

    @property
    def rotational_inertia(self) -> float:
        """Mass moment of inertia per unit length about the centreline: the given one, else
        density·(w² + t²)/12 (rectangle) or density·(w² + t²)/16 (ellipse, circle)."""
        if self.rotational_inertia_given > 0.0:
            return self.rotational_inertia_given
        return self.density * (self.width ** 2 + self.thickness ** 2) / (12.0 if self.shape == "rectangle"
                                                                         else 16.0)


@dataclass(frozen=True)
class CreaseSpec:
    """One crease: rest curvature sign·(π − γ)·Δ_C^{(l_b,l_e)} on κ2, centred at ``centre``.

    ``angle`` is γ in radians (π means no crease); ``plateau`` is l_e − l_b; ``sign`` is ±1.
    """

    centre: float
    angle: float
    C: float
    plateau: float
    sign: int = 1

    @property
    def turning(self) -> float:
        """The signed turning angle sign·(π − γ) that the crease puts into the rest shape (radians)."""
        return self.sign * (math.pi - self.angle)


@dataclass(frozen=True)
class RestSpec:
    """Rest curvature: κ10 = 2π O_c / l on κ1 (uniform), creases on κ2.

    ``profile`` selects Δ or one of the SI's δ1, δ2, δ3 (widths matched to Δ's nominal region);
    ``sampling`` is "integrated" (exact integral over each Voronoi cell, the default) or "pointwise"
    (the comparison case: density at the vertex times the cell length). The scene format's default
    overcurvature is 1 on a closed rod (a stress-free circle) and 0 on an open one (straight at rest).
    """

    overcurvature: float = 1.0
    creases: tuple[CreaseSpec, ...] = ()
    profile: ProfileKind = "delta"
    sampling: SamplingKind = "integrated"


@dataclass(frozen=True)
class StiffnessSegmentSpec:
    """A plateau of the stiffness profile B(s): (value − base)(end − begin) Δ_C^{(begin,end)}(s) added
    to the base (``begin`` < ``end`` in arclength; on a closed rod ``end`` may exceed l)."""

    begin: float
    end: float
    C: float
    value: float = 1.0


@dataclass(frozen=True)
class BendingSpec:
    """SI §6's bending moment M = B(s)·(a or b)·f(κ) (docs/scenes.md, ``[bending]``).

    B(s) is dimensionless: ``base`` + Σ (value − base)(l_e − l_b)Δ over the ``segments`` (eq. S12 with
    base = w_c/w and plateaus of value 1 between the creases), or the piecewise-linear ``table_s`` (from
    0 to l), ``table_values``; each stencil gets the harmonic mean of B over its Voronoi cell
    (``dersim.stiffness_profile``). ``law = "tanh"``: f(κ) = κ_y tanh(κ/κ_y) + α κ (κ_y in 1/length) for
    the ``components`` (``"kappa1"``, ``"kappa2"``); f(κ) = κ otherwise.
    """

    law: Literal["linear", "tanh"] = "linear"
    components: tuple[str, ...] = ("kappa1", "kappa2")
    kappa_y: float = 0.0
    alpha: float = 0.05
    base: float = 1.0
    segments: tuple[StiffnessSegmentSpec, ...] = ()
    table_s: tuple[float, ...] = ()
    table_values: tuple[float, ...] = ()

    @property
    def uniform(self) -> bool:
        """Whether B ≡ 1 (no profile: the stiffnesses are the section's)."""
        return self.base == 1.0 and not self.segments and not self.table_s


@dataclass(frozen=True)
class ScheduleSpec:
    """Piecewise-linear (``smooth = False``) or C¹ smoothstep (``smooth = True``) interpolation of
    (time, value) knots; constant beyond the ends; ``period`` > 0 repeats the pattern."""

    times: tuple[float, ...] = (0.0,)
    values: tuple[float, ...] = (0.0,)
    smooth: bool = False
    period: float = 0.0


@dataclass(frozen=True)
class ActuationSpec:
    """One actuated segment: κ20a(t)·Δ_C^{(begin,end)} added to the κ2 rest curvature.

    ``begin`` < ``end`` in arclength; on a closed rod ``end`` may exceed l (the segment wraps past s = l).
    ``C`` ≪ end − begin gives the boxcar. ``kappa20a`` is the schedule of κ20a in time; since Δ has unit
    mass, κ20a is the segment's total added turning (radians) and the curvature inside the segment is
    κ20a/(end − begin).
    """

    begin: float
    end: float
    C: float
    kappa20a: ScheduleSpec


@dataclass(frozen=True)
class InitialSpec:
    """The initial state.

    "circle": the planar circle of radius l/(2π) (closed rods), d1 along the plane normal;
    "straight": a straight rod along x (open rods); "static": a named equilibrium from the statics cache
    (``state`` such as "folded" or "inverted"); "file": a saved state ``path`` (.npz, relative to the
    scene file). ``perturbation`` is the amplitude of a seeded random displacement.

    Twist (right-handed about the tangent d3, positive θ turns d1 towards d2): on an open rod ``twist``
    is the total twist in radians added linearly along the rod. On a closed rod the material frame must
    close on itself, so its total twist is a whole number of turns (a fractional total twist cannot
    exist on a closed framed rod): ``twist_turns`` = n turns the frame n times about the tangent going
    once around, uniformly in arclength (twist density 2πn/l), and ``twist`` must be 0.
    """

    shape: InitialShape = "circle"
    state: str = ""
    path: str = ""
    perturbation: float = 0.0
    seed: int = 0
    twist: float = 0.0
    relax: bool = True
    twist_turns: int = 0


@dataclass(frozen=True)
class EffectsSpec:
    """Which physical effects are simulated; an effect not listed costs nothing.

    ``damping_mass`` (α, 1/time) and ``damping_stiffness`` (β, time) are the Rayleigh coefficients used
    when "damping" is listed; ``gravity`` is the acceleration vector used when "gravity" is listed.
    ``contact_activation`` (d̂/t), ``contact_stiffness`` (κ, force) shape the barrier of "contact"
    (self-contact) and "plane" (the plane n·x = ``plane_offset``, n = ``plane_normal`` normalised);
    docs/contact.md.
    """

    enabled: tuple[str, ...] = ("stretch", "bend", "twist")
    damping_mass: float = 0.0
    damping_stiffness: float = 0.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    contact_activation: float = 0.5
    contact_stiffness: float = 1.0
    plane_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    plane_offset: float = 0.0

    def __contains__(self, name: object) -> bool:
        return name in self.enabled


@dataclass(frozen=True)
class ClampSpec:
    """A clamp on one end of an open rod: the end vertex, its neighbour and the end edge's twist are
    prescribed. ``shortening`` is the end-to-end approach (length) over time, applied to the far end
    along the rod's initial axis; ``rotation`` is a rotation (radians) about that axis over time.
    ``kind = "pin"`` holds the end vertex only (rotations free, no ``rotation``); ``"slider"`` holds it
    but for the world components named in ``free``; the shortening moves what is held.
    ``rotation_axis`` (unit, world; None: the initial axis) turns a clamp's end edge rigidly about
    the end vertex; ``translation`` (length) moves what is held along the unit ``translation_axis``.
    ``end = "vertex"``: a pin or slider on vertex ``vertex`` (0 … N − 1) anywhere along the rod."""

    end: Literal["start", "end", "vertex"]
    shortening: ScheduleSpec = field(default_factory=ScheduleSpec)
    rotation: ScheduleSpec = field(default_factory=ScheduleSpec)
    kind: Literal["clamp", "pin", "slider"] = "clamp"
    free: tuple[str, ...] = ()
    rotation_axis: tuple[float, float, float] | None = None
    translation: ScheduleSpec = field(default_factory=ScheduleSpec)
    translation_axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    vertex: int = -1


@dataclass(frozen=True)
class LoadSpec:
    """A point force (force units) and a point moment (force × length) on vertex ``vertex``
    (0 … N − 1), world axes, both times the dimensionless ``schedule`` (constant 1 by default)."""

    vertex: int
    force: tuple[float, float, float]
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    schedule: ScheduleSpec = field(default_factory=lambda: ScheduleSpec(values=(1.0,)))


@dataclass(frozen=True)
class BoundarySpec:
    """Clamps (open rods) and rigid-mode pinning (closed rods: fixes vertex 0, two components of vertex
    1 and the first twist angle, removing exactly the six rigid modes)."""

    clamps: tuple[ClampSpec, ...] = ()
    pin_rigid_modes: bool = False


@dataclass(frozen=True)
class TimeSpec:
    """Time stepping. ``duration`` and ``dt`` in nondimensional time; ``adaptive`` halves the step on a
    rejected step (Newton failure or error estimate above ``error_tolerance``) and grows it back,
    up to ``dt_max`` (0: no limit). ``error_tolerance`` bounds the estimated local error of the vertex
    positions per step (a length, for every integrator); ``rho_inf`` ∈ [0, 1] is generalized-α's
    spectral radius at infinity."""

    duration: float = 1.0
    dt: float = 1.0e-3
    integrator: IntegratorKind = "implicit_midpoint"
    rho_inf: float = 0.8
    adaptive: bool = True
    dt_min: float = 1.0e-8
    dt_max: float = 0.0
    newton_tolerance: float = 1.0e-8
    newton_max_iterations: int = 25
    error_tolerance: float = 1.0e-3


@dataclass(frozen=True)
class OutputSpec:
    """Output: every ``stride``-th accepted step is a frame, and (``every`` > 0) the first step at or
    after each multiple of ``every`` in simulated time, ``event_every`` apart while a snap is under way
    (0: ``every``/10; ``dersim.frame_clock``); ``logs`` names the files written; the run stops once
    they hold ``max_bytes`` (0: no limit)."""

    stride: int = 10
    logs: tuple[str, ...] = ("mcap", "rrd")
    max_bytes: int = 5_000_000_000
    every: float = 0.0
    event_every: float = 0.0


@dataclass(frozen=True)
class CheckSpec:
    """What ``dersim check`` runs on this scene: the κ20a ramp rates (per unit time, fastest first once
    sorted) over which the delay law κ_onset = κ0 + c·r^p is fitted. A scene whose snap leaves the
    normal form's range at the fast rates (its lag there is not yet a power law) names slower ones."""

    rates: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125, 0.0625)


@dataclass(frozen=True)
class Scene:
    """A complete, validated scene. Build it with ``scenarios.load_scene`` or a library factory.

    Its numbers are nondimensional (module docstring); ``units`` says what the scene was given in.
    """

    name: str
    description: str
    rod: RodSpec
    section: SectionSpec
    rest: RestSpec
    actuation: tuple[ActuationSpec, ...] = ()
    initial: InitialSpec = field(default_factory=InitialSpec)
    effects: EffectsSpec = field(default_factory=EffectsSpec)
    boundary: BoundarySpec = field(default_factory=BoundarySpec)
    time: TimeSpec = field(default_factory=TimeSpec)
    output: OutputSpec = field(default_factory=OutputSpec)
    source_dir: str = ""
    units: UnitsSpec = field(default_factory=UnitsSpec)
    loads: tuple[LoadSpec, ...] = ()
    bending: BendingSpec = field(default_factory=BendingSpec)
    check: CheckSpec = field(default_factory=CheckSpec)

    @property
    def kappa10(self) -> float:
        """The uniform in-plane rest curvature κ10 = 2π O_c / l."""
        return 2.0 * math.pi * self.rest.overcurvature / self.rod.length
