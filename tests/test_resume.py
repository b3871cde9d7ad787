"""Restart: a run cut off mid-way and resumed reproduces the uninterrupted run's later frames."""

import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

from logs.mcap_reader import read_run

ARGS = ["annulus_1crease_bistable", "--set", "rod.vertices=60", "--set", "time.duration=1.0",
        "--set", "output.stride=5", "--quiet"]


def dersim(*args):
    return subprocess.run([sys.executable, "-m", "dersim.cli", *args], capture_output=True, text=True,
                          timeout=600)


def test_truncated_run_resumes_to_the_same_trajectory(tmp_path):
    full, cut = tmp_path / "full", tmp_path / "cut"
    assert dersim("run", *ARGS, "--out", str(full)).returncode == 0
    reference = read_run(full / "trajectory.mcap")
    cut.mkdir()
    data = (full / "trajectory.mcap").read_bytes()
    (cut / "trajectory.mcap").write_bytes(data[: len(data) // 2])  # as if killed mid-write
    partial = read_run(cut / "trajectory.mcap")
    assert partial.truncated and 0 < len(partial.frames) < len(reference.frames)
    out = dersim("run", *ARGS, "--resume", str(cut))
    assert out.returncode == 0, out.stderr
    # the resume says that it met a killed recording, and how standard tools read one
    assert "no footer" in out.stderr and "mcap recover" in out.stderr and "--recover" in out.stderr
    resumed = read_run(cut / "trajectory.mcap")
    assert len(resumed.frames) == len(reference.frames)
    worst = max(float(np.max(np.abs(a.q - b.q))) for a, b in zip(resumed.frames, reference.frames))
    worst_v = max(float(np.max(np.abs(a.v - b.v))) for a, b in zip(resumed.frames, reference.frames))
    assert worst < 1e-10 and worst_v < 1e-10
    assert [f.t for f in resumed.frames] == [f.t for f in reference.frames]


def test_killed_run_resumes(tmp_path):
    """A real subprocess SIGKILLed mid-run leaves a truncated MCAP that --resume continues to the
    end, reproducing every frame of the uninterrupted run (q, v to 1e-10; the same times)."""
    args = [*ARGS[:-1], "--set", "time.duration=3.0", "--quiet"]
    full = tmp_path / "full"
    assert dersim("run", *args, "--out", str(full)).returncode == 0
    reference = read_run(full / "trajectory.mcap")
    size = (full / "trajectory.mcap").stat().st_size
    out_dir = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "dersim.cli", "run", *args, "--out", str(out_dir)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mcap = out_dir / "trajectory.mcap"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and (
            not mcap.exists() or mcap.stat().st_size < size // 5):  # a flush or two in: mid-run
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_run(mcap)
    assert before.truncated and 1 <= len(before.frames) < len(reference.frames)
    out = dersim("run", *args, "--resume", str(out_dir))
    assert out.returncode == 0, out.stderr
    after = read_run(mcap)
    assert not after.truncated
    assert [f.t for f in after.frames] == [f.t for f in reference.frames]
    assert abs(after.frames[-1].t - 3.0) < 1e-12
    worst_q = max(float(np.max(np.abs(a.q - b.q))) for a, b in zip(after.frames, reference.frames))
    worst_v = max(float(np.max(np.abs(a.v - b.v))) for a, b in zip(after.frames, reference.frames))
    assert worst_q < 1e-10 and worst_v < 1e-10
    shutil.rmtree(out_dir)


def test_resume_refuses_a_different_scene(tmp_path):
    assert dersim("run", *ARGS, "--out", str(tmp_path)).returncode == 0
    out = dersim("run", *ARGS, "--set", "rest.overcurvature=0.8", "--resume", str(tmp_path))
    assert out.returncode == 2 and "different scene" in out.stderr and "Traceback" not in out.stderr
