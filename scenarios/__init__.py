"""scenarios: the Scene type, the scene file format, validation, and the library of named scenes."""

from scenarios.annulus import actuated_segments, annulus_data, creased_annulus
from scenarios.build import scene_from_dict
from scenarios.errors import SceneError
from scenarios.library import SceneEntry, list_scenes, scene_names
from scenarios.loader import apply_overrides, load_scene, load_scene_file, parse_override, scene_to_dict
from scenarios.sections import section_stiffness
from scenarios.schedule import constant, cycle, evaluate, evaluate_many, hold_release, ramp
from scenarios.spec import (ActuationSpec, BoundarySpec, ClampSpec, CreaseSpec, EffectsSpec, InitialSpec,
                            OutputSpec, RestSpec, RodSpec, Scene, ScheduleSpec, SectionSpec, TimeSpec)

__all__ = ["ActuationSpec", "BoundarySpec", "ClampSpec", "CreaseSpec", "EffectsSpec", "InitialSpec",
           "OutputSpec", "RestSpec", "RodSpec", "Scene", "ScheduleSpec", "SectionSpec", "TimeSpec",
           "SceneEntry", "SceneError", "actuated_segments", "annulus_data", "apply_overrides", "constant",
           "creased_annulus", "cycle", "evaluate", "evaluate_many", "hold_release", "list_scenes",
           "load_scene", "load_scene_file", "parse_override", "ramp", "scene_from_dict", "scene_names",
           "scene_to_dict", "section_stiffness"]
