"""The command line end to end: real subprocesses, real files, clear errors for user mistakes."""

import json
import subprocess
import sys

import pytest

SMALL = ["--set", "rod.vertices=60", "--set", "time.duration=0.3"]


def dersim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dersim.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_scenes_lists_the_library():
    out = dersim("scenes")
    assert out.returncode == 0
    names = [line.split()[0] for line in out.stdout.splitlines()]
    assert "annulus_1crease_bistable" in names and "clamped_strip_buckling" in names


def test_run_writes_summary_and_logs(tmp_path):
    out = dersim("run", "annulus_1crease_bistable", *SMALL, "--out", str(tmp_path), "--quiet")
    assert out.returncode == 0, out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("scene", "parameters", "vertices", "steps", "rejected", "newton_iterations",
                "wall_seconds", "final_elastic_energy", "final_kinetic_energy", "final_state", "events"):
        assert key in summary
    assert summary["status"] == "completed"
    assert summary["vertices"] == 60
    assert summary["parameters"]["rod"]["vertices"] == 60
    assert summary["steps"] > 0 and summary["final_elastic_energy"] > 0
    assert (tmp_path / "trajectory.mcap").stat().st_size > 0
    assert (tmp_path / "trajectory.rrd").stat().st_size > 0
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("args, needle", [
    (["run", "annulus_1crease_bistable", "--set", "rod.vertexes=10"], "rod.vertexes"),
    (["run", "annulus_1crease_bistable", "--set", "rod.vertices=2"], "rod.vertices"),
    (["run", "no_such_scene"], "no_such_scene"),
    (["replay", "missing.mcap"], "missing.mcap"),
])
def test_user_errors_are_one_clear_line(args, needle, tmp_path):
    out = dersim(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert needle in out.stderr
    assert "Traceback" not in out.stderr


def test_run_that_cannot_continue_stops_cleanly(tmp_path):
    """Newton allowed one iteration at an impossible tolerance: every step fails, the step halves
    down to dt_min and the run stops with a clear error, a failed summary and a readable log."""
    out = dersim("run", "annulus_1crease_bistable", *SMALL, "--set", "time.newton_max_iterations=1",
                 "--set", "time.newton_tolerance=1e-30", "--set", "time.dt_min=1e-3",
                 "--out", str(tmp_path), "--quiet")
    assert out.returncode == 2
    assert "time.dt_min" in out.stderr and "Traceback" not in out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "dt_min" in summary["error"]
    from logs.mcap_reader import read_run

    run = read_run(tmp_path / "trajectory.mcap")
    assert len(run.frames) >= 1
