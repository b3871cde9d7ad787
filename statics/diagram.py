"""The bifurcation diagram of ``dersim statics`` (``diagram.png``): ε against the continuation parameter.

Each branch is drawn in its own colour and named in the legend by its state (folded, inverted, circle,
cone, …; a branch switched onto at a branch point says so), solid where stable and dashed where
unstable. Special points: branch points as filled circles, folds as larger open squares, so a fold and
a branch point at the same place both stay visible; each is numbered in the order of
``special_points.json``. The title names the scene and its parameters.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from statics.continuation import branch_name_parts

PARAM_LABELS = {"overcurvature": "$O_c$", "crease_angle": r"$\gamma$ (deg)", "kappa20a": r"$\kappa_{20a}$",
                "delta": r"$\delta$"}
"""x-axis labels of the continuation parameters (the crease angle is shown in degrees)."""


def branch_label(name: str) -> str:
    """A branch's legend entry: ``"folded"``, ``"circle → branch point 1 (+)"`` for ``"circle:bp0+"``;
    a parameter suffix (``"inverted:gamma"``, the route's leg) is dropped."""
    base, steps = branch_name_parts(name)
    return " → ".join([base] + [f"branch point {step[0] + 1} ({step[1]})" for step in steps
                                if isinstance(step, tuple)])


def diagram_figure(branches: list, param: str, display: float = 1.0, title: str = ""):
    """The diagram as a matplotlib Figure (``branches``: the continuation's Branch objects; ``display``:
    the factor from the continued parameter to the axis, 180/π for the crease angle)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(7.2, 5.0))
    colours = plt.get_cmap("tab10")
    handles, number = [], 0
    for k, br in enumerate(branches):
        colour = colours(k % 10)
        lam = np.array([p.lam * display for p in br.points])
        energy = np.array([p.info.get("energy", np.nan) for p in br.points])
        stable = np.array([bool(p.info.get("stable", True)) for p in br.points])
        both = stable[:-1] & stable[1:]
        for i in range(len(lam) - 1):
            ax.plot(lam[i:i + 2], energy[i:i + 2], color=colour, lw=1.8 if both[i] else 1.1,
                    ls="-" if both[i] else "--", zorder=2)
        handles.append(Line2D([], [], color=colour, lw=1.8, label=branch_label(br.name)))
        for sp in br.specials:
            number += 1
            x, y = sp.point.lam * display, sp.point.info.get("energy", np.nan)
            if sp.kind == "branch":
                ax.plot([x], [y], "o", color=colour, ms=5, zorder=4)
            else:
                ax.plot([x], [y], "s", mfc="none", mec=colour, mew=1.4, ms=10, zorder=3)
            ax.annotate(str(number), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=7,
                        color=colour)
    handles += [Line2D([], [], color="0.3", lw=1.8, label="stable"),
                Line2D([], [], color="0.3", lw=1.1, ls="--", label="unstable"),
                Line2D([], [], color="0.3", marker="o", ls="", label="branch point"),
                Line2D([], [], color="0.3", marker="s", mfc="none", ms=9, ls="", label="fold")]
    ax.set_xlabel(PARAM_LABELS.get(param, param))
    ax.set_ylabel(r"elastic energy $\varepsilon$")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(handles=handles, fontsize=7, frameon=False)
    fig.tight_layout()
    return fig


def draw_diagram(path: Path, branches: list, param: str, display: float = 1.0, title: str = "") -> None:
    """Write ``diagram_figure`` to ``path`` (PNG)."""
    import matplotlib.pyplot as plt

    fig = diagram_figure(branches, param, display, title)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def scene_title(scene, param: str, to: float) -> str:
    """``"annulus_1crease_switch: n_c = 1, O_c = 0.7, γ = 90°, l = 1 — continued in O_c to 1.2"``."""
    import math

    parts = [f"n_c = {len(scene.rest.creases)}", f"O_c = {scene.rest.overcurvature:g}"]
    angles = sorted({round(math.degrees(c.angle), 6) for c in scene.rest.creases})
    if angles:
        parts.append("γ = " + "/".join(f"{a:g}°" for a in angles))
    parts.append(f"l = {scene.rod.length:g}")
    symbol = {"overcurvature": "O_c", "crease_angle": "γ", "kappa20a": "κ20a", "delta": "δ"}.get(param, param)
    unit = "°" if param == "crease_angle" else ""
    return f"{scene.name}: {', '.join(parts)} — continued in {symbol} to {to:g}{unit}"
