"""The discrete rod's own loss of stability along a branch, and its convergence with the mesh.

A slow ramp of the dynamic engine can only leave where the *discrete* equilibrium loses stability, and
that point moves with the mesh. To compare a dynamic onset with a static special point, this locates
the discrete loss quasi-statically at any number of vertices, by a discrete continuation in κ20a:

* **start**: the discrete state the dynamics are in, at rest (for a leg of ``dersim check``: its settled
  start, ramped past every loss of stability the dynamics pass without leaving, exactly as the check's
  probe ramps do, at the same number of vertices);
* **continuation**: the rod with its six rigid modes pinned and the elastic terms only, κ20a stepped
  by ``step`` (radians) towards ``to``, Newton on ∇ε = 0 over the free DoFs from the previous
  equilibrium (frames committed after every Newton step);
* **stability**: λ_min, the lowest eigenvalue of the free-DoF Hessian (shift-invert at 0), positive on
  a stable equilibrium; the loss is a fold (the equilibrium ceases to exist: bisected on whether
  Newton from the last equilibrium finds one) or a sign change of λ_min on a continuing branch
  (Illinois method, Newton from the nearer bracket end), to a bracket of relative width ``rtol``.

:func:`mesh_order` (in ``studies.discrete_continuation``, with the continuation itself) gives the observed
order p of three losses at meshes refined by 2 each time and the Richardson extrapolation, to set against
the continuum special point.

``dersim check`` continues the same way at its own mesh past a crossing to the fold
(``locate_discrete_specials``) and, with ``--mesh-study``, over meshes from the continuum start.

``python -m studies.discrete_loss SCENE --vertices 200,400,800 --out FILE.json`` runs it on the first
leg of ``dersim check`` (the continuum path from the scene as it is, the discrete one at each mesh).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

from numpy.typing import NDArray

from scenarios.spec import Scene
from studies.consistency import (PROBE_REACH, bridge_sim, probe_past, ramp_scene_of, schedule_legs, settle,
                                 static_path)
from studies.discrete_continuation import DiscreteBranch, locate_discrete_loss, mesh_order


def passed_losses(scene: Scene, say) -> tuple[list[float], dict]:
    """For the first leg of ``dersim check`` on ``scene``: the continuum losses of stability its probe
    ramps pass without leaving (κ20a, in order) and the loss the onsets are compared with."""
    leg = schedule_legs(scene)[0]
    sim = settle(scene, 10.0)
    rs, res, start = bridge_sim(scene, sim)
    if not res.converged:
        raise ValueError("the start state did not converge to a continuum equilibrium")
    path = static_path(ramp_scene_of(scene), leg, sim, rs, res, start, 1.0, 0.9, say)
    passed = [float(next(sp for sp in br.specials if sp["stable_before"] and not sp["stable_after"])["value"])
              for br in path.branches[:-1]]
    return passed, path.loss


def discrete_start(scene: Scene, passed: list[float], say) -> tuple[float, NDArray, NDArray]:
    """(κ20a, q, d1): the scene's initial state settled at κ20a = 0, taken past each of ``passed`` by
    the check's probe ramp (rate 1, to ``PROBE_REACH`` × it, held); ValueError when the dynamics leave there."""
    sim = settle(scene, 10.0)
    kappa, state = 0.0, (sim.q.copy(), sim.system.frames.reference.u.numpy().copy())
    for k in passed:
        held = probe_past(ramp_scene_of(scene), 1.0, k, 0.9, state, say)
        if held is None:
            raise ValueError(f"at {scene.rod.vertices} vertices the dynamics leave their branch near the "
                             f"continuum's κ20a = {k:.6g}: not the path of the check at its own mesh")
        kappa, state = PROBE_REACH * k, (held.q.copy(), held.system.frames.reference.u.numpy().copy())
    return kappa, state[0], state[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.discrete_loss", description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--vertices", default="200,400,800")
    ap.add_argument("--step", type=float, default=0.02, help="κ20a step of the discrete continuation")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override at every mesh ('{n}' in VALUE becomes the vertex count), e.g. an "
                         "initial.path per mesh")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from scenarios.loader import load_scene

    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    # the continuum path takes every override that is not per mesh
    scene = load_scene(args.scene, [o for o in args.set if "{n}" not in o])
    passed, loss = passed_losses(scene, say)
    k_c = float(loss["value"])
    say(f"continuum: passes {passed}; first loss of stability: {loss['type']} at κ20a = {k_c:.7g}")
    losses = []
    for n in (int(v) for v in args.vertices.split(",")):
        t_n = time.perf_counter()
        scene_n = load_scene(args.scene, [f"rod.vertices={n}"] + [o.replace("{n}", str(n)) for o in args.set])
        kappa0, q, d1 = discrete_start(scene_n, passed, say)
        dl = locate_discrete_loss(DiscreteBranch(scene_n, q, d1), kappa0, 1.6 * k_c, args.step, say=say)
        dl.wall_seconds = time.perf_counter() - t_n
        say(f"{n} vertices: discrete loss at κ20a = {dl.kappa20a:.7g} ({dl.wall_seconds:.0f} s)")
        losses.append(dl)
    out = {"scene": scene.name, "leg": 0, "continuum": {"type": loss["type"], "kappa20a": k_c},
           "passed_quietly": passed, "discrete": [dataclasses.asdict(dl) for dl in losses],
           "relative_to_continuum": [(dl.kappa20a - k_c) / abs(k_c) for dl in losses],
           "wall_seconds": time.perf_counter() - t0}
    if len(losses) >= 3:
        out["mesh_order"] = mesh_order([dl.kappa20a for dl in losses])
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    say(json.dumps({k: v for k, v in out.items() if k != "discrete"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
