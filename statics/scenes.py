"""Scenes built directly from the spec dataclasses, for the statics' own tests and examples.

``scenarios.annulus.creased_annulus`` is the library's factory; this one depends on nothing but
``scenarios.spec`` so the statics stands on its own.
"""

from __future__ import annotations

import math

from scenarios.spec import (ActuationSpec, CreaseSpec, RestSpec, RodSpec, Scene, ScheduleSpec,
                            SectionSpec)


def section_ab(width_to_thickness: float = 20.0, poisson: float = 0.33, torsion_lambda: float = 0.3228
               ) -> tuple[float, float]:
    """a = (1+ν)/(6λ)(w/t)², b = (1+ν)/(6λ) (SI eq. S6)."""
    b = (1.0 + poisson) / (6.0 * torsion_lambda)
    return b * width_to_thickness ** 2, b


def annulus_scene(n_creases: int, overcurvature: float = 1.0, crease_angle_deg: float = 180.0,
                  C: float = 0.002, plateau_factor: float = 2e-4, sign: int = 1,
                  actuation: tuple[tuple[float, float], ...] = (), actuation_C: float = 0.002,
                  kappa20a: float = 0.0) -> Scene:
    """A closed annulus of length l = n_c with n_c equal creases at s = i − ½ (i = 1…n_c).

    ``n_creases = 0`` gives the uncreased ring of length 1. ``actuation`` lists (begin, end) segments
    actuated with a constant κ20a.
    """
    a, b = section_ab()
    length = float(max(n_creases, 1))
    gamma = math.radians(crease_angle_deg)
    creases = tuple(CreaseSpec(centre=i - 0.5, angle=gamma, C=C, plateau=plateau_factor * C, sign=sign)
                    for i in range(1, n_creases + 1))
    acts = tuple(ActuationSpec(begin=b0, end=e0, C=actuation_C,
                               kappa20a=ScheduleSpec(times=(0.0,), values=(kappa20a,)))
                 for b0, e0 in actuation)
    return Scene(name=f"annulus_{n_creases}c", description="statics test annulus",
                 rod=RodSpec(closed=True, length=length, vertices=200),
                 section=SectionSpec(a=a, b=b), rest=RestSpec(overcurvature=overcurvature, creases=creases),
                 actuation=acts)
