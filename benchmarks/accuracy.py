"""What accuracy costs in time: equilibria against vertex count, snaps against step size.

Equilibrium study. The folded state of the one-crease annulus (O_c = 0.7, γ = 90°, C = 0.002) is
computed by the discrete model (Newton on ε, dersim.equilibrium) for uniform and crease-graded meshes,
with the rest curvature integrated over Voronoi cells or sampled pointwise, and compared with the
mesh-converged continuum statics (collocation; mesh doubling changes its ε by < 10⁻⁹): the relative
error of ε, the shape error (RMS distance after removing rigid motion, over l), and the wall time of
the solve and of one implicit step at that resolution.

Snap study. The one-crease switch (κ20a ramped at 0.5 rad per time unit on the half opposite the crease)
is run with fixed steps h for implicit Euler (and, with --midpoint, implicit midpoint, which is slow
with a near-inextensible strip); the onset κ20a and the κ20a (hence the time) of the kinetic-energy
peak are compared with a reference run (implicit Euler with h four times below the smallest step
studied; its own error is estimated from the run at twice its step).

Writes benchmarks/results/accuracy.json and accuracy.png.
Usage: python benchmarks/accuracy.py [--quick] [--midpoint] [--plot-only] (``--plot-only`` redraws
accuracy.png from the accuracy.json there).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
EQUILIBRIUM_SCENE = "annulus_1crease_bistable"
SNAP_SCENE = "annulus_1crease_switch"
SNAP_RATE = 0.5


def equilibrium_study(sizes: list[int]) -> dict:
    from scenarios.vocabulary import kabsch_distance
    from dersim.equilibrium_run import static_equilibrium
    from scenarios.loader import load_scene
    from statics.cache import equilibrium_state, state_summary

    base = ["initial.shape=\"static\"", "initial.state=\"folded\"", "initial.perturbation=0"]
    scene0 = load_scene(EQUILIBRIUM_SCENE, base)
    reference = state_summary(scene0, "folded")["energy"]
    rows = []
    for mesh in ("uniform", "graded"):
        for sampling in ("integrated", "pointwise"):
            for n in sizes:
                overrides = base + [f"rod.vertices={n}", f"rod.mesh=\"{mesh}\"",
                                    f"rest.sampling=\"{sampling}\""]
                scene = load_scene(EQUILIBRIUM_SCENE, overrides)
                row = {"mesh": mesh, "sampling": sampling, "vertices": n}
                t0 = time.perf_counter()
                try:
                    eq = static_equilibrium(scene)
                except Exception as exc:  # a resolution where the rest curvature or Newton fails
                    row.update(error=str(exc).splitlines()[0], energy_error=None, shape_error=None)
                    rows.append(row)
                    continue
                row["solve_seconds"] = time.perf_counter() - t0
                x = np.array(eq.sim.model.positions(eq.sim.q))
                _, x_ref, _, _ = equilibrium_state(scene, "folded", s=eq.sim.model.s)
                row["energy"] = eq.energies["elastic"]
                row["energy_error"] = abs(eq.energies["elastic"] - reference) / reference
                row["shape_error"] = kabsch_distance(x_ref, x) / scene.rod.length
                row["newton_iterations"] = eq.newton_iterations
                row["step_seconds"] = step_seconds(scene)
                rows.append(row)
                print(json.dumps(row))
    return {"scene": EQUILIBRIUM_SCENE, "state": "folded", "reference_energy": reference,
            "rows": rows, "orders": convergence_orders(rows)}


def step_seconds(scene) -> float | None:
    """Median wall time of one damped implicit-Euler step (h = 10⁻³) at the scene's resolution
    (None where the step does not converge, as for pointwise sampling on coarse meshes)."""
    from dersim.integrator import StepFailure
    from dersim.simulation import Simulation

    sim = Simulation(dataclasses.replace(scene, time=dataclasses.replace(
        scene.time, integrator="implicit_euler", adaptive=False)))
    samples = []
    try:
        for _ in range(5):
            t0 = time.perf_counter()
            sim.advance(1e-3)
            samples.append(time.perf_counter() - t0)
    except StepFailure:
        return None
    return float(np.median(samples))


def convergence_orders(rows: list[dict]) -> dict:
    """Least-squares slopes of log(error) against log(N) for each mesh/sampling, N ≥ 80."""
    orders = {}
    for mesh in ("uniform", "graded"):
        for sampling in ("integrated", "pointwise"):
            sel = [r for r in rows if r["mesh"] == mesh and r["sampling"] == sampling
                   and r.get("energy_error") and r["vertices"] >= 80]
            if len(sel) < 3:
                continue
            n = np.log([r["vertices"] for r in sel])
            key = f"{mesh}/{sampling}"
            orders[key] = {name: -float(np.polyfit(n, np.log([max(r[name], 1e-16) for r in sel]), 1)[0])
                           for name in ("energy_error", "shape_error")}
    return orders


def snap_study(steps: list[float], integrators: tuple[str, ...]) -> dict:
    from dersim.ramps import run_ramp
    from scenarios.loader import load_scene

    def run(integrator: str, h: float) -> dict:
        scene = load_scene(SNAP_SCENE, [f"time.integrator=\"{integrator}\"", f"time.dt={h}",
                                        "time.adaptive=false", "rod.vertices=150"])
        t0 = time.perf_counter()
        r = run_ramp(scene, SNAP_RATE, 8.8, 6.0)
        wall = time.perf_counter() - t0
        k = r.trace[:, 2]
        peak = int(np.argmax(k))
        return {"integrator": integrator, "dt": h, "onset_kappa20a": r.onset_kappa20a,
                "peak_kappa20a": float(r.trace[peak, 0]), "to": r.to_label, "steps": r.steps,
                "rejected": r.rejected, "wall_seconds": wall}

    h_ref = min(steps) / 4.0
    reference = run("implicit_euler", h_ref)
    check = run("implicit_euler", 2.0 * h_ref)
    reference["self_error_onset"] = abs(check["onset_kappa20a"] - reference["onset_kappa20a"])
    reference["self_error_peak"] = abs(check["peak_kappa20a"] - reference["peak_kappa20a"])
    print(json.dumps(reference))
    rows = []
    for integrator in integrators:
        for h in steps:
            row = run(integrator, h)
            for key in ("onset_kappa20a", "peak_kappa20a"):
                if row[key] is not None and reference[key] is not None:
                    row[key.replace("kappa20a", "error")] = abs(row[key] - reference[key])
            # the ramp maps κ20a to time: an error of δκ in the peak is δκ / rate in time
            if "peak_error" in row:
                row["peak_time_error"] = row["peak_error"] / SNAP_RATE
            rows.append(row)
            print(json.dumps(row))
    return {"scene": SNAP_SCENE, "rate": SNAP_RATE, "reference": reference, "rows": rows}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    eq = result["equilibrium"]["rows"]
    for mesh, marker in (("uniform", "o"), ("graded", "s")):
        for sampling, ls in (("integrated", "-"), ("pointwise", ":")):
            sel = [r for r in eq if r["mesh"] == mesh and r["sampling"] == sampling and r.get("energy_error")]
            if not sel:
                continue
            label = f"{mesh}, {sampling}"
            axes[0].loglog([r["vertices"] for r in sel], [r["energy_error"] for r in sel], marker + ls,
                           label=label)
            axes[1].loglog([r["solve_seconds"] for r in sel],
                           [r["energy_error"] for r in sel], marker + ls, label=label)
    axes[0].set_xlabel("vertices N")
    axes[0].set_ylabel("relative error of ε (folded state)")
    axes[0].set_title("equilibrium vs continuum statics")
    axes[1].set_xlabel("wall time of the static solve [s]")
    axes[1].set_ylabel("relative error of ε")
    axes[1].set_title("accuracy against time")
    for ax in axes[:2]:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    snap = result["snap"]["rows"]
    for integrator, marker in (("implicit_euler", "o-"), ("implicit_midpoint", "s-")):
        sel = [r for r in snap if r["integrator"] == integrator and r.get("peak_error")]
        if sel:
            axes[2].loglog([r["wall_seconds"] for r in sel], [max(r["peak_error"], 1e-6) for r in sel],
                           marker, label=f"{integrator}: peak κ20a")
        sel = [r for r in snap if r["integrator"] == integrator and r.get("onset_error")]
        if sel:
            axes[2].loglog([r["wall_seconds"] for r in sel], [max(r["onset_error"], 1e-6) for r in sel],
                           marker, alpha=0.5, label=f"{integrator}: onset κ20a")
    axes[2].set_xlabel("wall time per snap run [s]")
    axes[2].set_ylabel("|κ20a − reference| [rad]")
    axes[2].set_title("snap accuracy against time (fixed steps)")
    axes[2].grid(True, which="both", alpha=0.3)
    axes[2].legend(fontsize=7)
    axes[2].set_yscale("linear")  # the errors span less than a factor of two
    for ax in axes:  # minor-tick labels (2×10⁻², 3×10⁻², …) collided with each other and the decades
        pairs = [(ax.xaxis, ax.get_xlim())]
        if ax.get_yscale() == "log":
            pairs.append((ax.yaxis, ax.get_ylim()))
        for axis, (low, high) in pairs:
            axis.set_major_locator(LogLocator(base=10.0, numticks=12))
            if high / low < 30.0:  # less than 1.5 decades: label 2× and 5× of each decade, sparsely
                axis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0), numticks=12))
                axis.set_minor_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
            else:
                axis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer resolutions and steps")
    parser.add_argument("--plot-only", action="store_true",
                        help="redraw accuracy.png from the existing accuracy.json")
    parser.add_argument("--midpoint", action="store_true",
                        help="also run the snaps with implicit midpoint (slow: with EA/GJ = 1e6 one "
                             "snap run takes minutes, see docs/accuracy.md)")
    args = parser.parse_args(argv)
    if args.plot_only:
        result = json.loads((RESULTS / "accuracy.json").read_text())
        plot(result, RESULTS / "accuracy.png")
        return result
    sizes = [40, 80, 160, 320] if args.quick else [40, 60, 80, 120, 160, 240, 320, 480, 640, 960]
    steps = [0.1, 0.02] if args.quick else [0.2, 0.1, 0.05, 0.02, 0.01]
    integrators = ("implicit_euler", "implicit_midpoint") if args.midpoint else ("implicit_euler",)
    RESULTS.mkdir(parents=True, exist_ok=True)
    result = {"benchmark": "accuracy", "machine": platform.platform(),
              "equilibrium": equilibrium_study(sizes), "snap": {"rows": []}}
    (RESULTS / "accuracy.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    result["snap"] = snap_study(steps, integrators)
    (RESULTS / "accuracy.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    plot(result, RESULTS / "accuracy.png")
    return result


if __name__ == "__main__":
    main()
