"""``dersim check``: static-vs-dynamic consistency of an actuated scene (DESIGN.md §7, §8).

1. Statics. From the scene's initial static state, continue in κ20a (every actuated segment) in the
   direction of the scene's schedule to the first loss of stability — a fold or a symmetry-breaking
   branch point, whichever comes first (DESIGN §8) — and continue every other static state of the scene
   to ``kappa_max``: the stable states there are where a snap may land.
2. Dynamics. Ramp κ20a at several decreasing rates from the same initial state (with a tiny seeded
   imperfection, so that a symmetry-breaking instability is seen as in any real strip) and record the
   first snap's onset; extrapolate the onset to zero rate (κ_0 + c r^{2/3}).
3. Compare. (a) each run's onset, (b) κ_0 against the static first loss of stability, (c) the settled
   state at ``kappa_max`` against the nearest stable static state there: ε and the shape distance after
   removing rigid motion (RMS over the centreline, relative to l), and the snap's direction.

Writes ``consistency.json`` and ``consistency.png`` (dynamic ε(κ20a) over the static branches).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dersim.ramps import RampResult, extrapolate_onset, run_ramp
from scenarios.spec import Scene


@dataclass(frozen=True)
class Tolerances:
    """Agreement required: onset (relative to the static κ20a), settled ε (relative), shape (RMS/l)."""

    onset: float = 0.02
    energy: float = 0.01
    shape: float = 0.02


@dataclass
class StaticPath:
    """A static branch in κ20a: (κ20a, ε, stable) per point, its special points, and end state X."""

    state: str
    kappa: NDArray[np.float64]
    energy: NDArray[np.float64]
    stable: NDArray[np.bool_]
    specials: list[dict] = field(default_factory=list)
    end_positions: NDArray[np.float64] | None = None
    wall_seconds: float = 0.0


def kabsch_distance(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """RMS distance between two point sets (N, 3) after the best rigid motion of y onto x."""
    xc, yc = x - x.mean(axis=0), y - y.mean(axis=0)
    u, _, vt = np.linalg.svd(yc.T @ xc)
    d = np.sign(np.linalg.det(u @ vt))
    rot = u @ np.diag([1.0, 1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((yc @ rot - xc) ** 2, axis=1))))


def ramp_direction(scene: Scene) -> float:
    """+1 or −1: the sign of the scene's largest scheduled κ20a."""
    values = [v for seg in scene.actuation for v in seg.kappa20a.values]
    extreme = max(values, key=abs) if values else 0.0
    if extreme == 0.0:
        raise ValueError(f"scene {scene.name!r}: its actuation schedules never leave κ20a = 0")
    return math.copysign(1.0, extreme)


def static_path(scene: Scene, state: str, kappa_max: float, s_out: NDArray[np.float64],
                stop_at_instability: bool) -> StaticPath:
    """Continue the named static state in κ20a from 0 towards ``kappa_max``."""
    from statics.cache import static_solution
    from statics.cli import special_points
    from statics.continuation import Settings

    t0 = time.perf_counter()
    rs, X, p = static_solution(scene, state)
    rs.settings = Settings(ds=0.05, ds_max=0.5, dlam_max=0.2)
    cont = rs.continuer("kappa20a", p)
    k = rs.rod.param_names.index("kappa20a")
    start = cont.start_point(X, p[k], math.copysign(1.0, kappa_max))
    bounds = tuple(sorted((p[k] - 1e-9 * math.copysign(1.0, kappa_max), kappa_max)))
    if stop_at_instability:  # the first two special points: the loss of stability and what follows
        branch = cont.run(start, state, "kappa20a", lam_bounds=bounds, stop_after=2)
    else:
        branch = cont.run(start, state, "kappa20a", lam_bounds=bounds, to=kappa_max)
    pts = branch.points
    path = StaticPath(state=state, kappa=np.array([pt.lam for pt in pts]),
                      energy=np.array([pt.info.get("energy", np.nan) for pt in pts]),
                      stable=np.array([bool(pt.info.get("stable", False)) for pt in pts]),
                      specials=special_points([branch]), wall_seconds=time.perf_counter() - t0)
    if not stop_at_instability and abs(pts[-1].lam - kappa_max) < 1e-9:
        path.end_positions = rs.state_arrays(pts[-1].X, s_out)[1]
    return path


