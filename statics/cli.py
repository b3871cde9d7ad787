"""``dersim statics SCENE --param P --to X [--out DIR]``: continue a scene's equilibria in one parameter.

With ``--curve Q --to2 Y`` the folds and simple branch points found are then followed in two parameters
(``statics.region``).

``run_statics`` obtains the scene's static states (folded and inverted for a creased annulus, the cones
or the circle for an uncreased one) by the paper's route (through the cache), continues each in the
parameter from the scene's value to ``to`` (folds are passed; the run stops where the branch leaves the
interval), switches at every simple branch point found onto the bifurcating branch (both directions,
same interval) and at every double point of a D_n-symmetric annulus onto one branch per symmetry class
of its modes, and writes

    branches.csv          one row per computed point: branch, state, param, value, energy, mu, stable,
                          index (number of conjugate points), and the other parameters;
    special_points.json   every fold and branch point: branch, type, param, value, energy, stability and
                          index on each side, whether it was located precisely, multiplicity (and at a
                          double point the symmetry classes of its modes, ``statics.symmetry``);
    diagram.png           ε against the parameter, stable black, unstable grey, branch points black
                          dots, folds grey dots (the paper's Figure 4).

Parameters: "overcurvature", "crease_angle" (degrees on the command line, the first crease's; the others keep their turning ratio), "kappa20a"
(every actuated segment); for an open rod (the SI's clamped–clamped elastica) "delta" (end shortening);
or any real-valued key of the scene file that enters the continuum problem, in the file's units
(``rest.crease[0].angle_deg``, ``section.width_to_thickness``, ``rest.C``, ``actuation[0].C``; see
``statics.scene_key``), with the names above and ``rest.overcurvature``, ``rest.angle_deg`` as aliases.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from logs.jsonio import dumps, write_json
from logs.output_dir import OutputDirError, prepare
from scenarios.arguments import finite_float
from scenarios.errors import SceneError
from scenarios.loader import load_scene
from scenarios.spec import Scene
from statics.cache import static_solution
from statics.collocation import Collocation
from statics.continuation import Branch, Continuer, Settings, stderr_progress, switched_branch_name
from statics.diagram import draw_diagram, scene_title
from statics.elastica import Elastica, elastica_spec, euler_load
from statics.judge import Judge, unconverged
from statics.params import canonical_param, check_target, is_scene_key, scene_key_target
from statics.region import REGION_FILES, check_curve, fold_region
from statics.route import MeshSettings, RodStatics
from statics.symmetry import classify

STATICS_FILES = ("branches.csv", "special_points.json", "diagram.png")
"""The files a continuation writes into its output directory."""


def run_statics(scene: Scene, param: str, to: float, out_dir: str | Path, switch: bool = True,
                mesh: MeshSettings = MeshSettings(), settings: Settings | None = None,
                progress=stderr_progress, cache=None, starts: list | None = None,
                curve: str | None = None, to2: float | None = None, source: str | None = None,
                overrides: list[str] | tuple[str, ...] = (), judge: Judge | None = None) -> dict:
    """Continue ``scene``'s equilibria in ``param`` to ``to``; write the three files; return a summary
    {"param", "to", "max_abs_mu", "branches": [{name, state, points, stop, wall_s}],
    "special_points": [...], "files": {...}}. The starting states are the scene's static states (the
    paper's route, cached) unless ``starts`` gives them as [(name, RodStatics, X, p)] (for instance a
    dynamic state converged by the bridge). With ``curve`` (and its target ``to2``) every fold and simple
    branch point found is then followed in that second parameter (``statics.region``: fold_curves.csv,
    region.png; the summary gains "fold_curves"). A scene key as ``param`` needs ``source`` (the
    scene's file or library
    name) and the ``overrides`` it was loaded with, and is continued in the file's units. With ``judge``
    (a ``Judge``: a second stability judge, the discrete Hessian of ``studies.discrete_stability``) its
    index is put beside the continuum index (``discrete_index`` in branches.csv and on both sides of
    every special point) and the summary gains "disagreements" (``Judge.disagreements``) and
    "unconverged" (the points where it could not decide)."""
    param = canonical_param(param)
    key = scene_key_target(param, to, source, overrides) if is_scene_key(param) else None
    if key is not None and curve is not None:
        raise ValueError(f"--curve {curve!r}: fold curves are followed from overcurvature, crease_angle "
                         f"or kappa20a, not from the scene key {param!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not scene.rod.closed:
        branches = _elastica_branches(scene, param, to, progress)
        display = 1.0
    else:
        if starts is None:
            starts = _static_starts(scene, mesh, cache, progress)
        if key is not None:
            starts = [(name, RodStatics(rs.scene, rs.mesh_settings, rs.settings, rs.progress, key=key),
                       X, np.append(p, key.value)) for name, rs, X, p in starts]
        branches = _rod_branches(starts, param, to, switch, settings, progress, judge)
        display = 180.0 / math.pi if param == "crease_angle" else 1.0
    specials = special_points(branches, display)
    _write_csv(out / "branches.csv", branches, display)
    write_json(out / "special_points.json", specials)
    draw_diagram(out / "diagram.png", branches, param, display, title=scene_title(scene, param, to))
    region = None
    if curve is not None:
        region = fold_region(branches, starts, param, canonical_param(curve), to2, out, progress)
    mus = [abs(pt.info["mu"]) for b in branches for pt in b.points if "mu" in pt.info]
    max_mu = max(mus) if mus else 0.0
    if progress and max_mu >= 1e-10:
        progress(f"warning: max |mu| = {max_mu:.2e} ≥ 1e-10 (the quaternion closure is not satisfied)")
    summary = {"param": param, "to": to, "max_abs_mu": max_mu,
               "branches": [{"name": b.name, "state": b.name.split(":")[0], "points": len(b.points),
                             "stop": b.stop_reason, "wall_s": getattr(b, "wall_s", None)} for b in branches],
               "special_points": specials,
               "files": {k: str(out / k) for k in STATICS_FILES}}
    if judge is not None:
        summary["disagreements"] = judge.disagreements(branches, display)
        summary["unconverged"] = unconverged(branches, display)
    if region is not None:
        summary["fold_curves"] = region
        summary["files"].update({k: str(out / k) for k in ("fold_curves.csv", "region.png")})
    return summary


def _static_starts(scene, mesh, cache, progress) -> list:
    """[(name, RodStatics, X, p)] of the scene's static states that the route reaches."""
    names = ("folded", "inverted") if scene.rest.creases else ("cone_plus", "cone_minus", "circle")
    starts = []
    for name in names:
        try:
            starts.append((name, *static_solution(scene, name, mesh, cache, progress)))
        except (ValueError, RuntimeError) as err:
            if progress:
                progress(f"{name}: not available ({err})")
    return starts


