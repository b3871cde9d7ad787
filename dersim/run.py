"""``dersim run``: simulate a scene, record it, detect snaps, and write ``summary.json`` (docs/design.md §5).

Every output frame goes to the recorders (MCAP, rerun) and to the snap detector; finished snaps are
recorded as events and listed in the summary. ``resume=True`` continues an interrupted run in the same
directory from the last complete frame of its MCAP, which holds the lossless state (q, v, t), the
step-start reference frames, the step size and the run counters, so the continued run reproduces the
uninterrupted one.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import warp as wp

from dersim.events import SnapDetector
from dersim.labels import released_label, state_label
from dersim.progress import ProgressBar
from dersim.scene_diff import scene_differences
from dersim.si_summary import si_block
from dersim.simulation import Simulation, SimulationError
from scenarios.loader import scene_to_dict
from scenarios.spec import Scene

SUMMARY_FORMAT = 1
COUNTERS = ("steps", "rejected", "newton_iterations", "frames")
BACKOFF = ("hold", "remaining", "since_lift")  # the step-size controller's memory of Newton failures
RUN_FILES = ("summary.json", "trajectory.mcap", "trajectory.rrd", "trajectory.interrupted.mcap")
"""The files a run writes into its output directory (an earlier run's are refused without --force)."""


class ResumeError(ValueError):
    """A run directory that cannot be resumed (names the file and what is wrong)."""


class OutputLimitReached(Exception):
    """The logs reached ``output.max_bytes``: the run stops after the frame just written."""


def run_meta(sim: Simulation):
    """The recorder's RunMeta for a simulation."""
    from logs.recorder import RunMeta

    scene, model = sim.scene, sim.model
    return RunMeta(scene_name=scene.name, scene=scene_to_dict(scene), closed=model.closed,
                   n_vertices=model.n_vertices, n_edges=model.n_edges, width=scene.section.width,
                   arclength=model.s, length=scene.rod.length,
                   crease_centres=[c.centre for c in scene.rest.creases],
                   crease_halfwidth=max([2.0 * c.C + 0.5 * c.plateau for c in scene.rest.creases]
                                        + [0.01 * scene.rod.length]),
                   actuated_segments=[(a.begin, a.end) for a in scene.actuation])


class RunProgress:
    """The run's progress bar (``dersim.progress``): simulated time out of the duration, with κ20a,
    the current state's label (refreshed at most every 0.5 s of wall time), steps, rejected steps and
    the step size. It takes the place of the engine's plain ``Simulation.progress``. Times and the
    step size are in seconds (unit "s") for an SI scene, else nondimensional (unit "t")."""

    LABEL_EVERY_S = 0.5

    def __init__(self, sim: Simulation, enabled: bool) -> None:
        self.sim = sim
        units = sim.scene.units
        self.time_unit = units.time
        self.bar = ProgressBar(sim.scene.time.duration * units.time, sim.scene.name,
                               unit="s" if units.system == "SI" else "t", enabled=enabled)
        self._label_at = -float("inf")

    def frame(self, kappa20a: np.ndarray, d1: np.ndarray, d2: np.ndarray) -> None:
        """At an output frame: the actuation and (throttled) the state label."""
        if not self.bar.on_terminal:
            return
        if kappa20a.size:
            self.bar.postfix["κ20a"] = float(kappa20a[0])
        now = time.perf_counter()
        if now - self._label_at >= self.LABEL_EVERY_S:
            self._label_at = now
            self.bar.postfix["state"] = state_label(self.sim.model, self.sim.q, d1, d2)

    def update(self, t: float, stats, h: float, force: bool = False) -> None:
        self.bar.update_to(t * self.time_unit, steps=stats.steps, rejected=stats.rejected,
                           dt=float(h) * self.time_unit)

    def close(self) -> None:
        self.bar.close()


class FrameObserver:
    """Called at every output frame: energies, label, snap detection, recording. ``seconds`` is the
    wall time spent here (the summary's ``wall_parts.logging``)."""

    def __init__(self, recorder, skip_first: bool = False, files: tuple[Path, ...] = (),
                 max_bytes: int = 0, progress: RunProgress | None = None) -> None:
        self.recorder = recorder
        self.detector = SnapDetector()
        self.skip_first = skip_first
        self.files, self.max_bytes = files, max_bytes
        self.progress = progress
        self.seconds = 0.0

    @property
    def event_under_way(self) -> bool:
        """A snap has started and not yet settled (the frame clock's denser window)."""
        return self.detector.moving

    def __call__(self, sim: Simulation) -> None:
        start = time.perf_counter()
        try:
            self._observe(sim)
        finally:
            self.seconds += time.perf_counter() - start

    def _observe(self, sim: Simulation) -> None:
        from logs.recorder import Frame

        energies = sim.energies()
        d1, d2 = sim.material_frames()
        kappa20a = sim.control.kappa20a(sim.t)
        if self.progress is not None:
            self.progress.frame(np.asarray(kappa20a), d1, d2)
        event = self.detector.update(sim.t, energies["kinetic"], energies["elastic"], kappa20a,
                                     lambda: released_label(sim))
        if event is not None:
            sim.stats.events.append(event)
            self.recorder.event(event["t"], event["kind"], event)
        if self.skip_first:  # the resumed run's first frame is the recorded frame it restarts from
            self.skip_first = False
            sim.stats.frames -= 1
            return
        scalars = {"elastic_energy": energies["elastic"], "kinetic_energy": energies["kinetic"],
                   "stretch_energy": energies.get("stretch", 0.0),
                   "newton_iterations": float(sim.last_newton), "dt": float(sim.h)}
        extra = dict(sim.system.restart_arrays())
        extra["run_counters"] = np.array([float(getattr(sim.stats, c)) for c in COUNTERS])
        extra["step_backoff"] = np.array([float(getattr(sim.backoff, c)) for c in BACKOFF])
        self.recorder.frame(Frame(t=sim.t, q=sim.q.copy(), v=sim.v.copy(), d1=d1, d2=d2,
                                  kappa20a=kappa20a, scalars=scalars, extra=extra))
        if self.max_bytes > 0:
            size = sum(p.stat().st_size for p in self.files if p.exists())
            if size >= self.max_bytes:
                raise OutputLimitReached(f"the logs reached output.max_bytes = {self.max_bytes} bytes "
                                         f"({size} bytes) at t = {sim.t:.6g}; the run stopped there")


def restore(sim: Simulation, frame) -> None:
    """Put a recorded frame's lossless state back into a fresh simulation of the same scene."""
    sim.q, sim.v, sim.t = frame.q.copy(), frame.v.copy(), float(frame.t)
    sim.h = float(frame.scalars["dt"])
    ref = sim.system.frames.reference
    ref.tangent.assign(wp.array(frame.extra["ref_tangent"], dtype=wp.vec3d))
    ref.u.assign(wp.array(frame.extra["ref_u"], dtype=wp.vec3d))
    ref.twist.assign(wp.array(frame.extra["ref_twist"], dtype=wp.float64))
    for name, value in zip(COUNTERS, frame.extra["run_counters"]):
        setattr(sim.stats, name, int(value))
    for name, value in zip(BACKOFF, frame.extra["step_backoff"]):
        setattr(sim.backoff, name, int(value))


@contextlib.contextmanager
def timed_static_start(parts: dict[str, float]):
    """Book the wall time of the registered static-start provider (``[initial] shape = "static"``)
    into ``parts["statics"]`` while the block runs."""
    from dersim import initial

    provider = initial._static_shape
    if provider is None:
        yield
        return

    def timed(model, scene):
        start = time.perf_counter()
        try:
            return provider(model, scene)
        finally:
            parts["statics"] += time.perf_counter() - start

    initial.register_static_shape(timed)
    try:
        yield
    finally:
        initial.register_static_shape(provider)


def run_scene(scene: Scene, out_dir: Path, progress: bool = True, resume: bool = False) -> dict:
    """Run ``scene``, writing its logs and ``summary.json`` into ``out_dir``; return the summary.
    ``progress``: the progress bar on stderr (``dersim.progress``: redrawn on a terminal only)."""
    from logs.jsonio import write_json
    from logs.backends import make_recorder

    start = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kinds = list(scene.output.logs) or ["null"]
    parts = {"statics": 0.0}
    with timed_static_start(parts):
        sim = Simulation(scene, progress=False)
    parts["setup"] = time.perf_counter() - start - parts["statics"]
    sim.progress = RunProgress(sim, progress)
    opening = time.perf_counter()
    if resume:
        recorder, events = _resume(scene, kinds, out_dir, sim)
    else:
        recorder, events = make_recorder(kinds, out_dir), []
        recorder.open(run_meta(sim))
    from logs.recorder import FILE_NAMES

    observer = FrameObserver(recorder, skip_first=resume, max_bytes=scene.output.max_bytes,
                             files=tuple(out_dir / FILE_NAMES[k] for k in kinds if k in FILE_NAMES),
                             progress=sim.progress)
    observer.seconds = time.perf_counter() - opening  # opening the logs (a resume replays them)
    sim.on_frame = observer
    sim.stats.events = list(events)
    opened = observer.seconds
    error = stopped = None
    try:
        sim.run()
    except SimulationError as exc:
        error = str(exc)
    except OutputLimitReached as exc:
        stopped = str(exc)
    finally:
        stepping = max(0.0, sim.stats.wall_seconds - (observer.seconds - opened))  # less its frames
        closing = time.perf_counter()
        recorder.close()
        observer.seconds += time.perf_counter() - closing
    summary = summarize(sim, error, stopped)
    summary["wall_parts"] = {"total": time.perf_counter() - start, "statics": parts["statics"],
                             "setup": parts["setup"], "stepping": stepping, "logging": observer.seconds}
    write_json(out_dir / "summary.json", summary)
    if error is not None:
        raise SimulationError(f"{error}; partial logs and summary.json are in {out_dir}")
    return summary


def _resume(scene: Scene, kinds: list[str], out_dir: Path, sim: Simulation):
    from logs.resume import resume_recorder

    if "mcap" not in kinds:
        raise ResumeError("--resume needs the MCAP record: output.logs must include \"mcap\"")
    try:
        resumed = resume_recorder(kinds, out_dir)
    except (OSError, ValueError) as exc:
        raise ResumeError(f"cannot resume from {out_dir}: {exc}") from None
    diff = scene_differences(resumed.meta.scene, scene_to_dict(scene))
    if diff:
        resumed.recorder.close()
        shown = "; ".join(diff[:6]) + (f"; and {len(diff) - 6} more" if len(diff) > 6 else "")
        raise ResumeError(f"{out_dir}/trajectory.mcap was recorded from a different scene or overrides "
                          f"(recorded → given): {shown}")
    if resumed.truncated:
        import sys

        from logs.mcap_reader import KILLED_NOTE

        print(f"dersim run: note: resuming from {out_dir}/trajectory.mcap at t = {resumed.frame.t:.6g}: "
              f"{KILLED_NOTE}", file=sys.stderr)
    restore(sim, resumed.frame)
    events = [payload for _, _, payload in resumed.events]
    return resumed.recorder, events


def summarize(sim: Simulation, error: str | None, stopped: str | None = None) -> dict:
    """The summary.json payload (keys are stable; add, don't rename). ``status``: "completed",
    "failed" (``error`` says why) or "stopped" (by ``output.max_bytes``; ``error`` says where).
    ``run_scene`` adds ``wall_parts`` (seconds): ``total`` (the whole call), ``statics`` (the static
    start, when computed rather than read from its cache), ``setup`` (model, Warp kernels loaded or
    compiled at their first launch, initial state), ``stepping`` (the time loop without the frames) and
    ``logging`` (opening the logs, the output frames: energies, labels, snap detection, recording, and
    closing the logs); the rest of ``total`` is writing the summary. Its numbers are nondimensional;
    ``si`` holds the SI values of an SI scene (``dersim.si_summary``; None otherwise)."""
    energies = sim.energies()
    d1, d2 = sim.material_frames()
    stats = sim.stats
    summary = {
        "format": SUMMARY_FORMAT,
        "scene": sim.scene.name,
        "parameters": scene_to_dict(sim.scene),
        "status": "failed" if error else "stopped" if stopped else "completed",
        "error": error or stopped,
        "vertices": sim.model.n_vertices,
        "dofs": sim.model.n_dof,
        "effects": list(sim.model.effects),
        "t_final": sim.t,
        "steps": stats.steps,
        "rejected": stats.rejected,
        "newton_iterations": stats.newton_iterations,
        "frames": stats.frames,
        "wall_seconds": stats.wall_seconds,
        "final_elastic_energy": energies["elastic"],
        "final_kinetic_energy": energies["kinetic"],
        "final_energy_terms": dict(energies),
        "final_state": state_label(sim.model, sim.q, d1, d2),
        "events": stats.events,
        "final_max_speed": float(np.max(np.abs(sim.v))) if sim.v.size else 0.0,
    }
    summary["si"] = si_block(sim.scene.units, summary)
    return summary
