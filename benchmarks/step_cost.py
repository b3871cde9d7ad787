"""Cost of one Newton iteration and one time step against vertex count, this checkout against an older
commit, measured alternately in one run.

    python benchmarks/step_cost.py [--quick] [--repeats R] [--before REV | --no-before]
    (or: dersim bench step_cost)

A creased annulus (n_c = 2, O_c = 0.7, γ = 90°, C = 0.002, stretch + bend + twist + mass damping) is
settled for 0.2 time units from the circle (the crease has formed), then each code times, per block:
  evaluate  — frames + all active energies with gradient and Hessian, assembled into the fixed pattern;
  solve     — one positive-definite solve of the Newton matrix by the system's solver, as the stepper
              calls it (the block Cholesky of dersim/block_cholesky.py since issue 15's third round, the
              banded Cholesky before: CSR values → factor → two sweeps);
  iteration — one Newton iteration of the stepper, timed inside the Newton loop: from the start of an
              iteration (the stepper's ``on_iteration`` hook) to the start of the next, the last one to
              the stepper's return (so it holds the matrix update, the solve, the line search's
              evaluations and the convergence test, and nothing of the step's start);
  step      — one accepted implicit-Euler step (dt = 1e-3), the whole ``Simulation.advance``; each
              block's steps start again from the settled state (``Simulation.reset_state``), so that
              long runs do not walk into the instability the annulus meets at t ≈ 0.26.
Every code runs in its own worker process (the old one from a ``git worktree`` of ``--before``, default
the commit before the step-cost work of issue 15), settled once; the workers time their blocks in turn,
the order rotating per repeat, so that the machine's load falls on both alike. Figures are medians over
the repeats' samples; the 1-minute load average is recorded around every block.
Writes benchmarks/results/step_cost.json and step_cost.png.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or ROOT / "benchmarks" / "results")
BEFORE = "3003129910f2"  # the last commit before the step-cost work of issue 15
TARGETS_MS = {100: 0.25, 1000: 1.0}  # Newton iteration (issue 15, item 1)


class Bench:
    """One code's settled annulus of N vertices and its timing blocks (runs inside a worker)."""

    def __init__(self, n_vertices: int) -> None:
        from dersim.simulation import Simulation
        from scenarios.annulus import creased_annulus

        scene = creased_annulus(2, 0.7, 90.0, vertices=n_vertices,
                                effects={"enabled": ["stretch", "bend", "twist", "damping"],
                                         "damping_mass": 5.0},
                                time={"dt": 1e-2, "duration": 0.2, "integrator": "implicit_euler"},
                                output={"logs": []})
        self.sim = sim = Simulation(scene)
        sim.run()
        self.marks: list[float] = []
        stepper = sim.stepper
        stepper.on_iteration = lambda: self.marks.append(time.perf_counter())
        step = stepper.step

        def timed_step(*args, **kwargs):
            try:
                return step(*args, **kwargs)
            finally:
                self.marks.append(time.perf_counter())

        stepper.step = timed_step
        system = sim.system
        self.q, self.v = sim.q.copy(), sim.v.copy()
        self.d1 = system.frames.reference.u.numpy().copy()
        ev = system.evaluate(self.q, True)
        self.data = ev.hessian_data.copy()
        self.data[system.diagonal_index] += 2e6 * sim.model.mass_diagonal
        self.rhs = ev.gradient.copy()
        solver = system._solver
        self.info = {"vertices": n_vertices, "dofs": sim.model.n_dof, "nnz": int(system.indices.size),
                     "solver": type(solver).__name__, "bandwidth": int(getattr(solver, "bandwidth", -1))}

    def block(self, calls: int, steps: int) -> dict:
        """Samples (seconds) of ``calls`` evaluations and solves and ``steps`` steps."""
        system, q, data, rhs = self.sim.system, self.q, self.data, self.rhs
        out: dict = {"evaluate": [], "solve": [], "step": [], "iteration": [], "newton": []}
        for _ in range(calls):
            t0 = time.perf_counter()
            system.evaluate(q, True)
            t1 = time.perf_counter()
            system.solve_pd(data, rhs)
            t2 = time.perf_counter()
            out["evaluate"].append(t1 - t0)
            out["solve"].append(t2 - t1)
        self.sim.reset_state(self.q, self.v, self.d1)  # every block steps from the settled state
        for _ in range(steps):
            self.marks.clear()
            before = self.sim.stats.newton_iterations
            t0 = time.perf_counter()
            self.sim.advance(1e-3)
            out["step"].append(time.perf_counter() - t0)
            out["iteration"].extend(np.diff(self.marks).tolist())
            out["newton"].append(self.sim.stats.newton_iterations - before)
        return out


def worker(n_vertices: int) -> None:
    """Line protocol on stdin/stdout: prints the setup as JSON, then answers each ``calls steps`` line
    with one JSON block of samples; an empty line ends it."""
    import dersim

    bench = Bench(n_vertices)
    print(json.dumps({**bench.info, "dersim": str(Path(dersim.__file__).parent)}), flush=True)
    for line in sys.stdin:
        if not line.strip():
            break
        calls, steps = map(int, line.split())
        print(json.dumps(bench.block(calls, steps)), flush=True)


