"""Factories for creased annuli (the paper's main objects) and their actuated segments.

A creased annulus with n_c creases is a closed rod of length l = n_c (each facet has length 1); crease
i (i = 1..n_c) is centred at s = i − ½, with width C and plateau l_e − l_b = 2×10⁻⁴ C; κ10 = 2π O_c / l.
The initial circle lies in a plane with d1 along the plane's normal (the strip's surface normal), so
the creases and the actuation bend about d2, the width direction (docs/design.md §3).

The factories build the same nested dict a scene file would hold and pass it through the loader's
validation, so a factory scene and the equivalent TOML scene are identical and equally checked.
"""

from __future__ import annotations

from typing import Any

from scenarios.build import PLATEAU_PER_C, scene_from_dict, segments_between_creases
from scenarios.spec import ActuationSpec, CreaseSpec, RodSpec, Scene, ScheduleSpec


def annulus_data(n_creases: int, overcurvature: float, crease_angle_deg: float, C: float = 0.002,
                 width_to_thickness: float = 20.0, poisson: float = 0.33, torsion_lambda: float = 0.3228,
                 plateau: float | None = None, profile: str = "delta", vertices: int = 200,
                 actuation: tuple[ActuationSpec, ...] = (), **tables: dict[str, Any]
                 ) -> dict[str, Any]:
    """The scene-file structure (nested dicts) of :func:`creased_annulus`; ``tables`` are extra
    scene tables by name (``time={"duration": 5.0}``, ``effects={...}``, ``initial={...}``, ...)."""
    rest: dict[str, Any] = {"overcurvature": overcurvature, "profile": profile}
    if n_creases > 0:
        rest.update(count=n_creases, angle_deg=crease_angle_deg, C=C,
                    plateau=PLATEAU_PER_C * C if plateau is None else plateau)
    data: dict[str, Any] = {
        "rod": {"closed": True, "length": float(max(n_creases, 1)), "vertices": vertices},
        "section": {"width_to_thickness": width_to_thickness, "poisson": poisson,
                    "torsion_lambda": torsion_lambda},
        "rest": rest,
        "actuation": [{"begin": a.begin, "end": a.end, "C": a.C, "times": list(a.kappa20a.times),
                       "values": list(a.kappa20a.values), "smooth": a.kappa20a.smooth,
                       "period": a.kappa20a.period} for a in actuation],
    }
    for name, table in tables.items():
        data[name] = {**data.get(name, {}), **table}
    return data


def creased_annulus(n_creases: int, overcurvature: float, crease_angle_deg: float, C: float = 0.002,
                    width_to_thickness: float = 20.0, poisson: float = 0.33,
                    torsion_lambda: float = 0.3228, plateau: float | None = None, profile: str = "delta",
                    vertices: int = 200, actuation: tuple[ActuationSpec, ...] = (), name: str = "",
                    description: str = "", **tables: dict[str, Any]) -> Scene:
    """A validated creased-annulus Scene.

    ``n_creases`` n_c ≥ 0 (0: a plain annulus of length 1); ``overcurvature`` O_c; ``crease_angle_deg``
    γ in degrees (180: flat); ``C`` and ``plateau`` (default 2×10⁻⁴ C) in units of length; section
    from w/t, ν, λ; ``actuation`` segments (see :func:`actuated_segments`); ``tables`` extra scene
    tables by name, e.g. ``time={"duration": 5.0, "dt": 0.01}``, ``effects={"enabled": [...]}``,
    ``initial={"perturbation": 1e-3}``.
    """
    data = annulus_data(n_creases, overcurvature, crease_angle_deg, C, width_to_thickness, poisson,
                        torsion_lambda, plateau, profile, vertices, actuation, **tables)
    data.setdefault("scene", {})
    data["scene"].setdefault("description", description or
                             f"creased annulus n_c = {n_creases}, O_c = {overcurvature:g}, "
                             f"γ = {crease_angle_deg:g}°")
    if name:
        data["scene"]["name"] = name
    return scene_from_dict(data, name=f"annulus_{n_creases}crease")


def actuated_segments(n_creases: int, n_a: int, l_a: float, kappa20a: ScheduleSpec = ScheduleSpec(),
                      C: float = 0.001, crease_C: float = 0.002, crease_plateau: float | None = None
                      ) -> tuple[ActuationSpec, ...]:
    """n_a actuated segments of length l_a placed symmetrically between adjacent creases of an
    n_c-crease annulus (paper, "Switches between different states"): segment j is centred midway
    between two creases, in every (n_c/n_a)-th gap starting from the gap at s = 0 ≡ l, so for n_c = 1
    a segment of length ½ covers the half opposite the crease, [¾, 5⁄4] wrapping past s = l.
    ``kappa20a`` is the shared schedule of κ20a (the segment's added turning ∫κ ds, radians; the
    curvature inside a segment is κ20a / l_a); ``C`` the boxcar's edge width."""
    plateau = PLATEAU_PER_C * crease_C if crease_plateau is None else crease_plateau
    rod = RodSpec(closed=True, length=float(n_creases))
    creases = tuple(CreaseSpec(centre=i - 0.5, angle=0.0, C=crease_C, plateau=plateau)
                    for i in range(1, n_creases + 1))
    spans = segments_between_creases("actuation", n_a, l_a, rod, creases)
    return tuple(ActuationSpec(begin=b, end=e, C=C, kappa20a=kappa20a) for b, e in spans)
