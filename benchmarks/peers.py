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
Each code runs a ladder of resolutions (edges, step), coarse to fine, over two periods; for each target
accuracy (``--targets``, default 1 % and 0.3 %) the first rung whose errors are all below it is the code's
matched-accuracy result, and its wall time per simulated second (after a warm-up run, so JIT compilation
is not counted) is compared with ours at the same target.

PyElastica is explicit (position Verlet): its step is bounded by the stretch wave and the shear-rotation
mode, dt = ¼ min(h, r)/√(EA/μ) (r the section radius; larger steps diverged here).
dismech-newton (``DiSMechSolver``, strain-space ADMM, float32, θ = ½: implicit midpoint) runs on the CPU
device. Its 0.1.0.post4 release does not import on Python 3.11 (``Slots | None`` on a Warp struct is
evaluated at class creation); :func:`import_dismech` gives Warp's ``Struct`` an ``__or__`` for the length of
the import only. A peer that is not installed is reported as such and the rest still runs.

Writes benchmarks/results/peers.json and peers.png. Usage:
    pip install -e '.[peers]'; python benchmarks/peers.py [--quick] [--target 0.01]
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


LADDERS = {  # (edges, steps per period), coarse to fine
    "cantilever": [(10, 25), (20, 25), (20, 50), (40, 50), (40, 100), (80, 100), (160, 200)],
    "ring": [(24, 25), (24, 50), (48, 50), (48, 100), (96, 100), (192, 200)],
}
#: PyElastica's step is set by stability, not by the ladder: its rungs refine the mesh only
#: (50 samples per period for the fit).
EXPLICIT_LADDERS = {
    "cantilever": [(10, 50), (20, 50), (40, 50), (80, 50), (160, 50)],
    "ring": [(24, 50), (48, 50), (96, 50), (192, 50)],
}


# -- the problems' analytic answers and the fits ---------------------------------------------------
def cantilever_reference(edges: int) -> dict:
    span = 1.0 - 0.5 / edges
    omega = 1.8751 ** 2 * math.sqrt(EI / (MU * span ** 4))
    return {"omega": omega, "sag": MU * GRAVITY * span ** 4 / (8.0 * EI), "period": 2 * math.pi / omega}


def ring_reference() -> dict:
    n = 2
    omega = math.sqrt(EI / (MU * RADIUS ** 4) * n * n * (n * n - 1) ** 2 / (n * n + 1))
    return {"omega": omega, "period": 2 * math.pi / omega}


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


# -- the codes: each run(problem, edges, steps_per_period) returns (t, y, wall, simulated) -----------
class Dersim:
    name = "dersim"

    def available(self) -> str | None:
        return None

    def run(self, problem: str, edges: int, per_period: int, periods: float) -> tuple:
        from dersim.simulation import Simulation
        from scenarios.build import scene_from_dict

        closed = problem == "ring"
        ref = ring_reference() if closed else cantilever_reference(edges)
        h = ref["period"] / per_period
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
    ladders = EXPLICIT_LADDERS

    def available(self) -> str | None:
        try:
            import elastica  # noqa: F401
        except Exception as exc:  # noqa: BLE001
            return f"import elastica failed: {exc!r}"
        return None

    def run(self, problem: str, edges: int, per_period: int, periods: float) -> tuple:
        import elastica as ea

        class Collection(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.CallBacks):
            pass

        closed = problem == "ring"
        ref = ring_reference() if closed else cantilever_reference(edges)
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
        # explicit stability: a quarter of the stretch wave's crossing time of an edge, or of the section
        # radius (the shear-rotation mode's frequency is ≈ √(GA/(ρI)) ∝ c/r, independent of the mesh)
        h_wave = 0.25 * min(1.0 / edges, r) / math.sqrt(stretch_rigidity(problem) / MU)
        substeps = max(1, int(math.ceil(ref["period"] / per_period / h_wave)))
        dt = ref["period"] / per_period / substeps
        samples = int(round(periods * per_period))
        t, y = [], []
        now = np.float64(0.0)
        start = time.perf_counter()
        for _ in range(samples):
            for _ in range(substeps):
                now = stepper.step(system, now, np.float64(dt))
            t.append(float(now))
            y.append(measure())
        wall = time.perf_counter() - start
        return np.array(t), np.array(y), wall, samples * substeps * dt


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

    def run(self, problem: str, edges: int, per_period: int, periods: float) -> tuple:
        import warp as wp

        dm, newton = import_dismech()
        closed = problem == "ring"
        ref = ring_reference() if closed else cantilever_reference(edges)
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
        h = ref["period"] / per_period
        steps = int(round(periods * per_period))
        t, y = [], []
        start = time.perf_counter()
        for k in range(steps):
            solver.step(s0, s1, None, None, h)
            s0, s1 = s1, s0
            t.append((k + 1) * h)
            y.append(measure(s0))
        wall = time.perf_counter() - start
        return np.array(t), np.array(y), wall, steps * h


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


