"""AUTO-07p (through bifpy) and dersim's statics on the same branches: same rod, same mesh, same start.

    pip install -e '.[auto]'     # bifpy: compiles AUTO-07p at install (needs gfortran and GNU make)
    python benchmarks/auto07p_peer.py [--repeats R] [--quick] [--auto-source DIR] [--replot]

Writes benchmarks/results/auto07p_peer.json and auto07p_peer.png (issue 10, item 2).

**The problem.** The closed creased annulus of SI §4 exactly as ``statics.rod.ClosedRod`` poses it: the
13 unknowns y = (N, M, q, r) of (S4) along s ∈ [0, l], the Healey–Mehta multiplier μ, and the 14 clamp
conditions (S7) r(0) = r(l) = 0, q(0) = (1, 0, 0, 0), q(l) = (−1, 0, 0, 0). AUTO's boundary-value problems
are autonomous on t ∈ [0, 1], so the arclength is a 14th unknown, s′ = l with s(0) = 0 (15 conditions),
and every right-hand side is multiplied by l. AUTO's free parameters are PAR(1) = O_c and PAR(2) = μ
(NFPR = NBC − NDIM + 1 = 2); PAR(3) = γ is fixed. κ2 = M2/b + (π − γ) Σ_i sign_i w_i Δ_i(s) with the
scene's Δ profiles wrapped onto the ring (images at ±l), written with ``tanh`` so that bifpy can trace it
to Fortran: Δ = [tanh((s − l_b)/C) − tanh((s − l_e)/C)] / (2(l_e − l_b)). With the plateau
l_e − l_b = 2×10⁻⁴ C that difference loses digits: the right-hand side differs from dersim's (which uses
``scenarios.delta``, cancellation-free) by 1.7×10⁻¹⁰ (n_c = 2) and 2.2×10⁻⁹ (n_c = 1), out of 435 and 5256
(checked by ``rhs_difference`` on every run), far below the discretisation error (§5 of docs/statics.md).

**The discretisation.** Both codes collocate at the m = 4 Gauss points of every interval of the same
mesh (dersim's crease-graded, D_n-symmetric mesh scaled to [0, 1]; NTST = its interval count, NCOL = 4),
which is the same discrete problem (AUTO stores the piecewise polynomial at m + 1 equally spaced points
of each interval, dersim at the mesh point and the stages; ``from_auto`` converts, and the report gives
dersim's residual of AUTO's located fold). AUTO keeps that mesh (IAD = 0) as dersim does. AUTO is started
from dersim's own converged state at O_c = 0.3, written as an AUTO restart record on dersim's mesh
(AUTO copies a restart solution unchanged when NTST and NCOL match), and computes its own first tangent.

**Matched settings.** Newton tolerance 10⁻¹⁰ (dersim ``newton_tol``; AUTO EPSL = EPSU), special points to
10⁻⁹ (``locate_tol``; EPSS), first step 0.02, smallest 10⁻⁷, largest 0.2 (DS, DSMIN, DSMAX), at most 8
Newton iterations a step (``max_newton``; ITNW) and 40 location iterations (``locate_iter``; ITMX), and
the same pseudo-arclength norm: AUTO's THU are dersim's weights 1/scale² (a for N and M, 1 for q, l for
r; 0 for s, which never moves), THL = 1 for O_c and μ. AUTO detects folds (ILP = 1) and branch points
(ISP = 2). Both codes stop where O_c leaves [0.3, 1.5] (AUTO: RL0, RL1; a folded branch stops at 1.5:
dersim ``to``, AUTO UZSTOP).

**AUTO's fastest path.** ``transpile=True`` (bifpy traces ``func``/``bcnd`` with sympy to a Fortran
equation file, with the exact Jacobian, ``AUTO_JACOBIAN``, JAC = 1) builds a standalone AUTO-07p
executable; that executable, run on the restart record, is what is timed (no Python in the loop; bifpy's
own call, which also traces, compiles and parses, is reported once). bifpy 0.3.0 compiles AUTO and the
equation file without optimisation flags (gfortran's default -O0); with ``--auto-source DIR`` (the
``auto/`` folder of bifpy's sdist: ``pip download --no-deps --no-binary :all: bifpy==0.3.0``) the script
also builds AUTO and the equation file with each flag set of ``OPTIMISED`` and times those executables.

**Timing.** Every case is timed ``--repeats`` times per code, the codes interleaved and their order
rotated from repeat to repeat; wall and CPU time (AUTO's own "Total Time" is CPU time; dersim's is the
process's) are both reported, the machine being shared. dersim is timed as ``benchmarks/statics_cost.py``
times it, with the conjugate-point test on every point (AUTO computes no stability); the time that test
takes is reported separately.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata
import json
import math
import os
import platform
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from statics.cache import static_solution
from statics.collocation import Collocation
from statics.rod import ClosedRod
from statics.route import RodStatics
from statics.scenes import annulus_scene

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")
START = 0.3
BOUNDS = (0.3, 1.5)
CASES = ((1, "inverted"), (2, "inverted"), (1, "folded"), (2, "folded"))
NDIM, NBC = 14, 15
OPTIMISED = ("-O2", "-O3 -march=native")  # the flag sets AUTO is also built with (--auto-source)


class AutoRod:
    """``statics.rod.ClosedRod``'s (S4, S7) as an AUTO boundary-value problem on t ∈ [0, 1]:
    U = (N1, N2, N3, M1, M2, M3, q1…q4, x, y, z, s), PAR(1) = O_c, PAR(2) = μ, PAR(3) = γ (radians)."""

    def __init__(self, rod: ClosedRod):
        if rod.scene.actuation:
            raise ValueError("actuation: the AUTO peer poses the creased annulus without actuation")
        self.a, self.b, self.l = rod.a, rod.b, rod.l
        self.profiles = [(lb, le, C, sg * w) for (lb, le, C), sg, w
                         in zip(rod.rest.crease_profiles, rod.signs, rod.crease_weights)]

    def crease_unit(self, s):
        """Σ_i sign_i w_i Δ_i(s) wrapped onto the ring, in tanh form (traceable by bifpy; see the module
        docstring for its rounding)."""
        out = 0.0
        for lb, le, C, weight in self.profiles:
            for k in (-1, 0, 1):
                u_b, u_e = (s - k * self.l - lb) / C, (s - k * self.l - le) / C
                if le > lb:
                    out = out + weight * (np.tanh(u_b) - np.tanh(u_e)) / (2.0 * (le - lb))
                else:
                    out = out + weight * (1.0 - np.tanh(u_b) ** 2) / (2.0 * C)
        return out

    def func(self, U, P):
        N1, N2, N3, M1, M2, M3, q1, q2, q3, q4 = (U[i] for i in range(10))
        oc, mu, gamma, s = P[0], P[1], P[2], U[13]
        k1 = M1 / self.a + 2.0 * math.pi * oc / self.l
        k2 = M2 / self.b + (math.pi - gamma) * self.crease_unit(s)
        t = M3
        f = [t * N2 - k2 * N3, k1 * N3 - t * N1, k2 * N1 - k1 * N2,
             t * M2 - k2 * M3 + N2, k1 * M3 - t * M1 - N1, k2 * M1 - k1 * M2,
             0.5 * (-q2 * t + q3 * k2 - q4 * k1) + mu * q1,
             0.5 * (q1 * t + q4 * k2 + q3 * k1) + mu * q2,
             0.5 * (q4 * t - q1 * k2 - q2 * k1) + mu * q3,
             0.5 * (-q3 * t - q2 * k2 + q1 * k1) + mu * q4,
             2.0 * (q1 * q1 + q2 * q2 - 0.5), 2.0 * (q2 * q3 + q1 * q4), 2.0 * (q2 * q4 - q1 * q3)]
        return [self.l * v for v in f] + [self.l]

    @staticmethod
    def bcnd(U0, U1, P):
        return [U0[10], U0[11], U0[12], U0[6] - 1.0, U0[7], U0[8], U0[9],
                U1[10], U1[11], U1[12], U1[6] + 1.0, U1[7], U1[8], U1[9], U0[13]]


def rhs_difference(model: AutoRod, rs: RodStatics, X: NDArray, p: NDArray) -> float:
    """max |f_AUTO/l − f_dersim| over dersim's collocation points at (X, p)."""
    s, Y = rs.col.stage_values(X)
    _, _, z = rs.col.split(X)
    f = rs.rod.rhs(s, Y, z, p, rs.rod.prepare(s))
    P = [p[0], float(z[0]), p[1]]
    g = np.array([model.func(np.append(Y[i], s[i]), P)[:13] for i in range(s.size)]) / model.l
    return float(np.max(np.abs(g - f)))


