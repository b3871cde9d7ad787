"""The one-crease snap as the peer benchmark: dersim against PyElastica on ``annulus_1crease_switch``.

The scene (scenarios/library/annulus_1crease_switch.toml, docs/scenes.md): a closed strip of length 1 with
one 90° crease at s = ½ (Δ of eq. (1), C = 0.002), overcurvature O_c = 0.7, a = EI1/GJ ≈ 274.68 (in-plane),
b = EI2/GJ ≈ 0.6867 (the crease's and the actuation's), GJ = 1, EA/GJ = 10⁶, mass per length 1,
rotational inertia (w² + t²)/12 per length, Rayleigh mass damping α = 2 on every degree of freedom. It
starts at rest in the static inverted state; κ20a, the added turning of the boxcar segment [¾, 5⁄4]
opposite the crease, ramps 0 → 10 over t ∈ [0, 10], holds to 11, returns to 0 at 14; the run ends at 17.
The state snaps (a fold) near κ20a ≈ 7.1 and settles on the folded branch.

Measured, the same way for both codes, from their trace (t, κ20a, ε, kinetic energy) sampled every
``SAMPLE`` time units: the **onset** is the elastic energy's maximum (a parabola through the three samples
around it) before the kinetic energy's peak during the ramp; the **settled ε** is ε = ½∫[a(κ1 − κ10)² +
b(κ2 − κ20 − κ20a Δ)² + τ²] ds at t = 17. References: the onset of dersim at its finest settings here
(``REFERENCE``), the settled ε of the statics' folded state at κ20a = 0 (continuum collocation).

PyElastica 1.0 builds the same rod as a ``CosseratRod.ring_rod`` from dersim's initial state (positions,
material directors d1 = surface normal, d2 = width, d3 = tangent), with the bend matrix diag(a, b, 1),
the rest curvature as rest_kappa = ψ/D (ψ the exact cell integral of κ10 and of κ20 + κ20a Δ that dersim
builds, D the Voronoi length: PyElastica's curvature is the rotation angle between neighbouring frames
over D, so ψ is its rest turning exactly), the shear and stretch matrix diag(S, S, EA) with S = EA (the
rod is unshearable in the limit), nodal masses μ l̄, rotational inertia J·l_e about every axis (dersim
has no rotary inertia of bending; J is the twist's), ``AnalyticalLinearDamper`` with the uniform constant
α (v and ω decay as e^{−αt}, dersim's α M damping). κ20a(t) is written into rest_kappa before every step
(at the step's midpoint, where position Verlet evaluates the forces). PyElastica is explicit, so its step
is bounded by the stiffest mode; the same search as benchmarks/peers.py finds it (double from a small
step until a probe run diverges, back off, √2 once), and each configuration's full run confirms it.

PyElastica's configurations: the scene's own (EA = 10⁶, J) and cheaper ones that trade the stiff modes
for a larger step (EA lowered, J raised); each must meet the same accuracy to count. A configuration
whose projected full run exceeds ``--budget`` seconds is reported with its step, cost per step and
projected time, not run.

Writes benchmarks/results/peer_snap.json. Usage:
    pip install -e '.[peers]'; python benchmarks/peer_snap.py [--quick] [--budget 1500] [--part dersim|PyElastica]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
SCENE = "annulus_1crease_switch"
SAMPLE = 0.01
"""Trace sampling interval (time units) for both codes: dersim's library step."""
SEAM = 0.625
"""Arclength of PyElastica's node 0: between the crease (½) and the actuated segment (from ¾)."""
RAMP_END = 11.0
"""The onset is looked for before this time (the release ramp starts here)."""


# -- the measurements, shared by both codes -------------------------------------------------------
def onset_from_trace(t: np.ndarray, kappa: np.ndarray, elastic: np.ndarray, kinetic: np.ndarray) -> dict:
    """Onset of the snap in a sampled trace: the maximum of ε before the kinetic energy's peak (t <
    ``RAMP_END``), refined by the parabola through the three samples around it; κ20a and t there."""
    during = np.flatnonzero(t < RAMP_END)
    peak = int(during[np.argmax(kinetic[during])])
    i = int(np.argmax(elastic[:peak + 1]))
    if 0 < i < peak:
        ts, es = t[i - 1:i + 2], elastic[i - 1:i + 2]
        c2, c1, _ = np.polyfit(ts - ts[1], es, 2)
        t_on = float(ts[1] - c1 / (2 * c2)) if c2 < 0 else float(t[i])
    else:
        t_on = float(t[i])
    return {"onset_t": t_on, "onset_kappa20a": float(np.interp(t_on, t, kappa)),
            "onset_elastic": float(elastic[i]), "kinetic_peak_t": float(t[peak]),
            "kinetic_peak": float(kinetic[peak])}


