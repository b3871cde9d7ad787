"""``dersim statics SCENE --param P --to X --curve Q --to2 Y``: the folds and branch points of every
branch followed in Q, and the bistability region they bound.

After the one-parameter continuation in P (``statics.cli.run_statics``), every located fold
(``statics.fold_curves``) and every located simple branch point (``statics.branch_curves``; points of
multiplicity 2 are not followed) of every branch is continued as Q goes from the scene's value to Y, and

    fold_curves.csv   one row per point of a curve: curve (id), type ("fold" or "branch"), branch (the
                      branch in P it started from), P, Q (crease angles in degrees), energy (ε), beta
                      (the branch-point system's unfolding unknown, 0 on folds), bounds (1 where the
                      curve is a candidate first loss of stability of its state, see below);
    region.png        the curves in the (Q, P) plane, folds solid and branch points dashed, and the
                      bistability region shaded: where every state is stable.

**First loss of stability.** A state's branch in P starts stable at the scene's P0. Up to its first
fold the branch is a graph over P, so the special points met on the way are ordered by P, and the first
of them is where the state loses stability (a symmetry-breaking branch point can come before the fold:
the one-crease switch under κ20a). Its candidates are the curves of the specials up to and including
the first fold (``bounds``); at each Q the state is stable from P0 to the nearest candidate curve
(curves may cross: the nearest is taken pointwise, over every crossing of a curve that turns in Q). A
special after the first fold (on the returning, unstable part) bounds nothing. A state with no
candidate is stable over the whole computed interval. The bistability region at Q is the P interval
from P0 to the nearest first loss over all states, shaded where every state's candidates reach that Q.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from scenarios.spec import Scene
from statics.branch_curves import follow_branch
from statics.continuation import Branch, branch_name_parts
from statics.fold_curves import FoldCurve, follow_fold
from statics.params import canonical_param, check_target

REGION_FILES = ("fold_curves.csv", "region.png")
"""The files the two-parameter continuation adds to the output directory."""

LABELS = {"overcurvature": "$O_c$", "crease_angle": r"$\gamma$ (deg)", "kappa20a": r"$\kappa_{20a}$"}


@dataclass
class RegionCurve:
    """One followed special point: its curve (points in increasing μ when followed both ways), the
    branch it started from, that branch's state, whether it is a candidate first loss of it, and its
    start (Q, P) in display units (the special point refined at the scene's Q)."""

    curve: FoldCurve
    branch: str
    state: str
    bounds: bool
    origin: tuple[float, float]


def check_curve(scene: Scene, param: str, curve: str, to2: float) -> str:
    """``curve``'s canonical name after checking it against the scene and ``to2`` against its range
    (the ranges of ``--to``); it must differ from ``param``. ValueError names option, value and rule."""
    if not scene.rod.closed:
        raise ValueError(f"--curve {curve!r}: fold curves are computed for closed annuli only")
    try:
        name = check_target(scene, curve, to2)
    except ValueError as err:
        raise ValueError(str(err).replace("--param ", "--curve ").replace("--to ", "--to2 ")) from None
    if name == "delta":
        raise ValueError(f"--curve {curve!r}: one of overcurvature, crease_angle, kappa20a")
    if name == canonical_param(param):
        raise ValueError(f"--curve {curve!r}: must differ from --param {param!r}")
    return name


def first_loss_candidates(br: Branch) -> set[int]:
    """Positions in ``br.specials`` of the candidates for the first loss of stability of its state: the
    specials up to and including the first fold, when the branch is a state's (not a switched branch)
    and starts stable; empty otherwise."""
    _, steps = branch_name_parts(br.name)
    if any(isinstance(s, tuple) for s in steps) or not br.points or not br.points[0].info.get("stable"):
        return set()
    out = set()
    for i, sp_ in enumerate(br.specials):
        out.add(i)
        if sp_.kind == "fold":
            break
    return out


def follow_specials(branches: list[Branch], starts: list, param: str, curve: str, targets: list[float],
                    progress: Callable[[str], None] | None = None) -> list[RegionCurve]:
    """Follow every located fold and simple branch point of ``branches`` (continued in ``param`` from
    ``starts`` = [(name, RodStatics, X, p)]) in ``curve`` to each of ``targets`` (internal units,
    radians for the crease angle); with two targets on either side the halves are joined in increasing
    μ. A special whose curve cannot be started is reported through ``progress`` and skipped."""
    base = {name: (rs, p) for name, rs, _, p in starts}
    out: list[RegionCurve] = []
    for br in branches:
        state = branch_name_parts(br.name)[0]
        rs, p = base[state]
        bounds = first_loss_candidates(br)
        for i, sp_ in enumerate(br.specials):
            where = f"{br.name}: {sp_.kind} at {param} = {sp_.point.lam:.8g}"
            if not sp_.point.info.get("located", True):
                continue
            if sp_.kind == "branch" and sp_.multiplicity > 1:
                if progress:
                    progress(f"{where} not followed (multiplicity {sp_.multiplicity})")
                continue
            follow = follow_fold if sp_.kind == "fold" else follow_branch
            try:
                halves = [follow(rs, sp_.point, p, param, curve, to, curve=len(out), progress=progress)
                          for to in targets]
            except (RuntimeError, ValueError) as err:  # a failed start; a singular solve (LinAlgError)
                if progress:
                    progress(f"{where} not followed ({err})")
                continue
            fc = halves[0]
            origin = (_display(curve, fc.points[0].mu), _display(param, fc.points[0].lam))
            if len(halves) == 2:
                a, b = sorted(halves, key=lambda h: h.points[-1].mu)
                fc = FoldCurve(a.curve, a.kind, a.lam_param, a.mu_param, a.points[::-1] + b.points[1:],
                               f"{a.stop_reason}; {b.stop_reason}", a.wall_s + b.wall_s)
            out.append(RegionCurve(fc, br.name, state, i in bounds, origin))
            if progress:
                progress(f"{where}: curve {fc.curve}, {len(fc.points)} points in {fc.wall_s:.1f} s "
                         f"({fc.stop_reason})")
    return out


def fold_region(branches: list[Branch], starts: list, param: str, curve: str, to2: float,
                out_dir: str | Path, progress: Callable[[str], None] | None = None) -> list[dict]:
    """Follow every located fold and simple branch point of ``branches`` (continued in ``param`` from
    ``starts``) in ``curve`` to ``to2`` (degrees for the crease angle); write the two files; return
    one summary per curve."""
    out = Path(out_dir)
    target = math.radians(to2) if curve == "crease_angle" else float(to2)
    curves = follow_specials(branches, starts, param, curve, [target], progress)
    write_csv(out / "fold_curves.csv", curves)
    states = {branch_name_parts(b.name)[0]: b for b in branches if not branch_name_parts(b.name)[1]}
    draw_region(out / "region.png", polylines(curves), param, curve, band=bistable_band(curves, states))
    return [{"curve": rc.curve.curve, "type": rc.curve.kind, "branch": rc.branch, "bounds": rc.bounds,
             "points": len(rc.curve.points), "stop": rc.curve.stop_reason, "wall_s": rc.curve.wall_s,
             "P_start": _display(rc.curve.lam_param, rc.curve.points[0].lam),
             "P_end": _display(rc.curve.lam_param, rc.curve.points[-1].lam),
             "Q_end": _display(rc.curve.mu_param, rc.curve.points[-1].mu)} for rc in curves]


def _display(name: str, value: float) -> float:
    return math.degrees(value) if name == "crease_angle" else float(value)


def _qp(fc: FoldCurve) -> tuple[NDArray, NDArray]:
    return (np.array([_display(fc.mu_param, pt.mu) for pt in fc.points]),
            np.array([_display(fc.lam_param, pt.lam) for pt in fc.points]))


def write_csv(path: Path, curves: list[RegionCurve]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["curve", "type", "branch", "P", "Q", "energy", "beta", "bounds"])
        for rc in curves:
            fc = rc.curve
            for pt in fc.points:
                w.writerow([fc.curve, fc.kind, rc.branch, repr(_display(fc.lam_param, pt.lam)),
                            repr(_display(fc.mu_param, pt.mu)), repr(float(pt.energy)),
                            repr(float(pt.beta)), int(rc.bounds)])


def _crossings(q: NDArray, p: NDArray, at: NDArray) -> list[NDArray]:
    """Every value of the polyline (q, p) at each abscissa of ``at`` (NaN where a segment does not span
    it), one array per segment; a curve that turns in q has several values there."""
    out = []
    for k in range(q.size - 1):
        q0, q1 = q[k], q[k + 1]
        lo, hi = min(q0, q1), max(q0, q1)
        inside = (at >= lo) & (at <= hi)
        if q1 == q0 or not np.any(inside):
            continue
        val = np.full(at.shape, np.nan)
        val[inside] = p[k] + (at[inside] - q0) * (p[k + 1] - p[k]) / (q1 - q0)
        out.append(val)
    return out


def bistable_band(curves: list[RegionCurve], states: dict[str, Branch], samples: int = 400
                  ) -> tuple[NDArray, NDArray, NDArray] | None:
    """(Q, P_lo, P_hi) of the bistability region on ``samples`` values of Q over the curves' range
    (display units), NaN where it is unknown (a candidate curve does not reach that Q) or empty; None
    when fewer than two of ``states`` (the branches of the states, name → branch) start stable.

    P_lo is the states' common start P0; P_hi the nearest first loss (module doc), or the end of the
    computed interval for a state without candidates."""
    stable = {s: b for s, b in states.items() if b.points and b.points[0].info.get("stable")}
    if len(stable) < 2 or not curves:
        return None
    first = next(iter(stable.values()))
    p0 = _display(first.param, first.points[0].lam)
    direction = math.copysign(1.0, _display(first.param, first.points[-1].lam) - p0)
    q_all = np.concatenate([_qp(rc.curve)[0] for rc in curves])
    q = np.linspace(q_all.min(), q_all.max(), samples)
    reach = np.full(q.shape, np.inf)  # direction · (first loss − P0) over the states
    for name, br in stable.items():
        cands = [rc for rc in curves if rc.state == name and rc.bounds]
        if not cands:
            end = max(direction * (_display(br.param, pt.lam) - p0) for pt in br.points)
            reach = np.minimum(reach, end)
            continue
        V = np.array([direction * (v - p0) for rc in cands for v in _crossings(*_qp(rc.curve), q)])
        if V.size == 0:
            return q, np.full(q.shape, np.nan), np.full(q.shape, np.nan)
        missing = np.isnan(V)
        # a candidate on the far side of P0: the state has lost stability before P0 there
        near = np.min(np.where(missing, np.inf, np.maximum(np.where(missing, 0.0, V), 0.0)), axis=0)
        reach = np.where(np.any(~missing, axis=0), np.minimum(reach, near), np.nan)
    hi = np.where(np.isfinite(reach) & (reach > 0), p0 + direction * reach, np.nan)
    return q, np.where(np.isnan(hi), np.nan, p0), hi


def polylines(curves: list[RegionCurve]) -> list[dict]:
    """The curves as plain data for ``draw_region`` (and JSON): per curve its id, type, branch, bounds,
    origin and the polyline Q, P in display units."""
    out = []
    for rc in curves:
        q, p = _qp(rc.curve)
        out.append({"curve": rc.curve.curve, "type": rc.curve.kind, "branch": rc.branch, "bounds": rc.bounds,
                    "origin": list(rc.origin), "Q": q.tolist(), "P": p.tolist()})
    return out


def draw_region(path: Path, lines: list[dict], param: str, curve: str,
                band: tuple[NDArray, NDArray, NDArray] | None = None, title: str | None = None,
                ax=None, legend: bool = True) -> None:
    """The curves ``lines`` (``polylines``) in the (Q, P) plane, folds solid and branch points dashed,
    each with its start (the one-parameter special point) as a dot and the candidates of a first loss
    drawn heavier, and the bistability region ``band`` (``bistable_band``) shaded. With ``ax`` it
    draws there and saves nothing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if band is not None:
        q, lo, hi = (np.asarray(x, dtype=float) for x in band)
        ax.fill_between(q, lo, hi, where=np.isfinite(hi), color="0.86", lw=0,
                        label="bistable: both states stable")
    for ln in lines:
        label = f"{ln['type']} {ln['curve']} ({ln['branch']})" + (", first loss" if ln["bounds"] else "")
        line, = ax.plot(ln["Q"], ln["P"], "-" if ln["type"] == "fold" else "--",
                        lw=2.0 if ln["bounds"] else 1.2, label=label)
        ax.plot(*ln["origin"], "o", color=line.get_color(), ms=4)
    ax.set_xlabel(LABELS.get(curve, curve))
    ax.set_ylabel(LABELS.get(param, param))
    if title:
        ax.set_title(title, fontsize=9)
    if legend and (lines or band is not None):
        ax.legend(fontsize=7, frameon=False)
    if own:
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
