"""What accuracy of the snap trajectory costs: errors against wall time per integrator and step size.

The library's one-crease switch (``annulus_1crease_switch``: 150 vertices, EA/GJ = 10⁶, mass damping
α = 2, from the relaxed static inverted state) with its actuation replaced by the ramp of
``dersim.ramps.ramp_scene``: κ20a held at 0 for 5, ramped 0 → 8.8 at 0.5 rad per time unit, held 3.
Each run gives, located between steps by dense output (``dersim.events``): the onset κ20a (the
elastic-energy maximum before the kinetic peak), the kinetic peak's κ20a (its time, t = 5 + κ/0.5)
and height, and the settled ε at the end of the hold. Cost: the integration's wall seconds
(``RunStats.wall_seconds``, state labels not included).

Ladder: fixed steps h (``time.adaptive = false``) for implicit Euler and generalized-α (ρ∞ = 0.8),
and adaptive runs (start dt = 0.04) at a ladder of ``time.error_tolerance``. Reference: the
generalized-α values at its three finest fixed steps, Richardson-extrapolated with their observed
order p (``dersim.convergence``) where 1 ≤ p ≤ 3, else the finest value marked ``converged: false``;
the settled ε's reference is implicit Euler's (``reference``). The reference is converged in the
step only, at the library's mesh (the mesh error of the settled state is docs/accuracy.md's
equilibrium study). Orders in h
(``fitted_orders``): generalized-α's observed order from the reference's three steps, implicit Euler's
least-squares slope of log |error| against log h over its fixed steps, for the quantities whose
reference converged.
Pareto front per quantity (``pareto``): for each relative accuracy 1 %, 0.1 %, 0.01 %, the cheapest
run reaching it.

Writes benchmarks/results/pareto.json and pareto.png. Usage: python benchmarks/pareto.py [--quick]
[--rows FILE] (the quick ladder takes a few minutes on two cores, the full one about 10 minutes on
an idle core; ``--rows`` redoes the analysis and the plot on the runs of an earlier result).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
from pathlib import Path

import numpy as np

import studies.starts  # noqa: F401  (registers the static initial states)

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
SCENE = "annulus_1crease_switch"
RATE, KAPPA_MAX, HOLD, SETTLE = 0.5, 8.8, 3.0, 5.0
RHO = 0.8
QUANTITIES = ("onset_kappa20a", "peak_kappa20a", "peak_kinetic", "settled_elastic")
TARGETS = (1e-2, 1e-3, 1e-4)
INTEGRATORS = ("implicit_euler", "generalized_alpha")


def snap_run(integrator: str, h: float, tolerance: float | None) -> dict:
    """One ramp: the located onset and kinetic peak, the settled ε and the integration's cost."""
    from dersim.events import SimulationDense, SnapDetector
    from dersim.ramps import ramp_scene
    from dersim.simulation import Simulation
    from scenarios.loader import load_scene

    adaptive = tolerance is not None
    overrides = [f'time.integrator="{integrator}"', f"time.rho_inf={RHO}", f"time.dt={h}",
                 f"time.adaptive={'true' if adaptive else 'false'}"]
    if adaptive:
        overrides.append(f"time.error_tolerance={tolerance}")
    sim = Simulation(ramp_scene(load_scene(SCENE, overrides), RATE, KAPPA_MAX, HOLD, SETTLE))
    dense, detector, events = SimulationDense(sim), SnapDetector(), []

    def observe(s: Simulation) -> None:
        if s.t < SETTLE:
            return
        e = s.energies()
        event = detector.update(s.t, e["kinetic"], e["elastic"], s.control.kappa20a(s.t), lambda: "", dense)
        if event is not None:
            events.append(event)

    sim.on_frame = observe
    stats = sim.run()
    first = next((e for e in events if e["peak_kinetic"] > 1.0), None)  # the snap, not a settling wobble
    row = {"integrator": integrator, "rho_inf": RHO if integrator == "generalized_alpha" else None,
           "dt": h, "adaptive": adaptive, "error_tolerance": tolerance, "steps": stats.steps,
           "rejected": stats.rejected, "newton_iterations": stats.newton_iterations,
           "wall_seconds": stats.wall_seconds, "settled_elastic": sim.energies()["elastic"],
           "settled_kinetic": sim.energies()["kinetic"], "located": None}
    for key in ("onset_kappa20a", "peak_kappa20a", "peak_kinetic"):
        row[key] = None
    if first is not None:
        row.update(onset_kappa20a=float(np.ravel(first["kappa20a"])[0]),
                   peak_kappa20a=float(np.ravel(first["kappa20a_peak"])[0]),
                   peak_kinetic=float(first["peak_kinetic"]), located=first["located"])
    return row


