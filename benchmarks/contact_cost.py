"""What self-contact costs per evaluation, solve and step: without ``contact``, with it listed but no
pair active, and with many active pairs.

An uncreased closed ring (O_c given, N vertices) is timed in three states, as medians over repeats:
  plain      — the ring without ``contact`` (the banded solve);
  idle       — the same state with ``contact`` listed: the broad phase runs, no pair is within reach
               (a circle: distant edges only), the banded solve is kept;
  stacked    — a triply covered loop (O_c = 3, relaxed with contact on from the (3, 1) torus curve of
               ``dersim.loop_start`` with its layers 2t apart), layers resting on each other
               through many active pairs: the pair kernel, the PSD projection and the sparse solve.
For each: ``evaluate`` (frames + energies with gradient and Hessian), ``solve`` (one Newton solve),
``bound`` (the CCD bound of a step of the size of one step's motion) and ``step`` (one accepted
implicit-Euler step). Ratios are taken within this one run.
Writes benchmarks/results/contact_cost.json. Usage: python benchmarks/contact_cost.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")


def median_time(fn, repeats: int) -> float:
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def ring_scene(n_vertices: int, overcurvature: float, contact: bool, duration: float):
    """A damped uncreased closed ring starting from a slightly perturbed circle."""
    from scenarios.build import scene_from_dict

    effects = ["stretch", "bend", "twist", "damping"] + (["contact"] if contact else [])
    return scene_from_dict({
        "rod": {"closed": True, "vertices": n_vertices}, "rest": {"overcurvature": overcurvature},
        "initial": {"shape": "circle", "perturbation": 0.002, "seed": 1},
        "effects": {"enabled": effects, "damping_mass": 2.0},
        "time": {"duration": duration, "dt": 0.01, "integrator": "implicit_euler", "dt_max": 0.05},
        "output": {"logs": []}}, name="contact_cost")


def measure(sim, repeats: int) -> dict:
    system, q = sim.system, sim.q.copy()
    ev = system.evaluate(q, True)
    data = ev.hessian_data.copy()
    data[system.diagonal_index] += 1e4 * sim.model.mass_diagonal
    rhs = ev.gradient.copy()
    dq = 1e-3 * np.random.default_rng(0).standard_normal(len(q))
    out = {"evaluate_s": median_time(lambda: system.evaluate(q, True), repeats)}
    system.evaluate(q, True)
    out["solve_s"] = median_time(lambda: system.solve_pd(data, rhs), repeats)
    out["bound_s"] = median_time(lambda: system.step_bound(q, dq), repeats)
    contact = next((e for e in system.effects if e.name == "contact"), None)
    if contact is not None:
        system.evaluate(q, True)
        pairs = contact.pair_hessian()
        out["active_pairs"] = 0 if pairs is None else len(pairs[0]) // 144
        out["candidate_pairs"] = len(contact.candidates(
            q[4 * np.arange(sim.model.n_vertices)[:, None] + np.arange(3)]))
    samples = []
    newton = []
    h = sim.h  # the step the adaptive run had reached
    for _ in range(max(3, repeats // 5)):
        before = sim.stats.newton_iterations
        t0 = time.perf_counter()
        sim.advance(h)
        samples.append(time.perf_counter() - t0)
        newton.append(sim.stats.newton_iterations - before)
    out["step_h"] = h
    out["step_s"] = statistics.median(samples)
    out["newton_per_step"] = statistics.median(newton)
    return out


def main() -> None:
    from dersim.loop_start import triple_loop_positions
    from dersim.simulation import Simulation

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    n = 90 if args.quick else 150
    repeats = 10 if args.quick else 30
    results = {}
    plain = Simulation(ring_scene(n, 1.0, False, 0.5))
    plain.run()
    results["plain"] = measure(plain, repeats)
    idle = Simulation(ring_scene(n, 1.0, True, 0.5))
    idle.run()
    results["idle"] = measure(idle, repeats)
    stacked = Simulation(ring_scene(n, 3.0, True, 1.0 if args.quick else 2.0))
    q = np.zeros(stacked.model.n_dof)
    t = stacked.scene.section.thickness
    stacked.model.positions(q)[:] = triple_loop_positions(stacked.model.s, stacked.scene.rod.length, 2.0 * t)
    stacked.reset_state(q, d1=np.tile([0.0, 0.0, 1.0], (stacked.model.n_edges, 1)))
    stacked.run()
    results["stacked"] = measure(stacked, repeats)
    base = results["plain"]
    ratios = {state: {k.replace("_s", ""): results[state][k] / base[k]
                      for k in ("evaluate_s", "solve_s", "step_s")}
              for state in ("idle", "stacked")}
    RESULTS.mkdir(parents=True, exist_ok=True)
    doc = {"benchmark": "contact_cost", "vertices": n, "repeats": repeats, "quick": args.quick,
           "machine": platform.platform(), "python": platform.python_version(),
           "results": results, "ratios_to_plain": ratios}
    (RESULTS / "contact_cost.json").write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(ratios, indent=2))


if __name__ == "__main__":
    main()
