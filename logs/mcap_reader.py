"""Read a dersim MCAP back: meta, lossless frames, scalars, events.

Reading is sequential (``mcap.stream_reader.StreamReader``), so it needs no summary section and
works on a file whose writer was killed: records are yielded until the first incomplete or corrupt
one, and everything before it (i.e. every frame up to the last flushed chunk) is returned.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap_protobuf.decoder import DecoderFactory
from mcap.stream_reader import StreamReader

from . import schemas
from .mcap_writer import EVENT_TOPIC, META_NAME, SCALAR_PREFIX, STATE_TOPIC
from .recorder import Frame, RunMeta


MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first eight bytes of every MCAP file."""

KILLED_NOTE = ("it has no footer (its writer was killed): read up to its last complete frame; standard "
               "tools read it with `mcap recover` or `rerun mcap convert --recover` (docs/logs.md)")
"""What the reader's users say when they meet a truncated MCAP."""


class LogError(ValueError):
    """A file that is not a readable dersim MCAP (the message names the file and what it is)."""


def check_mcap(path, allow_empty: bool = False) -> None:
    """Raise :class:`LogError` unless ``path`` is a file that starts like an MCAP.

    ``allow_empty``: also accept a file that holds less than the eight magic bytes but starts like them
    (a writer killed before its first flush), which reads as a truncated run with nothing in it."""
    path = Path(path)
    if path.is_dir():
        raise LogError(f"{str(path)!r} is a directory, not an MCAP file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except FileNotFoundError:
        raise LogError(f"{str(path)!r}: no such file") from None
    except OSError as err:
        raise LogError(f"{str(path)!r}: cannot be read ({err.strerror or err})") from None
    if allow_empty and MCAP_MAGIC.startswith(head):
        return
    if not head:
        raise LogError(f"{str(path)!r} is empty, not an MCAP file (a run killed before its first flush "
                       "leaves one)")
    if head != MCAP_MAGIC:
        raise LogError(f"{str(path)!r} is not an MCAP file (it does not start with the MCAP magic bytes)")


@dataclass
class Run:
    """Everything a dersim MCAP holds. ``truncated``: the file ended without a valid footer."""
    meta: RunMeta | None
    frames: list[Frame] = field(default_factory=list)
    events: list[tuple[float, str, dict]] = field(default_factory=list)
    truncated: bool = False

    def scalar(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t, values) of one scalar channel, from the frames."""
        fr = [f for f in self.frames if name in f.scalars]
        return np.array([f.t for f in fr]), np.array([f.scalars[name] for f in fr])


def iter_records(path) -> Iterator[tuple[str, object]]:
    """Yield ("meta", RunMeta), ("frame", Frame), ("event", (t, kind, payload)) in file order,
    and finally ("end", truncated: bool). Tolerates a truncated or partly written file; raises
    :class:`LogError` for a file that is not an MCAP at all (an empty file is a truncated one)."""
    check_mcap(path, allow_empty=True)
    channels: dict[int, Channel] = {}
    schemas_by_id: dict[int, Schema] = {}
    decoders: dict[int, object] = {}
    factory = DecoderFactory()

    def decode(rec: Message):
        """Decode with the schema stored in the file (so older files keep reading)."""
        if rec.channel_id not in decoders:
            ch = channels[rec.channel_id]
            decoders[rec.channel_id] = factory.decoder_for(ch.message_encoding, schemas_by_id.get(ch.schema_id))
        return decoders[rec.channel_id](rec.data)
    pending: Frame | None = None
    truncated = True
    with open(path, "rb") as f:
        for rec in _tolerant(StreamReader(f, validate_crcs=True).records):
            if isinstance(rec, Footer):
                truncated = False
            elif isinstance(rec, Metadata) and rec.name == META_NAME:
                yield "meta", _meta(path, rec)
            elif isinstance(rec, Schema):
                schemas_by_id[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message) and rec.channel_id in channels:
                topic = channels[rec.channel_id].topic
                if topic == STATE_TOPIC:
                    if pending is not None:
                        yield "frame", pending
                    pending = _frame(schemas.decode_state(decode(rec)))
                elif topic.startswith(SCALAR_PREFIX) and pending is not None:
                    name = topic[len(SCALAR_PREFIX):]
                    if not name.startswith("kappa20a/"):
                        pending.scalars[name] = schemas.decode_scalar(decode(rec))[1]
                elif topic == EVENT_TOPIC:
                    if pending is not None:
                        yield "frame", pending
                        pending = None
                    e = json.loads(rec.data)
                    yield "event", (e["t"], e["kind"], e["payload"])
    if pending is not None:
        yield "frame", pending
    yield "end", truncated


def _meta(path, rec: Metadata) -> RunMeta:
    try:
        return RunMeta.from_json(rec.metadata["meta"])
    except (KeyError, TypeError, ValueError) as err:
        raise LogError(f"{str(path)!r}: its {META_NAME!r} metadata is not a dersim run's ({err})") from None


def _tolerant(records: Iterator) -> Iterator:
    """Yield records until the stream ends or the first torn/corrupt record (a killed writer)."""
    while True:
        try:
            rec = next(records)
        except StopIteration:
            return
        except Exception:  # noqa: BLE001 - any decode failure of the tail means "stop here"
            return
        yield rec


def _frame(s: dict) -> Frame:
    return Frame(t=s["t"], q=s["q"], v=s["v"], d1=s["d1"], d2=s["d2"], kappa20a=s["kappa20a"],
                 scalars={}, extra=s["extra"], index=int(s["frame_index"]))


def read_run(path) -> Run:
    """Read a whole MCAP into memory."""
    run = Run(meta=None)
    for kind, item in iter_records(path):
        if kind == "meta":
            run.meta = item
        elif kind == "frame":
            run.frames.append(item)
        elif kind == "event":
            run.events.append(item)
        else:
            run.truncated = item
    return run


def read_meta(path) -> RunMeta:
    for kind, item in iter_records(path):
        if kind == "meta":
            return item
    raise LogError(f"{str(path)!r}: not a dersim MCAP (no {META_NAME!r} metadata record)")


def last_state(path) -> Frame:
    """The last complete lossless frame in the file (for restart)."""
    last = None
    for kind, item in iter_records(path):
        if kind == "frame":
            last = item
    if last is None:
        raise LogError(f"{str(path)!r}: the recording holds no complete frame")
    return last


def resume_state(out_dir) -> tuple[RunMeta, Frame]:
    """(meta, last complete frame) of ``out_dir/trajectory.mcap`` for ``dersim run --resume DIR``.

    The frame carries t, q, v, kappa20a, d1, d2, its index and ``extra`` (whatever the engine put
    there, e.g. reference frames), all float64-exact.
    """
    from .recorder import FILE_NAMES
    path = Path(out_dir) / FILE_NAMES["mcap"]
    return read_meta(path), last_state(path)