def reference(rows: list[dict]) -> dict:
    """Richardson extrapolation of generalized-α's three finest fixed steps for the snap's quantities;
    the settled ε from implicit Euler's finest fixed step (its settled ε is the same to 10⁻¹² at
    every h, with K ~10⁻¹⁴: the discrete equilibrium at κ20a = 8.8; generalized-α still rings at the
    end of the hold, K ~10⁻⁸, since it does not damp the resolved modes numerically)."""
    from dersim.convergence import extrapolate, observed_order

    fixed = sorted((r for r in rows if r["integrator"] == "generalized_alpha" and not r["adaptive"]),
                   key=lambda r: -r["dt"])[-3:]
    euler = min((r for r in rows if r["integrator"] == "implicit_euler" and not r["adaptive"]),
                key=lambda r: r["dt"])
    ratio = fixed[0]["dt"] / fixed[1]["dt"]
    out = {"from_dt": [r["dt"] for r in fixed],
           "settled_elastic": {"value": euler["settled_elastic"], "from": f"implicit_euler dt={euler['dt']}",
                               "settled_kinetic": euler["settled_kinetic"]}}
    for q in QUANTITIES[:-1]:
        v = [r[q] for r in fixed]
        p = observed_order(*v, ratio=ratio)
        converged = math.isfinite(p) and 1.0 <= p <= 3.0  # in the asymptotic range of a 2nd-order scheme
        out[q] = {"value": extrapolate(v[1], v[2], p, ratio) if converged else v[2], "observed_order": p,
                  "converged": converged, "values": v}
    return out


def converged(ref: dict, q: str) -> bool:
    return ref[q].get("converged", True)


def fitted_orders(rows: list[dict], ref: dict) -> dict:
    """Orders in h: generalized-α's observed order from its three finest steps (the reference's);
    implicit Euler's least-squares slope of log |Q − Q_ref| against log h over its fixed-step ladder.
    Only for the snap quantities whose reference converged."""
    out: dict[str, dict] = {"generalized_alpha": {}, "implicit_euler": {}}
    euler = [r for r in rows if r["integrator"] == "implicit_euler" and not r["adaptive"]]
    for q in QUANTITIES[:-1]:
        if not converged(ref, q):
            continue
        out["generalized_alpha"][q] = ref[q]["observed_order"]
        pts = [(r["dt"], abs(r[q] - ref[q]["value"])) for r in euler if r[q] is not None]
        pts = [(h, e) for h, e in pts if e > 0.0]
        if len(pts) >= 2:
            out["implicit_euler"][q] = float(np.polyfit(np.log([h for h, _ in pts]),
                                                        np.log([e for _, e in pts]), 1)[0])
    return out


def pareto(rows: list[dict], ref: dict) -> dict:
    """Per quantity with a converged reference and per relative accuracy, the cheapest run reaching it."""
    front = {}
    for q in QUANTITIES:
        if not converged(ref, q):
            front[q] = "reference not converged in h"
            continue
        front[q] = {}
        for target in TARGETS:
            ok = [r for r in rows if r["errors"][q] is not None and r["errors"][q] <= target]
            best = min(ok, key=lambda r: r["wall_seconds"]) if ok else None
            front[q][f"{target:g}"] = None if best is None else {
                k: best[k] for k in ("integrator", "dt", "adaptive", "error_tolerance", "wall_seconds")}
    return front


