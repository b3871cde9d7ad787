"""Speedups of the engine leave its results unchanged: short runs of three scenes (tests/step_reference.py)
against the trajectories the engine of commit 3003129 computed, stored in tests/data/step_reference.npz.

Positions and twist angles agree to 1e-10 (absolute; they are O(1)); velocities, which a step divides by
its length, to 1e-10/h; the Newton iterations of each step to one. On the machine that wrote the
fixture the speedups left q within 4e-13 and the Newton counts exact. The margins are for another CPU or
Warp release, which reorders sums: the shipped recording (tests/test_examples.py) moved by 5e-12 in q
under such a change, and Newton's stopping test sits at the residual's round-off floor, so one
iteration more or less is round-off too. A change of the physics or of the Newton path moves q by
orders of magnitude more, and the Newton counts by more than one."""

import numpy as np
import pytest

from step_reference import FIXTURE, cases, trajectory


@pytest.mark.parametrize("name", sorted(cases()))
def test_trajectory_matches_the_stored_reference(name: str) -> None:
    ref = np.load(FIXTURE)
    scene, settle, step = cases()[name]
    run = trajectory(scene, settle, step)
    np.testing.assert_allclose(run["newton"], ref[f"{name}_newton"], rtol=0.0, atol=1)
    np.testing.assert_allclose(run["q"], ref[f"{name}_q"], rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(run["v"], ref[f"{name}_v"], rtol=0.0, atol=1e-10 / step)
