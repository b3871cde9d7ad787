"""logs: recording and replay of dersim runs (docs/design.md §6).

The engine talks only to :class:`Recorder` (``open``/``frame``/``event``/``close``) built by
:func:`make_recorder`. rerun is imported only by the rerun backend (and by :func:`replay` when it
runs); mcap and protobuf by the MCAP backend and reader.
"""
from .mcap_reader import iter_records, last_state, read_meta, read_run, resume_state
from .backends import make_recorder
from .recorder import DOF_LAYOUT, Frame, MultiRecorder, NullRecorder, Recorder, RunMeta
from .replay import replay
from .resume import resume_recorder

__all__ = ["DOF_LAYOUT", "Frame", "MultiRecorder", "NullRecorder", "Recorder", "RunMeta",
           "make_recorder", "read_run", "iter_records", "last_state", "read_meta", "resume_state",
           "replay", "resume_recorder"]