class Worker:
    """A worker process running this file with ``src`` first on the import path."""

    def __init__(self, src: Path, n_vertices: int) -> None:
        env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker", str(n_vertices)], cwd=src,
                                     env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self.info = self._read()

    def _read(self) -> dict:
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker exited with {self.proc.wait()}")
        return json.loads(line)

    def block(self, calls: int, steps: int) -> dict:
        self.proc.stdin.write(f"{calls} {steps}\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        self.proc.stdin.write("\n")
        self.proc.stdin.close()
        self.proc.wait()


def checkout(rev: str) -> Path:
    """A detached worktree of ``rev`` in the temporary directory (reused when already there)."""
    full = subprocess.run(["git", "-C", str(ROOT), "rev-parse", rev], capture_output=True, text=True,
                          check=True).stdout.strip()
    directory = Path(tempfile.gettempdir()) / f"dersim_{full[:10]}"
    if not (directory / "dersim" / "integrator.py").exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(directory), full],
                       check=True, capture_output=True)
    return directory


def summarize(samples: dict, info: dict) -> dict:
    ms = lambda key: 1e3 * statistics.median(samples[key])  # noqa: E731
    return {**info, "evaluate_ms": ms("evaluate"), "solve_ms": ms("solve"), "iteration_ms": ms("iteration"),
            "iteration_mean_ms": 1e3 * statistics.fmean(samples["iteration"]), "step_ms": ms("step"),
            "newton_per_step": statistics.fmean(samples["newton"]), "iterations_timed": len(samples["iteration"])}


def measure(n_vertices: int, versions: dict[str, Path], repeats: int, calls: int, steps: int,
            load: list[float]) -> dict:
    """Alternating blocks of every version at N vertices; {version: summary}."""
    workers = {name: Worker(src, n_vertices) for name, src in versions.items()}
    samples = {name: {k: [] for k in ("evaluate", "solve", "step", "iteration", "newton")} for name in versions}
    try:
        names = list(versions)
        for r in range(repeats):
            for name in names[r % len(names):] + names[:r % len(names)]:
                for key, values in workers[name].block(calls, steps).items():
                    samples[name][key].extend(values)
                load.append(os.getloadavg()[0])
    finally:
        for w in workers.values():
            w.close()
    return {name: summarize(samples[name], workers[name].info) for name in versions}


def plot(rows: dict[str, list[dict]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for (key, label), color in zip([("evaluate_ms", "assembly (frames + energies + Hessian)"),
                                    ("solve_ms", "linear solve"), ("iteration_ms", "Newton iteration"),
                                    ("step_ms", "time step")], ["C0", "C1", "C2", "C3"]):
        for version, style in (("after", "o-"), ("before", "x:")):
            if version in rows:
                n = [r["vertices"] for r in rows[version]]
                ax.loglog(n, [r[key] for r in rows[version]], style, color=color,
                          label=f"{label}" if version == "after" else None)
    n = [r["vertices"] for r in next(iter(rows.values()))]
    ax.loglog(n, [1e-3 * x for x in n], "k:", lw=0.8, label="∝ N")
    ax.set_xlabel("vertices N")
    ax.set_ylabel("wall time [ms]")
    ax.set_title("dersim step cost, closed creased annulus (solid: now, dotted: before)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 100 and 1000 only, fewer repeats")
    parser.add_argument("--repeats", type=int, help="alternating blocks per code and size")
    parser.add_argument("--sizes", type=int, nargs="+", help="vertex counts")
    parser.add_argument("--before", default=BEFORE, help="the commit to compare with")
    parser.add_argument("--no-before", action="store_true", help="time this checkout only")
    parser.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return {}
    sizes = args.sizes or ([100, 1000] if args.quick else [100, 300, 1000, 3000, 10000])
    repeats = args.repeats or (3 if args.quick else 6)
    versions = {"after": ROOT}
    if not args.no_before:
        versions["before"] = checkout(args.before)
    load = [os.getloadavg()[0]]
    rows: dict[str, list[dict]] = {name: [] for name in versions}
    for n in sizes:
        calls, steps = (200, 20) if n <= 1000 else (40, 6)
        res = measure(n, versions, repeats, calls, steps, load)
        for name, row in res.items():
            rows[name].append(row)
            print(name, json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()}))
    ratios = {}
    if "before" in rows:
        ratios = {str(a["vertices"]): {k: b[k] / a[k] for k in ("evaluate_ms", "solve_ms", "iteration_ms", "step_ms")}
                  for a, b in zip(rows["after"], rows["before"])}
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True).stdout.strip())
    targets = {str(n): {"iteration_ms": t, "met": r["iteration_ms"] <= t}
               for n, t in TARGETS_MS.items() for r in rows["after"] if r["vertices"] == n}
    payload = {"benchmark": "step_cost", "machine": platform.platform(), "cpus": os.cpu_count(),
               "python": platform.python_version(), "numpy": np.__version__,
               "load_average_1min": {"min": min(load), "median": statistics.median(load), "max": max(load)},
               "after_commit": head, "after_uncommitted_changes": dirty,
               "before_commit": None if args.no_before else args.before, "repeats": repeats,
               "rows": rows["after"], "before_rows": rows.get("before", []),
               "ratios_before_over_after": ratios, "targets": targets}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "step_cost.json").write_text(json.dumps(payload, indent=2) + "\n")
    plot(rows, RESULTS / "step_cost.png")
    print(f"load average {payload['load_average_1min']}; wrote {RESULTS / 'step_cost.json'}")
    return payload


if __name__ == "__main__":
    main()
