"""Speed against the peers: dersim, PyElastica and dismech-newton on the same two problems, in one run.

Problems (nondimensional: length 1, mass per unit length μ = 1, EI = GJ = 1 about both axes, a circular
section of radius r, so EA = 4 EI/r²; r = 0.02 for the cantilever, 0.005 for the ring, slender enough that
PyElastica's shear and rotary inertia (Timoshenko terms, absent in DER) move the frequencies by < 0.2 %):
  cantilever — a rod clamped at one end, released straight under weak gravity g = 0.08 (−z). The tip
               oscillates about the static sag w = g L⁴/(8 EI) at ω₁ = 1.8751² √(EI/(μ L⁴)). Every code
               clamps its first edge (two nodes and the edge frame), so the continuum clamp sits at h/2 and
               the free span is L = 1 − h/2 (h the edge length). Accuracy: the error of the fitted ω₁ and of
               the fitted mean sag against these.
  ring       — a free closed ring of circumference 1 (R = 1/2π), stress free, started with the velocity
               of its inextensible in-plane n = 2 mode (v_r = A cos 2φ, v_φ = −(A/2) sin 2φ, A = 10⁻³).
               ω₂² = (EI/(μ R⁴)) n²(n² − 1)²/(n² + 1). Accuracy: the error of the fitted ω₂.
The comparison is made fair in four ways (issue 15, item 2):
  (a) the step: every code's step on every mesh is the largest found by one search — start from a step
      at which the code is accurate in time (the implicit codes: a hundredth of the period; PyElastica,
      explicit: ¼ min(h, r)/√(EA/μ), the stretch wave's and the shear-rotation mode's crossing time),
      double it until the run diverges or misses the target, then back off to the last step that met it
      and try once more at √2 times that;
  (b) the timed runs of the matched configurations are interleaved, the order rotated every repeat, so
      the machine's load falls on every code alike (the search's runs are not timed);
  (c) a matched result must hold under refinement: for each target the matched mesh is the first of the
      ladder from which every finer mesh also meets the target (each at its own searched step; on every
      mesh the search's smaller steps met it too); a match on the ladder's finest mesh is flagged, its
      refinement not checked;
  (d) each code's precision and device are recorded next to its ratios (:data:`CODE_FACTS`).

Writes benchmarks/results/peers.json and peers.png. Usage:
    pip install -e '.[peers]'; python benchmarks/peers.py [--quick] [--targets 0.01,0.003] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import math
import platform
import statistics
import time
import typing
from pathlib import Path

import numpy as np

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")

EI, GJ, MU = 1.0, 1.0, 1.0
SECTION_RADIUS = {"cantilever": 0.02, "ring": 0.005}
GRAVITY = 0.08
AMPLITUDE = 1.0e-3
RADIUS = 1.0 / (2.0 * math.pi)


def stretch_rigidity(problem: str) -> float:
    """EA of the circular section: 4 EI/r²."""
    return 4.0 * EI / SECTION_RADIUS[problem] ** 2


MESHES = {  # edges, coarse to fine
    "cantilever": [10, 20, 40, 80],
    "ring": [24, 48, 96, 192],
}
QUICK_MESHES = {"cantilever": [10, 20, 40], "ring": [24, 48, 96]}
IMPLICIT_START = 100
"""The implicit codes' search starts at this many steps per period (the implicit midpoint rule's period
error there is (2π/100)²/12 = 3.3×10⁻⁴, below every target)."""
MIN_STEPS_PER_PERIOD = 4.0
"""The search stops doubling below this many steps per period (the harmonic fit needs samples)."""
SAMPLES_PER_PERIOD = 50
"""PyElastica's recorded samples per period (its steps are far finer)."""
DIVERGED = 1.0
"""A measured displacement beyond this (length units) is a diverged run: it is stopped."""

