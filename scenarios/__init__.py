"""scenarios: the Scene type, the scene file format, validation, and the library of named scenes."""

from scenarios.spec import (ActuationSpec, BoundarySpec, ClampSpec, CreaseSpec, EffectsSpec, InitialSpec,
                            OutputSpec, RestSpec, RodSpec, Scene, ScheduleSpec, SectionSpec, TimeSpec)

__all__ = ["ActuationSpec", "BoundarySpec", "ClampSpec", "CreaseSpec", "EffectsSpec", "InitialSpec",
           "OutputSpec", "RestSpec", "RodSpec", "Scene", "ScheduleSpec", "SectionSpec", "TimeSpec"]
