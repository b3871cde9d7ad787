"""One sweep task, run on a worker: the existing ``run``, ``statics`` or ``check`` of one scene.

A task's address is the content hash of its resolved scene and its task (kind and options): its
outputs go to ``TASKS_DIR/<hash>/`` and nowhere else. They are written into a temporary sibling
``TASKS_DIR/.tmp-<hash>-<random>/`` that is renamed into place when complete, so a killed task leaves
no half-written result and a finished one is found and skipped by the next sweep. ``task.json`` in
that directory is the task's record (status, error, wall time, summary figures); it is also what the
worker returns to the client, so the client has every record even when its output directory is not
the one the workers write to.

The worker pins BLAS/OpenMP pools to one thread while the task runs (one task per worker core).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)

HASH_FORMAT = 1
RECORD = "task.json"
TMP_PREFIX = ".tmp-"


@dataclass(frozen=True)
class TaskSpec:
    """What a worker needs to run one task: scene name or path, all overrides, kind, options, and
    the hash the client computed (the worker recomputes it and refuses a task that differs)."""

    scene: str
    overrides: tuple[str, ...]
    kind: str
    options: dict[str, Any] = field(default_factory=dict)
    hash: str = ""


def content_hash(scene_dict: dict[str, Any], kind: str, options: dict[str, Any]) -> str:
    """sha256 (first 16 hex digits) of the resolved scene and the task; where a scene came from
    (``source_dir``) and its description do not enter, everything that decides the result does."""
    scene = {k: v for k, v in scene_dict.items() if k not in ("source_dir", "description")}
    text = json.dumps({"format": HASH_FORMAT, "scene": scene, "task": kind, "options": options},
                      sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def resolve(scene: str, overrides: tuple[str, ...], kind: str, options: dict[str, Any]):
    """(Scene, hash) of one task; raises ``SceneError`` for a bad scene or override."""
    from scenarios.loader import load_scene, scene_to_dict

    resolved = load_scene(scene, overrides)
    return resolved, content_hash(scene_to_dict(resolved), kind, options)


def one_line(exc: BaseException) -> str:
    """An exception as one line; errors of the input (ValueError and its kind) without the type."""
    text = str(exc).strip().splitlines()
    msg = text[0] if text else ""
    if isinstance(exc, ValueError) and msg:
        return msg
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def read_record(task_dir: Path) -> dict[str, Any] | None:
    """The record of a finished task, or None when ``task_dir`` holds none."""
    try:
        return json.loads((task_dir / RECORD).read_text())
    except (OSError, ValueError):
        return None


def write_record_dir(tasks_dir: Path, record: dict[str, Any], files_from: Path | None = None) -> dict:
    """Put ``record`` (and the files under ``files_from``) at ``tasks_dir/<hash>`` atomically; when
    another copy got there first, keep that one and return its record."""
    final = tasks_dir / record["hash"]
    tmp = files_from or tasks_dir / f"{TMP_PREFIX}{record['hash']}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / RECORD).write_text(json.dumps(record, indent=2, default=_jsonable) + "\n")
    try:
        os.rename(tmp, final)
    except OSError:
        existing = read_record(final)
        if existing is None:
            raise
        shutil.rmtree(tmp, ignore_errors=True)
        return existing
    return record


def execute(spec: TaskSpec, tasks_dir: str) -> dict[str, Any]:
    """Run one task into ``tasks_dir/<hash>/`` and return its record (never raises for the task's
    own failure: the record says ``status = "failed"`` and the one-line ``error``)."""
    from threadpoolctl import threadpool_limits

    root = Path(tasks_dir)
    done = read_record(root / spec.hash)
    if done is not None:  # e.g. a retry after a worker was lost just after the rename
        return done
    tmp = root / f"{TMP_PREFIX}{spec.hash}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir(parents=True)
    t0 = time.perf_counter()
    record: dict[str, Any] = {"hash": spec.hash, "task": spec.kind, "scene": spec.scene,
                              "overrides": list(spec.overrides), "options": spec.options,
                              "worker": socket.gethostname(), "pid": os.getpid()}
    try:
        with threadpool_limits(limits=1):
            scene, digest = resolve(spec.scene, spec.overrides, spec.kind, spec.options)
            if digest != spec.hash:
                raise RuntimeError(f"the worker resolved the scene to {digest}, the client to "
                                   f"{spec.hash}: is the scene file or dersim version on the "
                                   "workers the same?")
            record["figures"] = RUNNERS[spec.kind](scene, tmp, spec.options)
        record.update(status="ok", error=None)
    except Exception as exc:  # the task's failure is its result; the sweep goes on
        record.update(status="failed", error=one_line(exc), figures=None)
    record["wall_s"] = time.perf_counter() - t0
    return write_record_dir(root, record, files_from=tmp)


def per_segment(kappa20a: Any) -> list[float]:
    """κ20a at an onset as one value per actuated segment (events hold a list, or one number; none
    when the onset was not reached or the scene has no actuation)."""
    if kappa20a is None:
        return []
    if isinstance(kappa20a, (list, tuple)):
        return [float(k) for k in kappa20a]
    return [float(kappa20a)]


def _run(scene, out: Path, options: dict[str, Any]) -> dict[str, Any]:
    from dersim.run import run_scene

    s = run_scene(scene, out, progress=False)
    snaps = [e for e in s["events"] if e.get("kind") == "snap"]
    return {"final_state": s["final_state"], "final_energy": s["final_elastic_energy"],
            "final_kinetic_energy": s["final_kinetic_energy"], "n_snaps": len(snaps),
            "first_snap_kappa20a": (per_segment(snaps[0]["kappa20a"]) or [None])[0] if snaps else None,
            "snap_kappa20a": [per_segment(e["kappa20a"]) for e in snaps],
            "snap_t": [float(e["t"]) for e in snaps],
            "snap_transitions": [f"{e.get('from')}->{e.get('to')}" for e in snaps],
            "steps": s["steps"], "rejected": s["rejected"], "newton_iterations": s["newton_iterations"],
            "sim_wall_s": s["wall_seconds"]}


def _statics(scene, out: Path, options: dict[str, Any]) -> dict[str, Any]:
    import csv

    from statics.cli import run_statics

    result = run_statics(scene, options["param"], options["to"], out, progress=None)
    sps = result["special_points"]
    loss = next((sp for sp in sps if sp["stable_before"] and not sp["stable_after"]), None)
    stable, unknown = set(), set()
    with open(out / "branches.csv", newline="") as fh:
        seen = set()
        for row in csv.DictReader(fh):  # a primary branch's first point is the scene's own value
            if ":" not in row["branch"] and row["branch"] not in seen:
                seen.add(row["branch"])
                if row["stable"] in ("1", "True"):
                    stable.add(row["state"])
                elif row["stable"] == "":  # no stability test on this branch (the planar elastica)
                    unknown.add(row["state"])
    label = "+".join(sorted(stable)) or ("unknown" if unknown else "none")
    return {"final_state": label, "stable_states": sorted(stable),
            "n_folds": sum(sp["type"] == "fold" for sp in sps),
            "n_branch_points": sum(sp["type"] == "branch" for sp in sps),
            "first_instability_type": loss["type"] if loss else None,
            "first_instability_value": float(loss["value"]) if loss else None,
            "special_types": [sp["type"] for sp in sps],
            "special_values": [float(sp["value"]) for sp in sps],
            "special_energies": [None if sp["energy"] is None else float(sp["energy"]) for sp in sps],
            "special_branches": [sp["branch"] for sp in sps]}


def _check(scene, out: Path, options: dict[str, Any]) -> dict[str, Any]:
    from studies.consistency import check_scene

    r = check_scene(scene, out, rates=options["rates"])  # None: the scene's check.rates
    legs = [leg for leg in r["legs"] if "error" not in leg]
    return {"final_state": legs[-1]["landing"]["label_statics"] if legs else None,
            "check_passed": bool(r["passed"]),
            "static_instability_type": [leg["static_first_instability"]["type"] for leg in legs],
            "static_instability_kappa20a": [float(leg["static_first_instability"]["kappa20a"]) for leg in legs],
            "extrapolated_onset_kappa20a": [leg["delay_law"]["symmetric"].get("kappa0") for leg in legs],
            "snap_kappa20a": [[run["onset_kappa20a"] for run in leg["runs"]["symmetric"]] for leg in legs]}


RUNNERS = {"run": _run, "statics": _statics, "check": _check}


def _jsonable(x: Any) -> Any:
    import numpy as np

    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
