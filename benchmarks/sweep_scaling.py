"""Sweep throughput on Dask: tasks per minute against the number of workers, and the executor's
overhead per task against the task's own time.

    python benchmarks/sweep_scaling.py [--quick] [--tasks N] [--workers 1,2] [--set key=value]...

Each task is a ``dersim run`` of a small scene (default: annulus_1crease_bistable at 20 vertices for
0.2 time units; ``--set`` changes it), with a distinct overcurvature per task so every task has its own
content hash. For each worker count W a fresh LocalCluster is started (timed: ``startup_s``), every
worker runs one warm-up task (its first task pays for importing and loading the Warp kernels: that
cost is reported as ``cold_task_s``, not charged to the batch), then N tasks are timed from the first
submit to the last result (``batch_s``). ``own_s`` is the sum of the tasks' own wall times measured
inside the workers (scene load, run, writing outputs). The executor's overhead per task is
``(W × batch_s − own_s) / N``: worker time not spent in a task (scheduling, transfer, waiting). The
same N tasks are also run one after another in this process without Dask (``serial``), after a
warm-up task of their own.

Writes benchmarks/results/sweep_scaling.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from studies.executor import Executor  # noqa: E402
from studies.grid import Study, parse_grid  # noqa: E402
from studies.sweep import plan  # noqa: E402
from studies.tasks import execute  # noqa: E402

SCENE = "annulus_1crease_bistable"
FIXED = ("rod.vertices=20", "time.duration=0.2")


def specs(n: int, fixed: tuple[str, ...], offset: int) -> list:
    """``n`` distinct tasks: overcurvatures 0.6 + 1e-3 (offset + i)."""
    values = ",".join(repr(round(0.6 + 1e-3 * (offset + i), 6)) for i in range(n))
    study = Study(SCENE, axes=(parse_grid(f"rest.overcurvature={values}"),), fixed=fixed)
    _, tasks = plan(study)
    return list(tasks.values())


def timed_batch(ex: Executor, batch: list, tasks_dir: Path) -> tuple[float, list[dict]]:
    t0 = time.perf_counter()
    out = [o.value for o in ex.run(execute, {s.hash: (s, str(tasks_dir)) for s in batch})]
    return time.perf_counter() - t0, out


def measure_dask(workers: int, n: int, fixed: tuple[str, ...], offset: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        tasks_dir = Path(d) / "tasks"
        t0 = time.perf_counter()
        with Executor(workers=workers) as ex:
            startup = time.perf_counter() - t0
            cold_wall, cold = timed_batch(ex, specs(workers, fixed, offset), tasks_dir)
            batch_s, recs = timed_batch(ex, specs(n, fixed, offset + workers), tasks_dir)
    if any(r is None or r["status"] != "ok" for r in recs + cold):
        raise RuntimeError(f"a benchmark task failed: {[r and r.get('error') for r in recs + cold]}")
    own = sum(r["wall_s"] for r in recs)
    return {"workers": workers, "tasks": n, "startup_s": startup,
            "cold_task_s": max(r["wall_s"] for r in cold), "batch_s": batch_s, "own_s": own,
            "own_per_task_s": own / n, "tasks_per_min": 60.0 * n / batch_s,
            "tasks_per_min_with_startup": 60.0 * n / (batch_s + startup + cold_wall),
            "overhead_per_task_s": (workers * batch_s - own) / n,
            "overhead_fraction": (workers * batch_s - own) / own}


def measure_serial(n: int, fixed: tuple[str, ...], offset: int) -> dict:
    with tempfile.TemporaryDirectory() as d:
        warm, *batch = specs(n + 1, fixed, offset)
        execute(warm, d)
        t0 = time.perf_counter()
        recs = [execute(s, d) for s in batch]
        wall = time.perf_counter() - t0
    own = sum(r["wall_s"] for r in recs)
    return {"workers": 0, "tasks": n, "batch_s": wall, "own_s": own, "own_per_task_s": own / n,
            "tasks_per_min": 60.0 * n / wall}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 tasks instead of 16")
    ap.add_argument("--tasks", type=int, help="tasks per batch")
    ap.add_argument("--workers", default="1,2", help="worker counts, comma separated")
    ap.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep_scaling.json"))
    args = ap.parse_args(argv)
    n = args.tasks or (8 if args.quick else 16)
    fixed = FIXED + tuple(args.set)
    serial = measure_serial(n, fixed, offset=0)
    print(f"serial: {serial['tasks_per_min']:.1f} tasks/min, {serial['own_per_task_s']:.3f} s per task")
    runs, offset = [], n + 1
    for w in (int(x) for x in args.workers.split(",")):
        r = measure_dask(w, n, fixed, offset)
        offset += n + w
        runs.append(r)
        print(f"{w} worker(s): {r['tasks_per_min']:.1f} tasks/min (with start-up "
              f"{r['tasks_per_min_with_startup']:.1f}), start-up {r['startup_s']:.2f} s, cold first "
              f"task {r['cold_task_s']:.2f} s, task {r['own_per_task_s']:.3f} s, overhead "
              f"{1e3 * r['overhead_per_task_s']:.1f} ms per task ({100 * r['overhead_fraction']:.1f} %)")
    payload = {"benchmark": "sweep_scaling", "scene": SCENE, "overrides": list(fixed),
               "machine": {"python": platform.python_version(), "platform": platform.platform(),
                           "cpus": os.cpu_count(),
                           "load_average_1min_at_end": os.getloadavg()[0]},
               "serial": serial, "dask": runs}
    Path(args.out).write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {args.out}")
    return payload


if __name__ == "__main__":
    main()