def _rod_branches(starts, param, to, switch, settings, progress, judge=None) -> list[Branch]:
    if param == "crease_angle":
        to = math.radians(to)
    branches = []
    for name, rs, X, p in starts:
        if settings is not None:
            rs.settings = settings
        k = rs.rod.param_names.index(param)
        lo, hi = sorted((p[k], to))
        bounds = (lo - 1e-9, hi + 1e-9)
        t0 = time.perf_counter()
        cont = rs.continuer(param, p)
        start = cont.start_point(X, p[k], np.sign(to - p[k]) or 1.0)
        br = cont.run(start, name, param, lam_bounds=bounds, to=to)
        br.wall_s = time.perf_counter() - t0
        if progress:
            progress(f"{name}: {len(br.points)} points in {br.wall_s:.1f} s, "
                     f"{[(s.kind, round(s.point.lam, 6)) for s in br.specials]}")
        switched = _switch_all(cont, br, bounds, progress) if switch else []
        if judge is not None:
            for b in [br] + switched:
                judge.judge_branch(rs, cont, b, progress)
        branches += [br] + switched
    return branches


def _switch_all(cont: Continuer, br: Branch, bounds, progress, max_steps: int = 150) -> list[Branch]:
    new = []
    for i, sp_ in enumerate(s for s in br.specials if s.kind == "branch"):
        if not sp_.point.info.get("located", True):
            continue
        starts = [(sgn, 0, None) for sgn in (1.0, -1.0)]
        if sp_.point.info.get("multiplicity", 1) > 1:
            try:
                ks = classify(cont, sp_.point)
            except ValueError as err:
                if progress:
                    progress(f"{br.name}: branch point of multiplicity {sp_.point.info['multiplicity']} at "
                             f"{sp_.point.lam:.9g} not switched ({err})")
                continue
            sym = ks.summary()
            sp_.point.info["symmetry"] = sym
            starts = [(sgn, line, (ks.classes[line].direction, sym["classes"][cls]))
                      for line, sgn, cls in ks.starts()]
        for sgn, line, by_class in starts:
            name = switched_branch_name(br.name, i, sgn, line)
            t0 = time.perf_counter()
            try:
                start = (cont.branch_start(sp_.point, sgn) if by_class is None else
                         cont.branch_start(sp_.point, sgn, direction=by_class[0]))
                b2 = cont.run(start, name, br.param, lam_bounds=bounds, max_steps=max_steps)
            except RuntimeError as err:
                if progress:
                    progress(f"switch at {sp_.point.lam}: {err}")
                continue
            b2.wall_s = time.perf_counter() - t0
            if by_class is not None:
                by_class[1].setdefault("branches", []).append(name)
            new.append(b2)
    return new


