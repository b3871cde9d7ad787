"""Figures a reader can trust (issue 13 item 8): each is written and has the expected axes labels,
legend entries and title; the check's run colours keep a 3:1 contrast against the white background."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest


def _point(lam, energy, stable=True):
    return SimpleNamespace(lam=lam, info={"energy": energy, "stable": stable})


def _branch(name, lams, energies, stable, specials=()):
    points = [_point(l, e, s) for l, e, s in zip(lams, energies, stable)]
    return SimpleNamespace(name=name, points=points,
                           specials=[SimpleNamespace(kind=k, point=points[i]) for k, i in specials])


def _labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_diagram_names_its_branches_and_keeps_coinciding_points_apart(tmp_path):
    """Branches are named by state in the legend (a switched branch says where it came from), the
    title names the scene and its parameters, and a fold and a branch point at the same place are
    drawn with different markers (a filled circle inside an open square) so both stay visible."""
    from scenarios.loader import load_scene
    from statics.diagram import diagram_figure, draw_diagram, scene_title

    folded = _branch("folded", [0.5, 0.7, 0.9], [5.0, 5.2, 5.5], [True, True, True])
    inverted = _branch("inverted", [0.5, 0.7, 0.9, 1.0], [13.0, 13.2, 13.6, 13.8], [True, True, False, False],
                       specials=[("branch", 2), ("fold", 2)])
    switched = _branch("inverted:bp0+", [0.9, 0.95], [13.6, 13.7], [False, False])
    scene = load_scene("annulus_1crease_switch")
    title = scene_title(scene, "overcurvature", 1.0)
    assert title.startswith("annulus_1crease_switch: n_c = 1, O_c = 0.7, γ = 90°")
    fig = diagram_figure([folded, inverted, switched], "overcurvature", title=title)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "$O_c$" and "varepsilon" in ax.get_ylabel() and ax.get_title() == title
    labels = _labels(ax)
    assert {"folded", "inverted", "inverted → branch point 1 (+)", "stable", "unstable", "branch point",
            "fold"} <= set(labels)
    markers = {(line.get_marker(), tuple(np.ravel(line.get_xdata())), tuple(np.ravel(line.get_ydata())))
               for line in ax.get_lines() if line.get_marker() not in ("None", "", None)}
    assert ("o", (0.9,), (13.6,)) in markers and ("s", (0.9,), (13.6,)) in markers
    degrees = diagram_figure([folded], "crease_angle", display=180 / math.pi)
    assert degrees.axes[0].get_xlabel() == r"$\gamma$ (deg)"
    draw_diagram(tmp_path / "diagram.png", [folded, inverted], "overcurvature", title=title)
    assert (tmp_path / "diagram.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_peers_figure_labels_each_panel_and_its_dotted_lines(tmp_path):
    import runpy
    from pathlib import Path

    module = runpy.run_path(str(Path(__file__).resolve().parents[1] / "benchmarks" / "peers.py"))
    ladder = [{"wall_per_simulated_s": w, "error": e} for w, e in ((0.1, 0.05), (1.0, 0.004))]
    payload = {"codes": {"dersim": {"cantilever": {"ladder": ladder}, "ring": {"ladder": ladder}}},
               "targets": [0.01, 0.003]}
    fig = module["peers_figure"](payload)
    cantilever, ring = fig.axes
    assert cantilever.get_ylabel() == "max relative error of ω₁ and the sag"
    assert ring.get_ylabel() == "relative error of ω₂"
    for ax in (cantilever, ring):
        assert ax.get_xlabel() == "wall seconds per simulated second"
        assert "target accuracies (matched-accuracy comparison)" in _labels(ax)
        dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
        assert sorted(line.get_ydata()[0] for line in dotted) == [0.003, 0.01]
    module["plot"](payload, tmp_path / "peers.png")
    assert (tmp_path / "peers.png").stat().st_size > 0


def _relative_luminance(rgb) -> float:
    def linear(c):
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
    r, g, b = (linear(c) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


@pytest.mark.parametrize("n", [2, 4, 8])
def test_the_check_figure_colours_keep_contrast_against_white(n):
    from studies.consistency_plot import rate_colour

    colours = [rate_colour(i, n) for i in range(n)]
    for colour in colours:
        assert 1.05 / (_relative_luminance(colour) + 0.05) >= 3.0, colour
    assert len({tuple(np.round(c, 6)) for c in colours}) == n  # every rate its own colour


def test_the_check_figure_has_its_axes_labels(tmp_path):
    from studies.consistency_plot import draw, figure

    br = SimpleNamespace(kappa=np.array([0.0, 3.0, 7.0]), energy=np.array([13.0, 30.0, 65.0]),
                         stable=np.array([True, True, False]), label="inverted",
                         specials=[{"value": 7.0, "energy": 65.0, "type": "fold"}])
    runs = [SimpleNamespace(trace=np.array([[0.0, 13.0], [7.1, 66.0], [8.0, 20.0]]), rate=r) for r in (1.0, 0.5)]
    fit = {"rates": [1.0, 0.5], "onsets": [7.3, 7.2], "kappa0": 7.05, "kappa0_error": 0.01, "c": 0.2,
           "p": 0.67, "p_error": 0.05}
    report = {"leg": 0, "passed": True, "delay_law": {"symmetric": fit, "imperfect": {}},
              "static_special_points": [{"value": 7.0, "type": "fold"}]}
    figures = [{"report": report, "path": [br], "landing_branch": None,
                "runs": {"symmetric": runs, "imperfect": runs}}]
    scene = SimpleNamespace(name="annulus_1crease_switch")
    fig = figure(scene, figures, {"passed": True})
    top, bottom = fig.axes[:2]
    assert top.get_xlabel() == "κ20a (added turning per segment, rad)" and top.get_ylabel() == "elastic energy ε"
    assert bottom.get_xlabel() == "ramp rate r (rad per time unit)" and bottom.get_ylabel() == "onset κ20a"
    styles = {line.get_label(): line.get_linestyle() for line in top.get_lines()}
    assert styles["symmetric, rate 1"] == "-" and styles["imperfect, rate 1"] == "--"
    draw(tmp_path / "consistency.png", scene, figures, {"passed": True})
    assert (tmp_path / "consistency.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
