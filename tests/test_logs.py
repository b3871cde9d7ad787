"""Recording and replay: lossless MCAP round trip, crash safety, rerun CLIs, replay == run."""
from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
    sys.path.insert(0, str(ROOT))

from logs import (Frame, MultiRecorder, NullRecorder, Recorder, RunMeta, last_state,  # noqa: E402
                  make_recorder, read_run, replay)
from logs.synthetic import ring_frames, ring_meta  # noqa: E402

def _rerun_cli() -> str | None:
    """The `rerun` CLI of the rerun-sdk: on PATH, or beside this interpreter (an unactivated venv)."""
    beside = Path(sys.executable).with_name("rerun")
    return shutil.which("rerun") or (str(beside) if beside.exists() else None)


RERUN = _rerun_cli()
needs_rerun_cli = pytest.mark.skipif(RERUN is None, reason="the `rerun` CLI (installed with rerun-sdk) was not found")
EVENT = (0.5, "snap", {"kappa20a": np.float64(0.3), "from": "inverted", "to": "folded"})


def record(out_dir, n_vertices=24, n_frames=40, kinds=("mcap", "rrd"), closed=True, **options):
    meta = ring_meta(n_vertices) if closed else open_meta(n_vertices)
    frames = list(ring_frames(meta, n_frames)) if closed else list(open_frames(meta, n_frames))
    rec = make_recorder(list(kinds), out_dir, **options)
    rec.open(meta)
    for i, f in enumerate(frames):
        rec.frame(f)
        if i == n_frames // 2:
            rec.event(*EVENT)
    rec.close()
    return meta, frames


def open_meta(n):
    return RunMeta(scene_name="synthetic-open", scene={"rod": {"closed": False}}, closed=False,
                   n_vertices=n, n_edges=n - 1, width=0.1, arclength=np.linspace(0, 2, n),
                   crease_centres=[1.0], actuated_segments=[(0.5, 1.5)])


def open_frames(meta, n_frames):
    rng = np.random.default_rng(1)
    for k in range(n_frames):
        q = rng.standard_normal(meta.n_dof)
        d1 = rng.standard_normal((meta.n_edges, 3))
        d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
        yield Frame(t=0.01 * k, q=q, v=rng.standard_normal(meta.n_dof), d1=d1,
                    d2=np.cross(d1, [0.0, 0.0, 1.0]), kappa20a=rng.standard_normal(2),
                    scalars={"elastic_energy": float(rng.random())})


@pytest.mark.parametrize("closed", [True, False])
def test_mcap_round_trip_is_bit_exact(tmp_path, closed):
    meta, frames = record(tmp_path, kinds=["mcap"], closed=closed)
    run = read_run(tmp_path / "trajectory.mcap")
    assert not run.truncated
    assert run.meta.to_json() == meta.to_json()
    assert len(run.frames) == len(frames)
    for got, want in zip(run.frames, frames):
        assert got.t == want.t and got.index == want.index
        for name in ("q", "v", "kappa20a"):
            a, b = getattr(got, name), np.asarray(getattr(want, name))
            assert a.dtype == np.float64 and a.shape == b.shape
            assert a.tobytes() == b.tobytes(), name  # bit-exact, including signed zeros
        for name in ("d1", "d2"):  # view-only directors: float32 exact
            a, b = getattr(got, name), np.asarray(getattr(want, name))
            assert a.shape == b.shape and np.array_equal(a.astype(np.float32), b.astype(np.float32))
        assert got.scalars == want.scalars
        assert set(got.extra) == set(want.extra)
        for k in want.extra:
            assert got.extra[k].tobytes() == np.asarray(want.extra[k], dtype=np.float64).tobytes()
        np.testing.assert_array_equal(got.positions, want.positions)
    assert run.events == [(EVENT[0], EVENT[1], {"kappa20a": 0.3, "from": "inverted", "to": "folded"})]
    t, e = run.scalar("elastic_energy")
    assert len(t) == len(frames)
    assert last_state(tmp_path / "trajectory.mcap").q.tobytes() == frames[-1].q.tobytes()