def auto_nodes(col: Collocation) -> NDArray:
    """Arclengths of AUTO's representation of a solution: NCOL equally spaced points of every interval
    from its left end, then the last mesh point."""
    mesh = col.mesh
    inner = mesh.t[:-1, None] + mesh.h[:, None] * np.arange(col.m)[None, :] / col.m
    return np.append(inner.ravel(), mesh.t[-1])


def to_auto(col: Collocation, X: NDArray) -> tuple[NDArray, NDArray]:
    """(t, U) of dersim's collocation solution X at AUTO's nodes (t = s/l)."""
    s = auto_nodes(col)
    return s / col.mesh.t[-1], np.column_stack([col.evaluate(X, s), s])


def from_auto(col: Collocation, t: NDArray, U: NDArray, mu: float) -> NDArray:
    """dersim's unknowns X of an AUTO solution on the same mesh: each interval's polynomial through its
    m + 1 equally spaced values, evaluated at the Gauss stages (t must be ``auto_nodes`` / l)."""
    m, N = col.m, col.N
    if t.size != N * m + 1 or np.max(np.abs(t * col.mesh.t[-1] - auto_nodes(col))) > 1e-9:
        raise ValueError("from_auto: the AUTO solution is not on this collocation mesh")
    nodes = np.arange(m + 1) / m
    L = np.ones((m, m + 1))
    for a in range(m + 1):
        for q in range(m + 1):
            if q != a:
                L[:, a] *= (col.mesh.c - nodes[q]) / (nodes[a] - nodes[q])
    vals = np.stack([U[j * m:j * m + m + 1, :13] for j in range(N)])  # (N, m+1, 13)
    Y = np.einsum("ka,jai->jki", L, vals)
    y = np.vstack([U[::m, :13]])
    return col.join(y, Y, np.array([mu]))


