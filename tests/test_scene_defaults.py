"""Topology-dependent defaults of the scene format: an open rod is straight at rest, a closed one a
stress-free circle, unless the scene says otherwise."""

import tomllib

import pytest

from dersim.simulation import Simulation
from scenarios.build import scene_from_dict
from scenarios.library import library_path, list_scenes


def test_open_rod_defaults_to_a_straight_rest_shape() -> None:
    """A default open rod starts straight and unstressed: no rest curvature, zero elastic energy."""
    scene = scene_from_dict({"rod": {"closed": False, "vertices": 21}, "output": {"logs": []}})
    assert scene.rest.overcurvature == 0.0 and scene.kappa10 == 0.0
    assert Simulation(scene).energies()["elastic"] == pytest.approx(0.0, abs=1e-20)


def test_closed_rod_defaults_to_a_stress_free_circle() -> None:
    scene = scene_from_dict({"rod": {"closed": True, "vertices": 40}, "output": {"logs": []}})
    assert scene.rest.overcurvature == 1.0
    assert Simulation(scene).energies()["elastic"] < 1e-20


def test_explicit_overcurvature_wins_on_an_open_rod() -> None:
    scene = scene_from_dict({"rod": {"closed": False}, "rest": {"overcurvature": 0.5}})
    assert scene.rest.overcurvature == 0.5


@pytest.mark.parametrize("entry", list_scenes(), ids=lambda e: e.name)
def test_library_scenes_state_their_overcurvature(entry) -> None:
    with open(library_path(entry.name), "rb") as f:
        assert "overcurvature" in tomllib.load(f).get("rest", {}), entry.name
