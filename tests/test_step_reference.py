"""Speedups of the engine leave its results unchanged: short runs of three scenes (tests/step_reference.py)
against the trajectories the engine of commit 3003129 computed, stored in tests/data/step_reference.npz.

With the same Newton counts, positions and twist angles agree to 1e-10 (absolute; they are O(1)) and
velocities, which a step divides by its length, to 1e-10/h. On the machine that wrote the fixture the
speedups left q within 4e-13 with the counts exact; the margin is for another CPU or Warp release, which
reorders sums. Newton's stopping test (residual ≤ 1e-8 of the force scale) sits at the round-off floor,
so such a reordering may also end one step an iteration earlier or later (tests/test_examples.py met
this: 5.8e-9 in q after it); then each count may differ by one and q, v agree at the Newton
tolerance's scale, 1e-7 and 1e-7/h. A change of the physics or of the Newton path moves q by orders of
magnitude more and the counts by more than one."""

import numpy as np
import pytest

from step_reference import FIXTURE, cases, trajectory


@pytest.mark.parametrize("name", sorted(cases()))
def test_trajectory_matches_the_stored_reference(name: str) -> None:
    ref = np.load(FIXTURE)
    scene, settle, step = cases()[name]
    run = trajectory(scene, settle, step)
    np.testing.assert_allclose(run["newton"], ref[f"{name}_newton"], rtol=0.0, atol=1)
    same_path = np.array_equal(run["newton"], ref[f"{name}_newton"])
    atol = 1e-10 if same_path else 1e-7
    np.testing.assert_allclose(run["q"], ref[f"{name}_q"], rtol=0.0, atol=atol)
    np.testing.assert_allclose(run["v"], ref[f"{name}_v"], rtol=0.0, atol=atol / step)
