"""The statics of a scene's ``[bending]``: the open-rod elastica takes w_c/w, l_c and C from the scene's
eq. S12 plateaus; the closed-annulus statics refuse a profile or the tanh law with a one-line error."""

import math

import pytest

from dersim.cli import main as dersim_main
from scenarios.loader import load_scene
from statics.cli import run_statics
from statics.elastica import ElasticaSpec, elastica_spec

EULER = 4.0 * math.pi ** 2
"""The clamped–clamped Euler load of a unit elastica with B ≡ 1."""


def test_the_ribbon_scene_gives_the_elastica_of_its_plateaus():
    spec = elastica_spec(load_scene("ribbon_reduced_width"))
    assert spec.wc_ratio == 0.5 and spec.C == 1e-4 and spec.law == "linear"
    assert spec.l_c == pytest.approx(0.01, abs=1e-12)
    assert elastica_spec(load_scene("clamped_strip_buckling")) == ElasticaSpec()
    tanh = elastica_spec(load_scene("ribbon_reduced_width", ["bending.law=tanh", "bending.kappa_y=5"]))
    assert (tanh.law, tanh.kappa_y, tanh.alpha) == ("tanh", 5.0, 0.05)


@pytest.mark.parametrize("overrides, key", [
    (["bending.segment[1].end=0.9"], "bending.segment"),
    (["bending.segment[1].value=0.8"], "bending.segment"),
    (["bending.law=tanh", "bending.kappa_y=5", "bending.components=['kappa1']"], "bending.components"),
])
def test_a_profile_off_the_s12_layout_is_refused(overrides, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        elastica_spec(load_scene("ribbon_reduced_width", overrides))


def test_dersim_statics_follows_the_narrow_creased_ribbon(tmp_path):
    """Near the branch point the load is w_c/w = 0.5's P_b (0.943 × 4π², SI §6), not the full-width 4π²."""
    summary = run_statics(load_scene("ribbon_reduced_width"), "delta", 0.02, tmp_path, progress=None)
    (branch,) = summary["branches"]
    assert branch["points"] > 3
    rows = (tmp_path / "branches.csv").read_text().splitlines()[1:]
    first_load = float(rows[0].split(",")[-1])
    assert 0.94 * EULER < first_load < 0.95 * EULER


def test_the_closed_statics_refuse_a_stiffness_profile(tmp_path, capsys):
    rc = dersim_main(["statics", "annulus_1crease_switch", "--set", "bending.base=0.5", "--param",
                      "overcurvature", "--to", "1.1", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count("\n") == 0 and "bending" in err and "base = 0.5" in err
    assert not (tmp_path / "o").exists()
