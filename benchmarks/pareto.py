"""What accuracy of the snap trajectory costs: errors against wall time per integrator, step and mesh.

The library's one-crease switch (``annulus_1crease_switch``: EA/GJ = 10⁶, mass damping α = 2, from the
relaxed static inverted state) with its actuation replaced by the ramp of ``dersim.ramps.ramp_scene``:
κ20a held at 0 for 5, ramped 0 → 8.8 at 0.5 rad per time unit, held 3. Each run gives, located between
steps by dense output (``dersim.events``, ``dersim.dense``): the onset κ20a (the elastic-energy maximum
before the kinetic peak), the kinetic peak's time (from the ramp's start) and height, the shape at the
kinetic peak (the vertex positions there, resampled at 1200 equally spaced rest arclengths along the
polyline and compared after the best rigid motion, ``scenarios.vocabulary.kabsch_distance``, over l),
and the settled ε at the end of the hold. Cost: the integration's wall seconds
(``RunStats.wall_seconds``, state labels not included), its CPU seconds (``time.process_time``; what
the fronts and the plot use, since the shared machine's load inflates wall time by a factor that
changes from run to run) and its Newton iterations.

Ladder (``ladder``): fixed steps h (``time.adaptive = false``) for implicit Euler and generalized-α
(ρ∞ = 0.8) on the library's 150 vertices, both at other vertex counts, and adaptive runs (start
dt = 0.04) at a ladder of ``time.error_tolerance``. Reference (``reference``): the corner run —
generalized-α at the finest step on the finest mesh — and two Richardson legs through it, in h on its
mesh and in N at its step (``dersim.convergence``, observed orders), combined as
Q* = R_h + R_N − Q_corner; the shape reference is the corner's own peak shape (each run's distance
is to it, the corner's own error estimated by its distance to the legs' next runs).
Orders (``fitted_orders``): the legs' observed orders in h and N, and per integrator the least-squares
slope of log error against log h on the library mesh. Pareto front per quantity (``pareto``): for each
accuracy 1 %, 0.1 %, 0.01 % (relative; of l for the shape) the cheapest run reaching it.

Writes benchmarks/results/pareto.json and pareto.png (``--quick``: pareto_quick.json/png, a smaller
ladder whose reference is the library mesh at h = 0.005, about 10 minutes on the shared two cores; the
full one about 30). Usage: python benchmarks/pareto.py [--quick] [--rows FILE] (``--rows`` redoes the
analysis and the plot on the runs of an earlier result or of the JSON lines this script prints).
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

import studies.starts  # noqa: F401  (registers the static initial states)

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
SCENE = "annulus_1crease_switch"
RATE, KAPPA_MAX, HOLD, SETTLE = 0.5, 8.8, 3.0, 5.0
RHO = 0.8
LIBRARY_MESH = 150
#: The scalar quantities; "peak_time" is the kinetic peak's time from the ramp's start (t − settle).
SCALARS = ("onset_kappa20a", "peak_time", "peak_kinetic", "settled_elastic")
QUANTITIES = SCALARS[:3] + ("peak_shape",) + SCALARS[3:]
TARGETS = (1e-2, 1e-3, 1e-4)
INTEGRATORS = ("implicit_euler", "generalized_alpha")
#: Points of the common arclength grid the peak shapes are compared on.
SHAPE_GRID = 1200


def peak_shape(sim, positions: np.ndarray) -> np.ndarray:
    """The ring's vertex positions resampled at ``SHAPE_GRID`` equally spaced rest arclengths (linear
    along the polyline: the discrete rod's own centreline), so that meshes compare point by point."""
    from scenarios.vocabulary import periodic_interp

    length = sim.scene.rod.length
    grid = np.arange(SHAPE_GRID) * (length / SHAPE_GRID)
    return periodic_interp(np.asarray(sim.model.s), positions, length, grid)


def shape_distance(a: np.ndarray, b: np.ndarray, length: float) -> float:
    """RMS distance of two resampled shapes after the best rigid motion, over l."""
    from scenarios.vocabulary import kabsch_distance

    return kabsch_distance(a, b) / length


