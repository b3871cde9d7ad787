"""The continuation parameters of ``dersim statics``: their names (with aliases), and the check of a
target value against a scene (the option, the value and what is allowed named in each error).

Canonical names: "overcurvature" (O_c), "crease_angle" (γ, degrees on the command line: the first
crease's; the others keep their turning ratio), "kappa20a" (every actuated segment), "delta" (end
shortening of an open rod), or a dotted scene key continued by ``statics.scene_key``.
"""

from __future__ import annotations

import math

from scenarios.spec import Scene
from statics.rod import check_bending
from statics.scene_key import SceneKey, scene_key

ALIASES = {"overcurvature": "overcurvature", "oc": "overcurvature", "rest.overcurvature": "overcurvature",
           "crease_angle": "crease_angle", "gamma": "crease_angle", "angle_deg": "crease_angle",
           "rest.angle_deg": "crease_angle", "kappa20a": "kappa20a", "actuation": "kappa20a",
           "delta": "delta", "shortening": "delta"}


def canonical_param(param: str) -> str:
    """The parameter's canonical name (aliases: oc, gamma, angle_deg, actuation, shortening, …); a
    dotted name that is no alias is a scene key and is returned as it is."""
    try:
        return ALIASES[param.lower()]
    except KeyError:
        if "." in param:
            return param
        raise ValueError(f"--param {param!r}: one of overcurvature, crease_angle, kappa20a, delta, or a "
                         "scene key such as rest.crease[0].angle_deg") from None


def is_scene_key(name: str) -> bool:
    """Whether a canonical parameter name is a scene key (continued by ``statics.scene_key``)."""
    return name not in ALIASES.values()


def check_target(scene: Scene, param: str, to: float, source: str | None = None,
                 overrides: list[str] | tuple[str, ...] = ()) -> str:
    """``param``'s canonical name, after checking that ``scene`` has it and ``to`` is in its range.

    Ranges are the scene file's: O_c in [0, 1e3], γ in (0, 360) degrees; κ20a and δ any finite number
    (δ below the rod length); a scene key's own range (``scene`` loaded from ``source`` with
    ``overrides``, which a scene key needs). Raises ValueError naming the option, the value and what is
    allowed.
    """
    name = canonical_param(param)
    if not math.isfinite(to):
        raise ValueError(f"--to {to!r}: must be a finite number")
    if is_scene_key(name):
        scene_key_target(name, to, source, overrides)
        return name
    if name == "delta" and scene.rod.closed:
        raise ValueError(f"--param {param!r}: delta (end shortening) is for open rods; scene "
                         f"{scene.name!r} is closed (use overcurvature, crease_angle or kappa20a)")
    if name != "delta" and not scene.rod.closed:
        raise ValueError(f"--param {param!r}: an open rod (the clamped–clamped elastica) continues in delta")
    if scene.rod.closed:
        check_bending(scene)
    if name == "overcurvature" and not 0.0 <= to <= 1e3:
        raise ValueError(f"--to {to!r}: overcurvature O_c must be in [0, 1000]")
    if name == "crease_angle":
        if not scene.rest.creases:
            raise ValueError(f"--param {param!r}: scene {scene.name!r} has no creases")
        if not 0.0 < to < 360.0:
            raise ValueError(f"--to {to!r}: the crease angle γ is in degrees, in (0, 360)")
    if name == "kappa20a" and not scene.actuation:
        raise ValueError(f"--param {param!r}: scene {scene.name!r} has no [[actuation]] segment")
    if name == "delta" and not abs(to) < scene.rod.length:
        raise ValueError(f"--to {to!r}: the end shortening δ must be below the rod length "
                         f"{scene.rod.length:g}")
    return name


def scene_key_target(name: str, to: float, source: str | None, overrides) -> SceneKey:
    """The scene key ``name`` of the scene loaded from ``source`` with ``overrides``, continued to ``to``."""
    if source is None:
        raise ValueError(f"--param {name!r}: a scene key is continued from the scene's file or library "
                         "name (source), which was not given")
    return scene_key(source, list(overrides), name, to)
