"""Looped states with and without self-contact: the O_c = 3 triple loop of the uncreased strip and of
the three-crease strip (γ = 90°), and the buckling twisted ring.

Each scene runs twice, without and with ``contact``, and reports at every step the smallest centreline
distance between edges at least 3 apart along the rod (an independent brute-force check, Ericson's
segment distance over all such pairs), and at the end ε (bend + twist, the paper's energy), the contact
energy, the shape's departure from the contact-free end state (RMS vertex distance after the best rigid
alignment, Kabsch) and its non-planarity. The contact-free end state of each triple loop is also bridged
to the continuum equilibrium of its scene (``statics``: ε, name, bridge distance over l; the statics have
no contact), and both end states are compared with it in shape (``shape_vs_statics_rms``).
  triple loop  — started from the (3, 1) torus curve around the triply covered circle with its layers
                 2t apart (``dersim.loop_start``), damped (α = 2), 3 time units, implicit Euler;
  stacking_cos — median |cos| between an edge's surface normal d1 and the direction to its nearest
                 layer (edges within 2t): 1 face to face, 0 side by side (see docs/contact.md);
  twisted ring — isotropic a = b = 0.3 of Michell's threshold for two turns, w/t = 5, started planar
                 with a 10⁻³ out-of-plane bump, damped (α = 0.5), 6 time units.
Writes benchmarks/results/contact_loops.json and docs/images/contact_loops.png.
Usage: python benchmarks/contact_loops.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np

from dersim.gaps import ring_min_distance
from scenarios.vocabulary import kabsch_distance

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or ROOT / "benchmarks" / "results")
IMAGES = ROOT / "docs" / "images"


def kabsch_rms(x: np.ndarray, y: np.ndarray) -> float:
    """RMS distance between the closed polygons x, y (N, 3) after the best rotation and translation of
    x and the best cyclic relabelling of its vertices (a looped state has no preferred layer)."""
    return min(kabsch_distance(y, np.roll(x, shift, axis=0)) for shift in range(len(x)))


def stacking(x: np.ndarray, d1: np.ndarray, reach: float, min_separation: int = 3) -> float | None:
    """Median |cos| between the surface normal d1 of an edge and the direction to the nearest edge
    midpoint at least ``min_separation`` edges away, over edges whose neighbour is within ``reach``:
    1 when layers lie face to face (stacked along d1, what the capsule models right), 0 when side by
    side across the width (where a ribbon of width w ≫ t would overlap); None when nothing is that close."""
    n = len(x)
    mid = 0.5 * (x + np.roll(x, -1, axis=0))
    diff = mid[None, :, :] - mid[:, None, :]
    dist = np.linalg.norm(diff, axis=2)
    k = np.arange(n)
    sep = np.abs(k[:, None] - k[None, :])
    dist[np.minimum(sep, n - sep) < min_separation] = np.inf
    nearest = np.argmin(dist, axis=1)
    close = dist[k, nearest] < reach
    if not np.any(close):
        return None
    direction = diff[k, nearest] / dist[k, nearest][:, None]
    return float(np.median(np.abs(np.sum(direction[close] * d1[close], axis=1))))


def nonplanarity(x: np.ndarray) -> float:
    return float(np.linalg.svd(x - x.mean(0), compute_uv=False)[-1] / math.sqrt(len(x)))


def loop_scene(creases: int, vertices: int, contact: bool, duration: float):
    from scenarios.build import scene_from_dict

    rest = {"overcurvature": 3.0}
    if creases:
        rest.update(count=creases, angle_deg=90.0)
    effects = ["stretch", "bend", "twist", "damping"] + (["contact"] if contact else [])
    return scene_from_dict({
        "rod": {"closed": True, "vertices": vertices}, "rest": rest, "initial": {"shape": "circle"},
        "effects": {"enabled": effects, "damping_mass": 2.0},
        "time": {"duration": duration, "dt": 0.01, "integrator": "implicit_euler", "dt_max": 0.05},
        "output": {"logs": [], "stride": 1}}, name=f"triple_loop_{creases}")


def ring_scene(vertices: int, contact: bool, duration: float):
    from scenarios.build import scene_from_dict

    a = 0.3 * 2 / math.sqrt(3.0)
    effects = ["stretch", "bend", "twist", "damping"] + (["contact"] if contact else [])
    return scene_from_dict({
        "rod": {"closed": True, "length": 1.0, "vertices": vertices},
        "section": {"a": a, "b": a, "stretch_stiffness": 1e4, "width": 0.1, "width_to_thickness": 5.0},
        "rest": {"overcurvature": 0.0}, "initial": {"twist_turns": 2},
        "effects": {"enabled": effects, "damping_mass": 0.5},
        "time": {"duration": duration, "dt": 1e-3, "integrator": "implicit_euler", "dt_max": 0.02},
        "output": {"logs": [], "stride": 1}}, name="twisted_ring")


def run(scene, start) -> dict:
    """Run the scene from start(sim) (which resets the state); per-step distances and the end state."""
    from dersim.simulation import Simulation

    distances = []
    sim = Simulation(scene, on_frame=lambda s: distances.append(ring_min_distance(s.model.positions(s.q))))
    start(sim)
    t0 = time.perf_counter()
    stats = sim.run()
    wall = time.perf_counter() - t0
    e = sim.energies()
    x = sim.model.positions(sim.q).copy()
    d1, _ = sim.material_frames()
    t = scene.section.thickness
    reach = 2.0 * t
    return {"x": x, "sim": sim, "thickness": scene.section.thickness, "min_distance": min(distances),
            "final_distance": distances[-1], "epsilon": e["bend"] + e["twist"],
            "contact_energy": e.get("contact", 0.0), "kinetic": e["kinetic"], "steps": stats.steps,
            "newton_iterations": stats.newton_iterations, "wall_s": wall,
            "nonplanarity": nonplanarity(x), "stacking_cos": stacking(x, d1, reach)}


def bridged(scene, sim) -> dict:
    """The contact-free end state bridged to the continuum equilibrium of the same scene (the statics
    have no contact): its ε, the bridge's distance (RMS over l) and its centreline at the vertices."""
    from statics.route import RodStatics
    from studies.bridge import continuum_from_discrete, discrete_state

    d1, d2 = sim.material_frames()
    rs = RodStatics(scene)
    res = continuum_from_discrete(rs, discrete_state(sim.model, sim.q, d1, d2, 0.0))
    _, r, _, _ = rs.state_arrays(res.X, sim.model.s)
    return {"converged": res.converged, "epsilon": res.energy_continuum, "label": rs.label(res.X),
            "distance_rms_over_l": res.distance_rms, "x": r}