def snap_run(integrator: str, h: float, tolerance: float | None, vertices: int = LIBRARY_MESH) -> dict:
    """One ramp: the located onset and kinetic peak, the peak's shape (resampled, ``peak_shape``),
    the settled ε and the integration's cost (wall and CPU seconds, Newton iterations)."""
    from dersim.events import SimulationDense, SnapDetector
    from dersim.ramps import ramp_scene
    from dersim.simulation import Simulation
    from scenarios.loader import load_scene

    adaptive = tolerance is not None
    overrides = [f'time.integrator="{integrator}"', f"time.rho_inf={RHO}", f"time.dt={h}",
                 f"time.adaptive={'true' if adaptive else 'false'}", f"rod.vertices={vertices}"]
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
            events.append((event, detector.peak_positions))

    sim.on_frame = observe
    cpu = time.process_time()
    stats = sim.run()
    cpu = time.process_time() - cpu
    first = next(((e, x) for e, x in events if e["peak_kinetic"] > 1.0), None)  # the snap, not a wobble
    row = {"integrator": integrator, "rho_inf": RHO if integrator == "generalized_alpha" else None,
           "dt": h, "adaptive": adaptive, "error_tolerance": tolerance, "vertices": vertices,
           "steps": stats.steps, "rejected": stats.rejected, "newton_iterations": stats.newton_iterations,
           "wall_seconds": stats.wall_seconds, "cpu_seconds": cpu,
           "settled_elastic": sim.energies()["elastic"], "settled_kinetic": sim.energies()["kinetic"],
           "located": None, "onset_kappa20a": None, "peak_time": None, "peak_kinetic": None,
           "peak_shape": None, "length": sim.scene.rod.length}
    if first is not None:
        event, positions = first
        row.update(onset_kappa20a=float(np.ravel(event["kappa20a"])[0]),
                   peak_time=float(event["t_peak"]) - SETTLE, peak_kinetic=float(event["peak_kinetic"]),
                   located=event["located"])
        if positions is not None:
            row["peak_shape"] = peak_shape(sim, positions).tolist()
    return row


def ladder(quick: bool) -> dict:
    """The runs: (integrator, h, tolerance, vertices) in the order they run, the peak reference first
    (its peak shape is the shape reference), and which runs the references use.

    The kinetic peak is a spike about 0.003 time units wide (K rises from 19 to 35 and falls back to 24
    within 0.005 at h = 0.005), so no affordable fixed step resolves it, while the onset and the settled
    state converge on the fixed-step ladder. Hence two references:
    * onset and settled ε: two Richardson legs of generalized-α through the corner run, one in h on the
      library mesh (full: h = 0.01, 0.005, 0.0025; quick: 0.02, 0.01, 0.005) and one in N at
      h = 0.005 (75, 150, 300 vertices); the corner is their shared run (150 vertices, h = 0.005).
      The quick step leg is outside the asymptotic range (the onset's differences grow), so the quick
      ladder checks the pipeline and reports its references as not converged;
    * the peak's time, height and shape: generalized-α adaptive at the tightest tolerance on the
      finest mesh (full: 10⁻⁵ on 300 vertices; quick: 10⁻⁵ on 150), its own error estimated by its
      distance to the run at 10× the tolerance and to the run on the next coarser mesh."""
    ga, ie = "generalized_alpha", "implicit_euler"
    if quick:
        peak = {"corner": (ga, 0.04, 1e-5, LIBRARY_MESH), "looser": (ga, 0.04, 1e-4, LIBRARY_MESH),
                "coarser": (ga, 0.04, 1e-5, 75)}
        corner = (ga, 0.005, None, LIBRARY_MESH)
        step_leg = [(ga, h, None, LIBRARY_MESH) for h in (0.02, 0.01, 0.005)]
        mesh_leg = [(ga, 0.005, None, n) for n in (75, 150, 300)]
        others = [(ie, h, None, LIBRARY_MESH) for h in (0.02, 0.01, 0.005)]
        others += [(integ, 0.04, 1e-4, LIBRARY_MESH) for integ in INTEGRATORS]
    else:
        peak = {"corner": (ga, 0.04, 1e-5, 300), "looser": (ga, 0.04, 1e-4, 300),
                "coarser": (ga, 0.04, 1e-5, LIBRARY_MESH)}
        corner = (ga, 0.005, None, LIBRARY_MESH)
        step_leg = [(ga, h, None, LIBRARY_MESH) for h in (0.01, 0.005, 0.0025)]
        mesh_leg = [(ga, 0.005, None, n) for n in (75, 150, 300)]
        others = [(integ, h, None, LIBRARY_MESH) for h in (0.04, 0.02, 0.01, 0.005, 0.0025)
                  for integ in INTEGRATORS]
        others += [("implicit_euler", 0.01, None, n) for n in (75, 300)]
        others += [(integ, 0.04, tol, LIBRARY_MESH) for tol in (1e-3, 1e-4, 1e-5) for integ in INTEGRATORS]
    runs = [peak["corner"]]
    for r in [peak["looser"], peak["coarser"]] + step_leg + mesh_leg + others:
        if r not in runs:
            runs.append(r)
    return {"runs": runs, "peak": peak, "corner": corner, "step_leg": step_leg, "mesh_leg": mesh_leg}


