"""The recorded snap shipped in examples/ (issue 4 item 6): it reads back, holds the snap, replays."""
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