def torus_start(separation_in_t: float):
    from dersim.loop_start import triple_loop_positions

    def start(sim):
        q = np.zeros(sim.model.n_dof)
        t = sim.scene.section.thickness
        sim.model.positions(q)[:] = triple_loop_positions(sim.model.s, sim.scene.rod.length,
                                                          separation_in_t * t)
        sim.reset_state(q, d1=np.tile([0.0, 0.0, 1.0], (sim.model.n_edges, 1)))
    return start


def bump_start(sim):
    q = sim.q.copy()
    phase = 2.0 * np.pi * sim.model.s
    sim.model.positions(q)[:, 2] += 1e-3 * (np.cos(2 * phase) + np.sin(3 * phase))
    sim.reset_state(q)


def figure(cases: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(cases), figsize=(4.2 * len(cases), 7.5))
    for col, (name, pair) in enumerate(cases.items()):
        for row, key in enumerate(("free", "contact")):
            ax = axes[row, col]
            r = pair[key]
            x = np.vstack([r["x"], r["x"][:1]])
            x = x - x.mean(0)
            u = np.linalg.svd(x, full_matrices=False)[2]
            p = x @ u.T  # in-plane axes first, the normal last
            ax.scatter(p[:-1, 0], p[:-1, 1], c=np.arange(len(p) - 1), cmap="viridis", s=6, zorder=3)
            ax.plot(p[:, 0], p[:, 1], "k-", lw=0.5)
            ax.set_aspect("equal")
            ax.set_title(f"{name}, {'with' if key == 'contact' else 'without'} contact\n"
                         f"ε = {r['epsilon']:.3g}, min distance / t = {r['min_distance'] / r['thickness']:.3g}",
                         fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    scale = 0.5 if args.quick else 1.0
    cases = {
        "triple loop, uncreased": (lambda c: loop_scene(0, 90, c, 3.0 * scale), torus_start(2.0)),
        "triple loop, three creases": (lambda c: loop_scene(3, 150, c, 3.0 * scale), torus_start(2.0)),
        "twisted ring (2 turns)": (lambda c: ring_scene(60, c, 6.0 * scale), bump_start),
    }
    out = {}
    for name, (scene_of, start) in cases.items():
        out[name] = {key: run(scene_of(contact), start) for key, contact in (("free", False), ("contact", True))}
        out[name]["contact"]["shape_change_rms"] = kabsch_rms(out[name]["contact"]["x"], out[name]["free"]["x"])
        if name.startswith("triple loop"):
            static = out[name]["statics"] = bridged(scene_of(False), out[name]["free"]["sim"])
            for key in ("free", "contact"):
                out[name][key]["shape_vs_statics_rms"] = kabsch_rms(out[name][key]["x"], static["x"])
    figure(out, IMAGES / "contact_loops.png")
    doc = {"benchmark": "contact_loops", "quick": args.quick, "machine": platform.platform(),
           "cases": {name: {key: {k: v for k, v in r.items() if k not in ("x", "sim")} for key, r in pair.items()}
                     for name, pair in out.items()}}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "contact_loops.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc["cases"], indent=2))


if __name__ == "__main__":
    main()