def check_scene(scene: Scene, out_dir: Path, rates: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125),
                kappa_max: float | None = None, hold: float = 8.0, imperfection: float = 1e-4,
                tolerances: Tolerances = Tolerances(), progress=None) -> dict:
    """Run the static and dynamic halves of the check for ``scene``; write the report and plot."""
    from dersim.model import build_model
    from statics.cache import STATE_NAMES

    if scene.initial.shape != "static":
        raise ValueError(f"dersim check needs [initial] shape = \"static\" (scene {scene.name!r} has "
                         f"{scene.initial.shape!r}): the check starts statics and dynamics from the "
                         "same equilibrium")
    say = progress or (lambda msg: None)
    sign = ramp_direction(scene)
    s_out = build_model(scene).s
    start_state = scene.initial.state
    say(f"statics: {start_state} branch in κ20a to its first loss of stability")
    first = static_path(scene, start_state, sign * 50.0, s_out, stop_at_instability=True)
    loss = next((sp for sp in first.specials if sp["stable_before"] and not sp["stable_after"]), None)
    if loss is None:
        raise ValueError(f"the {start_state} branch of {scene.name!r} keeps its stability for |κ20a| "
                         "up to 50: nothing to snap")
    kappa_loss = float(loss["value"])
    kappa_max = kappa_max if kappa_max is not None else 1.25 * kappa_loss
    others = []
    for name in STATE_NAMES:
        if name in (start_state, "circle", "cone_plus", "cone_minus"):
            continue
        say(f"statics: {name} branch in κ20a to {kappa_max:.4g}")
        try:
            others.append(static_path(scene, name, kappa_max, s_out, stop_at_instability=False))
        except (ValueError, RuntimeError) as exc:
            say(f"statics: {name} not available ({exc})")

    perturbed = dataclasses.replace(scene, initial=dataclasses.replace(scene.initial,
                                                                       perturbation=imperfection))
    runs: list[RampResult] = []
    for rate in rates:
        say(f"dynamics: ramp at rate {rate:g}")
        runs.append(run_ramp(perturbed, rate, kappa_max, hold))
    report = compare(scene, first, loss, others, runs, kappa_max, tolerances)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    draw(out_dir / "consistency.png", scene, first, others, runs, report)
    from dersim.cli import write_json_atomic

    write_json_atomic(out_dir / "consistency.json", report)
    return report