CODE_FACTS = {
    "dersim": {"precision": "float64", "device": "CPU (its target)",
               "method": "DER, implicit midpoint (Newton, sparse direct solve)"},
    "dismech-newton": {"precision": "float32", "device": "CPU (a GPU-oriented Warp/Newton code)",
                       "method": "DiSMech strain-space ADMM, 10 iterations a step, θ = ½"},
    "PyElastica": {"precision": "float64", "device": "CPU (numba; its target)",
                   "method": "Cosserat rod, position Verlet (explicit)"},
}
"""What each code's ratio is measured with: its arithmetic precision, the device it ran on and its method."""


# -- the problems' analytic answers and the fits ---------------------------------------------------
def cantilever_reference(edges: int) -> dict:
    span = 1.0 - 0.5 / edges
    omega = 1.8751 ** 2 * math.sqrt(EI / (MU * span ** 4))
    return {"omega": omega, "sag": MU * GRAVITY * span ** 4 / (8.0 * EI), "period": 2 * math.pi / omega}


def ring_reference() -> dict:
    n = 2
    omega = math.sqrt(EI / (MU * RADIUS ** 4) * n * n * (n * n - 1) ** 2 / (n * n + 1))
    return {"omega": omega, "period": 2 * math.pi / omega}


def reference(problem: str, edges: int) -> dict:
    """The analytic answer (ω, period, and the sag for the cantilever) of ``problem`` on ``edges`` edges."""
    return ring_reference() if problem == "ring" else cantilever_reference(edges)


def fit_harmonic(t: np.ndarray, y: np.ndarray, omega_guess: float) -> tuple[float, float]:
    """(ω, mean) of the least-squares fit y ≈ c0 + c1 cos ωt + c2 sin ωt (ω by a scan, then golden section)."""
    from scipy.optimize import minimize_scalar

    def residual(w: float) -> float:
        basis = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
        coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
        return float(np.sum((basis @ coef - y) ** 2))

    grid = omega_guess * np.linspace(0.7, 1.3, 121)
    best = grid[int(np.argmin([residual(w) for w in grid]))]
    w = minimize_scalar(residual, bracket=None, bounds=(best - 0.006 * omega_guess, best + 0.006 * omega_guess),
                        method="bounded", options={"xatol": 1e-10 * omega_guess}).x
    basis = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(w), float(coef[0])


def ring_mode_velocity(x: np.ndarray) -> np.ndarray:
    """(N, 3) in-plane n = 2 inextensible mode velocity at ring positions x (N, 3) about the origin."""
    phi = np.arctan2(x[:, 1], x[:, 0])
    er = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
    ephi = np.column_stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)])
    return AMPLITUDE * (np.cos(2 * phi)[:, None] * er - 0.5 * np.sin(2 * phi)[:, None] * ephi)


def ring_mode_amplitude(x: np.ndarray) -> float:
    """Projection of the radial displacement of ring positions x (N, 3) onto cos 2φ."""
    c = x.mean(axis=0)
    d = x - c
    phi = np.arctan2(d[:, 1], d[:, 0])
    return float(np.mean((np.linalg.norm(d[:, :2], axis=1) - RADIUS) * np.cos(2 * phi)) * 2.0)


