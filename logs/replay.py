"""Rebuild the rerun view of a run from its MCAP alone (``dersim replay FILE.mcap``)."""
from __future__ import annotations

from pathlib import Path

from .mcap_reader import LogError, iter_records


def replay(mcap_path, rrd_out=None, spawn: bool = False, batch: int = 64) -> dict:
    """Feed the MCAP's frames and events, in file order, into the rerun writer.

    rrd_out: where to write the ``.rrd`` (default: beside the MCAP, ``<stem>.replay.rrd``);
    spawn: also open a viewer. Raises :class:`~logs.mcap_reader.LogError` for a file that is not a
    dersim MCAP (checked before anything is written). Returns {"rrd": path, "frames": n, "events": n, "truncated": bool}.
    The run's own ``.rrd`` went through the same :class:`~logs.rerun_writer.RerunRecorder`, with the
    same frames (the MCAP is lossless), so the two files hold the same data.
    """
    from .rerun_writer import RerunRecorder

    mcap_path = Path(mcap_path)
    if rrd_out is None and not spawn:
        rrd_out = mcap_path.with_suffix(".replay.rrd")
    rec = None
    n_frames = n_events = 0
    truncated = False
    for kind, item in iter_records(mcap_path):
        if kind == "meta":
            rec = RerunRecorder(rrd_out, spawn=spawn, batch=batch)
            rec.open(item)
        elif kind == "frame":
            rec.frame(item)
            n_frames += 1
        elif kind == "event":
            rec.event(*item)
            n_events += 1
        else:
            truncated = item
    if rec is None:
        raise LogError(f"{str(mcap_path)!r}: not a dersim MCAP (no 'dersim.run' metadata)")
    rec.close()
    return {"rrd": None if rrd_out is None else str(rrd_out), "frames": n_frames, "events": n_events,
            "truncated": truncated}