def load_rows(path: Path) -> list[dict]:
    """The runs of an earlier pareto.json, or of the JSON lines this script prints while it runs."""
    text = path.read_text()
    try:
        return json.loads(text)["rows"]
    except json.JSONDecodeError:
        return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def label(r: dict) -> str:
    return f"tol {r['error_tolerance']:g}" if r["adaptive"] else f"h {r['dt']:g}"


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    titles = {"onset_kappa20a": "onset κ20a", "peak_kappa20a": "kinetic peak κ20a (time)",
              "peak_kinetic": "kinetic peak height", "settled_elastic": "settled ε"}
    ref = reference(rows)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), constrained_layout=True)
    style = {("implicit_euler", False): ("o-", "C0", "implicit Euler, fixed h"),
             ("implicit_euler", True): ("s--", "C0", "implicit Euler, adaptive"),
             ("generalized_alpha", False): ("o-", "C3", f"generalized-α ρ∞={RHO}, fixed h"),
             ("generalized_alpha", True): ("s--", "C3", f"generalized-α ρ∞={RHO}, adaptive")}
    for ax, q in zip(axes.flat, QUANTITIES):
        for (integ, adaptive), (marker, color, name) in style.items():
            pts = sorted(((r["wall_seconds"], r["errors"][q], label(r)) for r in rows
                          if r["integrator"] == integ and r["adaptive"] == adaptive and r["errors"][q]),
                         key=lambda p: p[0])
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker, color=color, label=name, ms=5)
            for x, y, text in pts:
                ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7, color=color)
        for target in TARGETS:
            ax.axhline(target, color="0.8", lw=0.8, zorder=0)
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(NullFormatter())  # 2×10¹, 3×10¹, … collided with the decades
        ax.set_title(titles[q] + ("" if converged(ref, q) else
                                  "\n(reference not converged in h: distance to the finest run)"), fontsize=10)
        ax.set_xlabel("wall time of the run [s]")
        ax.set_ylabel("relative error")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("one-crease switch, ramp 0.5/time: error against cost (reference: generalized-α "
                 "Richardson-extrapolated; settled ε: the discrete equilibrium)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller ladder (a few minutes)")
    parser.add_argument("--rows", type=Path, help="redo the analysis on the rows of an earlier pareto.json "
                        "(or of this script's printed lines) instead of running")
    args = parser.parse_args(argv)
    steps = [0.02, 0.01, 0.005] if args.quick else [0.04, 0.02, 0.01, 0.005, 0.0025]
    tolerances = [1e-4] if args.quick else [1e-3, 1e-4, 1e-5]
    if args.rows is not None:
        rows = load_rows(args.rows)
    else:
        rows = []
        for h in steps:
            for integ in INTEGRATORS:
                rows.append(snap_run(integ, h, None))
                print(json.dumps(rows[-1]), flush=True)
        for tol in tolerances:
            for integ in INTEGRATORS:
                rows.append(snap_run(integ, 0.04, tol))
                print(json.dumps(rows[-1]), flush=True)
    ref = reference(rows)
    for r in rows:
        r["errors"] = {q: (None if r[q] is None else abs(r[q] / ref[q]["value"] - 1.0)) for q in QUANTITIES}
    result = {"benchmark": "pareto", "machine": platform.platform(), "scene": SCENE,
              "ramp": {"rate": RATE, "kappa_max": KAPPA_MAX, "hold": HOLD, "settle": SETTLE},
              "quick": args.quick, "reference": ref, "fitted_orders": fitted_orders(rows, ref),
              "pareto": pareto(rows, ref), "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "pareto.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rows, RESULTS / "pareto.png")
    return result


if __name__ == "__main__":
    main()
