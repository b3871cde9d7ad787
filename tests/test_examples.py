"""The recorded snap shipped in examples/ (issue 4 item 6): it reads back, holds the snap, replays, and
today's engine re-simulates its first time units from the scene it records."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from logs import read_run, replay  # noqa: E402

SNAP = ROOT / "examples" / "snap_1crease" / "trajectory.mcap"


def test_shipped_snap_is_small_and_reads_back():
    assert SNAP.exists(), f"{SNAP} is missing (see examples/README.md for the command that makes it)"
    assert SNAP.stat().st_size < 5 * 1024 * 1024
    run = read_run(SNAP)
    assert not run.truncated
    assert run.meta is not None and run.meta.scene_name == "annulus_1crease_switch"
    assert len(run.frames) >= 50
    assert all(np.all(np.isfinite(f.q)) for f in run.frames)
    snaps = [payload for _, kind, payload in run.events if kind == "snap"]
    assert snaps, "the shipped recording holds no snap event"
    assert snaps[0]["from"] == "inverted" and snaps[0]["to"] == "folded"
    assert 6.5 < float(np.ravel(snaps[0]["kappa20a"])[0]) < 8.0


def test_shipped_snap_replays_to_rrd(tmp_path):
    rrd = tmp_path / "snap.rrd"
    info = replay(SNAP, rrd_out=rrd)
    assert rrd.stat().st_size > 0
    assert info["frames"] == len(read_run(SNAP).frames) and info["events"] >= 1
    beside = Path(sys.executable).with_name("rerun")
    cli = shutil.which("rerun") or (str(beside) if beside.exists() else None)
    if cli is None:
        pytest.skip("the `rerun` CLI (installed with rerun-sdk) was not found")
    r = subprocess.run([cli, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


RECORDED_WITH = ["output.stride=2", "time.dt_max=0.1", 'output.logs=["mcap"]']
"""The overrides of examples/README.md's command."""
BEFORE_RELAX = ["initial.relax=false"]
"""The recording predates ``initial.relax`` (its static start was not relaxed on the mesh)."""


def test_the_engine_reproduces_the_shipped_recording():
    """The library scene with the README's overrides resolves to the scene the MCAP records (keys added
    since, absent from the record, at the values it ran with: dersim.scene_diff), and re-simulating
    it reproduces the recorded frames of the first 3 time units (the ramp towards the snap, 18
    frames): the same frame times to 1e-10 and the same q to 1e-7. Only the order of floating-point
    sums may differ (another Warp release or CPU, a static start recomputed to 9e-15): the frame times
    then agree to 1e-11, because the first adaptive steps are set by an error estimate that is a
    difference of nearly equal states, and q to 1e-11 until some step's Newton iteration stops one
    iteration earlier or later (its test, residual ≤ 1e-8 of the force scale, sits at the round-off
    floor); from then on q differs at the Newton tolerance's scale (measured: 5.8e-9 at t = 0.97,
    1.9e-8 at t = 3). A change of the dynamics moves q by orders of magnitude more. Fails when the
    engine's dynamics change; then re-record the example with the README's command."""
    import dataclasses

    import studies.starts  # noqa: F401  (the static start)
    from dersim.scene_diff import scene_differences
    from dersim.simulation import Simulation
    from scenarios.loader import load_scene, scene_to_dict

    run = read_run(SNAP)
    scene = load_scene(run.meta.scene_name, RECORDED_WITH + BEFORE_RELAX)
    recorded = {k: v for k, v in run.meta.scene.items() if k != "source_dir"}
    given = {k: v for k, v in scene_to_dict(scene).items() if k != "source_dir"}
    assert scene_differences(recorded, given) == []  # keys added since at the values it ran with
    horizon = 3.0
    scene = dataclasses.replace(scene, time=dataclasses.replace(scene.time, duration=horizon),
                                output=dataclasses.replace(scene.output, logs=()))
    frames = []
    sim = Simulation(scene, on_frame=lambda s: frames.append((s.t, s.q.copy())))
    sim.run()
    expected = [f for f in run.frames if f.t <= horizon * (1 - 1e-12)]
    assert len(expected) >= 15
    for f, (t, q) in zip(expected, frames):
        assert t == pytest.approx(f.t, abs=1e-10), "the step sequence changed: re-record the example"
        assert np.max(np.abs(q - f.q)) < 1e-7, f"t = {f.t}: re-record the example (examples/README.md)"
