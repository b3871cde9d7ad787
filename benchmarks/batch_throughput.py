"""Throughput of many small independent rods: stepped one at a time, or as one batch (issue 15, item 4).

    python benchmarks/batch_throughput.py [--quick] [--rods B] [--vertices N] [--repeats R]
    (or: dersim bench batch_throughput)

B damped creased annuli of N vertices (n_c = 2, γ = 90°, C = 0.002, O_c spread over 0.65–0.75, so the rods
differ as a sweep's do; stretch + bend + twist + mass damping), each settled for 0.2 time units by its own
``Simulation``. Then, alternately per repeat, each repeat from the settled states:

* ``one at a time``: ``Simulation.advance(1e-3)`` of every rod in turn, ``steps`` times;
* ``batch``: the same rods as one system: their rod arrays concatenated (closed rods keep the DoF layout:
  vertex and edge offsets are equal), so each kernel is one launch for the whole batch (one recorded graph
  per evaluation), the Newton matrix block-diagonal and solved by one banded Cholesky (each rod folded on
  its own, band 19), and one implicit-Euler Newton iteration for all rods at once (one line search on
  the summed incremental potential, converged when every rod's residual is).

Reported: rods × steps per second of each, their ratio, Newton iterations per step, and the largest
difference of any DoF between the two ways after all steps (both end within the Newton tolerance of the
same states). The issue's
threshold for keeping a batch API is a ratio ≥ 3 at N = 150. Writes benchmarks/results/batch_throughput.json.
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
import warp as wp

from dersim.assembly import Assembly
from dersim.effects import RodArrays, make_effects
from dersim.frames import FrameTracker, ReferenceFrames
from dersim.integrator import ImplicitStepper, NewtonOptions
from dersim.linsolve import BandedSolver, fold_permutation
from dersim.simulation import Simulation
from dersim.system import SystemEvaluation
from scenarios.annulus import creased_annulus

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
STEP, SETTLE = 1e-3, 0.2


def annulus(n_vertices: int, overcurvature: float):
    return creased_annulus(2, overcurvature, 90.0, vertices=n_vertices,
                           effects={"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 5.0},
                           time={"dt": 1e-2, "duration": 1.0, "integrator": "implicit_euler"},
                           output={"logs": []})


def union(rods: list[RodArrays]) -> RodArrays:
    """Closed rods side by side as one RodArrays (vertex and edge indices offset alike)."""
    if not all(r.closed for r in rods):
        raise ValueError("the batch prototype joins closed rods only")
    offsets = np.cumsum([0] + [r.n_vertices for r in rods[:-1]])
    cat = lambda key: np.concatenate([getattr(r, key) for r in rods])  # noqa: E731
    shifted = lambda key: np.concatenate([getattr(r, key) + o for r, o in zip(rods, offsets)])  # noqa: E731
    return RodArrays(n_vertices=int(sum(r.n_vertices for r in rods)), closed=True,
                     edge_vertices=shifted("edge_vertices").astype(np.int32),
                     stencil_vertices=shifted("stencil_vertices").astype(np.int32),
                     stencil_edges=shifted("stencil_edges").astype(np.int32),
                     rest_length=cat("rest_length"), voronoi_length=cat("voronoi_length"),
                     stretch_stiffness=cat("stretch_stiffness"), bend_stiffness=cat("bend_stiffness"),
                     twist_stiffness=cat("twist_stiffness"), rest_twist=cat("rest_twist"),
                     vertex_mass=cat("vertex_mass"))


class BatchSystem:
    """The ``integrator.System`` of B independent closed rods taken from their simulations' systems."""

    def __init__(self, sims: list[Simulation]) -> None:
        self.rod = rod = union([s.system.rod for s in sims])
        self.n_dof = rod.n_dof
        self.effects = make_effects([e.name for e in sims[0].system.effects], rod)
        self.assembly = Assembly(self.n_dof, self.effects)
        self.buffers = self.assembly.new_buffers()
        self.indptr, self.indices = self.assembly.indptr, self.assembly.indices
        self.diagonal_index = self.assembly.diagonal.astype(np.int64)
        offsets = np.cumsum([0] + [s.model.n_dof for s in sims[:-1]])
        perm = np.concatenate([fold_permutation(s.model.n_vertices, s.model.n_dof) + o
                               for s, o in zip(sims, offsets)])
        self.solver = BandedSolver(self.indptr, self.indices, self.n_dof, perm)
        self.frames = FrameTracker(rod)
        ref = self.frames.reference
        for dst, key in ((ref.tangent, "tangent"), (ref.u, "u"), (ref.twist, "twist")):
            dst.assign(np.concatenate([getattr(s.system.frames.reference, key).numpy() for s in sims]))
        self._q = wp.zeros(self.n_dof, dtype=wp.float64)
        self._q_host = self._q.numpy()
        self._rest_kappa = wp.array(np.concatenate([s.control.rest_kappa(s.t) for s in sims]), dtype=wp.vec2d)
        self._energy, self._grad, self._hess = (self.buffers.energy.numpy(), self.buffers.grad.numpy(),
                                                self.buffers.hess.numpy())
        self._graphs: dict = {}

    def _graph(self, hessian: bool | None):
        if hessian not in self._graphs:
            for record in (False, True):  # a plain run first: modules loaded, launches recorded
                with wp.ScopedCapture(device="cpu") if record else _nothing() as capture:
                    geometry = self.frames.update(self._q)
                    if hessian is not None:
                        self.assembly.evaluate(geometry, self._rest_kappa, self.buffers, hessian)
            self._graphs[hessian] = capture.graph
        return self._graphs[hessian]

    def evaluate(self, q, hessian: bool) -> SystemEvaluation:
        self._q_host[:] = q
        self.assembly.zero(self.buffers)
        wp.capture_launch(self._graph(bool(hessian)))
        return SystemEvaluation(float(self._energy.sum()), self._grad, self._hess)

    def solve_pd(self, data, rhs, diagonal=None):
        return self.solver.solve_pd(data, rhs, diagonal)

    def step_bound(self, q, dq) -> float:
        return 1.0

    def commit(self, q) -> None:
        self._q_host[:] = q
        wp.capture_launch(self._graph(None))
        self.frames.commit()