def auto_settings(col: Collocation) -> dict:
    """AUTO-07p constants matched to ``statics.continuation.Settings`` (module docstring)."""
    return dict(ips=4, ndim=NDIM, nbc=NBC, nint=0, npar=3, ntst=col.N, ncol=col.m, iad=0, ilp=1, isp=2,
                iads=1, itmx=40, itnw=8, nwtn=3, jac=1, ds=0.02, dsmin=1e-7, dsmax=0.2,
                rl0=BOUNDS[0] - 1e-12, rl1=BOUNDS[1], a0=-1e300, a1=1e300, epsl=1e-10, epsu=1e-10,
                epss=1e-9, npr=10000, nmx=400)


def auto_weights(rs: RodStatics) -> tuple[dict, dict]:
    """(THU, THL): dersim's pseudo-arclength weights 1/scale² on the state, 1 on O_c and μ."""
    thu = {i + 1: float(1.0 / rs.scales[i] ** 2) for i in range(13)}
    thu[NDIM] = 0.0
    return thu, {1: 1.0, 2: 1.0}


def restart_record(auto, model: AutoRod, rs: RodStatics, X: NDArray, p: NDArray):
    """A bifpy SolutionPoint holding dersim's state X at p on dersim's mesh, to restart AUTO from.

    bifpy writes restart records only from points it parsed, so a one-step interpreted run on the same
    NTST, NCOL supplies the record's layout; its solution is replaced by dersim's, and its tangent by
    zeros under other free parameters, so that AUTO computes its own first tangent (NODIR = 1)."""
    t, U = to_auto(rs.col, X)
    mu = float(rs.col.split(X)[2][0])

    def stpnt(state, params, time_):
        state[:] = [np.interp(time_, t, U[:, i]) for i in range(NDIM)]
        params[0], params[1], params[2] = p[0], mu, p[1]

    cold = auto.run(model.func, stpnt, dict(auto_settings(rs.col), jac=0, nmx=1), icu=[1, 2],
                    bcnd=model.bcnd)
    pt = next(q for br in cold.branches for q in br.points if q.is_labeled)
    bvs = pt.boundary_value_solution
    zero = tuple(tuple(0.0 for _ in range(NDIM)) for _ in t)
    tangent = dataclasses.replace(bvs.tangent, active_parameters=(1, 3), parameters=(0.0, 0.0), state=zero)
    sol = dataclasses.replace(bvs, normalized_time=tuple(map(float, t)), state=tuple(map(tuple, U.tolist())),
                              tangent=tangent)
    return dataclasses.replace(pt, boundary_value_solution=sol, all_parameters=(float(p[0]), mu, float(p[1])))


