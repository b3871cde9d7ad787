"""Continuation in any real-valued scene key (statics/scene_key.py, `--param KEY` of the statics CLI).

Every point of a branch continued in a key is checked against the scene loaded afresh with that key set
to the point's value: the point must solve that scene's own collocation problem (the ordinary path,
ClosedRod at the scene's parameters) and have its energy."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.loader import load_scene
from statics.cli import main, run_statics
from statics.params import check_target
from statics.collocation import Collocation
from statics.rod import ClosedRod
from statics.route import scene_mesh

ONE_CREASE = """\
[scene]
name = "one_crease_list"
format = 1

[rod]
closed = true
length = 1.0
vertices = 200

[rest]
overcurvature = 0.7

[[rest.crease]]
centre = 0.5
angle_deg = 90.0
C = 0.002
"""


@pytest.fixture(scope="module")
def one_crease_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("keys") / "one_crease_list.toml"
    path.write_text(ONE_CREASE)
    return str(path)


def _rows(out):
    import csv

    with open(out / "branches.csv") as fh:
        return list(csv.DictReader(fh))


def _check_points(summary, source, key, overrides=()):
    """Each branch point solves the scene rebuilt at its value (ClosedRod of that scene at its own
    parameters, on the branch's mesh, which is the start scene's); returns the checked values."""
    mesh = scene_mesh(load_scene(source, list(overrides)))
    checked = []
    for br in summary["_branches"]:
        for pt in br.points:
            rod = ClosedRod(load_scene(source, list(overrides) + [f"{key}={float(pt.lam)!r}"]))
            col = Collocation(rod, mesh)
            assert np.max(np.abs(col.residual(pt.X, rod.scene_params()))) < 1e-8, (key, pt.lam)
            _, Y, _ = col.split(pt.X)
            energy = col.quadrature(rod.energy_density(Y.reshape(-1, rod.n)).reshape(col.N, col.m))
            assert pt.info["energy"] == pytest.approx(energy, rel=1e-12)
            checked.append(pt.lam)
    return checked


def _run(tmp_path, source, key, to, overrides=()):
    import statics.cli as cli

    seen = []
    real = cli._rod_branches

    def keep(*a, **k):
        out = real(*a, **k)
        seen.extend(out)
        return out

    cli._rod_branches = keep
    try:
        scene = load_scene(source, list(overrides))
        summary = run_statics(scene, key, to, tmp_path / "out", switch=False, progress=None,
                              source=source, overrides=list(overrides))
    finally:
        cli._rod_branches = real
    summary["_branches"] = seen
    return summary


def test_width_to_thickness_changes_a_and_every_point_solves_its_scene(tmp_path):
    """section.width_to_thickness enters through a = b (w/t)²: the folded and inverted states of the
    one-crease switch continued from w/t = 20 to 21."""
    s = _run(tmp_path, "annulus_1crease_switch", "section.width_to_thickness", 21.0)
    assert {b["state"] for b in s["branches"]} == {"folded", "inverted"}
    assert all(b["stop"] == "target" for b in s["branches"])
    values = _check_points(s, "annulus_1crease_switch", "section.width_to_thickness")
    assert min(values) == 20.0 and max(values) == pytest.approx(21.0, abs=1e-12)
    rows = _rows(tmp_path / "out")
    assert {r["param"] for r in rows} == {"section.width_to_thickness"}


def test_a_list_indexed_crease_key(tmp_path, one_crease_file):
    """rest.crease[0].angle_deg (degrees, the file's units) from 90 to 100: every point solves its scene,
    and the end agrees with the same state continued in the alias crease_angle."""
    s = _run(tmp_path, one_crease_file, "rest.crease[0].angle_deg", 100.0)
    _check_points(s, one_crease_file, "rest.crease[0].angle_deg")
    alias = run_statics(load_scene(one_crease_file), "crease_angle", 100.0, tmp_path / "alias", switch=False,
                        progress=None)
    ends = {}
    for rows, scale in ((_rows(tmp_path / "out"), 1.0), (_rows(tmp_path / "alias"), 1.0)):
        for name in ("folded", "inverted"):
            last = [r for r in rows if r["branch"] == name][-1]
            ends.setdefault(name, []).append((float(last["value"]) * scale, float(last["energy"])))
    for name, ((v1, e1), (v2, e2)) in ends.items():
        assert v1 == pytest.approx(100.0, abs=1e-9) and v2 == pytest.approx(100.0, abs=1e-9)
        assert e1 == pytest.approx(e2, rel=1e-9), name
    assert alias["param"] == "crease_angle"


def test_a_crease_width_key_solves_its_scenes(tmp_path, one_crease_file):
    """rest.crease[0].C, which reshapes the Δ profile itself (not a multiplier of it), 0.002 → 0.003."""
    s = _run(tmp_path, one_crease_file, "rest.crease[0].C", 0.003)
    assert all(b["stop"] == "target" for b in s["branches"])
    assert len(_check_points(s, one_crease_file, "rest.crease[0].C")) >= 4


@pytest.mark.parametrize("key, to, overrides, words", [
    ("rod.vertices", 300.0, [], "integer key"),
    ("initial.state", 1.0, [], "text key"),
    ("rest.count", 2.0, [], "integer key"),
    ("time.dt", 1e-3, [], "does not enter the continuum problem"),
    ("rod.length", 1.5, [], "leaves it to its default"),
    ("rod.length", 1.5, ["rod.length=1.0"], "rod length"),
    ("rest.crease[0].angle_deg", 100.0, [], "array of tables with 0 entries"),
    ("section.nonsense", 1.0, [], "unknown key"),
    ("rest.overcurvature", 1.0, [], None),  # an alias of overcurvature: accepted
])
def test_keys_that_cannot_be_continued_are_refused_in_one_line(key, to, overrides, words):
    scene = load_scene("annulus_1crease_switch", overrides)
    if words is None:
        assert check_target(scene, key, to, "annulus_1crease_switch", overrides) == "overcurvature"
        return
    with pytest.raises(ValueError) as err:
        check_target(scene, key, to, "annulus_1crease_switch", overrides)
    msg = str(err.value)
    assert words in msg and key.split(".")[0] in msg and "\n" not in msg


def test_the_command_refuses_a_key_that_does_not_enter(tmp_path, capsys):
    rc = main(["annulus_1crease_switch", "--param", "time.dt", "--to", "0.001", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "time.dt" in err and "does not enter" in err
    assert not (tmp_path / "o" / "branches.csv").exists()


def test_dersim_statics_continues_in_a_scene_key_and_refuses_a_bad_one(tmp_path, capsys):
    """The user's command: `dersim statics SCENE --param KEY` with --set overrides passed through."""
    from dersim.cli import main as dersim_main

    rc = dersim_main(["statics", "annulus_1crease_switch", "--param", "rest.crease[0].C", "--to", "0.003",
                      "--out", str(tmp_path / "bad"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "rest.crease[0].C" in err and "0 entries" in err
    rc = dersim_main(["statics", "annulus_1crease_switch", "--set", "rest.C=0.003", "--param", "rest.C",
                      "--to", "0.0031", "--out", str(tmp_path / "ok"), "--quiet"])
    capsys.readouterr()
    rows = _rows(tmp_path / "ok")
    assert rc == 0 and {r["param"] for r in rows} == {"rest.C"}
    values = [float(r["value"]) for r in rows]
    assert min(values) == pytest.approx(0.003, abs=1e-15) and max(values) == pytest.approx(0.0031, abs=1e-12)