class _nothing:
    graph = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def measure(n_rods: int, n_vertices: int, steps: int, repeats: int) -> dict:
    sims = [Simulation(annulus(n_vertices, oc)) for oc in np.linspace(0.65, 0.75, n_rods)]
    for s in sims:
        s.run(until=SETTLE)
    batch = BatchSystem(sims)
    stepper = ImplicitStepper(system=batch, mass=np.concatenate([s.model.mass_diagonal for s in sims]),
                              fixed=np.zeros(0, dtype=np.int64), scheme="implicit_euler",
                              alpha=sims[0].stepper.alpha, options=NewtonOptions(tolerance=1e-8))
    settled = [(s.q.copy(), s.v.copy(), s.system.frames.reference.u.numpy().copy()) for s in sims]
    batch_reference = ReferenceFrames.empty(batch.rod.n_edges, batch.rod.n_stencils, "cpu")
    batch_reference.assign(batch.frames.reference)
    single: list[float] = []
    batched: list[float] = []
    newton_single: list[float] = []
    newton_batch: list[float] = []
    load = [os.getloadavg()[0]]
    for _ in range(repeats):  # every repeat from the settled states (before t ≈ 0.26's instability)
        for s, (q0, v0, d1) in zip(sims, settled):
            s.reset_state(q0, v0, d1)
        batch.frames.reference.assign(batch_reference)
        q = np.concatenate([q0 for q0, _, _ in settled])
        v = np.concatenate([v0 for _, v0, _ in settled])
        before = sum(s.stats.newton_iterations for s in sims)
        t0 = time.perf_counter()
        for _ in range(steps):
            for s in sims:
                s.advance(STEP)
        single.append(time.perf_counter() - t0)
        newton_single.append((sum(s.stats.newton_iterations for s in sims) - before) / (steps * n_rods))
        iterations = 0
        t0 = time.perf_counter()
        for _ in range(steps):
            res = stepper.step(q, v, STEP)
            batch.commit(res.q)
            q, v = res.q, res.v
            iterations += res.newton_iterations
        batched.append(time.perf_counter() - t0)
        newton_batch.append(iterations / steps)
        load.append(os.getloadavg()[0])
    single_q = np.concatenate([s.q for s in sims])
    rate = lambda walls: n_rods * steps / statistics.median(walls)  # noqa: E731
    return {"rods": n_rods, "vertices": n_vertices, "steps_per_repeat": steps, "repeats": repeats,
            "one_at_a_time_rod_steps_per_s": rate(single), "batch_rod_steps_per_s": rate(batched),
            "batch_over_one_at_a_time": rate(batched) / rate(single),
            "newton_per_rod_step_one_at_a_time": statistics.fmean(newton_single),
            "newton_per_batch_step": statistics.fmean(newton_batch),
            "max_dof_difference_batch_vs_one_at_a_time": float(np.max(np.abs(q - single_q))),
            "load_average_1min": load}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 rods, fewer steps")
    parser.add_argument("--rods", type=int, nargs="+")
    parser.add_argument("--vertices", type=int, default=150)
    parser.add_argument("--repeats", type=int)
    args = parser.parse_args(argv)
    rods = args.rods or ([8] if args.quick else [8, 32])
    repeats = args.repeats or (3 if args.quick else 5)
    rows = []
    for b in rods:
        rows.append(measure(b, args.vertices, 5 if args.quick else 10, repeats))
        print(json.dumps({k: (round(x, 3) if isinstance(x, float) else x) for k, x in rows[-1].items()}))
    best = max(r["batch_over_one_at_a_time"] for r in rows)
    payload = {"benchmark": "batch_throughput", "machine": platform.platform(), "cpus": os.cpu_count(),
               "python": platform.python_version(), "rows": rows, "threshold": 3.0,
               "kept": bool(best >= 3.0)}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "batch_throughput.json").write_text(json.dumps(payload, indent=2) + "\n")
    return payload


if __name__ == "__main__":
    main()
