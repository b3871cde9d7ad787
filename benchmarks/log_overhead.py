"""Recording cost per output frame vs vertex count, with synthetic frames (a rotating ring).

    python benchmarks/log_overhead.py [--quick] [--real SCENE [--set key=value]...]

Writes benchmarks/results/log_overhead.json: for each N and backend ("null", "mcap", "rrd",
"mcap+rrd") the wall time per frame (median and minimum of repeats, frames pre-built so only recording is
timed, open and close included) and the file bytes per frame and per frame per vertex. Compare
``seconds_per_frame`` with a real run's wall time per output frame (step cost × output stride) to
get the overhead fraction; ``--real SCENE`` does that for one real run (time spent building
frames and recording them, against the time spent stepping).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from logs import make_recorder  # noqa: E402
from logs.synthetic import ring_frames, ring_meta  # noqa: E402

KINDS = {"null": ["null"], "mcap": ["mcap"], "rrd": ["rrd"], "mcap+rrd": ["mcap", "rrd"]}


def measure(n_vertices: int, n_frames: int, kinds: list[str], repeats: int) -> dict:
    meta = ring_meta(n_vertices)
    frames = list(ring_frames(meta, n_frames))
    times, sizes = [], {}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            for f in frames:
                f.index = None
            t0 = time.perf_counter()
            rec = make_recorder(kinds, d)
            rec.open(meta)
            for i, f in enumerate(frames):
                rec.frame(f)
                if i == n_frames // 2:
                    rec.event(f.t, "snap", {"kappa20a": 0.3, "from": "inverted", "to": "folded"})
            rec.close()
            times.append(time.perf_counter() - t0)
            sizes = {p.name: p.stat().st_size for p in Path(d).iterdir()}
    times.sort()
    total = sum(sizes.values())
    return {"n_vertices": n_vertices, "n_frames": n_frames, "backend": "+".join(kinds),
            "seconds_per_frame": times[len(times) // 2] / n_frames,
            "seconds_per_frame_min": times[0] / n_frames, "repeats": repeats, "file_bytes": sizes,
            "bytes_per_frame": total / n_frames, "bytes_per_frame_per_vertex": total / n_frames / n_vertices}


def measure_real(scene_name: str, overrides: list[str], out_dir: str) -> dict:
    """One real run with mcap+rrd recording, timing frame building and recording separately."""
    from dersim.run import make_frame, run_meta
    from dersim.simulation import Simulation
    from scenarios.loader import load_scene

    scene = load_scene(scene_name, overrides)
    rec = make_recorder(["mcap", "rrd"], out_dir)
    spent = {"make_frame": 0.0, "record": 0.0}

    def on_frame(sim):
        t0 = time.perf_counter()
        frame = make_frame(sim)
        t1 = time.perf_counter()
        rec.frame(frame)
        spent["make_frame"] += t1 - t0
        spent["record"] += time.perf_counter() - t1

    sim = Simulation(scene, on_frame=on_frame, progress=False)
    t0 = time.perf_counter()
    rec.open(run_meta(sim))
    spent["record"] += time.perf_counter() - t0
    sim.run()
    t1 = time.perf_counter()
    rec.close()
    spent["record"] += time.perf_counter() - t1
    wall = time.perf_counter() - t0
    stepping = wall - spent["make_frame"] - spent["record"]
    sizes = {p.name: p.stat().st_size for p in Path(out_dir).iterdir()}
    n, frames = sim.model.n_vertices, sim.stats.frames
    return {"scene": scene_name, "overrides": overrides, "n_vertices": n, "steps": sim.stats.steps,
            "frames": frames, "stride": scene.output.stride, "wall_seconds": wall,
            "stepping_seconds": stepping, "make_frame_seconds": spent["make_frame"],
            "record_seconds": spent["record"],
            "recording_overhead": spent["record"] / stepping,
            "frame_output_overhead": (spent["make_frame"] + spent["record"]) / stepping,
            "file_bytes": sizes, "mcap_bytes_per_frame_per_vertex": sizes.get("trajectory.mcap", 0) / frames / n,
            "rrd_bytes_per_frame_per_vertex": sizes.get("trajectory.rrd", 0) / frames / n}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sizes and frames")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "log_overhead.json"))
    ap.add_argument("--real", metavar="SCENE", help="also time a real run of SCENE (needs the engine)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override for --real")
    args = ap.parse_args(argv)
    real = None
    if args.real:
        with tempfile.TemporaryDirectory() as d:
            real = measure_real(args.real, args.set, d)
        print(f"real run {args.real}: {real['steps']} steps, {real['frames']} frames, "
              f"recording {100 * real['recording_overhead']:.2f} % of stepping time, "
              f"frame building + recording {100 * real['frame_output_overhead']:.2f} %, "
              f"MCAP {real['mcap_bytes_per_frame_per_vertex']:.0f} B/frame/vertex", flush=True)
    sizes = [16, 64, 256] if args.quick else [16, 64, 256, 1024, 4096]
    n_frames, repeats = (100, 1) if args.quick else (300, 5)
    for kinds in KINDS.values():  # warm-up: imports, rerun's first recording stream
        measure(16, 10, kinds, 1)
    rows = []
    for n in sizes:
        for name, kinds in KINDS.items():
            r = measure(n, n_frames, kinds, repeats)
            rows.append(r)
            print(f"N={n:5d} {name:9s} {1e6 * r['seconds_per_frame']:9.1f} us/frame (min "
                  f"{1e6 * r['seconds_per_frame_min']:.1f}) "
                  f"{r['bytes_per_frame_per_vertex']:7.1f} B/frame/vertex", flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"benchmark": "log_overhead", "frames": "synthetic rotating ring",
                               "defaults": {"mcap": "zstd, flush every 10 frames or 1 s", "rrd": "columnar, batch 64"},
                               "python": platform.python_version(), "machine": platform.machine(),
                               "processor": platform.processor(), "rows": rows, "real_run": real}, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
