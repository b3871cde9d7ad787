"""``dersim sweep``: expand a study into content-addressed tasks, run the missing ones on Dask, and
tabulate every task's record (docs/design.md §5).

Re-running a sweep with the same output directory skips every task whose ``tasks/<hash>/task.json``
exists (finished, or failed inside the task: a bad override or a run that could not continue), so a
sweep whose client, worker or scheduler was killed resumes where it stopped. Tasks that failed from
outside (their workers were killed repeatedly) leave no record and are tried again by the next run;
``retry_failed`` tries again the recorded failures too.
"""

from __future__ import annotations

import json
import shutil
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scenarios.errors import SceneError
from studies.grid import Study
from studies.tasks import RECORD, TMP_PREFIX, TaskSpec, execute, read_record, resolve, write_record_dir


@dataclass
class SweepResult:
    """Rows in grid order (one per grid point) and the counts of this invocation."""

    rows: list[dict[str, Any]]
    ran: int
    reused: int
    failed: int
    files: dict[str, str]


def plan(study: Study) -> tuple[list[dict[str, Any]], dict[str, TaskSpec]]:
    """Resolve every grid point on the client: (rows with ``hash`` or a failed status, unique tasks).

    A point whose scene does not resolve (a bad override) is a failed row and is never submitted."""
    import os

    scene = study.scene
    if scene.endswith(".toml") or os.sep in scene:
        scene = os.path.abspath(scene)
    options = study.task_options
    rows, specs = [], {}
    for point in study.points():
        overrides = tuple(study.overrides(point))
        row: dict[str, Any] = {"point": point, "hash": None}
        try:
            _, digest = resolve(scene, overrides, study.task, options)
        except SceneError as exc:
            row["record"] = {"status": "failed", "error": str(exc), "wall_s": 0.0, "figures": None}
        else:
            row["hash"] = digest
            specs.setdefault(digest, TaskSpec(scene, overrides, study.task, options, digest))
        rows.append(row)
    return rows, specs


def run_sweep(study: Study, out_dir: str | Path, scheduler: str | None = None,
              workers: int | None = None, retry_failed: bool = False, allowed_failures: int = 2,
              progress: Callable[[dict[str, int]], None] | None = None) -> SweepResult:
    """Run ``study`` into ``out_dir``: ``tasks/…``, ``sweep.parquet``, ``sweep.csv``, ``sweep.png``,
    ``sweep.json`` (the study). ``progress`` receives the counts after each task."""
    from studies.executor import Executor
    from studies.results import draw, write_tables

    out = Path(out_dir)
    tasks_dir = out / "tasks"
    tasks_dir.mkdir(parents=True, exist_ok=True)
    _remove_partial(tasks_dir)
    (out / "sweep.json").write_text(json.dumps(study.to_dict(), indent=2) + "\n")
    rows, specs = plan(study)
    records: dict[str, dict[str, Any]] = {}
    for digest in specs:
        rec = read_record(tasks_dir / digest)
        if rec is not None and (rec["status"] == "ok" or not retry_failed):
            records[digest] = dict(rec, reused=True)
        elif rec is not None:
            shutil.rmtree(tasks_dir / digest)
    todo = {d: s for d, s in specs.items() if d not in records}
    counts = {"total": len(rows), "done": len(rows) - sum(r["hash"] in todo for r in rows),
              "reused": sum(r["hash"] in records for r in rows),
              "failed": sum(r["hash"] is None for r in rows)
              + sum(records[r["hash"]]["status"] != "ok" for r in rows if r["hash"] in records)}
    per_hash = Counter(r["hash"] for r in rows)  # grid points that share one task
    if progress:
        progress(dict(counts))
    if todo:
        with Executor(scheduler, workers, allowed_failures) as ex:
            for outcome in ex.run(execute, {d: (s, str(tasks_dir.resolve())) for d, s in todo.items()}):
                rec = _landed(tasks_dir, outcome.key, outcome.value, outcome.error)
                records[outcome.key] = dict(rec, reused=False)
                counts["done"] += per_hash[outcome.key]
                counts["failed"] += per_hash[outcome.key] * (rec["status"] != "ok")
                if progress:
                    progress(dict(counts))
        _remove_partial(tasks_dir)  # what tasks on workers killed during this sweep left
    table = [_row(study, r, records) for r in rows]
    files = write_tables(table, study.keys, out)
    files["sweep.png"] = str(draw(table, study, out / "sweep.png"))
    failed = sum(r["status"] != "ok" for r in table)
    return SweepResult(table, ran=len(todo), reused=counts["reused"], failed=failed, files=files)


def _remove_partial(tasks_dir: Path) -> None:
    """Delete what killed tasks left (their temporary directories: never a result)."""
    for stale in tasks_dir.glob(f"{TMP_PREFIX}*"):
        shutil.rmtree(stale, ignore_errors=True)


def _landed(tasks_dir: Path, digest: str, value: dict | None, error: str | None) -> dict[str, Any]:
    """The record of a task that came back; a copy is kept locally when the workers wrote elsewhere."""
    if value is None:
        return {"hash": digest, "status": "failed", "error": error, "wall_s": None, "figures": None}
    if not (tasks_dir / digest / RECORD).exists():  # the workers' directory is not this one
        value = write_record_dir(tasks_dir, value)
    return value


def _row(study: Study, row: dict[str, Any], records: dict[str, dict[str, Any]]) -> dict[str, Any]:
    rec = row.get("record") or records[row["hash"]]
    out = {"hash": row["hash"], "task": study.task, **row["point"], "status": rec["status"],
           "error": rec.get("error"), "wall_s": rec.get("wall_s"), "reused": bool(rec.get("reused"))}
    out.update(rec.get("figures") or {})
    return out