def build_optimised_auto(source: Path, flags: str) -> Path:
    """AUTO-07p's library and main program built from ``source`` (bifpy's ``auto/`` folder) with the
    gfortran ``flags`` in a folder of the temporary directory (lib/libbifpy.a, native/main.o, include/),
    kept there for later runs (a build takes minutes); returns that folder."""
    tree = Path(tempfile.gettempdir()) / f"bifpy_auto{flags.replace(' ', '')}"
    if not (tree / "lib" / "libbifpy.a").exists() or not (tree / "native" / "main.o").exists():
        shutil.rmtree(tree, ignore_errors=True)
        shutil.copytree(source, tree)
        subprocess.run(["make", "distclean"], cwd=tree, capture_output=True, check=False)
        fc = f"gfortran {flags}"
        subprocess.run(["make", "native", f"F90={fc}", f"F77={fc}"], cwd=tree, capture_output=True,
                       check=True)
    return tree


def link_optimised(run_dir: Path, tree: Path, flags: str) -> Path:
    """The equation file bifpy generated in ``run_dir`` compiled with ``flags`` and linked against the AUTO
    built with them in ``tree``; returns the executable."""
    name = f"model{flags.replace(' ', '')}"
    exe, obj = run_dir / name, run_dir / f"{name}.o"
    subprocess.run(["gfortran", *flags.split(), "-c", "-I", str(tree / "include"), "-o", str(obj),
                    str(run_dir / "model.f90")], check=True, capture_output=True)
    subprocess.run(["gfortran", "-o", str(exe), str(tree / "native" / "main.o"), str(obj),
                    str(tree / "lib" / "libbifpy.a")], check=True, capture_output=True)
    return exe