def _key(r: dict) -> tuple:
    return (r["integrator"], r["dt"], r["error_tolerance"], r["vertices"])


def _leg(rows: list[dict], leg: list[tuple], q: str, ratio: float) -> dict:
    """Observed order and extrapolation of ``q`` over one leg (coarse → fine, constant ratio)."""
    from dersim.convergence import extrapolate, observed_order

    by_key = {_key(r): r for r in rows}
    v = [by_key[tuple(k)][q] for k in leg]
    if None in v:
        return {"values": v, "observed_order": math.nan, "converged": False, "value": v[-1]}
    p = observed_order(*v, ratio=ratio)
    monotone = (v[0] - v[1]) * (v[1] - v[2]) > 0.0
    converged = math.isfinite(p) and monotone and 0.5 <= p <= 4.0
    return {"values": v, "observed_order": p, "converged": converged,
            "value": extrapolate(v[1], v[2], p, ratio) if converged else v[-1]}


def reference(rows: list[dict], plan: dict) -> dict:
    """The converged references (``ladder``). Onset: Q* = R_h + R_N − Q_corner, R_h the extrapolation
    in h on the corner's mesh, R_N in the vertex count at the corner's step (errors in h and in N
    assumed additive); a leg that is not monotone or whose observed order is outside [0.5, 4]
    contributes its finest value (``converged`` false). Settled ε: implicit Euler's at its finest step
    on the library mesh plus the mesh leg's correction (its settled state is the discrete equilibrium
    at κ20a = 8.8, K ~10⁻¹⁴; generalized-α still rings at the end of the hold). Peak time, height and
    shape: the peak corner's values, with the differences to its looser-tolerance and coarser-mesh
    twins as its error estimate (``converged`` when both are below 10⁻³ of the value; for the shape,
    the distances, below 10⁻³)."""
    by_key = {_key(r): r for r in rows}
    corner = by_key[tuple(plan["corner"])]
    step_ratio = plan["step_leg"][0][1] / plan["step_leg"][1][1]
    mesh_ratio = plan["mesh_leg"][1][3] / plan["mesh_leg"][0][3]
    out: dict = {"corner": {k: corner[k] for k in ("integrator", "dt", "vertices")}}
    for q in ("onset_kappa20a", "settled_elastic"):
        step = _leg(rows, plan["step_leg"], q, step_ratio)
        mesh = _leg(rows, plan["mesh_leg"], q, mesh_ratio)
        if q == "settled_elastic":
            euler = min((r for r in rows if r["integrator"] == "implicit_euler" and not r["adaptive"]
                         and r["vertices"] == LIBRARY_MESH), key=lambda r: r["dt"])
            base = by_key[(plan["mesh_leg"][0][0], plan["mesh_leg"][0][1], None, LIBRARY_MESH)]
            value = euler[q] + (mesh["value"] - base[q])
            out[q] = {"value": value, "mesh": mesh,
                      "from": f"implicit_euler dt={euler['dt']} N={LIBRARY_MESH} + the mesh leg",
                      "converged": mesh["converged"],
                      "floor": abs(mesh["value"] - mesh["values"][-1]) / abs(value)}
        else:
            value = step["value"] + mesh["value"] - corner[q]
            out[q] = {"value": value, "step": step, "mesh": mesh,
                      "converged": step["converged"] and mesh["converged"],
                      "floor": (abs(step["value"] - step["values"][-1])
                                + abs(mesh["value"] - mesh["values"][-1])) / abs(value)}
    peak = {name: by_key[tuple(k)] for name, k in plan["peak"].items()}
    out["peak_corner"] = {k: peak["corner"][k] for k in ("integrator", "error_tolerance", "vertices")}
    for q in ("peak_time", "peak_kinetic"):
        v = peak["corner"][q]
        spread = {name: abs(peak[name][q] / v - 1.0) for name in ("looser", "coarser")}
        out[q] = {"value": v, "relative_difference": spread, "converged": max(spread.values()) < 1e-3,
                  "floor": max(spread.values())}
    spread = {name: peak[name]["peak_shape_distance"] for name in ("looser", "coarser")}
    out["peak_shape"] = {"from": "the peak corner's shape", "distance": spread,
                         "converged": max(spread.values()) < 1e-3, "floor": max(spread.values())}
    return out


