"""rerun backend: the view of a run (docs/design.md §6), written to an ``.rrd`` file.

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
from dataclasses import dataclass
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


@dataclass
class _ViewRow:
    """One frame's view data, ready to send."""
    t: float
    index: int
    strip: np.ndarray
    verts: np.ndarray
    normals: np.ndarray
    scalars: dict[str, float]
    kappa20a: np.ndarray


def view_directors(d) -> np.ndarray:
    """Directors as the MCAP stores them (float32, view only), so a replay draws the same ribbon."""
    return np.asarray(d, dtype=np.float32).astype(np.float64)


class RerunRecorder:
    """Writes the rerun view to ``path`` (``spawn=True`` also opens a viewer)."""

    def __init__(self, path=None, *, spawn: bool = False, batch: int = 64, radius: float = 0.01):
        self.path = None if path is None else Path(path)
        self.spawn, self.batch, self.radius = spawn, batch, radius
        self._buf: list[_ViewRow] = []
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
        """Build this frame's geometry now (so the caller may reuse its arrays) and buffer it."""
        if frame.index is None:
            frame.index = self._next_index
        self._next_index = frame.index + 1
        m = self.meta
        pos = frame.positions
        self._buf.append(_ViewRow(
            t=float(frame.t), index=int(frame.index), strip=ribbon.centreline(pos, m.closed),
            verts=ribbon.ribbon_vertices(pos, view_directors(frame.d2), m.width, m.closed),
            normals=ribbon.ribbon_normals(view_directors(frame.d1), m.closed),
            scalars={k: float(v) for k, v in frame.scalars.items()},
            kappa20a=np.array(np.atleast_1d(frame.kappa20a), dtype=np.float64)))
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
        rows, self._buf = self._buf, []
        rec = self._rec

        def index(sel):
            return [rr.TimeColumn("sim_time", duration=np.array([rows[i].t for i in sel], dtype=np.float64)),
                    rr.TimeColumn("frame", sequence=np.array([rows[i].index for i in sel], dtype=np.int64))]

        idx = index(range(len(rows)))
        rec.send_columns("rod/centreline", indexes=idx,
                         columns=rr.LineStrips3D.columns(strips=[r.strip for r in rows]))
        rec.send_columns("rod/ribbon", indexes=idx, columns=rr.Mesh3D.columns(
            vertex_positions=np.concatenate([r.verts for r in rows]),
            vertex_normals=np.concatenate([r.normals for r in rows])).partition([len(r.verts) for r in rows]))
        for name in dict.fromkeys(k for r in rows for k in r.scalars):
            sel = [i for i, r in enumerate(rows) if name in r.scalars]
            vals = np.array([rows[i].scalars[name] for i in sel], dtype=np.float64)
            rec.send_columns(f"scalars/{name}", indexes=idx if len(sel) == len(rows) else index(sel),
                             columns=rr.Scalars.columns(scalars=vals))
        for k in range(max(len(r.kappa20a) for r in rows)):
            sel = [i for i, r in enumerate(rows) if len(r.kappa20a) > k]
            vals = np.array([rows[i].kappa20a[k] for i in sel], dtype=np.float64)
            rec.send_columns(f"scalars/kappa20a/{k}", indexes=idx if len(sel) == len(rows) else index(sel),
                             columns=rr.Scalars.columns(scalars=vals))

    def close(self) -> None:
        if self._rec is None:
            return
        self._send()
        self._rec.flush()
        self._rec.disconnect()
        self._rec = None
