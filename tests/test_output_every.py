"""Frames by simulated time (issue 13 item 5): ``output.every`` and the denser window around snaps."""

from __future__ import annotations

import numpy as np
import pytest

from dersim.frame_clock import FrameClock
from scenarios.errors import SceneError
from scenarios.loader import load_scene
from scenarios.spec import OutputSpec


def test_the_clock_lands_on_every_multiple_and_keeps_the_stride():
    clock = FrameClock(OutputSpec(stride=3, every=0.25), 0.0)
    assert clock.to_next(0.0) == pytest.approx(0.25)
    assert clock.to_next(0.1) == pytest.approx(0.15)
    assert not clock.due(0.1, 1)
    assert clock.due(0.25 - 1e-16, 2)  # a step landed on the multiple (to round-off)
    assert clock.to_next(0.25) == pytest.approx(0.25)
    assert clock.due(0.3, 3)  # the stride
    assert not clock.due(0.4, 4)
    off = FrameClock(OutputSpec(stride=2), 0.0)
    assert off.to_next(0.3) == np.inf and off.due(1.0, 2) and not off.due(1.1, 3)


def test_the_event_window_is_denser_only_while_an_event_is_under_way():
    clock = FrameClock(OutputSpec(stride=1000, every=1.0), 0.0)
    assert clock.event_every == pytest.approx(0.1)
    assert clock.to_next(0.05) == pytest.approx(0.95)
    assert clock.to_next(0.05, event=True) == pytest.approx(0.05)
    assert clock.due(0.1, 1, event=True) and not clock.due(0.15, 2, event=True)
    assert clock.due(0.2, 3, event=True) and not clock.due(0.3, 4, event=False)
    given = FrameClock(OutputSpec(every=1.0, event_every=0.02), 0.0)
    assert given.event_every == 0.02


@pytest.mark.parametrize("key, value", [("every", "-1"), ("event_every", "-0.5"), ("every", '"often"')])
def test_bad_intervals_are_scene_errors(key, value):
    with pytest.raises(SceneError, match=f"output.{key}"):
        load_scene("annulus_1crease_switch", [f"output.{key}={value}"])


def test_a_snap_run_has_frames_every_half_unit_and_a_dense_window_at_the_snap(tmp_path):
    """The switch scene with output.every = 0.5 (and the default stride of 10): a frame at every
    multiple of 0.5 of the 17 time units (the step shortened to land there), and between the snap's
    onset and its settling frames at most 0.05 apart; the snap is detected as without the clock."""
    from dersim.run import run_scene
    from logs import read_run

    scene = load_scene("annulus_1crease_switch", ["output.every=0.5", 'output.logs=["mcap"]'])
    summary = run_scene(scene, tmp_path, progress=False)
    t = np.array([f.t for f in read_run(tmp_path / "trajectory.mcap").frames])
    grid = 0.5 * np.arange(35)
    assert np.all(np.min(np.abs(t[:, None] - grid[None, :]), axis=0) < 1e-9)
    assert summary["frames"] == len(t)
    snaps = [e for e in summary["events"] if e["kind"] == "snap"]
    assert len(snaps) == 1 and snaps[0]["from"] == "inverted" and snaps[0]["to"] == "folded"
    inside = t[(t >= snaps[0]["t"]) & (t <= snaps[0]["t_settled"])]
    assert len(inside) > 20 and np.max(np.diff(inside)) <= 0.05 + 1e-9
    before = t[(t > 0.5) & (t < snaps[0]["t"] - 0.5)]
    assert np.min(np.diff(before)) >= 0.5 - 1e-9  # the ramp: the grid (its steps exceed 10 per frame)


def test_the_budget_counts_the_frames_of_every():
    from dersim.budget import estimate

    base = load_scene("annulus_1crease_switch", ["time.dt=0.01"])
    timed = load_scene("annulus_1crease_switch", ["time.dt=0.01", "output.every=0.01"])
    assert estimate(timed).frames == pytest.approx(estimate(base).frames + 1700)