# -- the codes: start_step(problem, edges); run(problem, edges, h, periods) -> (t, y, wall, simulated) ---
class Dersim:
    name = "dersim"

    def available(self) -> str | None:
        return None

    def start_step(self, problem: str, edges: int) -> float:
        return reference(problem, edges)["period"] / IMPLICIT_START

    def run(self, problem: str, edges: int, h: float, periods: float) -> tuple:
        from dersim.simulation import Simulation
        from scenarios.build import scene_from_dict

        closed = problem == "ring"
        ref = reference(problem, edges)
        data = {"rod": {"closed": closed, "length": 1.0, "vertices": edges if closed else edges + 1},
                "section": {"a": EI, "b": EI, "stretch_stiffness": stretch_rigidity(problem),
                            "width": 2 * SECTION_RADIUS[problem]},
                "rest": {"overcurvature": 1.0 if closed else 0.0},
                "initial": {"shape": "circle" if closed else "straight"},
                "effects": {"enabled": ["stretch", "bend", "twist"] + ([] if closed else ["gravity"])},
                "time": {"duration": periods * ref["period"], "dt": h, "integrator": "implicit_midpoint",
                         "adaptive": False},
                "output": {"logs": [], "stride": 1}}
        if closed:
            data["boundary"] = {"pin_rigid_modes": False}
        else:
            data["effects"]["gravity"] = [0.0, 0.0, -GRAVITY]
            data["boundary"] = {"clamp": [{"end": "start"}]}
        sim = Simulation(scene_from_dict(data, name=f"peers_{problem}"))
        model = sim.model
        if closed:
            x = model.positions(sim.q)
            centre = x.mean(axis=0)
            model.positions(sim.v)[:] = ring_mode_velocity(x - centre)
            measure = lambda: ring_mode_amplitude(model.positions(sim.q))  # noqa: E731
        else:
            measure = lambda: -float(model.positions(sim.q)[-1, 2])  # noqa: E731
        t, y = [], []

        def record(s) -> None:
            if s.t > 0.0:
                t.append(s.t)
                y.append(measure())

        sim.on_frame = record
        start = time.perf_counter()
        sim.run()  # the product's loop: a step whose Newton fails is retried at half the size
        wall = time.perf_counter() - start
        return np.array(t), np.array(y), wall, sim.t


class PyElastica:
    name = "PyElastica"

    def available(self) -> str | None:
        try:
            import elastica  # noqa: F401
        except Exception as exc:  # noqa: BLE001
            return f"import elastica failed: {exc!r}"
        return None

    def start_step(self, problem: str, edges: int) -> float:
        """¼ of the stretch wave's crossing time of an edge or of the section radius (the shear-rotation
        mode's frequency is ≈ √(GA/(ρI)) ∝ c/r, independent of the mesh)."""
        return 0.25 * min(1.0 / edges, SECTION_RADIUS[problem]) / math.sqrt(stretch_rigidity(problem) / MU)

    def run(self, problem: str, edges: int, h: float, periods: float) -> tuple:
        import elastica as ea

        class Collection(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.CallBacks):
            pass

        closed = problem == "ring"
        ref = reference(problem, edges)
        r = SECTION_RADIUS[problem]
        area, inertia = math.pi * r * r, math.pi * r ** 4 / 4
        E = EI / inertia
        kwargs = dict(base_radius=r, density=MU / area, youngs_modulus=E, shear_modulus=E / 2.0)  # GJ = EI
        system = Collection()
        if closed:
            rod = ea.CosseratRod.ring_rod(edges, np.zeros(3), np.array([0.0, 0.0, 1.0]),
                                          np.array([1.0, 0.0, 0.0]), 1.0, **kwargs)
        else:
            rod = ea.CosseratRod.straight_rod(edges, np.zeros(3), np.array([1.0, 0.0, 0.0]),
                                              np.array([0.0, 0.0, 1.0]), 1.0, **kwargs)
        system.append(rod)
        if closed:
            x = rod.position_collection[:, :edges].T
            rod.velocity_collection[:, :edges] = ring_mode_velocity(x).T
            measure = lambda: ring_mode_amplitude(rod.position_collection[:, :edges].T)  # noqa: E731
        else:
            system.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                                        constrained_director_idx=(0,))
            system.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0.0, 0.0, -GRAVITY]))
            measure = lambda: -float(rod.position_collection[2, -1])  # noqa: E731
        system.finalize()
        stepper = ea.PositionVerlet()
        steps = int(round(periods * ref["period"] / h))
        stride = max(1, int(round(ref["period"] / SAMPLES_PER_PERIOD / h)))
        t, y = [], []
        now, dt = np.float64(0.0), np.float64(h)
        start = time.perf_counter()
        for k in range(1, steps + 1):
            now = stepper.step(system, now, dt)
            if k % stride == 0 or k == steps:
                t.append(float(now))
                y.append(measure())
                if not abs(y[-1]) < DIVERGED:  # NaN or runaway: diverged, stop here
                    break
        wall = time.perf_counter() - start
        return np.array(t), np.array(y), wall, float(now)


