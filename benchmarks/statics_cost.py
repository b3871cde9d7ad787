"""What the statics continuation costs, before and after, in one run.

    python benchmarks/statics_cost.py [--quick] [--repeats R] [--after REV] [--without-before]
    (or: dersim bench statics_cost)

Writes benchmarks/results/statics_cost.json. The "before" code is the last commit before the condensed
solver (``BEFORE``) and "previous" the code of the last round (``PREVIOUS``: the test only where ς(l)
may have crossed, stage inverses, fixed-λ Newton, the route's switch from the circle, the D_n-symmetric
mesh; before this round's locator trials with one factorization, cheaper solves and det signs), each
checked out with ``git worktree`` into a temporary directory and timed in a subprocess; with
``--without-before`` the "before" code (about 160 s a repeat on a loaded machine) is left out, and the
JSON compares previous and after only; "after" is this checkout (or, with ``--after REV``, that commit in
a further worktree, which keeps other uncommitted work out of the measurement), timed the same way by the same
worker code, alternately with the others repeat by repeat, in an order that rotates from repeat to
repeat (the machine is shared; ratios are taken within this one run). Without ``--quick`` the old code
is timed a second time with OpenBLAS limited to one thread (the new code sets that limit itself), to
show how much of the gain that limit alone explains.

Cases (n_c = 2: γ = 90°, C = 0.002, default mesh; the state is computed by each version's own route at
O_c = 0.3, so that each runs on its own default mesh):

* ``inverted_Oc``: the inverted branch from O_c = 0.3 up through its fold (O_c = 0.684) and back down
  until it leaves [0.3, 1.5]; points, wall time, and the share spent in the analysis of the points
  (``RodStatics.analyse``, and ``analyse_after`` where the code has it), so that a point's cost is
  reported with and without it, and the number of full conjugate-point tests.
* ``folded_Oc``: the folded branch from O_c = 0.3 to 1.5 (no special point).
* ``static_start``: ``statics.cache.static_solution(load_scene("annulus_1crease_switch"), "inverted",
  directory=<empty temporary dir>)``, the quick start's cold static start (n_c = 1, 187 intervals).

Every case also counts the factorizations and the solves with their factors (``Collocation.factorize``,
``CondensedLU.solve``; none for the code before the condensed solver), which do not depend on the load,
records the worker's CPU time beside the wall time (``cpu_s``: on a machine loaded beyond its cores the
wall time is several times the CPU time; the CPU time is closer to what a quiet machine takes) and the
CPU time inside the counted calls (``cpu_in_s``: factorizations, solves, residuals, Jacobi frames, full
conjugate-point tests; a residual inside a factorization's ∂G/∂λ counts in both), and
reports the located fold (O_c, energy), so the JSON shows that every code finds the same.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(os.environ.get("DERSIM_BENCH_RESULTS") or ROOT / "benchmarks" / "results") / "statics_cost.json"
BEFORE = "3c13bdffea37c50dea386d9031870a27b51bdd37"  # the last commit before statics/condensed.py
PREVIOUS = "a708967d48dde774759970c5059f9b265e7af0a9"  # the last round: the test where ς(l) may cross
TARGETS = {"point_ms": 30.0, "inverted_Oc_s": 5.0, "static_start_s": 5.0}


def worker(state_file: str) -> dict:
    """Time the cases with whatever ``statics`` is first on sys.path; returns the measurements."""
    import numpy as np

    import statics.route as route
    from scenarios import load_scene
    from statics.cache import static_solution
    from statics.route import RodStatics
    from statics.scenes import annulus_scene

    out: dict = {"statics": str(Path(sys.modules["statics"].__file__).parent)}
    spent = {"analyse_s": 0.0, "analyses": 0, "full_tests": 0, "factorizations": None, "solves": None}

    def timed(method):
        def wrapper(self, *args):
            t = time.perf_counter()
            try:
                return method(self, *args)
            finally:
                spent["analyse_s"] += time.perf_counter() - t
                spent["analyses"] += 1
        return wrapper

    def counted(function, key):
        def wrapper(*args, **kwargs):
            spent[key] += 1
            c = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                cpu_in[key] = cpu_in.get(key, 0.0) + time.process_time() - c
        return wrapper

    cpu_in: dict[str, float] = {}  # CPU seconds inside each counted call (nested calls count in both)

    for name in ("analyse", "analyse_after"):
        if hasattr(RodStatics, name):
            setattr(RodStatics, name, timed(getattr(RodStatics, name)))
    route.conjugate_point_test = counted(route.conjugate_point_test, "full_tests")
    try:
        from statics.collocation import Collocation
        from statics.condensed import CondensedLU
        counts = True
        Collocation.factorize = counted(Collocation.factorize, "factorizations")
        CondensedLU.solve = counted(CondensedLU.solve, "solves")
        Collocation.residual = counted(Collocation.residual, "residuals")
        if hasattr(route, "jacobi_frames"):
            route.jacobi_frames = counted(route.jacobi_frames, "jacobi_frames")
    except ImportError:  # the code before the condensed solver
        counts = False

    def reset() -> None:
        spent.update(analyse_s=0.0, analyses=0, full_tests=0, factorizations=0 if counts else None,
                     solves=0 if counts else None, residuals=0 if counts else None, jacobi_frames=0)
        cpu_in.clear()

    with np.load(state_file) as f:
        states = {k: (f[k], f[k + "_p"]) for k in ("folded", "inverted")}
    rs = RodStatics(annulus_scene(2, 0.3, 90.0))
    for case, name, kw in (("inverted_Oc", "inverted", {"lam_bounds": (0.3, 1.5)}),
                           ("folded_Oc", "folded", {"to": 1.5, "lam_bounds": (0.3, 1.5)})):
        X, p = states[name]
        reset()
        t, c = time.perf_counter(), time.process_time()
        cont = rs.continuer("overcurvature", p)
        br = cont.run(cont.start_point(X, p[0], 1.0), name, "overcurvature", **kw)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        out[case] = {"wall_s": wall, "cpu_s": cpu, "points": len(br.points), "stop": br.stop_reason, **spent,
                     "intervals": rs.col.N, "cpu_in": dict(cpu_in),
                     "specials": [[s.kind, s.point.lam, s.point.info["energy"]] for s in br.specials]}
    with tempfile.TemporaryDirectory() as d:
        reset()
        t, c = time.perf_counter(), time.process_time()
        _, X, p = static_solution(load_scene("annulus_1crease_switch"), "inverted", directory=d)
        out["static_start"] = {"wall_s": time.perf_counter() - t, "cpu_s": time.process_time() - c, **spent,
                               "cpu_in": dict(cpu_in), "params": list(map(float, p))}
    return out


def make_state(path: Path) -> None:
    """The n_c = 2 folded and inverted states at O_c = 0.3 (route of this checkout)."""
    import numpy as np

    from statics.route import RodStatics, paper_route
    from statics.scenes import annulus_scene

    res = paper_route(RodStatics(annulus_scene(2, 0.3, 90.0)))
    arrays = {}
    for name in ("folded", "inverted"):
        arrays[name], arrays[name + "_p"] = res.states[name]
    np.savez(path, **arrays)


def run_version(src: Path, state: Path, env_extra: dict | None = None, flag: str = "--worker") -> dict:
    """Run this file's ``flag`` part in a subprocess with ``src`` first on the import path."""
    env = dict(os.environ, PYTHONPATH=str(src), **(env_extra or {}))
    proc = subprocess.run([sys.executable, __file__, flag, str(state)], env=env, cwd=src,
                          capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"{flag} in {src} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def checkout(rev: str, directory: Path) -> Path:
    """A detached worktree of ``rev`` at ``directory`` (reused when it is already there at ``rev``; one
    at another commit, such as a former ``PREVIOUS``, is moved to ``rev``)."""
    if not (directory / "statics" / "collocation.py").exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(directory), rev],
                       check=True, capture_output=True)
    head = subprocess.run(["git", "-C", str(directory), "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    want = subprocess.run(["git", "-C", str(ROOT), "rev-parse", rev], capture_output=True, text=True,
                          check=True).stdout.strip()
    if head != want:
        subprocess.run(["git", "-C", str(directory), "checkout", "--detach", "--quiet", want], check=True,
                       capture_output=True)
    return directory


def median(values: list[float]) -> float:
    v = sorted(values)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def summarize(runs: list[dict]) -> dict:
    """Medians over repeats of every timing (and the fastest repeat's wall and CPU time: on a machine
    loaded beyond its cores a repeat is only ever slowed), plus the per-point costs and the counts."""
    s: dict = {}
    for case in ("inverted_Oc", "folded_Oc", "static_start"):
        wall = median([r[case]["wall_s"] for r in runs])
        ana = median([r[case]["analyse_s"] for r in runs])
        first = runs[0][case]
        cpu = median([r[case]["cpu_s"] for r in runs]) if "cpu_s" in first else None
        keys = first.get("cpu_in", {})
        s[case] = {"wall_s": wall, "cpu_s": cpu, "wall_min_s": min(r[case]["wall_s"] for r in runs),
                   "cpu_min_s": None if cpu is None else min(r[case]["cpu_s"] for r in runs),
                   "analyse_s": ana, "analyses": first["analyses"],
                   "full_tests": first.get("full_tests"), "factorizations": first.get("factorizations"),
                   "solves": first.get("solves"), "residuals": first.get("residuals"),
                   "jacobi_frames": first.get("jacobi_frames"),
                   "cpu_in_s": {k: median([r[case]["cpu_in"].get(k, 0.0) for r in runs]) for k in keys},
                   "without_analyse_s": median([r[case]["wall_s"] - r[case]["analyse_s"] for r in runs])}
        if case != "static_start":
            n = first["points"]
            s[case].update(points=n, specials=first["specials"], stop=first["stop"],
                           intervals=first.get("intervals"), point_ms=1e3 * wall / n,
                           point_cpu_ms=None if cpu is None else 1e3 * cpu / n,
                           point_without_analyse_ms=1e3 * s[case]["without_analyse_s"] / n)
    return s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, no single-thread rerun of the old code")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--after", help="time this commit instead of the working tree")
    ap.add_argument("--without-before", action="store_true",
                    help="leave out the code before the condensed solver (previous and after only)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--make-state", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.worker)))
        return 0
    if args.make_state:
        make_state(Path(args.make_state))
        print("{}")
        return 0
    repeats = 1 if args.quick else args.repeats
    with_before = not args.without_before
    with tempfile.TemporaryDirectory() as tmp:
        prev = checkout(PREVIOUS, Path(tempfile.gettempdir()) / "statics_previous")
        new = ROOT
        if args.after:
            rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", args.after], capture_output=True,
                                 text=True, check=True).stdout.strip()
            new = checkout(rev, Path(tempfile.gettempdir()) / f"statics_after_{rev[:10]}")
        versions = [("after", new, None), ("previous", prev, None)]
        if with_before:
            old = checkout(BEFORE, Path(tempfile.gettempdir()) / "statics_before")
            versions.insert(1, ("before", old, None))
            if not args.quick:
                versions.append(("before_blas1", old, {"OPENBLAS_NUM_THREADS": "1"}))
        states = {}
        for _, src, _ in versions:  # each version's own route (and so its own default mesh)
            if src not in states:
                states[src] = Path(tmp) / f"nc2_Oc0.3_{len(states)}.npz"
                run_version(src, states[src], flag="--make-state")
        load = [os.getloadavg()[0]]
        runs: dict[str, list[dict]] = {key: [] for key, _, _ in versions}
        for r in range(repeats):
            # the order rotates from repeat to repeat, so that a load that drifts during the run does not
            # always favour the same version
            for key, src, env in versions[r % len(versions):] + versions[:r % len(versions)]:
                runs[key].append(run_version(src, states[src], env))
            load.append(os.getloadavg()[0])
    res = {k: summarize(v) for k, v in runs.items()}
    a, pr = res["after"], res["previous"]
    ratios_previous = {case: pr[case]["wall_s"] / a[case]["wall_s"] for case in a}
    ratios_previous.update({f"{case}_cpu": pr[case]["cpu_s"] / a[case]["cpu_s"] for case in a
                            if pr[case]["cpu_s"] and a[case]["cpu_s"]})
    ratios_previous.update({f"{case}_min": pr[case]["wall_min_s"] / a[case]["wall_min_s"] for case in a})
    ratios_previous.update({f"{case}_cpu_min": pr[case]["cpu_min_s"] / a[case]["cpu_min_s"] for case in a
                            if pr[case]["cpu_min_s"] and a[case]["cpu_min_s"]})
    ratios_previous["point"] = pr["inverted_Oc"]["point_ms"] / a["inverted_Oc"]["point_ms"]
    met = {"point_ms (without the conjugate-point test)": a["inverted_Oc"]["point_without_analyse_ms"]
           <= TARGETS["point_ms"],
           "point_ms (with it)": a["inverted_Oc"]["point_ms"] <= TARGETS["point_ms"],
           "point_ms (CPU time, with it)": a["inverted_Oc"]["point_cpu_ms"] <= TARGETS["point_ms"],
           "inverted_Oc_s": a["inverted_Oc"]["wall_s"] <= TARGETS["inverted_Oc_s"],
           "static_start_s": a["static_start"]["wall_s"] <= TARGETS["static_start_s"]}
    head = subprocess.run(["git", "-C", str(new), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "-C", str(new), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True).stdout.strip())
    result = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                          "load_average_during": load},
              "before_commit": BEFORE if with_before else None, "previous_commit": PREVIOUS,
              "after_commit": head, "after_uncommitted_changes": dirty, "repeats": repeats, "results": res,
              "ratios_previous_over_after": ratios_previous, "targets": TARGETS, "targets_met": met}
    if with_before:
        b = res["before"]
        ratios = {case: b[case]["wall_s"] / a[case]["wall_s"] for case in a}
        ratios.update({f"{case}_without_analyse": b[case]["without_analyse_s"] / a[case]["without_analyse_s"]
                       for case in a})
        ratios["point_without_analyse"] = (b["inverted_Oc"]["point_without_analyse_ms"]
                                           / a["inverted_Oc"]["point_without_analyse_ms"])
        result["ratios_before_over_after"] = ratios
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1))
    for case in ("inverted_Oc", "folded_Oc", "static_start"):
        line = (f"{case:13s} previous {pr[case]['wall_s']:6.2f} s (CPU {pr[case]['cpu_s']:.2f})  after "
                f"{a[case]['wall_s']:6.2f} s (CPU {a[case]['cpu_s']:.2f})  ×{ratios_previous[case]:.2f}")
        if with_before:
            line += f"   before {b[case]['wall_s']:7.2f} s  ×{ratios[case]:.1f}"
        print(line)
    for case in ("inverted_Oc", "folded_Oc", "static_start"):
        print(f"{case:13s} factorizations / solves / full tests of analyses: "
              + ", ".join(f"{k} {res[k][case]['factorizations']} / {res[k][case]['solves']} / "
                          f"{res[k][case]['full_tests']} of {res[k][case]['analyses']}" for k in ("previous", "after")))
    print(f"point (inverted_Oc): previous {pr['inverted_Oc']['point_ms']:.0f} ms (CPU "
          f"{pr['inverted_Oc']['point_cpu_ms']:.0f}), after {a['inverted_Oc']['point_ms']:.0f} ms (CPU "
          f"{a['inverted_Oc']['point_cpu_ms']:.0f})")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
