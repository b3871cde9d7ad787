"""``dersim statics SCENE --param P --to X --curve Q --to2 Y``: the folds of every branch followed in Q.

After the one-parameter continuation in P (``statics.cli.run_statics``), every located fold of every
branch is continued as Q goes from the scene's value to Y (``statics.fold_curves``), and

    fold_curves.csv   one row per point of a fold curve: curve (id), type ("fold"), branch (the branch
                      in P it started from), P, Q (crease angles in degrees), energy (ε);
    region.png        the fold curves in the (Q, P) plane: each is the boundary, in the two parameters,
                      of the region where its branch's two states on either side of the fold exist (on
                      the inverted branch of a switch, the switching threshold of a symmetric ramp).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable

import numpy as np

from scenarios.spec import Scene
from statics.continuation import Branch
from statics.fold_curves import FoldCurve, follow_fold

REGION_FILES = ("fold_curves.csv", "region.png")
"""The files the two-parameter continuation adds to the output directory."""

LABELS = {"overcurvature": "$O_c$", "crease_angle": r"$\gamma$ (deg)", "kappa20a": r"$\kappa_{20a}$"}


def check_curve(scene: Scene, param: str, curve: str, to2: float) -> str:
    """``curve``'s canonical name after checking it against the scene and ``to2`` against its range
    (the ranges of ``--to``); it must differ from ``param``. ValueError names option, value and rule."""
    from statics.cli import canonical_param, check_target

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


def fold_region(branches: list[Branch], starts: list, param: str, curve: str, to2: float,
                out_dir: str | Path, progress: Callable[[str], None] | None = None) -> list[dict]:
    """Follow every located fold of ``branches`` (continued in ``param`` from ``starts`` =
    [(name, RodStatics, X, p)]) in ``curve`` to ``to2`` (degrees for the crease angle); write the two
    files; return one summary per curve."""
    out = Path(out_dir)
    base = {name: (rs, p) for name, rs, _, p in starts}
    target = math.radians(to2) if curve == "crease_angle" else float(to2)
    curves: list[tuple[str, FoldCurve]] = []
    for br in branches:
        rs, p = base[br.name.split(":")[0]]
        for sp_ in br.specials:
            if sp_.kind != "fold" or not sp_.point.info.get("located", True):
                continue
            try:
                fc = follow_fold(rs, sp_.point, p, param, curve, target, curve=len(curves), progress=progress)
            except RuntimeError as err:
                if progress:
                    progress(f"{br.name}: fold at {param} = {sp_.point.lam:.8g} not followed ({err})")
                continue
            curves.append((br.name, fc))
            if progress:
                progress(f"{br.name}: fold curve {fc.curve}, {len(fc.points)} points in {fc.wall_s:.1f} s "
                         f"({fc.stop_reason})")
    write_csv(out / "fold_curves.csv", curves)
    draw_region(out / "region.png", curves, param, curve)
    return [{"curve": fc.curve, "type": fc.kind, "branch": name, "points": len(fc.points),
             "stop": fc.stop_reason, "wall_s": fc.wall_s,
             "P_start": _display(fc.lam_param, fc.points[0].lam),
             "P_end": _display(fc.lam_param, fc.points[-1].lam),
             "Q_end": _display(fc.mu_param, fc.points[-1].mu)} for name, fc in curves]


def _display(name: str, value: float) -> float:
    return math.degrees(value) if name == "crease_angle" else float(value)


def write_csv(path: Path, curves: list[tuple[str, FoldCurve]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["curve", "type", "branch", "P", "Q", "energy"])
        for name, fc in curves:
            for pt in fc.points:
                w.writerow([fc.curve, fc.kind, name, repr(_display(fc.lam_param, pt.lam)),
                            repr(_display(fc.mu_param, pt.mu)), repr(float(pt.energy))])


def draw_region(path: Path, curves: list[tuple[str, FoldCurve]], param: str, curve: str,
                title: str | None = None) -> None:
    """The fold curves in the (Q, P) plane, each with its start (the one-parameter fold) as a dot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for name, fc in curves:
        q = np.array([_display(fc.mu_param, pt.mu) for pt in fc.points])
        p = np.array([_display(fc.lam_param, pt.lam) for pt in fc.points])
        line, = ax.plot(q, p, lw=1.8, label=f"fold {fc.curve} ({name})")
        ax.plot(q[:1], p[:1], "o", color=line.get_color(), ms=5)
    ax.set_xlabel(LABELS.get(curve, curve))
    ax.set_ylabel(LABELS.get(param, param))
    if title:
        ax.set_title(title, fontsize=10)
    if curves:
        ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
