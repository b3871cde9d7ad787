"""Static-vs-dynamic consistency (issue 9 item 5): every switch of an actuated scene snaps where its
static state first loses stability, lands in a state the statics know as stable, and both engines name
every state alike."""

from __future__ import annotations

import json

import numpy as np
import pytest

from scenarios.loader import load_scene
from scenarios.vocabulary import kabsch_distance
from studies.consistency import check_scene, schedule_legs


def test_kabsch_distance_removes_rigid_motion():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    assert kabsch_distance(x, x @ q.T + np.array([1.0, -2.0, 3.0])) < 1e-12
    assert kabsch_distance(x, x + 0.1 * rng.normal(size=x.shape)) > 0.05


@pytest.mark.parametrize("name, extremes", [("annulus_1crease_switch", [10.0]),
                                             ("annulus_1crease_cycle", [8.0, -8.0]),
                                             ("annulus_4crease_switch", [-5.0, 2.0]),
                                             ("annulus_3crease_loop", [-6.0, 6.0])])
def test_every_switch_of_a_schedule_is_a_leg(name, extremes):
    assert [leg.extreme for leg in schedule_legs(load_scene(name))] == extremes


def _assert_leg_is_consistent(leg: dict) -> None:
    """What every passed leg must show, beyond its own checks dict."""
    loss = leg["static_first_instability"]["kappa20a"]
    for variant in ("symmetric", "imperfect"):
        onsets = [r["onset_kappa20a"] for r in leg["runs"][variant]]  # fastest rate first
        assert all(o is not None for o in onsets)
        # a slower ramp leaves nearer the instability
        assert all(abs(a) > abs(b) for a, b in zip(onsets, onsets[1:]))
    # a symmetric ramp overshoots the static loss of stability (an imperfect one may leave before a
    # branch point: the imperfect pitchfork folds at κ_bp − O(δ^(2/3)))
    assert all(abs(r["onset_kappa20a"]) > abs(loss) for r in leg["runs"]["symmetric"])
    fit = leg["delay_law"]["symmetric"]
    assert fit["relative_difference"] <= 0.002  # tells the branch point from the fold 0.8 % later
    assert leg["landing"]["converged"] and leg["landing"]["stable"]
    assert leg["released"]["label_statics"] != leg["start"]["label_statics"]


@pytest.mark.slow
def test_one_crease_switch_agrees_with_statics(tmp_path):
    """Inverted → folded: the static first instability is the symmetry-breaking branch point, the fold
    0.8 % later; the symmetric ramps extrapolate to one of them within 0.2 % (which one is reported)."""
    report = check_scene(load_scene("annulus_1crease_switch"), tmp_path)
    (leg,) = report["legs"]
    assert leg["start"]["label_statics"] == "inverted" and leg["released"]["label_statics"] == "folded"
    assert leg["static_first_instability"]["type"] == "branch"
    _assert_leg_is_consistent(leg)
    assert report["passed"]
    on_disk = json.loads((tmp_path / "consistency.json").read_text())
    assert on_disk["passed"] and (tmp_path / "consistency.png").stat().st_size > 0


def test_one_crease_switch_lands_in_the_folded_static_state(tmp_path):
    """The quick version of the check (two fast rates, no fit): start, landing and release are each a
    converged continuum equilibrium named alike by both engines, and the switch goes inverted → folded."""
    report = check_scene(load_scene("annulus_1crease_switch", ["rod.vertices=100"]), tmp_path, rates=(1.0, 0.5),
                         step_check=False, hold=5.0, settle_time=6.0, variants=("symmetric",))
    (leg,) = report["legs"]
    assert leg["checks"]["names_agree"] and leg["checks"]["switched"]
    assert leg["checks"]["landing_converged"] and leg["checks"]["landing_stable"]
    assert leg["start"]["label_statics"] == "inverted" and leg["released"]["label_statics"] == "folded"
    loss = leg["static_first_instability"]
    assert loss["type"] == "branch" and loss["located"]
    onsets = [r["onset_kappa20a"] for r in leg["runs"]["symmetric"]]
    assert onsets[0] > onsets[1] > loss["kappa20a"]
    # the discrete rod at the check's mesh loses stability at its own branch point (a crossing of λ_min,
    # not a fold), nearer the continuum's branch point than the fold 0.8 % later
    dl = leg["discrete_loss"]
    assert dl["vertices"] == 100 and dl["kind"] == "crossing"
    specials = {sp["type"]: sp["value"] for sp in leg["static_special_points"]}
    assert abs(dl["kappa20a"] - specials["branch"]) < abs(dl["kappa20a"] - specials["fold"])
    assert "error" in leg["delay_law"]["symmetric"]  # two rates cannot fit a free exponent: said so
    assert not report["passed"]  # and the check does not pass without the fit


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", [
    ("annulus_1crease_cycle", []),
    # 800 vertices (the library's): the folds' discretisation is 0.05 % and 0.07 %; at 200 it was 0.33 % and
    # 1.04 % and failed the 0.2 % (docs/consistency.md); about 11 min
    ("annulus_4crease_switch", []),
    pytest.param("annulus_3crease_loop", [], marks=pytest.mark.xfail(strict=True, reason=(
        "at 200 vertices the discrete rod does not lose stability at the continuum's double branch "
        "point (−2.318): it goes on to a fold at −2.620, where the onsets extrapolate (12 % off the "
        "statics); from 400 vertices on it does, but the noise-seeded delay carries the ramps past "
        "κ_max (no fit), and leg 1 lands 3.7 % before its branch point on meshes without the scene's "
        "D3 symmetry: docs/consistency.md"))),
])
def test_every_library_switch_passes_the_check(tmp_path, name, overrides):
    report = check_scene(load_scene(name, overrides), tmp_path)
    for leg in report["legs"]:
        assert leg["passed"], (leg["leg"], leg["checks"])
        _assert_leg_is_consistent(leg)
    assert report["passed"] and len(report["legs"]) == 2
