"""The discretisation part (b) of ``dersim check`` for one leg, over meshes of one's choosing.

``dersim check`` judges a leg's discrete special point against the continuum's at its own mesh and, where
that misses by more than the tolerance, over N, 2N, 4N. This runs that mesh study alone, for any leg and
any meshes (e.g. the three-crease loop's C3 meshes 201, 402, 804, where only h changes between them):

* **the leg's start** as the check reaches it, cheaply: the scene's initial state settled 10 time units
  at κ20a = 0, taken through each earlier leg by a rate-1 ramp to its extreme, held 8 and released with
  the check's structural imperfection (``imperfect_scene``), settled 10 (the check takes the slowest
  symmetric ramp's landing instead: the same state by name);
* **the statics** of the check (``static_path``: bridged, continued to the first loss of stability, the
  probe ramps past the losses the dynamics pass quietly);
* **the mesh study** of the check (``_mesh_study``: the leg's last static branch sampled on each mesh at
  0.8 × its loss, continued discretely with the start's rotation imposed where it has one) for the
  discrete ``kind``, judged by ``match_discretisation`` at the tolerance of the check.

``python -m studies.mesh_study SCENE --leg K --vertices N1,N2,N3 [--kind fold|crossing] [--set KEY=VALUE]
--out FILE.json``; κ20a in radians.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from dersim.simulation import Simulation
from logs.jsonio import write_json
from scenarios.arguments import vertex_list
from scenarios.loader import load_scene
from scenarios.spec import Scene, ScheduleSpec
from studies.consistency import (Tolerances, _mesh_study, _quiet, _state, bridge_sim, imperfect_scene,
                                 ramp_scene_of, schedule_legs, settle, static_path)
from studies.consistency_judge import match_discretisation

DEPLOY_HOLD = 8.0
"""Time units an earlier leg's extreme is held before the release (the check's hold)."""


def leg_start(scene: Scene, leg: int, imperfection: float = 1e-3, say=None) -> Simulation:
    """The discrete state leg ``leg`` starts from: the settled initial state taken through the earlier
    legs (rate 1 to each extreme, held, released with the imperfection, settled)."""
    say = say or (lambda msg: None)
    sim = settle(scene, 10.0)
    scene = ramp_scene_of(scene)
    for earlier in schedule_legs(scene)[:leg]:
        say(f"leg {earlier.index}: rate-1 ramp to κ20a = {earlier.extreme:g}, held, released")
        t_ramp = abs(earlier.extreme)
        ramp = Simulation(_quiet(scene, ScheduleSpec(times=(0.0, t_ramp, t_ramp + DEPLOY_HOLD),
                                                      values=(0.0, earlier.extreme, earlier.extreme)),
                                 t_ramp + DEPLOY_HOLD, own_initial=False))
        q, u = _state(sim)
        ramp.reset_state(q, None, u)
        ramp.run()
        sim = settle(imperfect_scene(scene, imperfection), 10.0, _state(ramp), release_from=earlier.extreme)
    return sim


def leg_mesh_study(scene: Scene, leg: int, meshes: tuple[int, ...], kind: str, say=None) -> dict:
    """The check's statics and mesh study of ``leg`` over ``meshes`` for the discrete ``kind``, judged."""
    say = say or (lambda msg: None)
    t0 = time.perf_counter()
    legs = schedule_legs(scene)
    if not 0 <= leg < len(legs):
        raise ValueError(f"--leg {leg}: the scene {scene.name!r} has legs 0 to {len(legs) - 1}")
    sim = leg_start(scene, leg, say=say)
    rs, res, start = bridge_sim(scene, sim)
    if not res.converged:
        raise ValueError(f"leg {leg}: the start state did not converge to a continuum equilibrium")
    path = static_path(ramp_scene_of(scene), legs[leg], sim, rs, res, start, 1.0, 0.9, say,
                       probe_scene=ramp_scene_of(imperfect_scene(scene, 1e-3)))
    say(f"leg {leg}: continuum " + ", ".join(f"{sp['type']} {sp['value']:.7g}" for sp in path.first.specials))
    study = _mesh_study(scene, path, meshes, kind, path.kappa_loss, say, leg)
    finest = next((pt for pt in reversed(study["points"]) if pt.get("points")), None)
    matched = None
    if finest is not None:
        same = [p for p in finest["points"] if p["kind"] == kind]
        matched = None if not same else {"kind": kind, "kappa20a": same[0]["kappa20a"], "vertices": finest["vertices"]}
    judged = match_discretisation(matched, path.first.specials, Tolerances().onset, study)
    return {"scene": scene.name, "leg": leg, "start": start, "static_special_points": path.first.specials,
            "passed_quietly": [br.specials for br in path.branches[:-1]], "discretisation": judged,
            "wall_seconds": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.mesh_study", description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--leg", type=int, default=0, help="which leg of the scene's schedule (from 0)")
    ap.add_argument("--vertices", type=vertex_list, required=True, help="the meshes, refined by one ratio")
    ap.add_argument("--kind", choices=("fold", "crossing"), default="fold", help="the discrete point studied")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    say = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    try:
        out = leg_mesh_study(load_scene(args.scene, args.set), args.leg, args.vertices, args.kind, say)
    except ValueError as exc:
        print(f"python -m studies.mesh_study: {exc}", file=sys.stderr)
        return 2
    write_json(Path(args.out), out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
