"""Cost of one Newton iteration and one time step against vertex count, split into assembly and solve.

A creased annulus (n_c = 2, O_c = 0.7, γ = 90°, C = 0.002) is settled for a few steps so the state is
bent and twisted, then for each N the benchmark times, as medians over repeats:
  evaluate  — frames + all active energies with gradient and Hessian, assembled into the fixed pattern;
  solve     — one banded Cholesky of the Newton matrix;
  iteration — the stepper's whole Newton iteration (evaluate, matrix update, solve, line search);
  step      — one accepted implicit-Euler step (dt = 1e-3) of the damped annulus, settled for
              0.2 time units from the circle so that the crease has formed.
Writes benchmarks/results/step_cost.json and step_cost.png. Usage: python benchmarks/step_cost.py [--quick]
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


def measure(n_vertices: int, repeats: int) -> dict:
    from dersim.simulation import Simulation
    from scenarios.annulus import creased_annulus

    scene = creased_annulus(2, 0.7, 90.0, vertices=n_vertices,
                            effects={"enabled": ["stretch", "bend", "twist", "damping"],
                                     "damping_mass": 5.0},
                            time={"dt": 1e-2, "duration": 0.2, "integrator": "implicit_euler"},
                            output={"logs": []})
    sim = Simulation(scene)
    sim.run()
    system, q = sim.system, sim.q.copy()
    ev = system.evaluate(q, True)
    data = ev.hessian_data.copy()
    data[system.diagonal_index] += 2e6 * sim.model.mass_diagonal
    rhs = ev.gradient.copy()
    evaluate = median_time(lambda: system.evaluate(q, True), repeats)
    solve = median_time(lambda: system.solve_pd(data, rhs), repeats)
    iterations_before = sim.stats.newton_iterations
    step_samples = []
    for _ in range(max(3, repeats // 5)):
        t0 = time.perf_counter()
        sim.advance(1e-3)
        step_samples.append(time.perf_counter() - t0)
    newton = (sim.stats.newton_iterations - iterations_before) / len(step_samples)
    step = statistics.median(step_samples)
    return {"vertices": n_vertices, "dofs": sim.model.n_dof, "nnz": int(system.indices.size),
            "solver": type(system._solver).__name__,
            "bandwidth": int(getattr(system._solver, "bandwidth", -1)),
            "evaluate_ms": 1e3 * evaluate, "solve_ms": 1e3 * solve,
            "iteration_ms": 1e3 * step / max(newton, 1.0), "step_ms": 1e3 * step,
            "newton_per_step": newton}


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["vertices"] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    for key, label in [("evaluate_ms", "assembly (frames + energies + Hessian)"),
                       ("solve_ms", "linear solve"), ("iteration_ms", "Newton iteration"),
                       ("step_ms", "time step")]:
        ax.loglog(n, [r[key] for r in rows], "o-", label=label)
    ax.loglog(n, [1e-3 * x for x in n], "k:", label="∝ N")
    ax.set_xlabel("vertices N")
    ax.set_ylabel("wall time [ms]")
    ax.set_title("dersim step cost, closed creased annulus")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer sizes and repeats")
    args = parser.parse_args(argv)
    sizes = [100, 1000] if args.quick else [100, 300, 1000, 3000, 10000]
    repeats = 5 if args.quick else 30
    rows = []
    for n in sizes:
        rows.append(measure(n, repeats))
        print(json.dumps(rows[-1]))
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {"benchmark": "step_cost", "machine": platform.platform(), "processor": platform.processor(),
               "python": platform.python_version(), "numpy": np.__version__, "rows": rows}
    (RESULTS / "step_cost.json").write_text(json.dumps(payload, indent=2) + "\n")
    plot(rows, RESULTS / "step_cost.png")
    return payload


if __name__ == "__main__":
    main()