def converged(ref: dict, q: str) -> bool:
    return bool(ref[q].get("converged", True))


def errors(row: dict, ref: dict) -> dict:
    """Relative errors of the scalars against the reference; the peak shape's RMS distance over l."""
    out = {q: (None if row[q] is None else abs(row[q] / ref[q]["value"] - 1.0)) for q in SCALARS}
    out["peak_shape"] = row["peak_shape_distance"]
    return out


def library_peak(plan: dict) -> tuple:
    """The peak-reference run on the library mesh (the tightest tolerance there)."""
    return min((k for k in plan["peak"].values() if k[3] == LIBRARY_MESH), key=lambda k: k[2])


def fitted_orders(rows: list[dict], ref: dict, plan: dict) -> dict:
    """Orders: the onset's observed orders on the two legs (in h and in N), and per integrator the
    least-squares slope of log |Q − Q_h| against log h over its fixed steps on the library mesh, with
    Q_h that mesh's own limit h → 0 (so that its mesh error does not flatten the slope): the step
    leg's extrapolation for the onset, the peak reference on that mesh for the peak's time and height,
    the distance to that run's peak shape for the shape."""
    by_key = {_key(r): r for r in rows}
    peak = by_key[library_peak(plan)]
    limit = {"onset_kappa20a": ref["onset_kappa20a"]["step"]["value"], "peak_time": peak["peak_time"],
             "peak_kinetic": peak["peak_kinetic"]}
    out: dict = {"onset_step_leg": ref["onset_kappa20a"]["step"]["observed_order"],
                 "onset_mesh_leg": ref["onset_kappa20a"]["mesh"]["observed_order"],
                 "h_limits": {**limit, "from_peak_run": list(library_peak(plan))},
                 "slope_in_h": {i: {} for i in INTEGRATORS}}
    for integ in INTEGRATORS:
        sel = [r for r in rows if r["integrator"] == integ and not r["adaptive"]
               and r["vertices"] == LIBRARY_MESH]
        for q in QUANTITIES[:4]:
            if q == "peak_shape":
                pts = [(r["dt"], r["peak_shape_same_mesh"]) for r in sel if r.get("peak_shape_same_mesh")]
            else:
                pts = [(r["dt"], abs(r[q] / limit[q] - 1.0)) for r in sel if r[q] is not None]
            pts = [(h, e) for h, e in pts if e > 0.0]
            if len(pts) >= 3:
                out["slope_in_h"][integ][q] = float(np.polyfit(np.log([h for h, _ in pts]),
                                                               np.log([e for _, e in pts]), 1)[0])
    return out