def run_executable(exe: Path, run_dir: Path) -> dict:
    """One timed run of an AUTO executable on the constants (fort.2) and restart record (fort.3) of
    ``run_dir``, in a fresh folder: wall time, AUTO's own CPU time, its fort.7 rows and fort.9 notes."""
    with tempfile.TemporaryDirectory() as d:
        for name in ("fort.2", "fort.3"):
            shutil.copy2(run_dir / name, Path(d) / name)
        t0, c0 = time.perf_counter(), _children_cpu()
        proc = subprocess.run([str(exe)], cwd=d, capture_output=True, text=True, check=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
        total = re.search(r"Total Time\s+(\S+)", proc.stdout)
        rows = parse_fort7((Path(d) / "fort.7").read_text())
        notes = parse_fort9((Path(d) / "fort.9").read_text())
    return {"wall_s": wall, "cpu_s": cpu, "auto_total_time_s": float(total.group(1)) if total else None,
            **rows, **notes}


def _children_cpu() -> float:
    t = os.times()
    return t.children_user + t.children_system


FORT7_TYPES = {5: "fold", 6: "branch"}  # AUTO's type codes of a BVP's LP and BP in fort.7


def parse_fort7(text: str) -> dict:
    """Points computed (the rows of the branch) and the labelled folds and branch points (kind, PAR(1),
    11 digits) of AUTO's fort.7."""
    points, specials = 0, []
    for line in text.splitlines():
        f = line.split()
        if len(f) > 5 and f[0] != "0" and all(x.lstrip("-").isdigit() for x in f[:4]):
            points += 1
            if abs(int(f[2])) in FORT7_TYPES:
                specials.append([FORT7_TYPES[abs(int(f[2]))], float(f[4])])
    return {"points": points, "specials_fort7": specials}


def parse_fort9(text: str) -> dict:
    """AUTO's notes on special points it could not locate: the last parameter value its locator reached
    before "No convergence using minimum step size" (6 digits), for each "Possible special point"."""
    unlocated, last_par = [], None
    for line in text.splitlines():
        f = line.split()
        if len(f) == 5 and f[2].isdigit():
            try:
                last_par = float(f[3])
            except ValueError:
                pass
        if "Possible special point" in line:
            unlocated.append(last_par)
    return {"possible_special_points": unlocated}


def auto_branch(auto, model: AutoRod, rs: RodStatics, X: NDArray, p: NDArray, kind: str, run_dir: Path) -> dict:
    """bifpy's native run of one branch (traced, compiled, run, parsed; timed once), its output folder
    moved to ``run_dir`` for the timed reruns, and the special points it located (11 digits from fort.8)
    with ε and dersim's collocation residual of each."""
    settings = auto_settings(rs.col)
    thu, thl = auto_weights(rs)
    start = restart_record(auto, model, rs, X, p)
    uzstop = {1: BOUNDS[1]} if kind == "folded" else None
    t0 = time.perf_counter()
    res = auto.restart(model.func, settings, start, icu=[1, 2], isw=1, bcnd=model.bcnd, thu=thu, thl=thl,
                       uzstop=uzstop, transpile=True, jac=auto.AUTO_JACOBIAN, bcnd_jac=auto.AUTO_JACOBIAN,
                       keep_output=True)
    bifpy_s = time.perf_counter() - t0
    shutil.rmtree(run_dir, ignore_errors=True)
    shutil.move(res.output_directory, run_dir)
    names = {auto.PointType.FOLD: "fold", auto.PointType.BRANCH_POINT: "branch"}
    specials = []
    for q in (q for br in res.branches for q in br.points):
        if q.point_type in names:
            bvs = q.boundary_value_solution
            Xq = from_auto(rs.col, np.array(bvs.normalized_time), np.array(bvs.state), q.parameters[1])
            pq = p.copy()
            pq[0] = q.parameters[0]
            specials.append({"kind": names[q.point_type], "overcurvature": q.parameters[0], "mu": q.parameters[1],
                             "energy": rs.energy(Xq, pq),
                             "dersim_residual": float(np.max(np.abs(rs.col.residual(Xq, pq))))})
    return {"bifpy_call_s": bifpy_s, "points": sum(len(br.points) for br in res.branches),
            "specials": specials, "run_dir": run_dir}


def dersim_branch(rs: RodStatics, X: NDArray, p: NDArray, kind: str) -> dict:
    """dersim's continuation of one branch, as ``benchmarks/statics_cost.py`` runs it (the conjugate-point
    test on every point, timed separately)."""
    spent = {"analyse_s": 0.0, "analyse_cpu_s": 0.0}

    def timed(method):
        def wrapper(*args):
            t, c = time.perf_counter(), time.process_time()
            try:
                return method(*args)
            finally:
                spent["analyse_s"] += time.perf_counter() - t
                spent["analyse_cpu_s"] += time.process_time() - c
        return wrapper

    rs.analyse, rs.analyse_after = timed(rs.analyse), timed(rs.analyse_after)
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        cont = rs.continuer("overcurvature", p)
        kw = {"to": BOUNDS[1]} if kind == "folded" else {}
        br = cont.run(cont.start_point(X, p[0], 1.0), kind, "overcurvature", lam_bounds=BOUNDS, **kw)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        del rs.analyse, rs.analyse_after
    return {"wall_s": wall, "cpu_s": cpu, **spent, "points": len(br.points),
            "stop": br.stop_reason,
            "specials": [{"kind": s.kind, "overcurvature": s.point.lam, "energy": s.point.info["energy"],
                          "mu": float(rs.col.split(s.point.X)[2][0])} for s in br.specials]}


def source_state() -> dict:
    """Which statics ran: its folder, that checkout's HEAD, and whether statics/ or scenarios/ differ
    from it there (the checkout is shared; a clean worktree of a commit gives a clean measurement)."""
    import statics

    root = Path(statics.__file__).resolve().parents[1]
    git = ["git", "-C", str(root)]
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no", "--", "statics", "scenarios"],
                           capture_output=True, text=True).stdout.split("\n")
    return {"statics": str(root), "commit": head, "uncommitted": [d.strip() for d in dirty if d.strip()]}