def compare(scene: Scene, first: StaticPath, loss: dict, others: list[StaticPath],
            runs: list[RampResult], kappa_max: float, tol: Tolerances) -> dict:
    """The figures of the check and whether each agrees within its tolerance."""
    from dersim.model import build_model

    model = build_model(scene)
    kappa_loss = float(loss["value"])
    onsets = [r.onset_kappa20a for r in runs]
    snapped = [r for r in runs if r.onset_kappa20a is not None]
    fit = extrapolate_onset(np.array([r.rate for r in snapped]),
                            np.array([r.onset_kappa20a for r in snapped])) if len(snapped) >= 2 else None
    folds = [sp for sp in first.specials if sp["type"] == "fold"]  # the saddle-node, if it came next
    settled = []
    for r in runs:
        x = np.array(model.positions(r.q))
        best = None
        for path in others:
            if path.end_positions is None or not path.stable[-1]:
                continue
            dist = kabsch_distance(path.end_positions, x) / scene.rod.length
            if best is None or dist < best["shape_distance"]:
                best = {"state": path.state, "static_energy": float(path.energy[-1]),
                        "shape_distance": dist}
        entry = {"rate": r.rate, "onset_kappa20a": r.onset_kappa20a, "from": r.from_label,
                 "to": r.to_label, "settled_energy": r.settled_elastic, "nearest_static": best,
                 "steps": r.steps, "rejected": r.rejected, "wall_seconds": r.wall_seconds}
        if best is not None:
            entry["energy_error"] = abs(r.settled_elastic - best["static_energy"]) / best["static_energy"]
        settled.append(entry)
    onset_error = None if fit is None else abs(fit[0] - kappa_loss) / abs(kappa_loss)
    checks = {
        "onset_extrapolated": onset_error is not None and onset_error <= tol.onset,
        "settled_energy": bool(settled) and all(e.get("energy_error", math.inf) <= tol.energy
                                                for e in settled),
        "settled_shape": bool(settled) and all(e["nearest_static"] is not None and
                                               e["nearest_static"]["shape_distance"] <= tol.shape
                                               for e in settled),
        "direction": bool(settled) and all(e["nearest_static"] is not None and
                                           e["nearest_static"]["state"] != first.state and
                                           e["to"] == e["nearest_static"]["state"] for e in settled),
    }
    return {
        "scene": scene.name,
        "start_state": first.state,
        "static_first_instability": {"kappa20a": kappa_loss, "type": loss["type"],
                                     "energy": loss["energy"], "located": loss.get("located")},
        "static_first_fold": ({"kappa20a": folds[0]["value"], "energy": folds[0]["energy"]}
                              if folds else None),
        "static_wall_seconds": first.wall_seconds + sum(p.wall_seconds for p in others),
        "kappa_max": kappa_max,
        "static_states_at_kappa_max": [{"state": p.state, "energy": float(p.energy[-1]),
                                        "stable": bool(p.stable[-1]),
                                        "reached": p.end_positions is not None} for p in others],
        "dynamic_onsets": [{"rate": r.rate, "kappa20a": k} for r, k in zip(runs, onsets)],
        "extrapolated_onset": None if fit is None else {"kappa20a": fit[0], "coefficient": fit[1],
                                                        "law": "kappa0 + c * rate^(2/3)",
                                                        "relative_error": onset_error},
        "settled": settled,
        "tolerances": dataclasses.asdict(tol),
        "checks": checks,
        "passed": all(checks.values()),
    }


def draw(path: Path, scene: Scene, first: StaticPath, others: list[StaticPath],
         runs: list[RampResult], report: dict) -> None:
    """Dynamic ε(κ20a) traces over the static branches (stable black, unstable grey)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for p in [first, *others]:
        for stable in (True, False):
            mask = p.stable == stable
            k = np.where(mask, p.kappa, np.nan)
            ax.plot(k, np.where(mask, p.energy, np.nan), "-",
                    color="black" if stable else "0.6", lw=2 if stable else 1.5)
        ax.annotate(p.state, (p.kappa[-1], p.energy[-1]), fontsize=8)
    cmap = plt.get_cmap("viridis")
    for i, r in enumerate(runs):
        ax.plot(r.trace[:, 0], r.trace[:, 1], lw=0.8, color=cmap(i / max(len(runs) - 1, 1)),
                label=f"dynamics, rate {r.rate:g}")
    loss = report["static_first_instability"]
    ax.plot([loss["kappa20a"]], [loss["energy"]], "o", color="black", label=f"static {loss['type']}")
    if report["extrapolated_onset"] is not None:
        ax.axvline(report["extrapolated_onset"]["kappa20a"], color="tab:red", ls="--", lw=1,
                   label="onset extrapolated to rate 0")
    ax.set_xlabel("κ20a (added turning per segment, rad)")
    ax.set_ylabel("elastic energy ε")
    ax.set_title(f"{scene.name}: {'passed' if report['passed'] else 'FAILED'}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