def pareto(rows: list[dict], ref: dict, plan: dict) -> dict:
    """Per quantity and per accuracy, the cheapest run (CPU seconds) reaching it, the peak reference
    itself excluded; a target below the reference's own error estimate (``floor``: its Richardson
    corrections, or its distances to its twins) is not judged, nor a quantity whose reference did not
    converge."""
    front: dict = {}
    corner = tuple(plan["peak"]["corner"])
    for q in QUANTITIES:
        if not converged(ref, q):
            front[q] = f"reference not converged (its own spread {ref[q]['floor']:.2g})"
            continue
        front[q] = {}
        for target in TARGETS:
            if target < ref[q]["floor"]:
                front[q][f"{target:g}"] = f"below the reference's own error ({ref[q]['floor']:.2g})"
                continue
            ok = [r for r in rows if r["errors"][q] is not None and r["errors"][q] <= target
                  and _key(r) != corner]
            best = min(ok, key=lambda r: r["cpu_seconds"]) if ok else None
            front[q][f"{target:g}"] = None if best is None else {
                k: best[k] for k in ("integrator", "dt", "adaptive", "error_tolerance", "vertices",
                                     "cpu_seconds", "wall_seconds", "newton_iterations")}
    return front


def load_rows(path: Path) -> list[dict]:
    """The runs of an earlier pareto.json, or of the JSON lines this script prints while it runs."""
    text = path.read_text()
    if text.lstrip().startswith("{\n"):
        return json.loads(text)["rows"]
    return [json.loads(line) for line in text.splitlines() if line.startswith("{")]


def label(r: dict) -> str:
    text = f"tol {r['error_tolerance']:g}" if r["adaptive"] else f"h {r['dt']:g}"
    return text if r["vertices"] == LIBRARY_MESH else f"{text}, N {r['vertices']}"


TITLES = {"onset_kappa20a": "onset κ20a", "peak_time": "time of the kinetic peak (from the ramp's start)",
          "peak_kinetic": "height of the kinetic peak", "peak_shape": "shape at the kinetic peak (RMS/l)",
          "settled_elastic": "settled ε"}