def _elastica_branches(scene: Scene, param: str, to: float, progress) -> list[Branch]:
    """The straight branch to its first branch point in load control, then the buckled branch in δ to
    ``to``, for the elastica of the scene's ``[bending]`` (``statics.elastica.elastica_spec``)."""
    if param != "delta":
        raise ValueError(f"--param {param!r}: an open rod (the clamped–clamped elastica) continues in delta")
    spec = elastica_spec(scene)
    t0 = time.perf_counter()
    P, (cont, bp, col, _) = euler_load(spec, progress=progress)
    straight = Branch("straight", "P", [bp])
    straight.specials = []
    straight.wall_s = time.perf_counter() - t0
    buck = cont.run(cont.branch_start(bp, 1.0), "buckled:P", "P", ds=0.5, max_steps=4, locate=False)
    prob = Elastica(spec, "displacement")
    cd = Collocation(prob, col.mesh)
    q = buck.points[-1]
    d0 = 1.0 - col.split(q.X)[0][-1, 4]
    c2 = Continuer(cd, np.array([0.0, d0, spec.wc_ratio]), 1, np.ones(6), Settings(ds=0.01, dlam_max=0.02),
                   analyse=lambda c, X, lam: {"energy": _elastica_energy(cd, prob, X, c.params(lam)),
                                              "P": Elastica.load(cd.split(X)[0][0])},
                   progress=progress)
    t1 = time.perf_counter()
    b2 = c2.run(c2.start_point(q.X, d0, 1.0), "buckled", "delta", to=to)
    b2.wall_s = time.perf_counter() - t1
    return [b2]


def _elastica_energy(col, prob, X, p) -> float:
    _, Y, _ = col.split(X)
    Yf = Y.reshape(-1, prob.n)
    B, _ = prob.stiffness(p, col.aux)
    f, _, _ = prob.law(Yf[:, 2])
    return col.quadrature((0.5 * B * f * Yf[:, 2]).reshape(col.N, col.m))


