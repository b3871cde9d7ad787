"""The recording interface the engine calls, and the trivial backends.

The engine builds one :class:`RunMeta` when a run starts, one :class:`Frame` per output frame and
calls :meth:`Recorder.event` when something happens (a snap). It never imports mcap or rerun:
:func:`logs.backends.make_recorder` picks the backends by name and imports each one only when it is
asked for.

DoF layout (the engine's, recorded verbatim): vertex ``i`` position at ``q[4i:4i+3]``, edge ``j``
twist angle at ``q[4j+3]``; an open rod of N vertices has E = N-1 edges and n_dof = 4N-1, a closed
rod has E = N edges and n_dof = 4N.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

DOF_LAYOUT = ("interleaved: x_i = q[4i:4i+3] (vertex i position), theta_j = q[4j+3] (edge j twist); "
              "open rod n_dof = 4N-1, closed rod n_dof = 4N; v has the same layout")


def jsonable(x: Any) -> Any:
    """Convert numpy scalars/arrays and tuples into plain JSON types (floats stay exact)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def normalize_payload(payload: dict) -> dict:
    """An event payload as it will read back from the MCAP (JSON round trip)."""
    return json.loads(json.dumps(jsonable(payload)))


@dataclass
class RunMeta:
    """What is fixed for a whole run.

    scene_name: library name or file stem. scene: the resolved scene as a JSON-able dict.
    closed: ring (True) or open rod. n_vertices N, n_edges E (N or N-1). width: strip width for
    rendering (nondimensional length). length: total arclength l. arclength: (N,) float64, s of
    each vertex. crease_centres: s of each crease centre; crease_halfwidth: half the coloured zone
    around each crease. actuated_segments: [(s_begin, s_end), ...] (may wrap past l when closed).
    recording_id: used as the rerun recording id so a replay matches the run's .rrd.
    """
    scene_name: str
    scene: dict
    closed: bool
    n_vertices: int
    n_edges: int
    width: float
    arclength: np.ndarray
    length: float | None = None
    crease_centres: list[float] = field(default_factory=list)
    crease_halfwidth: float = 0.05
    actuated_segments: list[tuple[float, float]] = field(default_factory=list)
    segment_names: list[str] = field(default_factory=list)
    dof_layout: str = DOF_LAYOUT
    recording_id: str | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        self.arclength = np.asarray(self.arclength, dtype=np.float64)
        if self.arclength.shape != (self.n_vertices,):
            raise ValueError(f"arclength must have shape ({self.n_vertices},), got {self.arclength.shape}")
        if self.n_edges != (self.n_vertices if self.closed else self.n_vertices - 1):
            raise ValueError(f"n_edges={self.n_edges} does not match n_vertices={self.n_vertices}, closed={self.closed}")
        if self.length is None:
            self.length = float(self.arclength[-1] - self.arclength[0]) if not self.closed else float(
                self.arclength[-1] - self.arclength[0] + (self.arclength[1] - self.arclength[0]))
        if self.recording_id is None:
            self.recording_id = f"dersim-{self.scene_name}"

    @property
    def n_dof(self) -> int:
        return 4 * self.n_vertices - (0 if self.closed else 1)

    def to_json(self) -> str:
        d = {k: jsonable(getattr(self, k)) for k in self.__dataclass_fields__}
        return json.dumps(d)

    @classmethod
    def from_json(cls, s: str) -> "RunMeta":
        d = json.loads(s)
        d["actuated_segments"] = [tuple(x) for x in d.get("actuated_segments", [])]
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        unknown = {k: v for k, v in d.items() if k not in cls.__dataclass_fields__}
        if unknown:  # written by a newer version: keep, don't fail
            known["extra"] = {**known.get("extra", {}), **unknown}
        return cls(**known)


@dataclass
class Frame:
    """One output frame.

    t: simulated time. q, v: (n_dof,) float64, layout as in the module docstring.
    d1, d2: (E,3) material directors (d1 the strip's surface normal, d2 along its width); they only
    draw the ribbon, so the MCAP keeps them as float32 (everything else float64-exact).
    kappa20a: (n_segments,) actuation values at t. scalars: named floats (elastic_energy,
    kinetic_energy, newton_iterations, dt, ...). extra: named float64 arrays a restart needs and
    that q cannot give back (e.g. the reference frame ``a1`` (E,3), ``ref_twist`` (E,)); recorded
    losslessly in the MCAP, ignored by the view. index: output frame number; filled by the
    recorder when None.
    """
    t: float
    q: np.ndarray
    v: np.ndarray
    d1: np.ndarray
    d2: np.ndarray
    kappa20a: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scalars: dict[str, float] = field(default_factory=dict)
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    index: int | None = None

    @property
    def n_vertices(self) -> int:
        return (len(self.q) + 1) // 4

    @property
    def positions(self) -> np.ndarray:
        """(N,3) vertex positions, a view of q's layout (copied)."""
        n = self.n_vertices
        qq = np.empty(4 * n)
        qq[: len(self.q)] = self.q
        return qq.reshape(n, 4)[:, :3].copy()

    @property
    def theta(self) -> np.ndarray:
        """(E,) edge twist angles."""
        return np.asarray(self.q[3::4])


@runtime_checkable
class Recorder(Protocol):
    """What the simulation loop calls. Call order: open, then frame/event any number of times, then close."""

    def open(self, meta: RunMeta) -> None: ...
    def frame(self, frame: Frame) -> None: ...
    def event(self, t: float, kind: str, payload: dict) -> None: ...
    def close(self) -> None: ...


class NullRecorder:
    """Records nothing (benchmarks, tests, `[output] logs = []`)."""

    def open(self, meta: RunMeta) -> None:
        pass

    def frame(self, frame: Frame) -> None:
        pass

    def event(self, t: float, kind: str, payload: dict) -> None:
        pass

    def close(self) -> None:
        pass


class MultiRecorder:
    """Fans every call out to several recorders; numbers frames once so all backends agree."""

    def __init__(self, recorders: list[Recorder]):
        self.recorders = list(recorders)
        self._next_index = 0

    def open(self, meta: RunMeta) -> None:
        for r in self.recorders:
            r.open(meta)

    def frame(self, frame: Frame) -> None:
        if frame.index is None:
            frame.index = self._next_index
        self._next_index = frame.index + 1
        for r in self.recorders:
            r.frame(frame)

    def event(self, t: float, kind: str, payload: dict) -> None:
        for r in self.recorders:
            r.event(t, kind, payload)

    def flush(self) -> None:
        """Make everything recorded so far durable where a backend can (the MCAP's chunk)."""
        for r in self.recorders:
            if hasattr(r, "flush"):
                r.flush()

    def close(self) -> None:
        for r in self.recorders:
            r.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


FILE_NAMES = {"mcap": "trajectory.mcap", "rrd": "trajectory.rrd"}