def scene(overrides: list[str] | None = None):
    import studies.starts  # noqa: F401  (registers the static initial states)
    from scenarios.loader import load_scene

    return load_scene(SCENE, overrides or [])


def folded_energy() -> float:
    """ε of the statics' folded state of the scene at κ20a = 0 (the settled state's reference)."""
    from statics.cache import state_summary

    return float(state_summary(scene(), "folded")["energy"])


# -- dersim -----------------------------------------------------------------------------------------
def run_dersim(vertices: int, dt: float) -> dict:
    """The library scene at ``vertices`` and fixed step ``dt`` (implicit Euler, its integrator): trace,
    onset, settled ε and wall time."""
    from dersim.simulation import Simulation

    sim = Simulation(scene([f"rod.vertices={vertices}", f"time.dt={dt}", "time.adaptive=false"]))
    trace = []
    next_sample = [0.0]

    def record(s) -> None:
        if s.t >= next_sample[0] - 1e-9 * dt:
            e = s.energies()
            trace.append((s.t, float(s.control.kappa20a(s.t)[0]), e["elastic"], e["kinetic"]))
            next_sample[0] += SAMPLE * max(1, round(dt / SAMPLE))

    sim.on_frame = record
    start = time.perf_counter()
    stats = sim.run()
    wall = time.perf_counter() - start
    tr = np.array(trace)
    return {"code": "dersim", "vertices": vertices, "dt": dt, "steps": stats.steps, "rejected": stats.rejected,
            "wall_s": wall, "simulated_s": sim.t, "wall_per_simulated_s": wall / sim.t,
            "settled_elastic": float(sim.energies()["elastic"]),
            **onset_from_trace(tr[:, 0], tr[:, 1], tr[:, 2], tr[:, 3])}


# -- PyElastica -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ElasticaConfig:
    """One PyElastica configuration: mesh, stretch and shear stiffness EA/GJ (None: the scene's) and the
    factor on the rotational inertia."""

    vertices: int = 150
    stretch: float | None = None
    inertia_factor: float = 1.0

    def label(self, sc) -> str:
        ea = self.stretch or sc.section.stretch_stiffness
        return f"N={self.vertices}, EA={ea:.0e}, J×{self.inertia_factor:g}"


