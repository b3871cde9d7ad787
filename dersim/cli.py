"""The ``dersim`` command line (DESIGN.md §5).

A user's mistake (a bad scene key, an unreadable file, a run that cannot continue) prints one clear
message and exits with status 2, never a traceback. Outputs are written to a temporary name and renamed
when complete, so no half-written summary is ever left behind.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Sequence

import numpy as np


class UserError(Exception):
    """An error caused by the command's input; printed without a traceback."""


def write_json_atomic(path: Path, payload: dict) -> None:
    """Write JSON to ``path`` via a temporary file and an atomic rename."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2, default=_json_default) + "\n")
    os.replace(tmp, path)


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _load(scene_arg: str, overrides: Sequence[str]):
    from scenarios.errors import SceneError
    from scenarios.loader import load_scene

    try:
        return load_scene(scene_arg, overrides)
    except SceneError as exc:
        raise UserError(str(exc)) from None


def cmd_scenes(args: argparse.Namespace) -> int:
    from scenarios.library import list_scenes

    entries = list_scenes()
    width = max(len(e.name) for e in entries)
    for entry in entries:
        print(f"{entry.name:<{width}}  {entry.description}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from dersim.run import run_scene

    from dersim.run import ResumeError

    scene = _load(args.scene, args.set or [])
    if args.resume and args.out and Path(args.out) != Path(args.resume):
        raise UserError(f"--out {args.out!r} and --resume {args.resume!r} name different directories")
    out = Path(args.resume or args.out or Path("runs") / scene.name)
    try:
        summary = run_scene(scene, out, progress=not args.quiet, resume=bool(args.resume))
    except ResumeError as exc:
        raise UserError(str(exc)) from None
    print(f"{scene.name}: {summary['steps']} steps ({summary['rejected']} rejected), "
          f"{summary['newton_iterations']} Newton iterations, {summary['wall_seconds']:.2f} s; "
          f"final ε = {summary['final_elastic_energy']:.6g}, state {summary['final_state']!r} → {out}")
    return 0


def cmd_statics(args: argparse.Namespace) -> int:
    from statics.cli import canonical_param, run_statics
    from studies.bridge import BridgeError
    from studies.from_run import statics_from_run

    scene = _load(args.scene, args.set or [])
    try:
        canonical_param(args.param)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if not np.isfinite(args.to):
        raise UserError(f"--to {args.to}: the target must be a finite number")
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_statics"
    if args.from_run is not None:
        try:
            result = statics_from_run(scene, args.from_run, args.param, args.to, out, frame=args.frame)
        except BridgeError as exc:
            raise UserError(str(exc)) from None
    else:
        if args.frame != -1:
            raise UserError(f"--frame {args.frame}: only with --from-run")
        out.mkdir(parents=True, exist_ok=True)
        result = run_statics(scene, args.param, args.to, out)
    print(json.dumps(result, indent=2, default=_json_default))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from dersim.consistency import check_scene

    scene = _load(args.scene, args.set or [])
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_check"
    rates = tuple(float(r) for r in args.rates.split(","))
    try:
        report = check_scene(scene, out, rates=rates,
                             progress=None if args.quiet else (lambda m: print(m, file=sys.stderr)))
    except ValueError as exc:
        raise UserError(str(exc)) from None
    loss = report["static_first_instability"]
    onset = report["extrapolated_onset"]
    print(f"{scene.name}: static first instability ({loss['type']}) at κ20a = {loss['kappa20a']:.5g}; "
          f"dynamic onset extrapolated to rate 0: "
          f"{'none' if onset is None else format(onset['kappa20a'], '.5g')}; "
          f"checks {report['checks']} → {'passed' if report['passed'] else 'FAILED'} ({out})")
    return 0 if report["passed"] else 1


def cmd_replay(args: argparse.Namespace) -> int:
    from logs.replay import replay

    path = Path(args.file)
    if not path.is_file():
        raise UserError(f"replay: {str(path)!r} is not a file")
    rrd = Path(args.rrd) if args.rrd else path.with_suffix(".replay.rrd")
    replay(path, rrd_out=rrd, spawn=args.spawn)
    print(f"wrote {rrd}")
    return 0


BENCHMARKS = {"accuracy": "accuracy.py", "step_cost": "step_cost.py", "peers": "peers.py",
              "statics_cost": "statics_cost.py"}


def cmd_bench(args: argparse.Namespace) -> int:
    import runpy

    root = Path(__file__).resolve().parents[1] / "benchmarks"
    names = [args.study] if args.study else sorted(BENCHMARKS)
    for name in names:
        script = root / BENCHMARKS[name]
        if not script.is_file():
            raise UserError(f"bench: {script} not found (the benchmarks ship with a source checkout)")
        module = runpy.run_path(str(script))
        module["main"](["--quick"] if args.quick else [])
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dersim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("scenes", help="list the library's scenes")
    p.set_defaults(func=cmd_scenes)

    p = sub.add_parser("run", help="simulate a scene")
    p.add_argument("scene", help="library name or path to a scene file")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE", help="override a scene key")
    p.add_argument("--out", help="output directory (default runs/<scene name>)")
    p.add_argument("--resume", metavar="DIR", help="continue the interrupted run recorded in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("statics", help="continue equilibria of a scene in one parameter")
    p.add_argument("scene")
    p.add_argument("--param", required=True, help="continuation parameter, e.g. overcurvature")
    p.add_argument("--to", required=True, type=float, help="target value of the parameter")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE")
    p.add_argument("--out")
    p.add_argument("--from-run", metavar="DIR_OR_MCAP",
                   help="start from a recorded dynamic state (a run directory or its trajectory.mcap)")
    p.add_argument("--frame", type=int, default=-1, help="frame of --from-run (default: the last)")
    p.set_defaults(func=cmd_statics)

    p = sub.add_parser("check", help="static-vs-dynamic consistency of an actuated scene")
    p.add_argument("scene")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE")
    p.add_argument("--out")
    p.add_argument("--rates", default="1,0.5,0.25,0.125", help="ramp rates, comma separated")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("bench", help="accuracy-vs-time and speed studies (writes benchmarks/results)")
    p.add_argument("study", nargs="?", choices=sorted(BENCHMARKS), help="one study (default: all)")
    p.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    p.set_defaults(func=cmd_bench)

    from studies.sweep_cli import add_parser as add_sweep_parser

    add_sweep_parser(sub)

    from studies.atlas_cli import add_parser as add_atlas_parser

    add_atlas_parser(sub)

    p = sub.add_parser("replay", help="replay a recorded MCAP in rerun")
    p.add_argument("file")
    p.add_argument("--rrd", help="write the rerun recording here (default FILE.replay.rrd)")
    p.add_argument("--spawn", action="store_true", help="open the rerun viewer")
    p.set_defaults(func=cmd_replay)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from dersim.initial import InitialStateError
    from dersim.simulation import SimulationError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (UserError, InitialStateError, SimulationError) as exc:
        print(f"dersim {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