def import_dismech():
    """Import dismech_newton on Python 3.11: its contact module annotates ``-> Slots | None`` where ``Slots``
    is a Warp struct (a ``warp.codegen.Struct`` instance, which has no ``|``). Give that class an ``__or__``
    returning ``typing.Any`` while the package imports, then remove it again."""
    import warp as wp

    struct_type = type(wp.struct(type("Probe", (), {"__annotations__": {"x": wp.float32}})))
    patched = "__or__" not in vars(struct_type)
    if patched:
        struct_type.__or__ = lambda self, other: typing.Any
        struct_type.__ror__ = lambda self, other: typing.Any
    try:
        import dismech_newton
        import newton
    finally:
        if patched:
            del struct_type.__or__, struct_type.__ror__
    return dismech_newton, newton


class Dismech:
    name = "dismech-newton"

    def available(self) -> str | None:
        try:
            import_dismech()
        except Exception as exc:  # noqa: BLE001
            return f"import dismech_newton failed: {exc!r}"
        return None

    def start_step(self, problem: str, edges: int) -> float:
        return reference(problem, edges)["period"] / IMPLICIT_START

    def run(self, problem: str, edges: int, h: float, periods: float) -> tuple:
        import warp as wp

        dm, newton = import_dismech()
        closed = problem == "ring"
        ref = reference(problem, edges)
        r, ea = SECTION_RADIUS[problem], stretch_rigidity(problem)
        rigidities = dict(radius=r, stretch_rigidity=ea, shear_rigidity=ea, bend_rigidity=EI, twist_rigidity=GJ)
        builder = newton.ModelBuilder(gravity=(0.0, 0.0, 0.0 if closed else -GRAVITY))
        if closed:
            phi = np.linspace(0.0, 2 * math.pi, edges + 1)
            points = RADIUS * np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
            points[-1] = points[0]
            rod = newton.Rod(points, closed=True, **rigidities)
        else:
            rod = newton.Rod.create_straight((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0, segment_count=edges,
                                             **rigidities)
        cfg = newton.ModelBuilder.ShapeConfig(density=MU / (math.pi * r * r))
        handles = dm.add_rod(builder, rod, cfg=cfg, proxies=False)
        if not closed:
            dm.fix_segment(builder, edge=handles[0])
        if closed:
            x0 = np.asarray(builder.particle_q, dtype=np.float64)
            builder.particle_qd = [wp.vec3(*v) for v in ring_mode_velocity(x0)]
        model = builder.finalize(device="cpu")
        solver = dm.DiSMechSolver(model, theta=0.5, self_contact=False)
        s0, s1 = model.state(), model.state()
        dm.flatten_state(s0)
        dm.flatten_state(s1)
        if closed:
            measure = lambda s: ring_mode_amplitude(s.particle_q.numpy().astype(np.float64))  # noqa: E731
        else:
            measure = lambda s: -float(s.particle_q.numpy()[-1, 2])  # noqa: E731
        steps = int(round(periods * ref["period"] / h))
        t, y = [], []
        start = time.perf_counter()
        for k in range(steps):
            solver.step(s0, s1, None, None, h)
            s0, s1 = s1, s0
            t.append((k + 1) * h)
            y.append(measure(s0))
            if not abs(y[-1]) < DIVERGED:
                break
        wall = time.perf_counter() - start
        return np.array(t), np.array(y), wall, t[-1]


# -- the study -------------------------------------------------------------------------------------
def accuracy(problem: str, edges: int, t: np.ndarray, y: np.ndarray) -> dict:
    if not np.all(np.isfinite(y)):
        return {"omega_error": math.inf, "sag_error": math.inf}
    if problem == "ring":
        ref = ring_reference()
        omega, _ = fit_harmonic(t, y, ref["omega"])
        return {"omega": omega, "omega_ref": ref["omega"], "omega_error": abs(omega / ref["omega"] - 1)}
    ref = cantilever_reference(edges)
    omega, mean = fit_harmonic(t, y, ref["omega"])
    return {"omega": omega, "omega_ref": ref["omega"], "omega_error": abs(omega / ref["omega"] - 1),
            "sag": mean, "sag_ref": ref["sag"], "sag_error": abs(mean / ref["sag"] - 1)}


def rung(code, problem: str, edges: int, h: float, periods: float) -> dict:
    """One untimed run of ``code`` at (edges, step h): its errors (inf when it diverged or stopped early)."""
    ref = reference(problem, edges)
    try:
        t, y, wall, simulated = code.run(problem, edges, h, periods)
    except (RuntimeError, FloatingPointError) as exc:  # e.g. dersim's Newton failing at every retry
        print(f"  {code.name}: {problem} edges={edges} dt={h:.3g} failed: {exc}")
        t, y, wall, simulated = np.zeros(0), np.zeros(0), math.nan, 0.0
    complete = simulated >= periods * ref["period"] - 0.51 * h and np.all(np.isfinite(y))  # steps round
    errors = accuracy(problem, edges, t, y) if complete else {"omega_error": math.inf, "sag_error": math.inf}
    row = {"edges": edges, "dt": h, "steps_per_period": ref["period"] / h, "wall_s": wall,
           "simulated_s": simulated, "wall_per_simulated_s": wall / simulated if simulated > 0 else math.inf,
           "diverged": not complete, **errors}
    row["error"] = max(row["omega_error"], row.get("sag_error", 0.0))
    return row


def search_steps(code, problem: str, edges: int, targets: list[float], periods: float, log) -> dict:
    """The step search on one mesh (module docstring, (a)): double from the code's start step until the
    run diverges, misses the loosest target or falls below ``MIN_STEPS_PER_PERIOD``; for each target, the
    largest step before the first miss, then one try at √2 times it. Returns the runs and, per target,
    the chosen run (None when the start step already misses)."""
    loosest = max(targets)
    runs, h = [], code.start_step(problem, edges)
    while True:
        row = rung(code, problem, edges, h, periods)
        runs.append(row)
        log(f"  {code.name:15s} {problem:10s} edges={edges:4d} dt={h:.3g} ({row['steps_per_period']:.4g}/period) "
            f"error={row['error']:.3e}{' diverged' if row['diverged'] else ''}")
        if row["error"] > loosest or row["steps_per_period"] / 2.0 < MIN_STEPS_PER_PERIOD:
            break
        h *= 2.0
    chosen = {}
    for target in targets:
        passing = []
        for row in runs:
            if row["error"] > target:
                break
            passing.append(row)
        if not passing:
            chosen[str(target)] = None
            continue
        best = passing[-1]
        if len(passing) < len(runs) or runs[-1]["error"] > target:  # a miss above: back off and try √2
            trial = next((r for r in runs if r["dt"] == best["dt"] * math.sqrt(2.0)), None)
            if trial is None and best["steps_per_period"] / math.sqrt(2.0) >= MIN_STEPS_PER_PERIOD:
                trial = rung(code, problem, edges, best["dt"] * math.sqrt(2.0), periods)
                runs.append(trial)
                log(f"  {code.name:15s} {problem:10s} edges={edges:4d} dt={trial['dt']:.3g} (back-off) "
                    f"error={trial['error']:.3e}{' diverged' if trial['diverged'] else ''}")
            if trial is not None and trial["error"] <= target:
                best = trial
        chosen[str(target)] = best
    return {"edges": edges, "runs": runs, "chosen": chosen}


def match_under_refinement(meshes: list[dict], target: float) -> dict | None:
    """The matched configuration for ``target`` (module docstring, (c)): on the coarsest mesh possible,
    the largest step whose every finer rung also meets the target — every run of that mesh and of each
    finer mesh at as many or more steps per period (a run that diverged marks a stability limit, not an
    accuracy, and is left out), each finer mesh having met the target somewhere. ``finest`` marks a match
    on the ladder's last mesh, with nothing finer to check; ``finer_errors`` are the finer meshes' errors
    at the same or the next finer step."""
    key = str(target)

    def finer_rungs(j: int, spp: float) -> list[dict]:
        return [r for r in meshes[j]["runs"] if not r["diverged"] and r["steps_per_period"] >= spp * (1 - 1e-9)]

    for i, mesh in enumerate(meshes):
        if any(m["chosen"][key] is None for m in meshes[i:]):
            continue
        passing = sorted((r for r in mesh["runs"] if r["error"] <= target), key=lambda r: r["steps_per_period"])
        for cand in passing:  # largest step first
            spp = cand["steps_per_period"]
            rungs = [finer_rungs(j, spp) for j in range(i, len(meshes))]
            if all(r["error"] <= target for rs in rungs for r in rs):
                nearest = [min(rs, key=lambda r: r["steps_per_period"])["error"] if rs else None
                           for rs in rungs[1:]]
                return {**cand, "finest": i == len(meshes) - 1, "finer_errors": nearest}
    return None


def study(code, problem: str, meshes: list[int], targets: list[float], periods: float, log) -> dict:
    """Every mesh's step search, and for each target the matched configuration (untimed here)."""
    code.run(problem, meshes[0], code.start_step(problem, meshes[0]), 0.2)  # warm-up: JIT not timed
    searched = [search_steps(code, problem, edges, targets, periods, log) for edges in meshes]
    matched = {str(t): match_under_refinement(searched, t) for t in targets}
    ladder = [row for mesh in searched for row in mesh["runs"] if not row["diverged"]]
    return {"meshes": searched, "matched": matched, "ladder": ladder}


def time_interleaved(codes: dict, payload: dict, periods: float, repeats: int, log) -> None:
    """Time every matched configuration ``repeats`` times, all codes' runs interleaved and the order
    rotated by one each repeat (module docstring, (b)); the median wall goes into each matched entry."""
    configs = {}
    for name, res in payload["codes"].items():
        for problem, study_ in res.items():
            for m in study_["matched"].values():
                if m is not None:
                    configs.setdefault((name, problem, m["edges"], m["dt"]), []).append(m)
    order = list(configs)
    walls = {key: [] for key in order}
    load = [os.getloadavg()[0]]
    for k in range(repeats):
        for key in order[k % len(order):] + order[:k % len(order)] if order else []:
            name, problem, edges, h = key
            _, _, wall, simulated = codes[name].run(problem, edges, h, periods)
            walls[key].append(wall / simulated)
            load.append(os.getloadavg()[0])
            log(f"  timed {k + 1}/{repeats} {name:15s} {problem:10s} edges={edges:4d} dt={h:.3g} "
                f"wall/sim s={walls[key][-1]:.3g}")
    for key, entries in configs.items():
        for m in entries:
            m["timed_wall_per_simulated_s"] = walls[key]
            m["wall_per_simulated_s"] = statistics.median(walls[key])
    payload["load_average_1min"] = {"min": min(load), "median": statistics.median(load), "max": max(load)}


def peer_table(payload: dict) -> list[dict]:
    """One row per (problem, target, code): the matched configuration, its precision and device, and its
    time ratio to dersim's."""
    table = []
    for problem in MESHES:
        for target in payload["targets"]:
            base = payload["codes"].get("dersim", {}).get(problem, {}).get("matched", {}).get(str(target))
            for name, res in payload["codes"].items():
                m = res[problem]["matched"].get(str(target))
                table.append({
                    "problem": problem, "target": target, "code": name, **CODE_FACTS[name],
                    "edges": m and m["edges"], "dt": m and m["dt"],
                    "steps_per_period": m and m["steps_per_period"],
                    "omega_error": m and m["omega_error"], "sag_error": m and m.get("sag_error"),
                    "finer_errors": m and m["finer_errors"], "finest_mesh": m and m["finest"],
                    "wall_per_simulated_s": m and m["wall_per_simulated_s"],
                    "timed_wall_per_simulated_s": m and m.get("timed_wall_per_simulated_s"),
                    "ratio_to_dersim": (m["wall_per_simulated_s"] / base["wall_per_simulated_s"])
                    if (m and base) else None})
    return table


CODE_COLORS = {"dersim": "C0", "PyElastica": "C1", "dismech-newton": "C2"}
"""One colour per code in both panels."""
ERROR_LABELS = {"cantilever": "max relative error of ω₁ and the sag", "ring": "relative error of ω₂"}
"""The y-axis of each panel: what the ladder's error measures on that problem (module docstring)."""


def peers_figure(payload: dict):
    """Error against wall time per simulated second, one panel per problem: every search run as a dot
    (untimed: wall as it happened), the matched configurations' interleaved median as an open circle;
    the dotted lines are the target accuracies at which the codes are compared."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, problem in zip(axes, ("cantilever", "ring")):
        for name, res in payload["codes"].items():
            ladder = res.get(problem, {}).get("ladder", [])
            if not ladder:
                continue
            color = CODE_COLORS.get(name)
            ax.loglog([r["wall_per_simulated_s"] for r in ladder], [r["error"] for r in ladder], ".", alpha=0.5,
                      color=color, label=f"{name} ({CODE_FACTS.get(name, {}).get('precision', '?')}, search runs)")
            timed = [m for m in res[problem].get("matched", {}).values() if m and "timed_wall_per_simulated_s" in m]
            if timed:
                ax.loglog([m["wall_per_simulated_s"] for m in timed], [m["error"] for m in timed], "o", ms=9,
                          mfc="none", color=color, label=f"{name}: matched, timed interleaved")
        for k, target in enumerate(payload["targets"]):
            ax.axhline(target, color="k", ls=":", lw=1,
                       label="target accuracies (matched-accuracy comparison)" if k == 0 else None)
        ax.set_xlabel("wall seconds per simulated second")
        ax.set_ylabel(ERROR_LABELS[problem])
        ax.set_title(problem)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot(payload: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = peers_figure(payload)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def finite_json(value):
    """``value`` with every non-finite float (a diverged run's error) replaced by None: strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("dersim", "pyelastica", "dismech-newton", "newton", "warp-lang", "numba", "numpy", "scipy"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="one period, one repeat, 1 %% only, the three coarsest meshes")
    parser.add_argument("--targets", default="0.01,0.003", help="matched accuracies (relative errors)")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved timed runs per configuration")
    parser.add_argument("--codes", default="dersim,PyElastica,dismech-newton")
    args = parser.parse_args(argv)
    periods = 1.0 if args.quick else 2.0
    targets = [0.01] if args.quick else [float(x) for x in args.targets.split(",")]
    repeats = 1 if args.quick else max(1, args.repeats)
    meshes = QUICK_MESHES if args.quick else MESHES
    codes = {c.name: c for c in (Dersim(), PyElastica(), Dismech()) if c.name in args.codes.split(",")}
    payload = {"benchmark": "peers", "machine": platform.platform(), "python": platform.python_version(),
               "targets": targets, "periods": periods, "repeats": repeats, "meshes": meshes,
               "implicit_start_steps_per_period": IMPLICIT_START, "versions": versions(),
               "facts": CODE_FACTS, "codes": {}, "unavailable": {}}
    for name, code in list(codes.items()):
        why = code.available()
        if why is not None:
            payload["unavailable"][name] = why
            print(f"{name}: not run ({why})")
            del codes[name]
            continue
        payload["codes"][name] = {p: study(code, p, meshes[p], targets, periods, print) for p in meshes}
    time_interleaved(codes, payload, periods, repeats, print)
    payload["table"] = peer_table(payload)
    for row in payload["table"]:
        print(json.dumps(row))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "peers.json").write_text(json.dumps(finite_json(payload), indent=2) + "\n")
    plot(payload, RESULTS / "peers.png")
    return payload


if __name__ == "__main__":
    main()