def plot(rows: list[dict], ref: dict, plan: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    fig, axes = plt.subplots(2, 3, figsize=(16, 9.5), constrained_layout=True)
    peak_corner = tuple(plan["peak"]["corner"])
    style = {("implicit_euler", "fixed"): ("o-", "C0", "implicit Euler, fixed h, N = 150"),
             ("implicit_euler", "adaptive"): ("s--", "C0", "implicit Euler, adaptive, N = 150"),
             ("implicit_euler", "mesh"): ("^", "C0", "implicit Euler, other N"),
             ("generalized_alpha", "fixed"): ("o-", "C3", f"generalized-α ρ∞={RHO}, fixed h, N = 150"),
             ("generalized_alpha", "adaptive"): ("s--", "C3", f"generalized-α ρ∞={RHO}, adaptive, N = 150"),
             ("generalized_alpha", "mesh"): ("^", "C3", f"generalized-α ρ∞={RHO}, other N")}

    def kind(r: dict) -> str:
        return "mesh" if r["vertices"] != LIBRARY_MESH else ("adaptive" if r["adaptive"] else "fixed")

    for ax, q in zip(axes.flat, QUANTITIES):
        for (integ, k), (marker, color, name) in style.items():
            pts = sorted(((r["cpu_seconds"], r["errors"][q], label(r)) for r in rows
                          if r["integrator"] == integ and kind(r) == k and r["errors"][q]
                          and not (q.startswith("peak") and _key(r) == peak_corner)),
                         key=lambda p: p[0])
            if not pts:
                continue
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker, color=color, label=name, ms=5)
            for x, y, text in pts:
                ax.annotate(text, (x, y), textcoords="offset points", xytext=(4, 3), fontsize=6.5,
                            color=color)
        for target in TARGETS:
            ax.axhline(target, color="0.8", lw=0.8, zorder=0)
        ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
        ax.xaxis.set_minor_formatter(NullFormatter())  # 2×10¹, 3×10¹, … collided with the decades
        ax.set_title(TITLES[q] + ("" if converged(ref, q) else "\n(a reference leg did not converge)"),
                     fontsize=10)
        ax.set_xlabel("CPU time of the run [s]")
        ax.set_ylabel("relative error" if q != "peak_shape" else "RMS distance / l")
    axes.flat[-1].axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    axes.flat[-1].legend(handles, labels, loc="center", fontsize=9)
    corner, peak = ref["corner"], ref["peak_corner"]
    fig.suptitle(f"one-crease switch, ramp {RATE}/time: error against cost. References: onset and settled ε "
                 f"Richardson in h and N through generalized-α h = {corner['dt']:g}, "
                 f"N = {corner['vertices']}; "
                 f"the peak generalized-α adaptive {peak['error_tolerance']:g}, N = {peak['vertices']}",
                 fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def analyse(rows: list[dict], plan: dict) -> tuple[dict, list[dict]]:
    """(the reference, the rows with their ``peak_shape_distance`` to the peak corner's shape and
    their ``errors``; the resampled shapes themselves leave the rows, the corner's goes into the
    reference)."""
    by_key = {_key(r): r for r in rows}
    shape = by_key[tuple(plan["peak"]["corner"])]["peak_shape"]
    same_mesh = by_key[library_peak(plan)]["peak_shape"]
    for r in rows:
        x = r.pop("peak_shape", None)
        for name, other, mesh_only in (("peak_shape_distance", shape, False),
                                       ("peak_shape_same_mesh", same_mesh, True)):
            if name not in r:
                usable = x is not None and other is not None and (r["vertices"] == LIBRARY_MESH
                                                                  or not mesh_only)
                r[name] = shape_distance(np.asarray(other), np.asarray(x), r["length"]) if usable else None
    ref = reference(rows, plan)
    ref["peak_shape"]["shape"] = shape
    for r in rows:
        r["errors"] = errors(r, ref)
    return ref, rows


def main(argv: list[str] | None = None) -> dict | None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smaller ladder (about 10 minutes)")
    parser.add_argument("--rows", type=Path, nargs="+", help="redo the analysis on the rows of earlier "
                        "runs (pareto.json, or this script's printed lines, e.g. of several shards)")
    parser.add_argument("--shard", default="0/1", help="K/N: run only the runs whose index is K mod N "
                        "and print their rows (no analysis unless N = 1)")
    args = parser.parse_args(argv)
    plan = ladder(args.quick)
    if args.rows is not None:
        rows = [r for path in args.rows for r in load_rows(path)]
    else:
        k, n = (int(x) for x in args.shard.split("/"))
        rows = []
        for i, (integ, h, tol, vertices) in enumerate(plan["runs"]):
            if i % n == k:
                rows.append(snap_run(integ, h, tol, vertices))
                print(json.dumps(rows[-1]), flush=True)
        if n > 1:
            return None
    ref, rows = analyse(rows, plan)
    result = {"benchmark": "pareto", "machine": platform.platform(), "scene": SCENE,
              "ramp": {"rate": RATE, "kappa_max": KAPPA_MAX, "hold": HOLD, "settle": SETTLE},
              "quick": args.quick, "reference": ref, "fitted_orders": fitted_orders(rows, ref, plan),
              "pareto": pareto(rows, ref, plan), "rows": rows}
    RESULTS.mkdir(parents=True, exist_ok=True)
    name = "pareto_quick" if args.quick else "pareto"
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    plot(rows, ref, plan, RESULTS / f"{name}.png")
    return result


if __name__ == "__main__":
    main()