@pytest.mark.parametrize("options", [{"flush_every": 4}, {"flush_every": 1000, "chunk_size": 3000}])
def test_truncated_file_reads_a_prefix(tmp_path, options):
    _, frames = record(tmp_path, kinds=["mcap"], mcap=options)
    data = (tmp_path / "trajectory.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    counts = []
    for n in np.linspace(0, len(data), 37).astype(int):
        cut.write_bytes(data[:n])
        run = read_run(cut)  # never raises
        counts.append(len(run.frames))
        for got, want in zip(run.frames, frames):
            assert got.q.tobytes() == want.q.tobytes()
            assert got.scalars == want.scalars  # frames are whole: never split across chunks
        if n < len(data):
            assert run.truncated
    assert counts == sorted(counts) and counts[-1] == len(frames)
    assert max(c for c, n in zip(counts, np.linspace(0, len(data), 37)) if n < 0.8 * len(data)) > 0


WRITER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {root!r})
    from logs.mcap_writer import McapRecorder
    from logs.synthetic import ring_meta, ring_frame
    meta = ring_meta(48)
    rec = McapRecorder({path!r}, flush_every=5, flush_seconds=60.0,
                       on_flush=lambda n: print(n, flush=True))
    rec.open(meta)
    k = 0
    while True:                      # runs until killed
        rec.frame(ring_frame(meta, 0.01 * k))
        k += 1
        time.sleep(0.002)
