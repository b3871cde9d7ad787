"""The atlas and state discovery: both one-crease states and the inverted fold; deduplication modulo
rigid motion, reflection and the cyclic relabelling of equal creases."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from studies.atlas import AtlasConfig, NcAtlas, atlas_for
from studies.atlas_cli import write_results
from studies.atlas_merge import merge
from studies.discovery import DiscoverySettings, DiscreteStart, discover, dynamic_starts, settle, shape_distance
from studies.dynamic_stability import judge_state


@pytest.fixture(scope="module")
def one_crease_atlas() -> NcAtlas:
    cfg = AtlasConfig(creases=(1,), lo=0.6, hi=1.15, seeds=(0.7,), samples=(0.7,), quick=True, max_steps=60)
    atlas = NcAtlas(1, cfg)
    atlas.result = atlas.compute()
    return atlas


@pytest.fixture(scope="module")
def one_crease(one_crease_atlas: NcAtlas) -> dict:
    return one_crease_atlas.result


def test_one_crease_bistable_pair_at_0_7(one_crease: dict) -> None:
    """Paper Fig. 3 (a): at O_c = 0.7 the one-crease annulus is bistable, folded below inverted in ε."""
    states = {s["label"]: s["energy"] for s in one_crease["stable_states"]["0.7"]}
    assert set(states) == {"folded", "inverted"}
    assert states["folded"] < states["inverted"]


def test_one_crease_inverted_branch_ends_in_a_fold_near_1(one_crease: dict) -> None:
    """Paper, Fig. 4: the inverted branch loses stability through a fold at O_c ≈ 1 for n_c = 1."""
    inverted = [b["name"] for b in one_crease["branches"] if b["label"] == "inverted"]
    folds = [s for s in one_crease["special_points"] if s["branch"] in inverted and s["type"] == "fold"]
    assert folds, "no fold located on the inverted branch"
    fold = min(folds, key=lambda s: s["value"])
    # the same continuum fold the paper's route reaches (tests/test_statics_creased.py locates it at
    # 1.01197933; here the branch starts from a dynamic state through the bridge): equal to the
    # location tolerance, not merely "near 1"
    assert abs(fold["value"] - 1.0119793310) < 1e-6
    assert fold["stable_before"] != fold["stable_after"]


def test_every_sample_state_is_judged(one_crease: dict) -> None:
    """Both sample states at O_c = 0.7 are judged stable by both static judges alike: the discrete
    Newton converges (the folded state's crease at 200 vertices too, since the closed-tangent start and
    the minimizer fallback of studies.discrete_stability), its index equals the conjugate-point index
    (0), and so no dynamics runs (the dynamics' own verdict is the next test's)."""
    rows = [r for r in one_crease["judged"] if r["value"] == 0.7]
    assert {r["label"] for r in rows} >= {"folded", "inverted"}
    for r in rows:
        assert r["stable"] and r["continuum_index"] == 0, r
        assert r["discrete_converged"] and r["discrete_index"] == 0, r
        assert r["agree"] and r["dynamics"] == [] and r["decided_by"] == "agree", r
    listed = {s["label"]: s["decided_by"] for s in one_crease["stable_states"]["0.7"]}
    assert listed == {r["label"]: r["decided_by"] for r in rows}


def test_dynamics_judge_overrules_a_wrong_static_index(one_crease_atlas: NcAtlas) -> None:
    """The wiring of the third judge: told a false continuum index, judge_state finds the static judges
    disagree, runs the dynamics and follows them — the saddle on the returning inverted branch (index 2
    near O_c = 0.91) is left along a pushed mode, the stable inverted state near 0.78 is left by none."""
    br = next(b for b in one_crease_atlas.branches if b.label() == "inverted")
    saddle = min((p for p in br.points if p.info["index"] == 2), key=lambda p: abs(p.lam - 0.91))
    stable = min((p for p in br.points if p.info["index"] == 0), key=lambda p: abs(p.lam - 0.78))
    assert abs(saddle.lam - 0.91) < 0.03 and abs(stable.lam - 0.78) < 0.03
    honest = judge_state(br.cont_rs, saddle.X, br.cont.params(saddle.lam), 2, 1)
    assert honest["agree"] and honest["dynamics"] == [] and not honest["stable"], honest
    wrong = judge_state(br.cont_rs, saddle.X, br.cont.params(saddle.lam), 0, 1)
    assert not wrong["agree"] and wrong["decided_by"] == "dynamics", wrong
    assert wrong["dynamic_index"] >= 1 and not wrong["stable"], wrong
    wrong = judge_state(br.cont_rs, stable.X, br.cont.params(stable.lam), 2, 1)
    assert wrong["decided_by"] == "dynamics" and wrong["dynamic_index"] == 0 and wrong["stable"], wrong


def test_two_crease_atlas_finds_both_states_and_the_inverted_fold() -> None:
    """n_c = 2, O_c ∈ [0.45, 0.75]: discovery at 0.5 finds the bistable pair, and the inverted branch
    ends in its fold at O_c = 0.68416458 (the value the statics' own route gives)."""
    cfg = AtlasConfig(creases=(2,), lo=0.45, hi=0.75, seeds=(0.5,), samples=(0.5,), quick=True, max_steps=60)
    res = atlas_for(2, cfg)
    states = {s["label"]: s["energy"] for s in res["stable_states"]["0.5"]}
    assert set(states) == {"folded", "inverted"} and states["folded"] < states["inverted"]
    inverted = [b["name"] for b in res["branches"] if b["label"] == "inverted"]
    folds = [s for s in res["special_points"] if s["branch"] in inverted and s["type"] == "fold"]
    assert folds and abs(folds[0]["value"] - 0.6841645762) < 1e-6


def test_two_crease_folded_state_found_and_bridged() -> None:
    """n_c = 2 at O_c = 0.7: discovery finds a stable folded state whose continuum ε agrees with the
    discrete one to the discretisation error (40 vertices per facet: ~0.1 %)."""
    cfg = DiscoverySettings(seeds=(1,), amplitudes=(0.05,), tilts=(), pulse_values=(), route=())
    found = discover(2, 90.0, 0.7, cfg)
    assert [f.label for f in found] == ["folded"]
    f = found[0]
    assert f.stable and f.bridge["converged"]
    assert abs(f.energy - f.discrete_energy) < 5e-3 * f.energy


def _closed_curve(P: int, rng: np.random.Generator) -> np.ndarray:
    t = 2 * np.pi * np.arange(P) / P
    x = np.stack([np.cos(t), np.sin(t), 0.1 * np.sin(2 * t)], axis=1)
    for k in (2, 3, 5):  # an asymmetric closed curve
        x += 0.05 * rng.standard_normal(3) * np.cos(k * t + rng.uniform(0, 2 * np.pi))[:, None]
    return x


def test_shape_distance_modulo_relabelling_rigid_motion_and_reflection() -> None:
    rng = np.random.default_rng(4)
    P, n_c, length = 120, 3, 3.0
    a = _closed_curve(P, rng)
    R = Rotation.random(random_state=7).as_matrix()
    mirror = np.diag([1.0, 1.0, -1.0])
    relabelled = np.roll(a, P // n_c, axis=0)  # crease i → i + 1
    reversed_s = np.roll(relabelled[::-1], 1, axis=0)  # s → −s (sample k → −k mod P)
    b = reversed_s @ (R @ mirror).T + np.array([0.3, -2.0, 1.0])
    assert shape_distance(a, b, n_c, length) < 1e-12
    # a shift that is not a crease relabelling is a different labelled state
    c = np.roll(a, P // (2 * n_c), axis=0) @ R.T
    assert shape_distance(a, c, n_c, length) > 1e-3


def test_discovery_deduplicates_a_cyclically_relabelled_copy() -> None:
    """The two-crease state restarted with its creases relabelled (vertices and edges rolled by one
    facet) is the same state modulo relabelling: discovery returns it once."""
    cfg = DiscoverySettings(seeds=(1,), amplitudes=(0.05,), tilts=(), pulse_values=(), route=())
    first = discover(2, 90.0, 0.7, cfg)
    assert len(first) == 1
    st = first[0].start
    N = st.n_vertices
    q = st.q.reshape(N, 4).copy()  # vertex k: x, y, z, then the twist θ of edge k
    x = q[:, :3]
    e = np.roll(x, -1, axis=0) - x
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    # material d1 (the reference turned by θ) as the new reference with θ = 0, so that no twist
    # bookkeeping of the old seam travels with the roll
    d1 = np.cos(q[:, 3:]) * st.reference + np.sin(q[:, 3:]) * np.cross(t, st.reference)
    q[:, 3] = 0.0
    copy = DiscreteStart(np.roll(q, N // 2, axis=0).reshape(-1), np.roll(d1, N // 2, axis=0), N)
    logs: list[str] = []
    again = discover(2, 90.0, 0.7, cfg, known=[copy], progress=logs.append)
    assert len(again) == 1
    assert any("known state 0" in m and "(seen)" in m for m in logs), logs


def test_two_default_perturbations_reach_both_three_crease_states_at_3() -> None:
    """The cut to two perturbations (seeds 1, 3 at amplitude 0.02) keeps both states the perturbations
    of the last round's full run reached at n_c = 3, O_c = 3: the loop3 (paper Fig. 3 (i)₂, from
    seed 1) and the flower ((i)₁, from seed 3), each converged by the bridge and stable."""
    cfg = replace(DiscoverySettings(), tilts=(), pulse_values=(), route=())
    assert len(dynamic_starts(3, 90.0, 3.0, cfg)) == 2
    found = {f.label: f for f in discover(3, 90.0, 3.0, cfg)}
    assert set(found) == {"loop3", "flower"}, found
    assert found["loop3"].source.startswith("perturbation seed 1")
    assert found["flower"].source.startswith("perturbation seed 3")
    # the continuum states the full run continued (docs/atlas.md: ε 4.075 and 8.384)
    assert abs(found["loop3"].energy - 4.0745) < 1e-3 and abs(found["flower"].energy - 8.3841) < 1e-3
    assert all(f.stable and f.bridge["converged"] for f in found.values())


def test_settling_stops_at_rest_in_the_state_the_full_duration_reaches() -> None:
    """The at-rest stop: the pulsed start (κ20a = −6 on one gap, off at t = 6) of n_c = 3 at O_c = 3
    stops well before the 20 time units, in the flower it reaches when run to the end (ε equal to
    10⁻⁸ relative: the kinetic energy left at the stop is ~10⁻⁸ of E)."""
    cfg = DiscoverySettings()
    name = "pulse gap0 kappa20a -6"
    stopped = settle(dict(dynamic_starts(3, 90.0, 3.0, cfg))[name](), name, cfg)
    full_cfg = replace(cfg, rest_kinetic=0.0)
    full = settle(dict(dynamic_starts(3, 90.0, 3.0, full_cfg))[name](), name, full_cfg)
    assert full.sim.t == pytest.approx(20.0) and 10.0 <= stopped.sim.t <= 15.0, stopped.sim.t
    assert stopped.label == full.label == "flower"
    assert abs(stopped.energy - full.energy) < 1e-8 * full.energy
    assert shape_distance(stopped.centreline, full.centreline, 3, 3.0) < 1e-6


def test_merge_joins_runs_of_separate_crease_counts(one_crease: dict, tmp_path) -> None:
    """studies.atlas_merge: two runs written as `dersim atlas --creases N` writes them are merged into
    one atlas.json with both counts, their thumbnails and both figures; runs with different settings
    are refused."""
    cfg = AtlasConfig(creases=(1,), lo=0.6, hi=1.15, seeds=(0.7,), samples=(0.7,), quick=True, max_steps=60)
    for d in "abc":
        (tmp_path / d).mkdir()
    write_results(tmp_path / "a", cfg, {1: one_crease}, "serial", 1.0)
    write_results(tmp_path / "b", replace(cfg, creases=(2,)), {2: one_crease | {"n_c": 2}}, "serial", 2.0)
    doc = merge(tmp_path / "m", [tmp_path / "a", tmp_path / "b"])
    assert doc["finished"] == [1, 2] and [r["wall_s"] for r in doc["runs"]] == [1.0, 2.0]
    thumbs = json.loads((tmp_path / "m" / "states.json").read_text())
    assert {t["label"] for t in thumbs["1"]["0.7"]} == {s["label"] for s in one_crease["stable_states"]["0.7"]}
    assert (tmp_path / "m" / "atlas.png").stat().st_size > 0 and (tmp_path / "m" / "states.png").stat().st_size > 0
    write_results(tmp_path / "c", replace(cfg, creases=(3,), switch_depth=2), {3: one_crease}, "serial", 1.0)
    with pytest.raises(ValueError, match="switch_depth"):
        merge(tmp_path / "m2", [tmp_path / "a", tmp_path / "c"])
    table = (tmp_path / "m" / "table.md").read_text().splitlines()
    assert len(table) == 4 and table[2].startswith("| 1 | ") and table[3].startswith("| 2 | ")


def test_the_loop3_branch_is_followed_once_past_its_symmetric_point() -> None:
    """The n_c = 3 loop3 branch passes a symmetric point (a pitchfork) at O_c = 3.1879, and an unbroken
    continuation runs on through it over the mirror image of what is already computed: from O_c = 3,
    its + half goes up to 3.1879 and then back down over the symmetric image of its first stretch and
    of the − half, so every state below 3 was found twice (the full run's 246 points, each special
    point listed twice). Followed by the atlas (``atlas_follow``), the + half is cut once two of its
    points lie on the − half modulo the symmetries (ε to 10⁻⁶, shape to 10⁻⁴): O_c = 2.75 is crossed
    once, and the branch point is still located and listed once."""
    cfg = replace(DiscoverySettings(), seeds=(1,), tilts=(), pulse_values=(), route=())
    found = next(f for f in discover(3, 90.0, 3.0, cfg) if f.label == "loop3")
    atlas = NcAtlas(3, AtlasConfig(creases=(3,), lo=2.5, hi=3.5, seeds=(3.0,), samples=(3.0,)))
    br = atlas.continue_state(found, 3.0)

    def crossings(values: np.ndarray, lam: float) -> int:
        return int(sum((a - lam) * (b - lam) <= 0 for a, b in zip(values[:-1], values[1:])))

    # what an unbroken run of the + half does: past the symmetric point it is back below 3
    cont = br.cont
    whole = cont.run(cont.start_point(found.X, 3.0, 1.0), "loop3+", "overcurvature", lam_bounds=(2.5, 3.5),
                     max_steps=50)
    assert crossings(np.array([p.lam for p in whole.points]), 2.75) == 1
    assert br.stop == ["bounds", "repeats its other half"], br.stop
    assert crossings(br.values(), 2.75) == 1
    assert [(s["type"], round(s["value"], 5)) for s in br.specials] == [("branch", 3.18788)]
    assert atlas.follow_log[1]["novel"] and atlas.follow_log[1]["repeats"] == "its other half"
