"""Energy terms.  Built-in effects ("stretch", "bend", "twist", "gravity", "contact", "plane") are imported on demand by
:func:`effect_class`, so an effect a scene does not list is never imported, compiled or launched."""

from dersim.effects.base import (BUILTIN_EFFECTS, Buffers, Effect, RodArrays, effect_class,
                                 make_effects, register_effect)

__all__ = ["BUILTIN_EFFECTS", "Buffers", "Effect", "RodArrays", "effect_class", "make_effects",
           "register_effect"]
