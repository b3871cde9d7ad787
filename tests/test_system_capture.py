"""The recorded evaluation (RodSystem's CPU graph of the frames and the energy kernels) gives bitwise what
the launches one by one give, with and without the Hessian, after a commit, after the step-start frames
were replaced by new arrays, and with an effect that is launched outside the graph (the strip's point
load; its gravity is in the graph)."""

import numpy as np
import pytest

from dersim.frames import ReferenceFrames
from dersim.initial import build_initial_state
from dersim.model import build_model
from dersim.system import RodSystem
from step_reference import annulus_scene, strip_scene


def systems(scene):
    model = build_model(scene)
    init = build_initial_state(model, scene)
    return (init.q, RodSystem(model, init.q, init.d1, capture=True),
            RodSystem(model, init.q, init.d1, capture=False))


def same(a, b, q, hessian):
    ea, eb = a.evaluate(q, hessian), b.evaluate(q, hessian)
    assert ea.energy == eb.energy
    np.testing.assert_array_equal(ea.gradient, eb.gradient)
    np.testing.assert_array_equal(ea.hessian_data, eb.hessian_data)


@pytest.mark.parametrize("scene", [annulus_scene("implicit_euler", 1e-2), strip_scene()],
                         ids=["annulus", "strip"])
def test_recorded_evaluation_is_bitwise_the_launched_one(scene) -> None:
    q0, captured, launched = systems(scene)
    assert captured._captured and captured._capture and not launched._capture
    assert [x.name for x in captured._launched] == ([] if scene.rod.closed else ["load"])
    rng = np.random.default_rng(0)
    q = q0 + 1e-3 * rng.standard_normal(q0.size)
    for hessian in (True, False, True):
        same(captured, launched, q, hessian)
    for s in (captured, launched):
        s.commit(q)
    q2 = q + 1e-3 * rng.standard_normal(q0.size)
    same(captured, launched, q2, True)
    for s in (captured, launched):  # new step-start arrays: a graph recorded on the old ones must not be used
        fresh = ReferenceFrames.empty(len(s.rod.edge_vertices), s.rod.n_stencils, s.frames.device)
        fresh.assign(s.frames.reference)
        s.frames.reference = fresh
    q3 = q2 + 1e-3 * rng.standard_normal(q0.size)
    same(captured, launched, q3, True)
    assert len(captured._graphs) == 4  # with and without the Hessian, the frames alone (commit), anew
