"""Restart: a run cut off mid-way and resumed reproduces the uninterrupted run's later frames."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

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


# keys added to the scene after the first recordings (each with a default that keeps the older
# behaviour): a recording made before them lacks them
LATER_KEYS = (("initial", "twist_turns"), ("section", "shape"), ("output", "every"),
              ("output", "event_every"), ("effects", "contact_stiffness"), ("units",), ("loads",),
              ("derived", "rotational_inertia"))


def older_recording(full, out_dir, keys=LATER_KEYS):
    """The first half of the run in ``full`` written into ``out_dir`` as a recording made before
    ``keys`` existed would be: its scene without them, the frames unchanged."""
    import dataclasses

    from logs.backends import make_recorder

    run = read_run(full / "trajectory.mcap")
    scene = json.loads(json.dumps(run.meta.scene))
    for path in keys:
        table = scene
        for part in path[:-1]:
            table = table[part]
        del table[path[-1]]
    frames = run.frames[: len(run.frames) // 2]
    recorder = make_recorder(["mcap"], out_dir)
    recorder.open(dataclasses.replace(run.meta, scene=scene))
    for frame in frames:
        recorder.frame(frame)
    for t, kind, payload in run.events:
        if t <= frames[-1].t:
            recorder.event(t, kind, payload)
    recorder.close()
    return run, len(frames)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    full = tmp_path_factory.mktemp("full")
    assert dersim("run", *ARGS, "--out", str(full)).returncode == 0
    return full


def test_a_recording_older_than_new_keys_resumes(full_run, tmp_path):
    """A recording whose scene lacks keys added since (the given scene has their defaults) resumes,
    and the continued run reproduces the uninterrupted one (q, v to 1e-10, the same frame times)."""
    reference, kept = older_recording(full_run, tmp_path)
    out = dersim("run", *ARGS, "--resume", str(tmp_path))
    assert out.returncode == 0, out.stderr
    resumed = read_run(tmp_path / "trajectory.mcap")
    assert [f.t for f in resumed.frames] == [f.t for f in reference.frames] and kept < len(resumed.frames)
    worst = max(max(float(np.max(np.abs(a.q - b.q))), float(np.max(np.abs(a.v - b.v))))
                for a, b in zip(resumed.frames, reference.frames))
    assert worst < 1e-10


def test_a_recording_older_than_a_key_refuses_a_non_default_value(full_run, tmp_path):
    """Absent from the recording, a key given other than its default (the value the older run had)
    is a difference, named with both values."""
    older_recording(full_run, tmp_path)
    out = dersim("run", *ARGS, "--set", "initial.twist_turns=1", "--resume", str(tmp_path))
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert "different scene" in out.stderr and "initial.twist_turns: (absent) → 1" in out.stderr
    assert "section.shape" not in out.stderr and "units" not in out.stderr


def test_scene_differences_against_defaults():
    """Unit level: absent keys at their default (nested tables, array-of-tables entries, whole
    blocks) are no difference; absent keys off their default and present keys that differ are."""
    from dersim.scene_diff import scene_differences
    from scenarios.loader import load_scene, scene_to_dict

    given = scene_to_dict(load_scene("clamped_strip_buckling"))
    assert len(given["boundary"]["clamps"]) == 2
    recorded = json.loads(json.dumps(given))
    for clamp in recorded["boundary"]["clamps"]:
        del clamp["kind"], clamp["vertex"]
    del recorded["loads"], recorded["initial"]["twist_turns"]
    assert scene_differences(recorded, given) == []
    given["boundary"]["clamps"][1]["kind"] = "pin"
    given["initial"]["twist"] = 0.5
    assert scene_differences(recorded, given) == ["boundary.clamps[1].kind: (absent) → 'pin'",
                                                  "initial.twist: 0.0 → 0.5"]


def test_a_key_whose_default_changed_the_older_behaviour():
    """``initial.relax`` (default true) came after runs whose static starts were not relaxed: absent
    from a recording, it is no difference when given false and one when given true."""
    from dersim.scene_diff import scene_differences
    from scenarios.loader import load_scene, scene_to_dict

    relaxed = scene_to_dict(load_scene("annulus_1crease_bistable"))
    unrelaxed = scene_to_dict(load_scene("annulus_1crease_bistable", ["initial.relax=false"]))
    assert relaxed["initial"]["relax"] is True
    recorded = json.loads(json.dumps(relaxed))
    del recorded["initial"]["relax"]
    assert scene_differences(recorded, unrelaxed) == []
    assert scene_differences(recorded, relaxed) == ["initial.relax: (absent) → True"]