def study(code, problem: str, targets: list[float], periods: float, repeats: int, log) -> dict:
    """Run code's ladder for problem until the finest target is met; the first rung meeting each target.
    Each rung runs ``repeats`` times: the accuracy is the first run's (runs are deterministic), the wall
    time the median."""
    rows, matched = [], {}
    ladder = getattr(code, "ladders", LADDERS)[problem]
    code.run(problem, *ladder[0], 0.2)  # warm-up: JIT compilation is not timed
    for edges, per_period in ladder:
        t, y, wall, simulated = code.run(problem, edges, per_period, periods)
        walls = [wall] + [code.run(problem, edges, per_period, periods)[2] for _ in range(repeats - 1)]
        wall = statistics.median(walls)
        row = {"edges": edges, "steps_per_period": per_period, "wall_s": wall, "simulated_s": simulated,
               "wall_per_simulated_s": wall / simulated, **accuracy(problem, edges, t, y)}
        row["error"] = max(row["omega_error"], row.get("sag_error", 0.0))
        rows.append(row)
        log(f"  {code.name:15s} {problem:10s} edges={edges:4d} per_period={per_period:4d} "
            f"ω err={row['omega_error']:.2e} sag err={row.get('sag_error', 0.0):.2e} "
            f"wall/sim s={row['wall_per_simulated_s']:.3g}")
        for target in targets:
            if str(target) not in matched and row["error"] <= target:
                matched[str(target)] = row
        if len(matched) == len(targets) or row["wall_s"] > 120.0:
            break
    return {"matched": matched, "ladder": rows}


def peer_table(payload: dict) -> list[dict]:
    """One row per (problem, target, code): the matched rung and its time ratio to dersim's."""
    table = []
    for problem in LADDERS:
        for target in payload["targets"]:
            base = payload["codes"].get("dersim", {}).get(problem, {}).get("matched", {}).get(str(target))
            for name, res in payload["codes"].items():
                m = res[problem]["matched"].get(str(target))
                table.append({
                    "problem": problem, "target": target, "code": name,
                    "edges": m and m["edges"], "steps_per_period": m and m["steps_per_period"],
                    "omega_error": m and m["omega_error"], "sag_error": m and m.get("sag_error"),
                    "wall_per_simulated_s": m and m["wall_per_simulated_s"],
                    "ratio_to_dersim": (m["wall_per_simulated_s"] / base["wall_per_simulated_s"])
                    if (m and base) else None})
    return table


ERROR_LABELS = {"cantilever": "max relative error of ω₁ and the sag", "ring": "relative error of ω₂"}
"""The y-axis of each panel: what the ladder's error measures on that problem (module docstring)."""


def peers_figure(payload: dict):
    """Error against wall time per simulated second, one panel per problem, one line per code; the
    dotted lines are the target accuracies at which the codes are compared."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, problem in zip(axes, ("cantilever", "ring")):
        for name, res in payload["codes"].items():
            ladder = res.get(problem, {}).get("ladder", [])
            if not ladder:
                continue
            ax.loglog([r["wall_per_simulated_s"] for r in ladder], [r["error"] for r in ladder], "o-",
                      label=name)
        for k, target in enumerate(payload["targets"]):
            ax.axhline(target, color="k", ls=":", lw=1,
                       label="target accuracies (matched-accuracy comparison)" if k == 0 else None)
        ax.set_xlabel("wall seconds per simulated second")
        ax.set_ylabel(ERROR_LABELS[problem])
        ax.set_title(problem)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot(payload: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = peers_figure(payload)
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    parser.add_argument("--quick", action="store_true", help="one period, one repeat, 1 %% only")
    parser.add_argument("--targets", default="0.01,0.003", help="matched accuracies (relative errors)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per rung (median)")
    parser.add_argument("--codes", default="dersim,PyElastica,dismech-newton")
    args = parser.parse_args(argv)
    periods = 1.0 if args.quick else 2.0
    targets = [0.01] if args.quick else [float(x) for x in args.targets.split(",")]
    repeats = 1 if args.quick else max(1, args.repeats)
    codes = [c for c in (Dersim(), PyElastica(), Dismech()) if c.name in args.codes.split(",")]
    payload = {"benchmark": "peers", "machine": platform.platform(), "python": platform.python_version(),
               "targets": targets, "periods": periods, "repeats": repeats, "versions": versions(),
               "codes": {}, "unavailable": {}}
    for code in codes:
        why = code.available()
        if why is not None:
            payload["unavailable"][code.name] = why
            print(f"{code.name}: not run ({why})")
            continue
        payload["codes"][code.name] = {p: study(code, p, targets, periods, repeats, print) for p in LADDERS}
    payload["table"] = peer_table(payload)
    for row in payload["table"]:
        print(json.dumps(row))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "peers.json").write_text(json.dumps(payload, indent=2) + "\n")
    plot(payload, RESULTS / "peers.png")
    return payload


if __name__ == "__main__":
    main()