class ElasticaSnap:
    """The scene as a PyElastica ring rod (module docstring), ready to step from t = 0."""

    def __init__(self, config: ElasticaConfig, dt: float) -> None:
        import elastica as ea
        from dersim.simulation import Simulation

        class Collection(ea.BaseSystemCollection, ea.Constraints, ea.Damping):
            pass

        sc = scene([f"rod.vertices={config.vertices}"])
        sim = Simulation(sc)  # dersim builds the initial state and the rest turning ψ: the same inputs
        model, sec = sim.model, sc.section
        self.scene, self.config, self.dt = sc, config, dt
        # PyElastica's seam (its node 0) goes where κ20a Δ vanishes, between the crease and the segment:
        # the periodic copies of rest_kappa there are written only once, at finalize
        n = model.n_vertices
        shift = int(round(SEAM * n / sc.rod.length)) % n
        x = np.roll(model.positions(sim.q), -shift, axis=0)
        d1, d2 = (np.roll(d, -shift, axis=0) for d in sim.material_frames())
        tangent = np.roll(x, -1, axis=0) - x
        tangent /= np.linalg.norm(tangent, axis=1)[:, None]
        directors = np.stack([d1.T, d2.T, tangent.T])  # rows d1, d2, d3 of each element
        radius = 0.01  # only sets PyElastica's defaults, all replaced below
        rod = ea.CosseratRod.ring_rod(n, x.mean(axis=0), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]),
                                      sc.rod.length, radius, 1.0 / (math.pi * radius ** 2), youngs_modulus=1.0,
                                      shear_modulus=1.0, position=x.T.copy(), directors=directors)
        edge = np.roll(model.rest_length, -shift)
        # PyElastica's Voronoi k joins elements k and k + 1, at node k + 1: dersim's stencil k + 1 + shift
        stencil = (np.arange(n) + 1 + shift) % n
        self.voronoi = model.voronoi_length[stencil]
        rod.rest_lengths[:] = edge
        rod.rest_voronoi_lengths[:] = self.voronoi
        rod.mass[:] = sec.density * 0.5 * (edge + np.roll(edge, 1))
        stiff = config.stretch or sec.stretch_stiffness
        inertia = sec.rotational_inertia * config.inertia_factor
        for k in range(n):
            rod.mass_second_moment_of_inertia[..., k] = np.eye(3) * inertia * edge[k]
            rod.inv_mass_second_moment_of_inertia[..., k] = np.eye(3) / (inertia * edge[k])
            rod.shear_matrix[..., k] = np.eye(3) * stiff
            rod.bend_matrix[..., k] = np.diag([sec.a, sec.b, 1.0])
        self.kappa_schedule = sc.actuation[0].kappa20a
        base = model.rest.turning(np.zeros(1))[stencil] / self.voronoi[:, None]
        per_unit = model.rest.actuation_turning.sum(axis=0)[stencil] / self.voronoi
        self.active = np.flatnonzero(per_unit > 0.0)
        if max(per_unit[0], per_unit[-1]) > 1e-12 * per_unit.max():
            raise ValueError("the actuated segment reaches PyElastica's seam")
        self.base2, self.per_unit = base[self.active, 1].copy(), per_unit[self.active]
        rod.rest_kappa[0] = base[:, 0]
        rod.rest_kappa[1] = base[:, 1]
        self.system = Collection()
        self.system.append(rod)
        self.system.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=sc.effects.damping_mass,
                                      time_step=dt)
        self.system.finalize()
        self.block = list(self.system.final_systems())
        self.rod, self.stepper = rod, ea.PositionVerlet()
        self.t = 0.0
        self.x0 = rod.position_collection.copy()
        self.elastic0 = self.elastic()

    def kappa20a(self, t: float) -> float:
        from scenarios.schedule import evaluate

        return float(evaluate(self.kappa_schedule, t))

    def elastic(self) -> float:
        """ε: PyElastica's bending and twist energy, GJ = 1 (its bend matrix is diag(a, b, 1)), from the
        curvature of the current configuration (a step leaves the midpoint's in place)."""
        for block in self.block:
            block.compute_internal_forces_and_torques(np.float64(self.t))
        return float(self.rod.compute_bending_energy())

    def kinetic(self) -> float:
        return float(self.rod.compute_translational_energy() + self.rod.compute_rotational_energy())

    def advance(self, until: float, sample: float, trace: list | None = None) -> bool:
        """Step to ``until``, writing κ20a into rest_kappa before each step; append (t, κ20a, ε, K) every
        ``sample``; False as soon as the rod diverges: non-finite, moved farther than its length, or a
        kinetic energy (translation and rotation) above ``KINETIC_BOUND`` times the initial ε (an unstable
        rotation spins the directors while the positions stay bounded)."""
        rod, dt = self.rod, np.float64(self.dt)
        steps = int(round((until - self.t) / self.dt))
        stride = max(1, int(round(sample / self.dt)))
        kappa_row = rod.rest_kappa[1]
        t = np.float64(self.t)
        for k in range(1, steps + 1):
            kappa_row[self.active] = self.base2 + self.kappa20a(float(t) + 0.5 * self.dt) * self.per_unit
            t = self.stepper.step(self.system, t, dt)
            if k % stride == 0 or k == steps:
                moved = float(np.max(np.abs(rod.position_collection - self.x0)))
                if not (moved < self.scene.rod.length and self.kinetic() < KINETIC_BOUND * self.elastic0):
                    self.t = float(t)
                    return False
                if trace is not None:
                    self.t = float(t)
                    kappa_row[self.active] = self.base2 + self.kappa20a(float(t)) * self.per_unit
                    trace.append((float(t), self.kappa20a(float(t)), self.elastic(), self.kinetic()))
        self.t = float(t)
        return True


