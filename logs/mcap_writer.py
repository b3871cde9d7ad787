"""MCAP backend: the record of a run (docs/design.md §6).

Channels (all times: log_time = publish_time = round(t * 1e9), i.e. one simulated time unit is
written as one second):

==========================  ===========================  ==========================================
topic                       schema (encoding)            content
==========================  ===========================  ==========================================
/dersim/state               dersim.State (protobuf)      lossless t, q, v, kappa20a, d1, d2, extra
/dersim/scalars/<name>      dersim.Scalar (protobuf)     each scalar; kappa20a/<k> per segment
/dersim/events              dersim.Event (json)          {"t", "kind", "payload"}
/foxglove/centreline        foxglove.PointCloud          float32 x,y,z per vertex, frame "world"
/foxglove/log               foxglove.Log                 one line per event
/foxglove/transforms        foxglove.FrameTransform      world -> rod_centroid (translation only)
/foxglove/ribbon            foxglove.SceneUpdate         the strip as a triangle list (as the .rrd's
                                                         ribbon: x ± ½w·d2, coloured by arclength)
==========================  ===========================  ==========================================

The resolved scene and the :class:`~logs.recorder.RunMeta` are an MCAP metadata record named
``dersim.run`` (key ``meta``: RunMeta as JSON) written before the first message.

Crash safety: the chunk in progress is closed and flushed to the OS every ``flush_every`` frames
and at least every ``flush_seconds`` of wall time, so a process killed with SIGKILL leaves every
frame up to the last flush readable (see :mod:`logs.mcap_reader`). ``fsync=True`` also survives
power loss, at a cost.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from . import ribbon, schemas
from .recorder import Frame, RunMeta, normalize_payload

META_NAME = "dersim.run"
STATE_TOPIC = "/dersim/state"
SCALAR_PREFIX = "/dersim/scalars/"
EVENT_TOPIC = "/dersim/events"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def sim_ns(t: float) -> int:
    return max(0, int(round(float(t) * 1e9)))


class McapRecorder:
    """Writes the run to ``path`` (a :class:`~logs.recorder.Recorder`).

    compression: "zstd" (default), "lz4" or "none". chunk_size: message bytes after which the chunk
    is closed at the end of the current frame (chunks never split a frame). flush_every / flush_seconds: close the chunk and flush
    after this many frames or this much wall time, whichever comes first. fsync: also fsync at each
    flush. foxglove: also write the Foxglove-schema channels; foxglove_ribbon: among them the strip as
    a SceneUpdate triangle list (about 60 bytes per vertex and frame). on_flush: callback(flushed_frames).
    """

    def __init__(self, path, *, compression: str = "zstd", chunk_size: int = 1 << 20,
                 flush_every: int = 10, flush_seconds: float = 1.0, fsync: bool = False,
                 foxglove: bool = True, foxglove_ribbon: bool = True, on_flush=None):
        self.path = Path(path)
        if compression not in _COMPRESSION:
            raise ValueError(f"compression={compression!r}; allowed: {sorted(_COMPRESSION)}")
        self.compression, self.chunk_size = compression, chunk_size
        self.flush_every, self.flush_seconds, self.fsync = flush_every, flush_seconds, fsync
        self.foxglove = foxglove
        self.foxglove_ribbon = foxglove and foxglove_ribbon
        self._writer: Writer | None = None
        self._file = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._since_flush = 0
        self._last_flush = time.monotonic()
        self._next_index = 0
        self.flushed_frames = 0  #: frames guaranteed on disk (handed to the OS)
        self.on_flush = on_flush  #: called with flushed_frames after every flush

    # ------------------------------------------------------------ plumbing
    def _schema(self, key: str, name: str, encoding: str, data: bytes) -> int:
        if key not in self._schemas:
            self._schemas[key] = self._writer.register_schema(name=name, encoding=encoding, data=data)
        return self._schemas[key]

    def _proto_channel(self, topic: str, msg_cls=None, dersim_name: str | None = None) -> int:
        if topic not in self._channels:
            if msg_cls is not None:
                sid = self._schema(msg_cls.DESCRIPTOR.full_name, msg_cls.DESCRIPTOR.full_name, "protobuf",
                                   build_file_descriptor_set(msg_cls).SerializeToString())
            else:
                sid = self._schema(dersim_name, dersim_name, "protobuf", schemas.file_descriptor_set_bytes())
            self._channels[topic] = self._writer.register_channel(topic, "protobuf", sid)
        return self._channels[topic]

    def _json_channel(self, topic: str, schema: dict) -> int:
        if topic not in self._channels:
            sid = self._schema(schema["title"], schema["title"], "jsonschema", json.dumps(schema).encode())
            self._channels[topic] = self._writer.register_channel(topic, "json", sid)
        return self._channels[topic]

    def _add(self, channel: int, t: float, data: bytes) -> None:
        ns = sim_ns(t)
        self._writer.add_message(channel, log_time=ns, data=data, publish_time=ns)
        self._chunk_bytes += len(data)

    # ------------------------------------------------------------ Recorder
    def open(self, meta: RunMeta) -> None:
        self.meta = meta
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        # chunks are closed only by flush(), between frames, so no frame ever straddles two chunks
        # and a torn file loses whole frames only
        self._writer = Writer(self._file, chunk_size=1 << 62, compression=_COMPRESSION[self.compression])
        self._chunk_bytes = 0
        self._writer.start(profile="", library="dersim.logs")
        self._writer.add_metadata(META_NAME, {"meta": meta.to_json(), "format": "dersim-logs 1"})
        self._state_ch = self._proto_channel(STATE_TOPIC, dersim_name="dersim.State")
        if self.foxglove:
            self._pc_ch = self._proto_channel("/foxglove/centreline", PointCloud)
            self._tf_ch = self._proto_channel("/foxglove/transforms", FrameTransform)
            self._pc_fields = [PackedElementField(name=n, offset=4 * i, type=PackedElementField.FLOAT32)
                               for i, n in enumerate("xyz")]
        if self.foxglove_ribbon:
            self._ribbon_ch = self._proto_channel("/foxglove/ribbon", SceneUpdate)
            self._ribbon_indices = ribbon.ribbon_triangles(meta.n_vertices, meta.closed).ravel().tolist()
            rgba = np.repeat(ribbon.vertex_colors(meta), 2, axis=0) / 255.0
            self._ribbon_colors = [tuple(float(c) for c in row) for row in rgba]
        self.flush()

    def frame(self, frame: Frame) -> None:
        if frame.index is None:
            frame.index = self._next_index
        self._next_index = frame.index + 1
        t = frame.t
        self._add(self._state_ch, t, schemas.encode_state(
            t, frame.index, frame.q, frame.v, frame.kappa20a, frame.d1, frame.d2, frame.extra))
        for name, value in frame.scalars.items():
            self._add(self._proto_channel(SCALAR_PREFIX + name, dersim_name="dersim.Scalar"), t,
                      schemas.encode_scalar(t, value))
        for k, value in enumerate(np.atleast_1d(frame.kappa20a)):
            self._add(self._proto_channel(f"{SCALAR_PREFIX}kappa20a/{k}", dersim_name="dersim.Scalar"), t,
                      schemas.encode_scalar(t, value))
        if self.foxglove:
            self._foxglove_frame(frame)
        self._since_flush += 1
        if (self._since_flush >= self.flush_every or self._chunk_bytes >= self.chunk_size
                or time.monotonic() - self._last_flush >= self.flush_seconds):
            self.flush()

    def _foxglove_frame(self, frame: Frame) -> None:
        x = frame.positions
        sec, nsec = divmod(sim_ns(frame.t), 1_000_000_000)
        pc = PointCloud(frame_id="world", point_stride=12, fields=self._pc_fields,
                        data=np.ascontiguousarray(x, dtype="<f4").tobytes())
        pc.timestamp.seconds, pc.timestamp.nanos = sec, nsec
        pc.pose.position.SetInParent()  # present (zero), so decoders see a full pose
        pc.pose.orientation.w = 1.0
        self._add(self._pc_ch, frame.t, pc.SerializeToString())
        c = x.mean(axis=0)
        tf = FrameTransform(parent_frame_id="world", child_frame_id="rod_centroid")
        tf.timestamp.seconds, tf.timestamp.nanos = sec, nsec
        tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in c)
        tf.translation.SetInParent()
        tf.rotation.w = 1.0
        self._add(self._tf_ch, frame.t, tf.SerializeToString())
        if self.foxglove_ribbon:
            self._add(self._ribbon_ch, frame.t, self._ribbon_update(frame, sec, nsec).SerializeToString())

    def _ribbon_update(self, frame: Frame, sec: int, nsec: int) -> SceneUpdate:
        """The strip as one triangle-list entity ``ribbon`` in frame ``world`` (replaced every frame)."""
        update = SceneUpdate()
        entity = update.entities.add(frame_id="world", id="ribbon")
        entity.timestamp.seconds, entity.timestamp.nanos = sec, nsec
        entity.frame_locked = False
        triangles = entity.triangles.add()
        triangles.pose.orientation.w = 1.0
        vertices = ribbon.ribbon_vertices(frame.positions, frame.d2, self.meta.width, self.meta.closed)
        for x, y, z in vertices.tolist():
            triangles.points.add(x=x, y=y, z=z)
        for r, g, b, a in self._ribbon_colors:
            triangles.colors.add(r=r, g=g, b=b, a=a)
        triangles.indices.extend(self._ribbon_indices)
        return update

    def event(self, t: float, kind: str, payload: dict) -> None:
        payload = normalize_payload(payload)
        ch = self._json_channel(EVENT_TOPIC, schemas.EVENT_JSON_SCHEMA)
        self._add(ch, t, json.dumps({"t": float(t), "kind": kind, "payload": payload}).encode())
        if self.foxglove:
            log = Log(level=Log.INFO, name="dersim", message=event_text(t, kind, payload))
            log.timestamp.seconds, log.timestamp.nanos = divmod(sim_ns(t), 1_000_000_000)
            self._add(self._proto_channel("/foxglove/log", Log), t, log.SerializeToString())
        self.flush()  # events are rare and precious

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS."""
        self._writer.flush()
        self._chunk_bytes = 0
        if self.fsync:
            os.fsync(self._file.fileno())
        self.flushed_frames = self._next_index
        self._since_flush = 0
        self._last_flush = time.monotonic()
        if self.on_flush is not None:
            self.on_flush(self.flushed_frames)

    def close(self) -> None:
        if self._writer is None:
            return
        self._writer.finish()
        self._file.close()
        self._writer = None


def event_text(t: float, kind: str, payload: dict) -> str:
    """One human-readable line for an event (shared by the Foxglove log and rerun TextLog)."""
    body = ", ".join(f"{k}={v}" for k, v in payload.items())
    return f"t={t:.6g} {kind}: {body}" if body else f"t={t:.6g} {kind}"
