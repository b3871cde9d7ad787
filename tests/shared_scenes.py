"""Scenes several test files build: one definition each."""

from scenarios.build import scene_from_dict
from scenarios.spec import Scene


def cantilever(vertices: int = 41, integrator: str = "implicit_euler") -> Scene:
    """A clamped–free strip of length 1 (a = 50, b = 1, EA = 1e5), straight, fixed steps of 1e-3."""
    return scene_from_dict({
        "rod": {"closed": False, "length": 1.0, "vertices": vertices},
        "section": {"a": 50.0, "b": 1.0, "stretch_stiffness": 1e5},
        "rest": {"overcurvature": 0.0}, "initial": {"shape": "straight"},
        "effects": {"enabled": ["stretch", "bend", "twist"]},
        "boundary": {"clamp": [{"end": "start"}]},
        "time": {"duration": 1.0, "dt": 1e-3, "integrator": integrator, "adaptive": False},
        "output": {"logs": []}}, name="test_cantilever")