def special_points(branches: list[Branch], display: float = 1.0) -> list[dict]:
    out = []
    for br in branches:
        for sp_ in br.specials:
            before = br.points[sp_.index - 1].info if sp_.index >= 1 else {}
            after = br.points[sp_.index].info if sp_.index < len(br.points) else {}
            row = {"branch": br.name, "type": sp_.kind, "param": br.param,
                   "value": sp_.point.lam * display, "energy": sp_.point.info.get("energy"),
                   "stable_before": before.get("stable"), "stable_after": after.get("stable"),
                   "index_before": before.get("index"), "index_after": after.get("index"),
                   "mu": sp_.point.info.get("mu"), "located": sp_.point.info.get("located", True),
                   "multiplicity": int(sp_.multiplicity)}
            if "symmetry" in sp_.point.info:
                row["symmetry"] = sp_.point.info["symmetry"]
            if "discrete_index" in before or "discrete_index" in after:
                row["discrete_index_before"] = before.get("discrete_index")
                row["discrete_index_after"] = after.get("discrete_index")
            out.append(row)
    return out


def _write_csv(path: Path, branches: list[Branch], display: float) -> None:
    keys = ["energy", "mu", "stable", "index", "logdetP_end", "kappa2_mean", "P"]
    if any("discrete_index" in pt.info for br in branches for pt in br.points):
        keys.append("discrete_index")
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["branch", "state", "point", "param", "value"] + keys)
        for br in branches:
            for i, pt in enumerate(br.points):
                w.writerow([br.name, br.name.split(":")[0], i, br.param, repr(float(pt.lam * display))]
                           + [_cell(pt.info.get(k, "")) for k in keys])


def _cell(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v


def build_parser() -> argparse.ArgumentParser:
    """The arguments of ``python -m statics.cli`` (those of ``dersim statics`` plus mesh and switching)."""

    ap = argparse.ArgumentParser(prog="python -m statics.cli", description=__doc__.splitlines()[0])
    ap.add_argument("scene", help="library name or path to a scene file")
    ap.add_argument("--param", required=True,
                    help="overcurvature, crease_angle (degrees), kappa20a, delta (open rods), or a scene "
                    "key such as rest.crease[0].angle_deg (in the file's units)")
    ap.add_argument("--to", type=finite_float, required=True,
                    help="target value of the parameter, in its units (crease_angle in degrees)")
    ap.add_argument("--out", default="out/statics", help="output directory (default out/statics)")
    ap.add_argument("--force", action="store_true", help="overwrite an earlier continuation's files in --out")
    ap.add_argument("--set", action="append", default=[], dest="overrides", metavar="TABLE.KEY=VALUE",
                    help="override a scene key")
    ap.add_argument("--refine", type=int, choices=range(0, 7), default=0, metavar="{0..6}",
                    help="mesh halvings on top of the default mesh (default 0)")
    ap.add_argument("--no-switch", action="store_true", help="do not switch branches at branch points")
    ap.add_argument("--curve", help="second parameter: follow every fold and simple branch point found in "
                    "--param as it goes to --to2")
    ap.add_argument("--to2", type=finite_float, help="target value of --curve, in its units (degrees for "
                    "crease_angle)")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Continue a scene's equilibria; a mistake in the input is one line on stderr and exit status 2."""

    args = build_parser().parse_args(argv)
    try:
        scene = load_scene(args.scene, args.overrides)
        check_target(scene, args.param, args.to, args.scene, args.overrides)
        files = STATICS_FILES
        if (args.curve is None) != (args.to2 is None):
            raise ValueError("--curve and --to2: give both or neither")
        if args.curve is not None:
            check_curve(scene, args.param, args.curve, args.to2)
            files = STATICS_FILES + REGION_FILES
        target = prepare(args.out, files, force=args.force)
    except (SceneError, OutputDirError, ValueError) as exc:
        print(f"statics: {exc}", file=sys.stderr)
        return 2
    try:
        summary = run_statics(scene, args.param, args.to, args.out, switch=not args.no_switch,
                              mesh=MeshSettings(refine=args.refine), curve=args.curve, to2=args.to2,
                              source=args.scene, overrides=args.overrides)
    finally:
        target.cleanup()
    print(dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
