"""``dersim sweep``: grids, content addresses, and sweeps on Dask that lose nothing.

Every service is started here on 127.0.0.1 and stopped here: an embedded LocalCluster, or a
``dask scheduler`` with two ``dask worker`` processes. The scenes are tiny (20 vertices, 0.2 time
units) so a task takes about a second; the first task on each worker also pays for loading Warp.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from dersim.cli import main
from scenarios.errors import SceneError
from scenarios.loader import load_scene
from studies.executor import Executor
from studies.grid import Study, parse_grid, split_values, study_from_args
from studies.tasks import content_hash, resolve

SCENE = "annulus_1crease_bistable"
TINY = ["--set", "rod.vertices=20", "--set", "time.duration=0.2"]
GRID = ["--grid", "rest.overcurvature=0.6,0.8", "--grid", "rest.angle_deg=80,100"]
KEYS = ["rest.overcurvature", "rest.angle_deg"]


def sweep(out: Path, *extra: str) -> int:
    return main(["sweep", SCENE, *TINY, *GRID, "--quiet", "--out", str(out), *extra])


def table(out: Path) -> list[dict]:
    return pq.read_table(out / "sweep.parquet").to_pylist()


def records(out: Path) -> dict[str, tuple[int, float]]:
    """hash → (inode, mtime) of every finished task's record."""
    found = {}
    for rec in (out / "tasks").glob("*/task.json"):
        st = rec.stat()
        found[rec.parent.name] = (st.st_ino, st.st_mtime_ns)
    return found


# ---- the study: grids and addresses (no cluster) ----

def test_grid_values_split_outside_brackets_and_quotes():
    assert split_values('1,2.5,[3,4],"a,b"') == ["1", "2.5", "[3,4]", '"a,b"']
    axis = parse_grid("actuation[0].values=[0,8],[0,10]")
    assert axis.values == ([0, 8], [0, 10])


def test_product_and_zip():
    axes = (parse_grid("rest.overcurvature=0.6,0.8"), parse_grid("rest.angle_deg=80,100"))
    product = Study(SCENE, axes=axes).points()
    assert [tuple(p.values()) for p in product] == [(0.6, 80), (0.6, 100), (0.8, 80), (0.8, 100)]
    zipped = Study(SCENE, axes=axes, mode="zip").points()
    assert [tuple(p.values()) for p in zipped] == [(0.6, 80), (0.8, 100)]
    with pytest.raises(SceneError, match="same number of values"):
        Study(SCENE, axes=(axes[0], parse_grid("rest.angle_deg=80,90,100")), mode="zip")


def test_bad_grid_and_statics_options_are_one_line_errors():
    with pytest.raises(SceneError, match="table.key=v1,v2"):
        parse_grid("overcurvature")
    with pytest.raises(SceneError, match="--param"):
        study_from_args(SCENE, ["rest.overcurvature=0.6"], None, "statics", False, [],
                        {"param": "stiffness", "to": 1.0})


