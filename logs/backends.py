"""The recorder factory: the backends named by kind ("mcap", "rrd", "null") behind one
:class:`~logs.recorder.MultiRecorder`. Each backend is imported only when it is asked for (rerun and
mcap are slow to import and a run may want neither); the backends import ``logs.recorder`` for the
frame types, and this module sits above both, so the deferred imports defer and do not break a cycle.
"""

from __future__ import annotations

from pathlib import Path

from logs.recorder import FILE_NAMES, MultiRecorder, NullRecorder, Recorder


def make_recorder(kinds: list[str], out_dir: str | Path, **options) -> MultiRecorder:
    """Build the recorders named in ``kinds`` ("mcap", "rrd", "null") writing into ``out_dir``.

    Files: ``out_dir/trajectory.mcap`` and ``out_dir/trajectory.rrd`` (docs/design.md §5).
    ``options``: ``mcap={...}`` and ``rrd={...}`` keyword arguments for each backend.
    """
    out = Path(out_dir)
    recs: list[Recorder] = []
    for kind in kinds:
        if kind == "mcap":
            from logs.mcap_writer import McapRecorder
            out.mkdir(parents=True, exist_ok=True)
            recs.append(McapRecorder(out / FILE_NAMES["mcap"], **options.get("mcap", {})))
        elif kind == "rrd":
            from logs.rerun_writer import RerunRecorder
            out.mkdir(parents=True, exist_ok=True)
            recs.append(RerunRecorder(out / FILE_NAMES["rrd"], **options.get("rrd", {})))
        elif kind == "null":
            recs.append(NullRecorder())
        else:
            raise ValueError(f"unknown recorder kind {kind!r}; allowed: 'mcap', 'rrd', 'null'")
    return MultiRecorder(recs)

