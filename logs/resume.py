"""Continue recording an interrupted run (``dersim run SCENE --resume DIR``).

:func:`resume_recorder` finds the last complete lossless frame in ``DIR/trajectory.mcap``, opens
fresh recorders and feeds them every frame and event recorded up to that frame, in file order, so
that when the engine carries on from that frame the files end up as an uninterrupted run's would.
The old file is kept as ``trajectory.interrupted.mcap`` until the copy is flushed, so a second kill
during the resume loses nothing.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

from .mcap_reader import iter_records
from .backends import make_recorder
from .recorder import FILE_NAMES, Frame, MultiRecorder, RunMeta

INTERRUPTED = "trajectory.interrupted.mcap"


def _load(path: Path):
    """(meta, items up to and including the last frame, whether the file was cut off: no footer) of
    one MCAP; items in file order."""
    meta, items, truncated = None, [], False
    for kind, item in iter_records(path):
        if kind == "meta":
            meta = item
        elif kind in ("frame", "event"):
            items.append((kind, item))
        elif kind == "end":
            truncated = bool(item)
    while items and items[-1][0] != "frame":  # events after the last frame will happen again
        items.pop()
    return meta, items, truncated


def _source(out_dir: Path):
    """The fuller of trajectory.mcap and a leftover trajectory.interrupted.mcap."""
    cands = [p for p in (out_dir / FILE_NAMES["mcap"], out_dir / INTERRUPTED) if p.exists()]
    if not cands:
        raise FileNotFoundError(f"{out_dir}: no {FILE_NAMES['mcap']} to resume from")
    loaded = [(_load(p), p) for p in cands]
    loaded = [(m, items, truncated, p) for (m, items, truncated), p in loaded if m is not None and items]
    if not loaded:
        raise ValueError(f"{out_dir}: the recorded MCAP holds no complete frame to resume from")
    return max(loaded, key=lambda x: sum(k == "frame" for k, _ in x[1]))


class Resumed(NamedTuple):
    recorder: MultiRecorder  #: opened, fed the prefix; keep calling frame/event, then close
    meta: RunMeta            #: as recorded (meta.scene: the resolved scene, to check against)
    frame: Frame             #: the last complete frame: restore the engine from it
    events: list             #: [(t, kind, payload)] recorded up to that frame (for summary.json)
    truncated: bool = False  #: the recording had no footer (its writer was killed; docs/logs.md)


def resume_recorder(kinds: list[str], out_dir, **options) -> Resumed:
    """(recorder, meta, last_frame, events): recorders opened and already fed the recorded prefix.

    The engine restores its state from ``last_frame`` (t, q, v, and whatever it put in ``extra``:
    reference frames, step size, counters), then keeps calling ``recorder.frame`` and
    ``recorder.event``, and finally ``recorder.close()``; frame numbers continue from
    ``last_frame.index + 1``. Events recorded after the last complete frame are dropped (the resumed
    run meets them again). ``kinds`` and ``options`` are as for :func:`~logs.backends.make_recorder`.
    """
    out_dir = Path(out_dir)
    meta, items, truncated, src = _source(out_dir)
    if src == out_dir / FILE_NAMES["mcap"]:
        src = out_dir / INTERRUPTED
        os.replace(out_dir / FILE_NAMES["mcap"], src)
    rec = make_recorder(kinds, out_dir, **options)
    rec.open(meta)
    for kind, item in items:
        rec.frame(item) if kind == "frame" else rec.event(*item)
    rec.flush()
    if "mcap" in kinds:
        src.unlink()
    return Resumed(rec, meta, items[-1][1], [item for kind, item in items if kind == "event"], truncated)
