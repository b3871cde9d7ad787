"""Schemas of dersim's own MCAP channels, and a fast exact encoder for them.

The lossless state is a protobuf message (so Foxglove, ``rerun mcap convert`` and any protobuf
tool can decode it) whose array fields are *packed doubles* (packed floats for the view-only directors): on the wire a
packed field is the tag, a varint byte count, then the raw little-endian IEEE-754 values. We write those
bytes straight from numpy (``ndarray.astype('<f8').tobytes()``), which is exact and far cheaper than
filling protobuf repeated fields element by element; we read with the protobuf runtime, so every
file we write is checked to be valid protobuf whenever it is read.

Equivalent ``.proto`` (proto3, package ``dersim``)::

    message NamedArray {            // an extra float64 array a restart needs (e.g. reference frames)
      string name = 1;
      repeated uint32 shape = 2;    // row-major shape
      repeated double data = 3;     // prod(shape) values
    }
    message State {                 // topic /dersim/state, one per output frame
      double t = 1;                 // simulated time (nondimensional)
      uint64 frame_index = 2;       // 0, 1, 2, ... in output order
      repeated double q = 3;        // (n_dof,) interleaved DoFs: x_i = q[4i:4i+3], theta_j = q[4j+3]
      repeated double v = 4;        // (n_dof,) velocities, same layout
      repeated double kappa20a = 5; // (n_segments,) actuation values at t
      repeated float d1 = 6;        // (E,3) row-major director d1 (surface normal), float32: view only
      repeated float d2 = 7;        // (E,3) row-major director d2 (along the width), float32: view only
      repeated NamedArray extra = 8;
    }
    message Scalar {                // topics /dersim/scalars/<name>
      double t = 1;
      double value = 2;
    }
"""
from __future__ import annotations

import struct

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.message_factory import GetMessageClass

PACKAGE = "dersim"
FILE_NAME = "dersim/logs.proto"

_F = descriptor_pb2.FieldDescriptorProto


def _file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name=FILE_NAME, package=PACKAGE, syntax="proto3")

    def message(name, fields):
        m = fd.message_type.add(name=name)
        for number, (fname, ftype, label, type_name) in enumerate(fields, start=1):
            f = m.field.add(name=fname, number=number, type=ftype, label=label)
            if type_name:
                f.type_name = type_name
        return m

    opt, rep = _F.LABEL_OPTIONAL, _F.LABEL_REPEATED
    message("NamedArray", [("name", _F.TYPE_STRING, opt, None),
                           ("shape", _F.TYPE_UINT32, rep, None),
                           ("data", _F.TYPE_DOUBLE, rep, None)])
    message("State", [("t", _F.TYPE_DOUBLE, opt, None),
                      ("frame_index", _F.TYPE_UINT64, opt, None),
                      ("q", _F.TYPE_DOUBLE, rep, None),
                      ("v", _F.TYPE_DOUBLE, rep, None),
                      ("kappa20a", _F.TYPE_DOUBLE, rep, None),
                      ("d1", _F.TYPE_FLOAT, rep, None),
                      ("d2", _F.TYPE_FLOAT, rep, None),
                      ("extra", _F.TYPE_MESSAGE, rep, ".dersim.NamedArray")])
    message("Scalar", [("t", _F.TYPE_DOUBLE, opt, None),
                       ("value", _F.TYPE_DOUBLE, opt, None)])
    return fd


_FD = _file_descriptor()
_POOL = descriptor_pool.DescriptorPool()
_POOL.Add(_FD)
StateMsg = GetMessageClass(_POOL.FindMessageTypeByName("dersim.State"))
ScalarMsg = GetMessageClass(_POOL.FindMessageTypeByName("dersim.Scalar"))


def file_descriptor_set_bytes() -> bytes:
    """The serialized ``FileDescriptorSet`` that MCAP stores as the schema data."""
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(_FD)
    return fds.SerializeToString()


EVENT_JSON_SCHEMA = {
    "title": "dersim.Event",
    "type": "object",
    "properties": {"t": {"type": "number"}, "kind": {"type": "string"},
                   "payload": {"type": "object"}},
    "required": ["t", "kind", "payload"],
}


# ---------------------------------------------------------------- wire encoding
def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _packed(field: int, a, dtype: str = "<f8") -> bytes:
    data = np.ascontiguousarray(a, dtype=dtype).tobytes()
    if not data:
        return b""
    return _varint(field << 3 | 2) + _varint(len(data)) + data


def _fixed64(field: int, x: float) -> bytes:
    return _varint(field << 3 | 1) + struct.pack("<d", x)


def _string(field: int, s: str) -> bytes:
    b = s.encode()
    return _varint(field << 3 | 2) + _varint(len(b)) + b


def encode_state(t, frame_index, q, v, kappa20a, d1, d2, extra) -> bytes:
    """Encode one ``dersim.State`` message: t, q, v, kappa20a, extra exactly (float64 bit
    patterns preserved); the directors d1, d2 rounded to float32 (they only draw the ribbon)."""
    parts = [_fixed64(1, float(t)), _varint(2 << 3 | 0) + _varint(int(frame_index)),
             _packed(3, q), _packed(4, v), _packed(5, kappa20a),
             _packed(6, d1, "<f4"), _packed(7, d2, "<f4")]
    for name, arr in (extra or {}).items():
        arr = np.asarray(arr, dtype=np.float64)
        shape = b"".join(_varint(int(n)) for n in arr.shape)
        body = _string(1, name)
        if shape:
            body += _varint(2 << 3 | 2) + _varint(len(shape)) + shape
        body += _packed(3, arr.ravel())
        parts.append(_varint(8 << 3 | 2) + _varint(len(body)) + body)
    return b"".join(parts)


def encode_scalar(t: float, value: float) -> bytes:
    return struct.pack("<BdBd", 0x09, float(t), 0x11, float(value))


def decode_state(m) -> dict:
    """A ``dersim.State`` (bytes, or a message decoded with the file's own schema) as float64 numpy
    arrays (d1, d2: float32 values widened)."""
    if isinstance(m, (bytes, bytearray, memoryview)):
        m = StateMsg.FromString(bytes(m))
    extra = {e.name: np.array(e.data, dtype=np.float64).reshape(tuple(e.shape)) for e in m.extra}
    return {"t": m.t, "frame_index": m.frame_index,
            "q": np.array(m.q, dtype=np.float64), "v": np.array(m.v, dtype=np.float64),
            "kappa20a": np.array(m.kappa20a, dtype=np.float64),
            "d1": np.array(m.d1, dtype=np.float64).reshape(-1, 3),
            "d2": np.array(m.d2, dtype=np.float64).reshape(-1, 3), "extra": extra}


def decode_scalar(m) -> tuple[float, float]:
    if isinstance(m, (bytes, bytearray, memoryview)):
        m = ScalarMsg.FromString(bytes(m))
    return m.t, m.value
