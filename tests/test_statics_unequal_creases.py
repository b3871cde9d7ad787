"""Scenes whose creases have different angles: the continuum rest curvature at the scene's own
parameters is the scene's, crease by crease, and a crease-angle continuation scales every turning."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scenarios.build import scene_from_dict
from statics.rod import ClosedRod

UNEQUAL = {"rod": {"closed": True, "length": 2.0, "vertices": 60},
           "rest": {"overcurvature": 0.7, "crease": [{"centre": 0.5, "angle_deg": 90.0},
                                                      {"centre": 1.5, "angle_deg": 130.0}]},
           "initial": {"shape": "circle"}}


def test_the_rest_curvature_at_the_scene_parameters_is_the_scenes_own():
    rod = ClosedRod(scene_from_dict(UNEQUAL, name="unequal"))
    s = np.linspace(0.0, 2.0, 4001)
    _, k20 = rod.kappa0(rod.scene_params(), rod.prepare(s))
    assert np.max(np.abs(k20 - rod.rest.kappa20(s))) < 1e-12 * np.max(np.abs(k20))
    # the second crease turns by π − 130°, not by the first crease's π − 90°
    second = s > 1.0
    assert math.isclose(np.trapezoid(k20[second], s[second]), math.radians(50.0), rel_tol=1e-6)


def test_a_crease_angle_continuation_scales_every_turning():
    rod = ClosedRod(scene_from_dict(UNEQUAL, name="unequal"))
    s = np.linspace(0.0, 2.0, 4001)
    p = rod.scene_params().copy()
    p[1] = math.radians(135.0)  # the first crease halfway to flat: every crease at half its turning
    _, k20 = rod.kappa0(p, rod.prepare(s))
    assert np.max(np.abs(k20 - 0.5 * rod.rest.kappa20(s))) < 1e-12 * np.max(np.abs(k20))
    p[1] = math.pi
    assert np.max(np.abs(rod.kappa0(p, rod.prepare(s))[1])) == 0.0


def test_a_flat_first_crease_before_a_creased_one_is_refused():
    flat_first = {**UNEQUAL, "rest": {"overcurvature": 0.7, "crease": [{"centre": 0.5, "angle_deg": 180.0},
                                                                     {"centre": 1.5, "angle_deg": 130.0}]}}
    with pytest.raises(ValueError, match=r"rest.crease\[0\].angle_deg = 180"):
        ClosedRod(scene_from_dict(flat_first, name="flat_first"))