""")


def test_sigkill_leaves_a_readable_mcap(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(root=str(ROOT), path=str(path))],
                            stdout=subprocess.PIPE, text=True)
    flushed = 0
    try:
        for line in proc.stdout:
            flushed = int(line)
            if flushed >= 40:
                break
        proc.send_signal(signal.SIGKILL)  # mid-run, possibly mid-chunk
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert flushed >= 40
    run = read_run(path)
    assert run.truncated and run.meta.scene_name == "synthetic-ring"
    assert len(run.frames) >= flushed
    ref = ring_meta(48)
    from logs.synthetic import ring_frame
    for k, f in enumerate(run.frames):
        assert f.index == k
        assert f.q.tobytes() == ring_frame(ref, 0.01 * k).q.tobytes()
    assert last_state(path).index == len(run.frames) - 1


def rrd_rows(path: Path, entity: str, column: str, index: str) -> list[tuple[int, object]]:
    """(time in ns, value) of every row of ``entity`` holding ``column`` in an .rrd, in time order
    (rerun's chunk reader)."""
    from rerun.chunk import RrdReader

    out = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if column in batch.schema.names and index in batch.schema.names:
            times = batch.column(index).cast("int64").to_pylist()
            out += [(t, v) for t, v in zip(times, batch.column(column).to_pylist()) if v is not None]
    return sorted(out, key=lambda row: row[0])


@needs_rerun_cli
@pytest.mark.parametrize("closed", [True, False])
def test_rerun_cli_verifies_rrd_and_converts_mcap(tmp_path, closed):
    """`rerun mcap convert` of the MCAP holds what the run's own .rrd shows: at every frame's time
    (t·10⁹ ns in both) the Foxglove point cloud equals the .rrd's centreline (float32, bit for bit;
    a closed rod's strip repeats its first vertex), the decoded dersim.State equals the recorded q
    and v exactly, and every scalar channel equals the .rrd's plot."""
    meta, frames = record(tmp_path, closed=closed)
    rrd, mcap = tmp_path / "trajectory.rrd", tmp_path / "trajectory.mcap"
    r = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    conv = tmp_path / "converted.rrd"
    r = subprocess.run([RERUN, "mcap", "convert", str(mcap), "--application-id", "dersim", "-o", str(conv)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([RERUN, "rrd", "verify", str(conv)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    times = [round(f.t * 1e9) for f in frames]
    direct = rrd_rows(rrd, "/rod/centreline", "LineStrips3D:strips", "sim_time")
    cloud = rrd_rows(conv, "/foxglove/centreline", "Points3D:positions", "message_log_time")
    state = rrd_rows(conv, "/dersim/state", "dersim.State:message", "message_log_time")
    assert [t for t, _ in direct] == [t for t, _ in cloud] == [t for t, _ in state] == times
    n = meta.n_vertices
    for f, (_, strip), (_, points), (_, msg) in zip(frames, direct, cloud, state):
        strip, points = np.asarray(strip[0], dtype=np.float32), np.asarray(points, dtype=np.float32)
        assert strip.shape == ((n + 1, 3) if closed else (n, 3)) and points.shape == (n, 3)
        assert points.tobytes() == strip[:n].tobytes()
        x = np.stack([f.q[4 * i:4 * i + 3] for i in range(n)])  # vertex i at q[4i:4i+3]
        assert points.tobytes() == x.astype(np.float32).tobytes()
        assert np.array(msg[0]["q"]).tobytes() == f.q.tobytes() and np.array(msg[0]["v"]).tobytes() == f.v.tobytes()
    assert frames[0].scalars
    for name in frames[0].scalars:
        view = rrd_rows(rrd, f"/scalars/{name}", "Scalars:scalars", "sim_time")
        raw = rrd_rows(conv, f"/dersim/scalars/{name}", "dersim.Scalar:message", "message_log_time")
        assert len(view) == len(raw) == len(frames)
        assert [v[0] for _, v in view] == [m[0]["value"] for _, m in raw] == [f.scalars[name] for f in frames]


@needs_rerun_cli
def test_replay_matches_the_runs_rrd(tmp_path):
    record(tmp_path, n_frames=150)  # > one columnar batch, with an event in between
    out = tmp_path / "replay.rrd"
    info = replay(tmp_path / "trajectory.mcap", rrd_out=out)
    assert info == {"rrd": str(out), "frames": 150, "events": 1, "truncated": False}
    r = subprocess.run([RERUN, "rrd", "verify", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([RERUN, "rrd", "compare", "--unordered", str(tmp_path / "trajectory.rrd"), str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


@needs_rerun_cli
def test_rrd_compare_sees_a_changed_frame(tmp_path):
    """Guards the replay test: the comparison does notice a different trajectory."""
    from logs.rerun_writer import RerunRecorder
    meta = ring_meta(24)
    for name, bump in (("a", 0.0), ("b", 1e-3)):
        r = RerunRecorder(tmp_path / f"{name}.rrd")
        r.open(meta)
        for k, f in enumerate(ring_frames(meta, 20)):
            f.q[0] += bump * (k == 7)
            r.frame(f)
        r.close()
    r = subprocess.run([RERUN, "rrd", "compare", "--unordered", str(tmp_path / "a.rrd"), str(tmp_path / "b.rrd")],
                       capture_output=True, text=True)
    assert r.returncode != 0


def test_ribbon_geometry():
    from logs import ribbon
    meta = ring_meta(16)
    f = next(ring_frames(meta, 1))
    verts = ribbon.ribbon_vertices(f.positions, f.d2, meta.width, closed=True)
    assert verts.shape == (32, 3)
    np.testing.assert_allclose(np.linalg.norm(verts[0::2] - verts[1::2], axis=1), meta.width)
    np.testing.assert_allclose(0.5 * (verts[0::2] + verts[1::2]), f.positions, atol=1e-15)
    tris = ribbon.ribbon_triangles(16, closed=True)
    assert tris.shape == (32, 3) and tris.max() == 31
    assert ribbon.ribbon_triangles(16, closed=False).shape == (30, 3)
    meta = ring_meta(64)  # crease zones: at least 1.5 spacings (0.094) either side of the centre
    cols = ribbon.vertex_colors(meta)
    s = meta.arclength
    assert (cols[np.isclose(s, 1.5)] == ribbon.CREASE).all()
    assert (cols[np.isclose(s, 0.5)] == ribbon.BOTH).all()  # crease inside the actuated segment
    assert (cols[(s > 0.6) & (s < 0.8)] == ribbon.ACTUATED).all()
    assert (cols[(s > 1.7) & (s < 2.3)] == ribbon.BASE).all()


def test_recorder_interface():
    assert isinstance(NullRecorder(), Recorder)
    calls = []

    class Spy(NullRecorder):
        def frame(self, frame):
            calls.append(frame.index)

    multi = MultiRecorder([Spy(), Spy()])
    meta = ring_meta(8)
    multi.open(meta)
    for f in ring_frames(meta, 3):
        multi.frame(f)
    multi.close()
    assert calls == [0, 0, 1, 1, 2, 2]
    with pytest.raises(ValueError, match="unknown recorder kind"):
        make_recorder(["video"], "/nonexistent")
    with pytest.raises(ValueError, match="arclength"):
        RunMeta(scene_name="x", scene={}, closed=True, n_vertices=4, n_edges=4, width=0.1, arclength=[0, 1])


def _feed(rec, meta, ks, event_at=(12, 30)):
    from logs.synthetic import ring_frame
    for k in ks:
        f = ring_frame(meta, 0.05 * k)
        rec.frame(f)
        if k in event_at:
            rec.event(f.t, "snap", {"k": k, "from": "inverted", "to": "folded"})


@needs_rerun_cli
def test_resume_continues_an_interrupted_recording(tmp_path):
    from logs import resume_recorder
    meta = ring_meta(20)
    full, cut = tmp_path / "full", tmp_path / "cut"
    rec = make_recorder(["mcap", "rrd"], full)
    rec.open(meta)
    _feed(rec, meta, range(50))
    rec.close()
    # an interrupted run: flushed every 4 frames, never closed, killed while writing its last chunk
    path = cut / "trajectory.mcap"
    sizes = []
    rec = make_recorder(["mcap"], cut, mcap={"flush_every": 4, "on_flush": lambda n: sizes.append(path.stat().st_size)})
    rec.open(meta)
    _feed(rec, meta, range(31))  # flushes after frames 3,7,11,12(event),16,...,28; then 29,30+event
    path.write_bytes(path.read_bytes()[: sizes[-2] + 100])
    rec.recorders[0]._writer = None  # abandoned, as by a killed process
    resumed, meta2, last, events, truncated = resume_recorder(["mcap", "rrd"], cut)
    assert truncated  # cut mid-write: no footer
    assert [e[2]["k"] for e in events] == [12]
    assert meta2.to_json() == meta.to_json()
    assert last.index == 28  # the torn chunk (frames 29, 30, event at 30) is dropped
    _feed(resumed, meta, range(last.index + 1, 50))
    resumed.close()
    assert not (cut / "trajectory.interrupted.mcap").exists()
    a, b = read_run(full / "trajectory.mcap"), read_run(cut / "trajectory.mcap")
    assert [f.index for f in b.frames] == list(range(50))
    assert all(x.q.tobytes() == y.q.tobytes() and x.v.tobytes() == y.v.tobytes() for x, y in zip(a.frames, b.frames))
    assert a.events == b.events and len(a.events) == 2
    r = subprocess.run([RERUN, "rrd", "compare", "--unordered", str(full / "trajectory.rrd"),
                        str(cut / "trajectory.rrd")], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]


def test_backends_import_only_what_they_need(tmp_path):
    """STYLE item 8: `import logs` and an MCAP-only recorder never import rerun."""
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        import logs
        from logs.synthetic import ring_meta, ring_frames
        rec = logs.make_recorder(["mcap", "null"], {str(tmp_path)!r})
        meta = ring_meta(8)
        rec.open(meta)
        for f in ring_frames(meta, 3):
            rec.frame(f)
        rec.close()
        assert "rerun" not in sys.modules, "rerun imported"
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("closed", [True, False])
def test_foxglove_ribbon_is_the_strip_as_a_triangle_list(tmp_path, closed):
    """/foxglove/ribbon (foxglove.SceneUpdate) decodes with the standard protobuf decoder into one
    triangle-list entity per frame: the .rrd's ribbon vertices x ± ½w·d2 (to float64), its triangles
    and its arclength colours, in frame "world" at the frame's time."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from logs import ribbon

    meta, frames = record(tmp_path, closed=closed)
    with open(tmp_path / "trajectory.mcap", "rb") as fh:
        decoded = [(m.log_time, msg) for _, _, m, msg in
                   make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/foxglove/ribbon"])]
    assert [t for t, _ in decoded] == [round(f.t * 1e9) for f in frames]
    colours = np.repeat(ribbon.vertex_colors(meta), 2, axis=0) / 255.0
    for f, (_, update) in zip(frames, decoded):
        (entity,) = update.entities
        assert entity.frame_id == "world" and entity.id == "ribbon"
        (tri,) = entity.triangles
        points = np.array([(p.x, p.y, p.z) for p in tri.points])
        assert np.array_equal(points, ribbon.ribbon_vertices(f.positions, f.d2, meta.width, meta.closed))
        assert list(tri.indices) == ribbon.ribbon_triangles(meta.n_vertices, meta.closed).ravel().tolist()
        assert np.allclose([(c.r, c.g, c.b, c.a) for c in tri.colors], colours, rtol=0, atol=1e-15)


@needs_rerun_cli
def test_a_killed_mcap_converts_with_recover_only(tmp_path):
    """docs/logs.md, killed runs: an MCAP cut off mid-write (no footer) converts to an empty recording
    with plain `rerun mcap convert`, and with `--recover` to every frame the project's reader reads,
    q exact."""
    record(tmp_path, kinds=("mcap",), n_frames=60)
    data = (tmp_path / "trajectory.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    run = read_run(cut)
    assert run.truncated and 0 < len(run.frames) < 60
    for flag, name in (([], "plain.rrd"), (["--recover"], "recovered.rrd")):
        r = subprocess.run([RERUN, "mcap", "convert", str(cut), *flag, "-o", str(tmp_path / name)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    from rerun.chunk import RrdReader

    assert RrdReader(tmp_path / "plain.rrd").recordings() == []  # nothing converted
    states = rrd_rows(tmp_path / "recovered.rrd", "/dersim/state", "dersim.State:message", "message_log_time")
    assert [t for t, _ in states] == [round(f.t * 1e9) for f in run.frames]
    assert all(np.array(m[0]["q"]).tobytes() == f.q.tobytes() for (_, m), f in zip(states, run.frames))