KINETIC_BOUND = 10.0
"""A kinetic energy above this multiple of the initial ε is a diverged run (the snap releases < 1×)."""
PROBE_STEPS = 500
"""A probe of the step search runs at least this many steps."""


def probe_stable(config: ElasticaConfig, dt: float, duration: float) -> tuple[bool, float]:
    """Run max(``duration``, ``PROBE_STEPS`` steps) from the start at step dt: (stayed bounded, seconds per
    step). The first 20 steps (numba's compilation) are not timed."""
    model = ElasticaSnap(config, dt)
    ok = model.advance(20 * dt, dt)
    start, t0 = time.perf_counter(), model.t
    ok = ok and model.advance(max(duration, (20 + PROBE_STEPS) * dt), 10 * dt)
    steps = max(1, round((model.t - t0) / dt))
    return ok, (time.perf_counter() - start) / steps


def search_elastica_step(config: ElasticaConfig, duration: float, log) -> dict:
    """The peers' step search (benchmarks/peers.py, (a)) on probe runs of ``duration``: start at ¼ of the
    stretch wave's crossing time of an edge, double while the probe stays bounded, back off, √2 once."""
    sc = scene([f"rod.vertices={config.vertices}"])
    stiff = config.stretch or sc.section.stretch_stiffness
    h = 0.25 * (sc.rod.length / config.vertices) / math.sqrt(stiff / sc.section.density)
    tried, good = [], None
    while True:
        ok, cost = probe_stable(config, h, duration)
        tried.append({"dt": h, "stable": ok, "seconds_per_step": cost})
        log(f"  PyElastica probe {config.label(sc)} dt={h:.3g}: {'bounded' if ok else 'diverged'}, "
            f"{cost * 1e6:.0f} µs/step")
        if not ok and good is None and len(tried) < 6:  # the start was too large: halve until bounded
            h *= 0.5
            continue
        if not ok:
            break
        good, h = h, 2.0 * h
    if good is not None and not tried[-1]["stable"] and tried[-1]["dt"] == 2.0 * good:
        ok, cost = probe_stable(config, good * math.sqrt(2.0), duration)
        tried.append({"dt": good * math.sqrt(2.0), "stable": ok, "seconds_per_step": cost})
        log(f"  PyElastica probe {config.label(sc)} dt={good * math.sqrt(2.0):.3g} (back-off): "
            f"{'bounded' if ok else 'diverged'}")
        if ok:
            good = good * math.sqrt(2.0)
    costs = [r["seconds_per_step"] for r in tried if r["stable"]]
    return {"dt": good, "tried": tried, "seconds_per_step": min(costs) if costs else None}


def run_elastica(config: ElasticaConfig, dt: float) -> dict:
    """The full scene in PyElastica at step dt: trace, onset, settled ε and wall time (None onset when
    the run diverged)."""
    model = ElasticaSnap(config, dt)
    model.advance(20 * dt, 1.0)  # compile numba's kernels, then start again
    model = ElasticaSnap(config, dt)
    trace = [(0.0, 0.0, model.elastic(), model.kinetic())]
    start = time.perf_counter()
    ok = model.advance(model.scene.time.duration, SAMPLE, trace)
    wall = time.perf_counter() - start
    row = {"code": "PyElastica", "config": model.config.label(model.scene), "vertices": config.vertices,
           "stretch": config.stretch or model.scene.section.stretch_stiffness,
           "inertia_factor": config.inertia_factor, "dt": dt, "steps": round(model.t / dt), "wall_s": wall,
           "simulated_s": model.t, "wall_per_simulated_s": wall / model.t if model.t else None, "diverged": not ok}
    if not ok:
        return row
    tr = np.array(trace)
    row["settled_elastic"] = model.elastic()
    row.update(onset_from_trace(tr[:, 0], tr[:, 1], tr[:, 2], tr[:, 3]))
    return row


