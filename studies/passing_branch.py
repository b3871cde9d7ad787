"""The branch a leg's discrete rod goes on along past a static special point, seen by the continuum.

Where the discrete equilibrium passes a continuum special point of the branch the check follows (the
three-crease loop's leg 0 at 200 vertices passes the double branch point −2.31845 and stays stable to a
fold at −2.6202), this follows the discrete branch quasi-statically from the check's discrete start to a
κ20a beyond the point, bridges it there to a continuum equilibrium (``studies.bridge``) and continues
that equilibrium both ways to its first special points: the continuum branch the rod is actually on.

* **discrete start**: ``studies.discrete_loss.discrete_start`` (the settled initial state, taken past
  every loss the check's probe ramps pass quietly);
* **discrete branch**: ``DiscreteBranch.solve`` (Newton, rigid modes pinned) in steps of ``step``
  (radians of κ20a) to ``kappa``; λ_min there says whether it is still stable;
* **continuum**: ``bridge_sim`` at ``kappa`` (the equilibrium, its stability index and both engines'
  names) and ``static_branch`` away from 0 (``stop_after`` = 2) and towards 0 (to its first special
  point).

``python -m studies.passing_branch SCENE --to K [--vertices N] --out FILE.json``; κ20a in radians.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from scenarios.loader import load_scene
from scenarios.spec import Scene
from studies.consistency import _holder, bridge_sim, static_branch
from studies.discrete_continuation import DiscreteBranch
from studies.discrete_loss import discrete_start, passed_losses


def passing_branch(scene: Scene, passed: list[float], kappa: float, step: float = 0.02, say=None) -> dict:
    """The discrete branch from the check's start (past ``passed``) followed to ``kappa``, bridged there,
    and the continuum branch through the bridged equilibrium with its first special points either way
    (``special_points`` entries). ValueError when the discrete branch ends before ``kappa``."""
    say = say or (lambda msg: None)
    t0 = time.perf_counter()
    k0, q, u = discrete_start(scene, passed, say)
    branch = DiscreteBranch(scene, q, u)
    state = (branch.q, branch.u)
    direction = np.sign(kappa - k0)
    for k in [*np.arange(k0 + direction * step, kappa, direction * step), kappa]:
        state = branch.solve(float(k), *state)
    lam = branch.lowest_eigenvalue(kappa, state[0])
    say(f"{scene.rod.vertices} vertices: discrete equilibrium at κ20a = {kappa:g}, λ_min = {lam:.4g}")
    rs, res, report = bridge_sim(scene, _holder(scene, kappa, *state))
    out = {"vertices": scene.rod.vertices, "kappa20a": kappa, "discrete_lambda_min": lam,
           "discrete_energy": branch.energy(kappa, state[0]), "bridge": report, "continuum": {}}
    if res.converged:
        for side, to in (("away_from_0", direction * 50.0), ("towards_0", 0.0)):
            br = static_branch(rs, res, to, stop_after=2 if side == "away_from_0" else 1)
            out["continuum"][side] = {"specials": br.specials, "stop_reason": br.stop_reason,
                                      "wall_seconds": br.wall_seconds}
            say(f"continuum {side}: " + ", ".join(f"{sp['type']} {sp['value']:.7g}" for sp in br.specials))
    out["wall_seconds"] = time.perf_counter() - t0
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.passing_branch", description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--to", type=float, required=True, help="κ20a (radians) to follow the discrete branch to")
    ap.add_argument("--vertices", type=int, default=None, help="the discrete mesh (default: the scene's)")
    ap.add_argument("--step", type=float, default=0.02, help="κ20a step of the discrete branch")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    scene = load_scene(args.scene)
    passed, _ = passed_losses(scene, say)
    mesh = scene if args.vertices is None else load_scene(args.scene, [f"rod.vertices={args.vertices}"])
    out = {"scene": scene.name, "passed_quietly": passed, **passing_branch(mesh, passed, args.to, args.step, say)}
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
