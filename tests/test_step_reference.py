"""Speedups of the engine leave its results unchanged: short runs of three scenes (tests/step_reference.py)
against the trajectories the engine of commit 3003129 computed, stored in tests/data/step_reference.npz.

Positions and twist angles agree to 1e-12 (absolute; they are O(1)); velocities, which a step divides by
its length, to 1e-12/h; the Newton iterations exactly. A change of the summation order in a kernel moves
results by round-off (~1e-15), a change of the physics or of the Newton path by far more."""

import numpy as np
import pytest

from step_reference import FIXTURE, cases, trajectory


@pytest.mark.parametrize("name", sorted(cases()))
def test_trajectory_matches_the_stored_reference(name: str) -> None:
    ref = np.load(FIXTURE)
    scene, settle, step = cases()[name]
    run = trajectory(scene, settle, step)
    np.testing.assert_array_equal(run["newton"], ref[f"{name}_newton"])
    np.testing.assert_allclose(run["q"], ref[f"{name}_q"], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(run["v"], ref[f"{name}_v"], rtol=0.0, atol=1e-12 / step)