# -- the study --------------------------------------------------------------------------------------
DERSIM_LADDER = [(150, 0.04), (150, 0.01), (300, 0.01), (300, 0.0025)]
"""dersim's (vertices, step) rungs, coarse to fine; the last is the onset reference."""
ELASTICA_CONFIGS = [ElasticaConfig(150, None, 1.0), ElasticaConfig(150, 1.0e4, 100.0),
                    ElasticaConfig(75, 1.0e4, 25.0)]
"""PyElastica's configurations: the scene's own first, then softer stretch (EA/GJ = 10⁴, which moves
the statics' ε by 0.2 %) and heavier rotation (at J×1 the in-plane bending-rotation mode, ≈ √(a/J)·2/h,
bounds the step at ≈ 5×10⁻⁶ whatever EA is)."""
TARGETS = (0.01, 0.003)
"""Relative accuracy of the onset κ20a and of the settled ε, both required."""


def errors(row: dict, onset_ref: float, folded: float) -> dict:
    return {"onset_error": abs(row["onset_kappa20a"] / onset_ref - 1.0),
            "settled_error": abs(row["settled_elastic"] / folded - 1.0)}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="probes only (no full PyElastica run), dersim's "
                                                            "first rung")
    parser.add_argument("--budget", type=float, default=1500.0,
                        help="longest projected PyElastica run (s) that is attempted")
    parser.add_argument("--probe", type=float, default=0.02, help="probe length (time units) of the step search")
    parser.add_argument("--runs", type=int, default=2,
                        help="full PyElastica runs attempted, the cheapest projected first (within --budget)")
    parser.add_argument("--part", choices=("all", "dersim", "PyElastica"), default="all",
                        help="run one code only, keeping the other's results from the existing JSON")
    args = parser.parse_args(argv)
    path = RESULTS / "peer_snap.json"
    payload = {"benchmark": "peer_snap", "scene": SCENE, "machine": platform.platform(),
               "python": platform.python_version(), "sample": SAMPLE, "targets": list(TARGETS)}
    if args.part in ("all", "dersim"):
        ladder = DERSIM_LADDER[:1] if args.quick else DERSIM_LADDER
        payload["dersim"] = []
        for vertices, dt in ladder:
            payload["dersim"].append(run_dersim(vertices, dt))
            print(json.dumps(payload["dersim"][-1]))
        payload["reference"] = {"onset_kappa20a": payload["dersim"][-1]["onset_kappa20a"],
                                "onset_from": f"dersim at {ladder[-1][0]} vertices, dt = {ladder[-1][1]}",
                                "folded_elastic": folded_energy(),
                                "folded_from": "statics, the folded state at κ20a = 0"}
    if args.part in ("all", "PyElastica"):
        configs = ELASTICA_CONFIGS[:1] if args.quick else ELASTICA_CONFIGS
        duration = scene().time.duration
        entries = []
        for config in configs:
            found = search_elastica_step(config, args.probe, print)
            entry = {"config": config.label(scene()), "search": found}
            if found["dt"] is not None:
                entry["projected_wall_s"] = found["seconds_per_step"] * duration / found["dt"]
                entry["projected_wall_per_simulated_s"] = found["seconds_per_step"] / found["dt"]
            entries.append((config, entry))
        runnable = sorted((e for e in entries if e[1].get("projected_wall_s", math.inf) <= args.budget),
                          key=lambda e: e[1]["projected_wall_s"])
        for config, entry in [] if args.quick else runnable[:args.runs]:  # the cheapest projected first
            dt = entry["search"]["dt"]
            run = run_elastica(config, dt)
            if run["diverged"]:  # the probe was too short to show it: back off once
                run = run_elastica(config, 0.5 * dt)
            entry["run"] = run
            print(json.dumps(run))
        payload["PyElastica"] = [entry for _, entry in entries]
    if args.part != "all" and path.exists():  # the other part's results, read as late as possible
        payload = {**json.loads(path.read_text()), **payload}
    if "reference" in payload:
        ref = payload["reference"]
        runs = payload.get("dersim", []) + [e["run"] for e in payload.get("PyElastica", []) if "run" in e]
        for row in runs:
            if not row.get("diverged"):
                row.update(errors(row, ref["onset_kappa20a"], ref["folded_elastic"]))
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2) + "\n")
    return payload


if __name__ == "__main__":
    main()