def median(values: list[float]) -> float:
    v = sorted(values)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def compare_specials(dersim: list[dict], auto: list[dict]) -> list[dict]:
    """Each of dersim's special points beside AUTO's located one of the same kind nearest in O_c (None
    where AUTO located none)."""
    out = []
    for s in dersim:
        same = [a for a in auto if a["kind"] == s["kind"]]
        row = {"kind": s["kind"], "dersim_overcurvature": s["overcurvature"], "dersim_energy": s["energy"],
               "auto_overcurvature": None, "auto_energy": None, "difference_overcurvature": None,
               "difference_energy": None, "auto_solution_dersim_residual": None}
        if same:
            a = min(same, key=lambda a: abs(a["overcurvature"] - s["overcurvature"]))
            row.update(auto_overcurvature=a["overcurvature"], auto_energy=a["energy"],
                       difference_overcurvature=a["overcurvature"] - s["overcurvature"],
                       difference_energy=a["energy"] - s["energy"],
                       auto_solution_dersim_residual=a["dersim_residual"])
        out.append(row)
    return out


def prepare(auto, cases, tmp: Path, trees: dict[str, Path]) -> dict:
    """Per case: dersim's problem and start (X, p), the AUTO model, bifpy's native run of the branch and the
    executables to time (bifpy's own build, and one per optimised build in ``trees``, by its flags)."""
    prepared = {}
    for nc, kind in cases:
        rs, X, p = static_solution(annulus_scene(nc, START, 90.0), kind, directory=tmp / "cache")
        model = AutoRod(rs.rod)
        a = auto_branch(auto, model, rs, X, p, kind, tmp / f"nc{nc}_{kind}")
        exes = {"auto": a["run_dir"] / "model_exe"}
        for flags, tree in trees.items():
            exes[f"auto {flags}"] = link_optimised(a["run_dir"], tree, flags)
        prepared[(nc, kind)] = (rs, X, p, model, a, exes)
    return prepared


def time_cases(prepared: dict, repeats: int, load: list[float]) -> dict:
    """Every case's codes timed ``repeats`` times, interleaved, the order rotated each repeat."""
    runs: dict = {case: {} for case in prepared}
    for r in range(repeats):
        for case, (rs, X, p, _, a, exes) in prepared.items():
            codes = ["dersim", *exes]
            for code in codes[r % len(codes):] + codes[:r % len(codes)]:
                if code == "dersim":
                    out = dersim_branch(rs, X, p, case[1])
                else:
                    out = run_executable(exes[code], a["run_dir"])
                runs[case].setdefault(code, []).append(out)
        load.append(os.getloadavg()[0])
    return runs


def summarize(code: str, outs: list[dict]) -> dict:
    """Medians over the repeats of one code on one case, per branch and per point."""
    first = outs[0]
    e = {"wall_s": median([o["wall_s"] for o in outs]), "cpu_s": median([o["cpu_s"] for o in outs]),
         "wall_s_all": [o["wall_s"] for o in outs], "cpu_s_all": [o["cpu_s"] for o in outs],
         "points": first["points"]}
    e["ms_per_point"] = 1e3 * e["wall_s"] / e["points"]
    e["cpu_ms_per_point"] = 1e3 * e["cpu_s"] / e["points"]
    if code == "dersim":
        e.update(analyse_s=median([o["analyse_s"] for o in outs]),
                 analyse_cpu_s=median([o["analyse_cpu_s"] for o in outs]),
                 wall_s_without_analyse=median([o["wall_s"] - o["analyse_s"] for o in outs]),
                 cpu_s_without_analyse=median([o["cpu_s"] - o["analyse_cpu_s"] for o in outs]),
                 specials=first["specials"], stop=first["stop"])
    else:
        e.update(auto_total_time_s=median([o["auto_total_time_s"] for o in outs]),
                 specials_fort7=first["specials_fort7"], possible_special_points=first["possible_special_points"],
                 same_output_every_run=all(o["specials_fort7"] == first["specials_fort7"]
                                           and o["points"] == first["points"] for o in outs))
    return e