def test_sweep_file_linspace_and_relative_scene(tmp_path):
    (tmp_path / "study.toml").write_text(
        'scene = "scene.toml"\ntask = "statics"\nset = ["rod.vertices=20"]\n'
        '[grid]\n"rest.overcurvature" = { from = 0.5, to = 1.0, num = 6 }\n'
        '[statics]\nparam = "kappa20a"\nto = 5.0\n')
    study = study_from_args(None, [], str(tmp_path / "study.toml"), None, False, [], {})
    assert study.scene == str(tmp_path / "scene.toml")
    assert [round(v, 12) for v in study.axes[0].values] == [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert study.task_options == {"param": "kappa20a", "to": 5.0}


def test_content_hash_is_the_resolved_scene_and_task():
    opts: dict = {}
    _, a = resolve(SCENE, ("rod.vertices=20", "rest.overcurvature=0.6"), "run", opts)
    _, b = resolve(SCENE, ("rest.overcurvature=0.6", "rod.vertices=20"), "run", opts)
    _, c = resolve(SCENE, ("rod.vertices=20", "rest.overcurvature=0.6000001"), "run", opts)
    _, d = resolve(SCENE, ("rod.vertices=20", "rest.overcurvature=0.6"), "check", {"rates": [1.0]})
    _, e = resolve(SCENE, ("rod.vertices=20", "rest.overcurvature=0.6",
                           'scene.description="another text"'), "run", opts)
    assert a == b == e  # the order of overrides and the description do not change the result
    assert len({a, c, d}) == 3


# ---- the executor ----

def test_a_task_that_kills_its_workers_is_failed_not_retried_forever():
    with Executor(workers=1, allowed_failures=1) as ex:
        died = list(ex.run(os._exit, {"crash": (3,)}))
        fine = list(ex.run(math.sqrt, {"sqrt": (4.0,)}))
    assert died[0].value is None and "killed the workers" in died[0].error
    assert fine[0].value == 2.0 and fine[0].error is None


# ---- sweeps on a LocalCluster ----

@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    rc = sweep(out, "--workers", "2")
    return out, rc


def test_local_sweep_has_a_row_per_task_with_the_run_outputs(local_sweep):
    out, rc = local_sweep
    assert rc == 0
    rows = table(out)
    assert len(rows) == 4
    assert [(r["rest.overcurvature"], r["rest.angle_deg"]) for r in rows] == \
        [(0.6, 80.0), (0.6, 100.0), (0.8, 80.0), (0.8, 100.0)]
    for r in rows:
        assert r["status"] == "ok" and r["error"] is None and r["wall_s"] > 0
        summary = json.loads((out / "tasks" / r["hash"] / "summary.json").read_text())
        assert (out / "tasks" / r["hash"] / "trajectory.mcap").is_file()
        assert summary["parameters"]["rest"]["overcurvature"] == r["rest.overcurvature"]
        assert r["final_state"] == summary["final_state"]
        assert r["final_energy"] == summary["final_elastic_energy"]
        assert r["n_snaps"] == len(summary["events"])
    csv_head = (out / "sweep.csv").read_text().splitlines()[0].split(",")
    assert csv_head == list(rows[0])
    assert (out / "sweep.png").stat().st_size > 0
    assert not list((out / "tasks").glob(".tmp-*"))


def test_a_task_is_the_same_run_as_dersim_run(local_sweep, tmp_path):
    from dersim.run import run_scene

    out, _ = local_sweep
    row = table(out)[2]
    scene = load_scene(SCENE, ["rod.vertices=20", "time.duration=0.2", "rest.overcurvature=0.8",
                               "rest.angle_deg=80"])
    direct = run_scene(scene, tmp_path, progress=False)
    assert row["final_state"] == direct["final_state"]
    assert row["final_energy"] == pytest.approx(direct["final_elastic_energy"], rel=1e-12)
    assert row["steps"] == direct["steps"]


def test_rerun_skips_finished_tasks_and_a_bad_override_is_a_failed_row(local_sweep):
    out, _ = local_sweep
    before = records(out)
    rc = main(["sweep", SCENE, *TINY, "--grid", "rest.overcurvature=0.6,0.8",
               "--grid", "rest.angle_deg=80,100,-5", "--quiet", "--out", str(out)])
    assert rc == 1
    rows = table(out)
    assert len(rows) == 6
    failed = [r for r in rows if r["status"] == "failed"]
    assert [r["rest.angle_deg"] for r in failed] == [-5.0, -5.0]
    for r in failed:
        assert "rest.angle_deg = -5" in r["error"] and "\n" not in r["error"]
    kept = [r for r in rows if r["status"] == "ok"]
    assert len(kept) == 4 and all(r["reused"] for r in kept)
    assert records(out) == before  # nothing was run again or rewritten


def test_a_task_that_fails_on_its_worker_is_recorded_and_the_sweep_goes_on(tmp_path):
    rc = main(["sweep", SCENE, *TINY, "--grid", "rest.overcurvature=0.6,0.8", "--task", "check",
               "--rates", "1", "--workers", "1", "--quiet", "--out", str(tmp_path)])
    assert rc == 1
    rows = table(tmp_path)
    assert [r["status"] for r in rows] == ["failed", "failed"]
    # the bistable scene has no actuation: the check has no switch to test (a worker-side failure)
    assert all("has no [[actuation]] segment" in r["error"] and "\n" not in r["error"] for r in rows)
    recorded = json.loads((tmp_path / "tasks" / rows[0]["hash"] / "task.json").read_text())
    assert recorded["status"] == "failed" and recorded["error"] == rows[0]["error"]


def test_killing_the_client_and_rerunning_finishes_only_the_missing_tasks(tmp_path):
    grid = ["--grid", "rest.overcurvature=0.6,0.7,0.8,0.9"]
    cmd = [sys.executable, "-m", "dersim.cli", "sweep", SCENE, *TINY, *grid, "--workers", "1",
           "--quiet", "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not records(tmp_path) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its LocalCluster's workers
        proc.wait()
    before = records(tmp_path)
    assert 1 <= len(before) < 4, "the client was not killed mid-sweep"
    assert main(["sweep", SCENE, *TINY, *grid, "--quiet", "--out", str(tmp_path)]) == 0
    rows = table(tmp_path)
    assert all(r["status"] == "ok" for r in rows) and len(rows) == 4
    assert {r["hash"] for r in rows if r["reused"]} == set(before)
    after = records(tmp_path)
    assert {h: after[h] for h in before} == before
    assert not list((tmp_path / "tasks").glob(".tmp-*"))


# ---- an external scheduler and two workers ----

@pytest.fixture
def dask_cluster(tmp_path):
    """``dask scheduler`` and two single-threaded ``dask worker`` processes on 127.0.0.1."""
    file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen(
                ["dask", "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                 "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, procs[1:]
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
            p.wait()


def test_external_scheduler_runs_the_same_sweep(dask_cluster, local_sweep, tmp_path):
    address, _ = dask_cluster
    assert sweep(tmp_path, "--scheduler", address) == 0
    local = {r["hash"]: r for r in table(local_sweep[0])}
    rows = table(tmp_path)
    assert len(rows) == 4 and set(local) >= {r["hash"] for r in rows}
    for r in rows:
        assert r["status"] == "ok" and not r["reused"]
        assert r["final_energy"] == local[r["hash"]]["final_energy"]
        assert r["final_state"] == local[r["hash"]]["final_state"]


def test_killing_a_worker_mid_sweep_loses_nothing(dask_cluster, tmp_path):
    import threading

    from distributed import Client

    address, workers = dask_cluster
    result: dict = {}
    grid = ["--grid", "rest.overcurvature=0.6,0.7,0.8,0.9", "--grid", "rest.angle_deg=80,100"]
    argv = ["sweep", SCENE, *TINY, *grid, "--scheduler", address, "--quiet", "--out", str(tmp_path)]
    killed = None
    with Client(address, timeout="30s") as client:
        pids = client.run(os.getpid)  # worker address → pid
        thread = threading.Thread(target=lambda: result.setdefault("rc", main(argv)))
        thread.start()
        deadline = time.monotonic() + 120
        while killed is None and time.monotonic() < deadline and thread.is_alive():
            for addr, keys in client.processing().items():
                if keys:
                    victim = next(p for p in workers if p.pid == pids[addr])
                    victim.kill()  # SIGKILL, mid-task
                    killed = victim.pid, {k.rsplit("-", 1)[0] for k in keys}
                    break
            time.sleep(0.02)
    thread.join(timeout=300)
    assert killed is not None, "no worker was caught running a task"
    assert result.get("rc") == 0
    rows = table(tmp_path)
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        assert (tmp_path / "tasks" / r["hash"] / "summary.json").is_file()
    pid, lost = killed
    for digest in lost:  # the tasks the killed worker held were finished by the other one
        assert json.loads((tmp_path / "tasks" / digest / "task.json").read_text())["pid"] != pid
    assert not list((tmp_path / "tasks").glob(".tmp-*"))
