"""The ``dersim`` command line (docs/design.md §5).

A user's mistake (a bad scene key, an unreadable file, an output directory that cannot be used, a run
that cannot continue) prints one clear line and exits with status 2, never a traceback; argument
values are checked by the parser, scenes and output directories before any work starts. JSON outputs
are strict (``null`` where a number is not finite) and written to a temporary name and renamed when
complete, so no half-written summary is ever left behind.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from dersim.errors import InitialStateError, UserError
from scenarios.arguments import finite_float, frame_index, rate_list, vertex_list
from scenarios.arguments import positive_int, vertex_count


def write_json_atomic(path: Path, payload: dict) -> None:
    """Write strict JSON to ``path`` via a temporary file and an atomic rename (``logs.jsonio``)."""
    from logs.jsonio import write_json

    write_json(path, payload)


def _output_dir(option: str, path: str | Path, writes: tuple[str, ...], force: bool = False,
                resume: bool = False):
    from logs.output_dir import OutputDirError, prepare

    try:
        return prepare(path, writes, option=option, force=force, resume=resume)
    except OutputDirError as exc:
        raise UserError(str(exc)) from None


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
    from dersim.run import RUN_FILES, ResumeError, run_scene

    scene = _load(args.scene, args.set or [])
    if args.resume and args.out and Path(args.out) != Path(args.resume):
        raise UserError(f"--out {args.out!r} and --resume {args.resume!r} name different directories")
    if args.resume and not Path(args.resume).is_dir():
        raise UserError(f"--resume {args.resume!r}: not a directory (give the interrupted run's --out)")
    if args.resume and args.force:
        raise UserError("--force with --resume: a resumed run keeps its directory; give one or the other")
    _budget(scene, "run", quiet=args.quiet)
    out = Path(args.resume or args.out or Path("runs") / scene.name)
    target = _output_dir("--resume" if args.resume else "--out", out, RUN_FILES, force=args.force,
                         resume=bool(args.resume))
    try:
        summary = run_scene(scene, out, progress=not args.quiet, resume=bool(args.resume))
    except ResumeError as exc:
        raise UserError(str(exc)) from None
    finally:
        target.cleanup()
    print(f"{scene.name}: {summary['steps']} steps ({summary['rejected']} rejected), "
          f"{summary['newton_iterations']} Newton iterations, {summary['wall_seconds']:.2f} s; "
          f"final ε = {summary['final_elastic_energy']:.6g}, state {summary['final_state']!r} → {out}")
    if summary["status"] == "stopped":
        print(f"dersim run: stopped: {summary['error']}", file=sys.stderr)
        return 1
    return 0


def _budget(scene, command: str, quiet: bool = False) -> None:
    """Refuse a run that cannot fit this machine; warn (on stderr) about one that is costly."""
    from dersim.budget import BudgetError, check

    try:
        warnings = check(scene)
    except BudgetError as exc:
        raise UserError(str(exc)) from None
    for warning in warnings:
        print(f"dersim {command}: warning: {warning}", file=sys.stderr)


def cmd_statics(args: argparse.Namespace) -> int:
    from logs.jsonio import dumps
    from statics.cli import STATICS_FILES, run_statics
    from statics.params import check_target
    from studies.bridge import BridgeError
    from studies.from_run import statics_from_run

    scene = _load(args.scene, args.set or [])
    try:
        check_target(scene, args.param, args.to, args.scene, args.set or [])
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.from_run is None and args.frame != -1:
        raise UserError(f"--frame {args.frame}: only with --from-run")
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_statics"
    writes = STATICS_FILES + (("bridge.json",) if args.from_run is not None else ())
    if (args.curve is None) != (args.to2 is None):
        raise UserError("--curve and --to2: give both or neither")
    if args.curve is not None:
        from statics.region import REGION_FILES, check_curve

        if args.from_run is not None:
            raise UserError(f"--curve {args.curve!r}: not with --from-run (fold curves start from the "
                            f"scene's static states)")
        try:
            check_curve(scene, args.param, args.curve, args.to2)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        writes += REGION_FILES
    judge = None
    if args.discrete_index is not None:
        from studies.discrete_stability import discrete_judge

        if args.from_run is not None:
            raise UserError(f"--discrete-index {args.discrete_index}: not with --from-run")
        if not scene.rod.closed:
            raise UserError(f"--discrete-index {args.discrete_index}: the discrete judge is for closed "
                            f"annuli; scene {scene.name!r} is open")
        judge = discrete_judge(args.discrete_index, args.discrete_every)
    elif args.discrete_every != 1 or args.fail_on_disagreement:
        raise UserError("--discrete-every and --fail-on-disagreement: only with --discrete-index")
    target = _output_dir("--out", out, writes, force=args.force)
    from studies.progress import StaticsProgress

    bar = StaticsProgress(enabled=not args.quiet)
    try:
        if args.from_run is not None:
            try:
                result = statics_from_run(scene, args.from_run, args.param, args.to, out, frame=args.frame)
            except BridgeError as exc:
                raise UserError(str(exc)) from None
        else:
            result = run_statics(scene, args.param, args.to, out, curve=args.curve, to2=args.to2,
                                 progress=bar if not args.quiet else None, source=args.scene,
                                 overrides=args.set or [], judge=judge)
    finally:
        bar.close()
        target.cleanup()
    print(dumps(result))
    failures = [d for d in result.get("disagreements", []) if not d["near_special"]]
    for d in result.get("disagreements", []):
        print(f"dersim statics: disagreement: {d['branch']} point {d['point']} at {result['param']} = "
              f"{d['value']:.9g}: continuum index {d['continuum_index']}, discrete index {d['discrete_index']}"
              + (" (near a special point, where the two discretizations place it differently)"
                 if d["near_special"] else ""), file=sys.stderr)
    if result.get("unconverged"):
        print(f"dersim statics: the discrete Newton did not converge at {len(result['unconverged'])} "
              f"point(s) (discrete_index 'unconverged')", file=sys.stderr)
    return 1 if failures and args.fail_on_disagreement else 0


def cmd_check(args: argparse.Namespace) -> int:
    from studies.consistency import check_scene
    from studies.dynamic_stability import check_judge

    scene = _load(args.scene, args.set or [])
    out = Path(args.out) if args.out else Path("runs") / f"{scene.name}_check"
    target = _output_dir("--out", out, CHECK_FILES, force=args.force)
    from studies.progress import StepProgress

    bar = StepProgress(None, f"check {scene.name}", unit="step", enabled=not args.quiet)
    try:
        report = check_scene(scene, out, rates=args.rates, mesh_study=args.mesh_study,
                             step_check=args.step_study, step_integrator=args.step_integrator,
                             progress=None if args.quiet else bar.step,
                             judge=check_judge if args.judge_dynamics else None)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    finally:
        bar.close()
        target.cleanup()
    for leg in report["legs"]:
        if "error" in leg:
            print(f"{scene.name} leg {leg['leg']}: not checked: {leg['error']}")
            continue
        loss = leg["static_first_instability"]
        dyn = leg["judgement"]["dynamics"]["symmetric"]
        disc = leg["judgement"]["discretisation"]
        fit = leg["delay_law_judged"]["symmetric"]
        onset = "none" if "kappa0" not in fit else f"{fit['kappa0']:.6g} (p = {fit['p']:.2f} ± {fit['p_error']:.2f})"
        against = ("" if "matched" not in dyn else f", {100 * dyn['relative_difference']:.3g} % from the discrete "
                   f"{dyn['matched']['kind']} at {dyn['matched']['kappa20a']:.6g}")
        mesh = ("" if "relative_difference_at_mesh" not in disc else
                f"; that point {100 * disc['relative_difference_at_mesh']:.3g} % from the continuum "
                f"{disc['continuum']['type']} at {disc['continuum']['kappa20a']:.6g}")
        study = disc.get("mesh_study", {})
        if "relative_difference" in study:
            mesh += f" ({100 * study['relative_difference']:.3g} % extrapolated over {study['vertices']} vertices)"
        print(f"{scene.name} leg {leg['leg']}: {leg['start']['label_statics']} → "
              f"{leg['released']['label_statics']}; static first instability ({loss['type']}) at κ20a = "
              f"{loss['kappa20a']:.6g}; dynamic onset extrapolated to rate 0: {onset}{against}{mesh}; "
              f"{'passed' if leg['passed'] else 'FAILED ' + str([k for k, v in leg['checks'].items() if not v])}")
        for name in ("landing", "released"):
            j = leg[name].get("judges")
            if j:
                print(f"{scene.name} leg {leg['leg']} {name} state: continuum index {j['continuum_index']}, discrete "
                      f"{j['discrete_index']}{'' if j['discrete_converged'] else ' (Newton not converged)'}, "
                      f"{j['dynamic_index']} of {len(j['dynamics'])} pushed runs left → "
                      f"{'stable' if j['stable'] else 'UNSTABLE'} ({j['decided_by']})")
    print(f"{scene.name}: {'passed' if report['passed'] else 'FAILED'} ({out})")
    return 0 if report["passed"] else 1


CHECK_FILES = ("consistency.json", "consistency.png", "step_study.png")
"""The files ``dersim check`` writes into its output directory."""


def cmd_replay(args: argparse.Namespace) -> int:
    from logs.mcap_reader import KILLED_NOTE, LogError, check_mcap
    from logs.replay import replay

    path = Path(args.file)
    try:
        check_mcap(path)
    except LogError as exc:
        raise UserError(str(exc)) from None
    rrd = Path(args.rrd) if args.rrd else path.with_suffix(".replay.rrd")
    if rrd.exists() and not rrd.is_file():
        raise UserError(f"--rrd {str(rrd)!r}: exists and is not a file")
    if not rrd.parent.is_dir():
        raise UserError(f"--rrd {str(rrd)!r}: the directory {str(rrd.parent)!r} does not exist")
    try:
        info = replay(path, rrd_out=rrd, spawn=args.spawn)
    except LogError as exc:
        raise UserError(str(exc)) from None
    if info["truncated"]:
        print(f"dersim replay: note: {str(path)!r}: {KILLED_NOTE}", file=sys.stderr)
    print(f"wrote {rrd} ({info['frames']} frames, {info['events']} events)")
    return 0


BENCHMARKS = {"accuracy": "accuracy.py", "step_cost": "step_cost.py", "peers": "peers.py",
              "statics_cost": "statics_cost.py", "pareto": "pareto.py", "batch_throughput": "batch_throughput.py"}


QUICK_RESULTS = Path("runs") / "bench_quick"
"""Where ``dersim bench --quick`` writes by default: never over the committed benchmarks/results."""


def bench_results(quick: bool, out: str | None, committed: Path) -> Path:
    """The directory a benchmark writes into: ``out``, else the committed results (a full run) or
    ``QUICK_RESULTS`` (a quick one); a quick run aimed at the committed results is refused."""
    target = Path(out) if out else QUICK_RESULTS if quick else committed
    if quick and target.resolve() == committed.resolve():
        raise UserError(f"--out {str(target)!r}: a --quick run may not overwrite the committed results "
                        f"in {committed} (give another directory)")
    if target.exists() and not target.is_dir():
        raise UserError(f"--out {str(target)!r}: exists and is not a directory")
    return target


def cmd_bench(args: argparse.Namespace) -> int:
    import os
    import runpy

    root = Path(__file__).resolve().parents[1] / "benchmarks"
    target = bench_results(args.quick, args.out, root / "results")
    names = [args.study] if args.study else sorted(BENCHMARKS)
    for name in names:
        script = root / BENCHMARKS[name]
        if not script.is_file():
            raise UserError(f"bench: {script} not found (the benchmarks ship with a source checkout)")
    target.mkdir(parents=True, exist_ok=True)
    previous = os.environ.get("DERSIM_BENCH_RESULTS")
    os.environ["DERSIM_BENCH_RESULTS"] = str(target.resolve())  # read by every benchmark script
    from studies.progress import StepProgress

    bar = StepProgress(len(names), "bench", unit="study", enabled=not args.quiet)
    try:
        for name in names:
            bar.message(f"dersim bench: {name} → {target}")
            module = runpy.run_path(str(root / BENCHMARKS[name]))
            module["main"](["--quick"] if args.quick else [])
            bar.step()
    finally:
        bar.close()
        if previous is None:
            del os.environ["DERSIM_BENCH_RESULTS"]
        else:
            os.environ["DERSIM_BENCH_RESULTS"] = previous
    print(f"dersim bench: results in {target}", file=sys.stderr)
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
    p.add_argument("--force", action="store_true",
                   help="overwrite the results of an earlier run in --out (else refused)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("statics", help="continue equilibria of a scene in one parameter")
    p.add_argument("scene")
    p.add_argument("--param", required=True,
                   help="continuation parameter: overcurvature (O_c), crease_angle (γ, degrees, the first "
                        "crease's; the others keep their turning ratio), kappa20a (every actuated segment), delta (end shortening, open rods), "
                        "or a real-valued scene key such as rest.crease[0].angle_deg (the file's units)")
    p.add_argument("--to", required=True, type=finite_float,
                   help="target value of the parameter, in its units (crease_angle in degrees)")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE", help="override a scene key")
    p.add_argument("--out", help="output directory (default runs/<scene name>_statics)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the results of an earlier continuation in --out (else refused)")
    p.add_argument("--from-run", metavar="DIR_OR_MCAP",
                   help="start from a recorded dynamic state (a run directory or its trajectory.mcap)")
    p.add_argument("--frame", type=frame_index, default=-1,
                   help="frame of --from-run, negative counts from the end (default -1: the last)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--curve", help="second parameter (as --param): follow every fold and simple branch point found in --param as "
                                   "it goes to --to2; writes fold_curves.csv and region.png")
    p.add_argument("--to2", type=finite_float,
                   help="target value of --curve, in its units (crease_angle in degrees)")
    p.add_argument("--discrete-index", type=vertex_count, metavar="VERTICES",
                   help="put the discrete rod's index (negative eigenvalues of its Hessian at the converged "
                        "discrete equilibrium with VERTICES vertices; 1-10 s a point) beside the continuum "
                        "index: a discrete_index column in branches.csv, on both sides of every special "
                        "point, and a disagreements list (each also a line on stderr)")
    p.add_argument("--discrete-every", type=positive_int, default=1, metavar="K",
                   help="with --discrete-index: judge every K-th point (and the last, and both neighbours "
                        "of every special point; default 1)")
    p.add_argument("--fail-on-disagreement", action="store_true",
                   help="with --discrete-index: exit 1 when the two indices differ at a point farther than "
                        "3e-3 (parameter units) from every special point")
    p.set_defaults(func=cmd_statics)

    p = sub.add_parser("check", help="static-vs-dynamic consistency of an actuated scene")
    p.add_argument("scene")
    p.add_argument("--set", action="append", metavar="TABLE.KEY=VALUE", help="override a scene key")
    p.add_argument("--out", help="output directory (default runs/<scene name>_check)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the results of an earlier check in --out (else refused)")
    p.add_argument("--rates", type=rate_list, default=None,
                   help="κ20a ramp rates (per unit time), two or more, comma separated (default: the "
                        "scene's check.rates, else 1,0.5,0.25,0.125,0.0625); a ramp that overshoots the static "
                        "loss of stability by more than 10 %% is replaced by one at half the slowest rate")
    p.add_argument("--mesh-study", type=vertex_list, metavar="N1,N2,N3",
                   help="also judge the discretisation by Richardson extrapolation of the discrete special "
                        "point over these vertex counts (refined by one ratio, e.g. 200,400,800); without it, a "
                        "leg whose discrete point misses the continuum's by more than 0.2 %% at the scene's mesh N "
                        "is judged over N, 2N, 4N")
    p.add_argument("--step-study", action="store_true",
                   help="also rerun the symmetric fitted rates at fixed steps h, h/2, h/4 (h the scene's dt) and "
                        "judge the onsets' step error (Richardson at the integrator's order, <= 1e-4 relative); "
                        "the step-converged onsets are what the symmetric delay law is then fitted to; about "
                        "doubles the check's cost")
    p.add_argument("--step-integrator", choices=("generalized_alpha", "implicit_euler", "implicit_midpoint"),
                   default="generalized_alpha",
                   help="the integrator of the --step-study ramps (default generalized_alpha: second order, "
                        "in its asymptotic range from h = 0.01; implicit Euler's onsets are not)")
    p.add_argument("--judge-dynamics", action="store_true",
                   help="judge the landing and the released state of every leg three ways (conjugate-point "
                        "index, discrete Hessian index, damped runs pushed along the softest modes of every "
                        "symmetry class; docs/atlas.md) and require both stable")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("bench", help="accuracy-vs-time and speed studies (writes benchmarks/results)")
    p.add_argument("study", nargs="?", choices=sorted(BENCHMARKS), help="one study (default: all)")
    p.add_argument("--quick", action="store_true",
                   help=f"fewer sizes and repeats; writes to {QUICK_RESULTS} unless --out (never over the "
                        f"committed benchmarks/results)")
    p.add_argument("--out", help="results directory (default benchmarks/results; with --quick "
                                 f"{QUICK_RESULTS})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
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
    args = build_parser().parse_args(argv)  # before the engine is imported: --help and usage errors are instant
    from dersim.device import init_warp

    init_warp()
    import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)
    from dersim.simulation import SimulationError

    try:
        return int(args.func(args))
    except (UserError, InitialStateError, SimulationError) as exc:
        print(f"dersim {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"dersim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
