"""rerun backend: the view of a run (DESIGN.md §6), written to an ``.rrd`` file.

Entities, all on the ``sim_time`` timeline (duration, one simulated time unit = one second) and a
``frame`` sequence timeline:

- ``rod/centreline`` LineStrips3D (closed rods repeat the first vertex);
- ``rod/ribbon`` Mesh3D: vertices x_i ± ½·width·d2_i, normals d1; triangles and per-vertex
  colours (creases red, actuated segments blue) are static;
- ``scalars/<name>`` and ``scalars/kappa20a/<k>`` Scalars;
- ``events`` TextLog;
- ``scene`` TextDocument (static) with the resolved scene as JSON.

Frames are buffered and sent with the columnar API (``send_columns``) every ``batch`` frames;
the same code path serves a live run and :func:`logs.replay.replay`, so both write the same data.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import rerun as rr

from . import ribbon
from .mcap_writer import event_text
from .recorder import Frame, RunMeta, normalize_payload

APP_ID = "dersim"


def default_blueprint():
    """3D view of the rod beside the scalar plots and the event log."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(name="rod", origin="/rod"),
        rrb.Vertical(rrb.TimeSeriesView(name="energies", origin="/scalars",
                                        contents=["+ /scalars/**", "- /scalars/kappa20a/**"]),
                     rrb.TimeSeriesView(name="kappa20a", origin="/scalars/kappa20a"),
                     rrb.TextLogView(name="events", origin="/events"),
                     row_shares=[2, 1, 1]),
        column_shares=[3, 2]), collapse_panels=True)


def view_directors(d) -> np.ndarray:
    """Directors as the MCAP stores them (float32, view only), so a replay draws the same ribbon."""
    return np.asarray(d, dtype=np.float32).astype(np.float64)


class RerunRecorder:
    """Writes the rerun view to ``path`` (``spawn=True`` also opens a viewer)."""

    def __init__(self, path=None, *, spawn: bool = False, batch: int = 64, radius: float = 0.01):
        self.path = None if path is None else Path(path)
        self.spawn, self.batch, self.radius = spawn, batch, radius
        self._buf: list[Frame] = []
        self._rec: rr.RecordingStream | None = None
        self._next_index = 0

    def open(self, meta: RunMeta) -> None:
        self.meta = meta
        rec = rr.RecordingStream(APP_ID, recording_id=meta.recording_id, send_properties=False)
        blueprint = default_blueprint()
        sinks = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self.path)))
        if self.spawn:
            rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        if sinks:
            rec.set_sinks(*sinks, default_blueprint=blueprint)
        self._rec = rec
        rec.log("scene", rr.TextDocument(json.dumps({"scene_name": meta.scene_name, "scene": meta.scene},
                                                    indent=2), media_type="text/plain"), static=True)
        colors = np.repeat(ribbon.vertex_colors(meta), 2, axis=0)
        rec.log("rod/ribbon", rr.Mesh3D.from_fields(
            triangle_indices=ribbon.ribbon_triangles(meta.n_vertices, meta.closed),
            vertex_colors=colors), static=True)
        rec.log("rod/centreline", rr.LineStrips3D.from_fields(
            radii=[self.radius], colors=[[60, 60, 60, 255]]), static=True)
        rec.flush()  # row-logged data is flushed at fixed points so chunking is deterministic

    def frame(self, frame: Frame) -> None:
        if frame.index is None:
            frame.index = self._next_index
        self._next_index = frame.index + 1
        self._buf.append(frame)
        if len(self._buf) >= self.batch:
            self._send()

    def event(self, t: float, kind: str, payload: dict) -> None:
        self._send()  # keep frames and events in order
        payload = normalize_payload(payload)
        rec = self._rec
        rec.set_time("sim_time", duration=float(t))
        rec.log("events", rr.TextLog(event_text(t, kind, payload), level="INFO"))
        rec.reset_time()
        rec.flush()

    def _send(self) -> None:
        if not self._buf:
            return
        frames, self._buf = self._buf, []
        m, rec = self.meta, self._rec
        idx = [rr.TimeColumn("sim_time", duration=np.array([f.t for f in frames], dtype=np.float64)),
               rr.TimeColumn("frame", sequence=np.array([f.index for f in frames], dtype=np.int64))]
        pos = [f.positions for f in frames]
        d1 = [view_directors(f.d1) for f in frames]
        d2 = [view_directors(f.d2) for f in frames]
        rec.send_columns("rod/centreline", indexes=idx, columns=rr.LineStrips3D.columns(
            strips=[ribbon.centreline(p, m.closed) for p in pos]))
        verts = np.concatenate([ribbon.ribbon_vertices(p, b, m.width, m.closed) for p, b in zip(pos, d2)])
        norms = np.concatenate([ribbon.ribbon_normals(a, m.closed) for a in d1])
        rec.send_columns("rod/ribbon", indexes=idx, columns=rr.Mesh3D.columns(
            vertex_positions=verts, vertex_normals=norms).partition([2 * m.n_vertices] * len(frames)))
        names = list(dict.fromkeys(k for f in frames for k in f.scalars))
        for name in names:
            sel = [i for i, f in enumerate(frames) if name in f.scalars]
            sub = idx if len(sel) == len(frames) else [
                rr.TimeColumn("sim_time", duration=np.array([frames[i].t for i in sel])),
                rr.TimeColumn("frame", sequence=np.array([frames[i].index for i in sel], dtype=np.int64))]
            vals = np.array([float(frames[i].scalars[name]) for i in sel], dtype=np.float64)
            rec.send_columns(f"scalars/{name}", indexes=sub, columns=rr.Scalars.columns(scalars=vals))
        ka = np.array([np.atleast_1d(f.kappa20a) for f in frames], dtype=np.float64)
        for k in range(ka.shape[1] if ka.ndim == 2 else 0):
            rec.send_columns(f"scalars/kappa20a/{k}", indexes=idx, columns=rr.Scalars.columns(scalars=ka[:, k]))

    def close(self) -> None:
        if self._rec is None:
            return
        self._send()
        self._rec.flush()
        self._rec.disconnect()
        self._rec = None