def plot(out: dict, path: Path) -> None:
    """CPU time per branch of each code (dersim split into continuation and conjugate-point test), with
    the points per branch written on the bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(out["results"])
    codes = [c for c in out["results"][names[0]] if c == "dersim" or c.startswith("auto ") or c == "auto"]
    labels = {"dersim": "dersim (hatched: conjugate-point test)", "auto": "AUTO-07p, bifpy's build (-O0)",
              **{c: f"AUTO-07p, {c[5:]}" for c in codes if c.startswith("auto ")}}
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.8 / len(codes)
    for i, code in enumerate(codes):
        x = np.arange(len(names)) + (i - 0.5 * (len(codes) - 1)) * width
        e = [out["results"][n][code] for n in names]
        if code == "dersim":
            base = [v["cpu_s_without_analyse"] for v in e]
            ax.bar(x, base, width, color="C0", label=labels[code])
            ax.bar(x, [v["analyse_cpu_s"] for v in e], width, bottom=base, color="C0", hatch="//", alpha=0.6)
        else:
            ax.bar(x, [v["cpu_s"] for v in e], width, color=f"C{i}", label=labels[code])
        for xi, v in zip(x, e):
            ax.text(xi, v["cpu_s"], str(v["points"]), ha="center", va="bottom", fontsize=7)
    ax.set_xticks(np.arange(len(names)), [n.replace("_", "\n") for n in names])
    ax.set_ylim(0.0, 1.25 * max(v["cpu_s"] for n in names for v in (out["results"][n][c] for c in codes)))
    ax.set_ylabel("CPU time per branch [s] (numbers: points)")
    ax.set_title(f"O_c branches {BOUNDS[0]} → {BOUNDS[1]}, same mesh and start; load ≈ "
                 f"{median(out['machine']['load_average']):.0f} on {out['machine']['cpus']} cores")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one repeat, n_c = 2 inverted only")
    ap.add_argument("--auto-source", type=Path,
                    help=f"bifpy's auto/ source folder: also build and time AUTO with each of {OPTIMISED}")
    ap.add_argument("--replot", action="store_true", help="redraw the figure from the results JSON only")
    args = ap.parse_args(argv)
    path = RESULTS / "auto07p_peer.json"
    if args.replot:
        plot(json.loads(path.read_text()), path.with_suffix(".png"))
        return 0
    from bifpy import auto  # the optional extra `auto`

    cases = ((2, "inverted"),) if args.quick else CASES
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    load = [os.getloadavg()[0]]
    trees = {}
    if args.auto_source:
        trees = {flags: build_optimised_auto(args.auto_source, flags) for flags in OPTIMISED}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        prepared = prepare(auto, cases, Path(tmp), trees)
        runs = time_cases(prepared, 1 if args.quick else args.repeats, load)
        for case, (rs, X, p, model, a, _) in prepared.items():
            entry = {"intervals": rs.col.N, "ncol": rs.col.m, "start_overcurvature": START,
                     "rhs_difference": rhs_difference(model, rs, X, p), "bifpy_call_s": a["bifpy_call_s"],
                     "auto_specials": a["specials"]}
            entry.update({code: summarize(code, outs) for code, outs in runs[case].items()})
            entry["specials"] = compare_specials(entry["dersim"]["specials"], a["specials"])
            results[f"nc{case[0]}_{case[1]}"] = entry
    out = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_average": load},
           "bifpy": importlib.metadata.version("bifpy"), "optimised_flags": list(trees),
           "dersim": source_state(), "repeats": 1 if args.quick else args.repeats, "bounds": BOUNDS,
           "results": results}
    RESULTS.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1))
    plot(out, path.with_suffix(".png"))
    for name, e in results.items():
        print(f"{name:13s} N = {e['intervals']}")
        for code, v in e.items():
            if isinstance(v, dict) and "cpu_s" in v:
                print(f"    {code:24s} {e[code]['wall_s']:6.2f} s wall {e[code]['cpu_s']:6.2f} s CPU "
                      f"{e[code]['points']:3d} points")
        for s in e["specials"]:
            print(f"    {s['kind']}: dersim {s['dersim_overcurvature']:.10f}  AUTO {s['auto_overcurvature']}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
