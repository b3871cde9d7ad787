"""Static-vs-dynamic consistency (issue 9 item 5): every switch of an actuated scene snaps where its
static state first loses stability, lands in a state the statics know as stable, and both engines name
every state alike."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dersim.model import build_model
from scenarios.loader import load_scene
from scenarios.vocabulary import kabsch_distance
from dersim.ramps import RampResult, Refinement, fit_delay_law, run_ramp
from studies.consistency import _fit, check_scene, fill_rates, schedule_legs, step_scene
from studies.consistency import imperfect_scene
from studies.consistency_judge import match_discretisation, match_dynamics, mesh_extrapolation, step_convergence
from studies.step_study_plot import draw_step_study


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


def _turning(scene) -> np.ndarray:
    """Each stencil's integrated κ2 turning at κ20a = 1 on every segment (radians)."""
    return build_model(scene).rest.turning(np.ones(len(scene.actuation)))[:, 1]


def test_the_imperfection_breaks_every_symmetry_of_the_actuation():
    """The imperfect variant shifts the first actuated segment only: on the three-crease loop's
    D3-symmetric 201-vertex mesh (creases mid-edge, segments 67 vertices apart) the symmetric scene's
    turning is invariant under the rotation by 67 vertices and the imperfect one is not, so the ramp
    seeds the double branch point's critical modes, which break that rotation (a shift of every segment
    alike kept it, and the double crossing with it). With one segment it is the whole shift."""
    scene = load_scene("annulus_3crease_loop", ["rod.vertices=201"])
    perfect, imperfect = _turning(scene), _turning(imperfect_scene(scene, 1e-3))
    assert np.max(np.abs(perfect - np.roll(perfect, 67))) < 1e-12 * np.max(np.abs(perfect))
    assert np.max(np.abs(imperfect - np.roll(imperfect, 67))) > 1e-3 * np.max(np.abs(imperfect))
    one = load_scene("annulus_1crease_switch", ["rod.vertices=100"])
    (seg,) = one.actuation
    (moved,) = imperfect_scene(one, 1e-3).actuation
    assert moved.begin - seg.begin == pytest.approx(1e-3 * one.rod.length, abs=1e-15)
    assert moved.end - seg.end == pytest.approx(1e-3 * one.rod.length, abs=1e-15)


def _assert_leg_is_consistent(leg: dict) -> None:
    """What every passed leg must show, beyond its own checks dict."""
    loss = leg["static_first_instability"]["kappa20a"]
    for variant in ("symmetric", "imperfect"):
        runs = sorted(leg["runs"][variant], key=lambda r: -r["rate"])  # fastest first (fill-in rates come last)
        onsets = [r["onset_kappa20a"] for r in runs]
        assert all(o is not None for o in onsets)
        # a slower ramp leaves nearer the instability
        assert all(abs(a) > abs(b) for a, b in zip(onsets, onsets[1:]))
    # a symmetric ramp overshoots the discrete rod's first loss of stability on the check's mesh, which
    # is what it integrates (an imperfect one may leave before a branch point: the imperfect pitchfork
    # folds at κ_bp − O(δ^(2/3))); that loss may lie before the continuum's by the mesh's error (the
    # three-crease deployment's fold: −2.6358 at 201 vertices against −2.66897)
    first_discrete = min(abs(p["kappa20a"]) for p in leg["discrete_special_points"]["symmetric"])
    assert all(abs(r["onset_kappa20a"]) > first_discrete for r in leg["runs"]["symmetric"])
    assert math.copysign(1.0, loss) == math.copysign(1.0, leg["runs"]["symmetric"][0]["onset_kappa20a"])
    # (a) the dynamics tend to a special point of their own discrete equilibrium, (b) that point is the
    # continuum's of the same kind, both within 0.2 % (which tells a branch point from a fold 0.8 % later)
    judged = leg["judgement"]
    assert judged["dynamics"]["symmetric"]["relative_difference"] <= 0.002
    assert judged["discretisation"]["passed"] and judged["discretisation"]["same_kind"]
    steps = leg["step_convergence"]  # with the step study: the fitted onsets converged in the step to 10⁻⁴
    assert steps is None or (steps["passed"] and all(e["relative_error"] <= 1e-4 for e in steps["rates"]))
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


@pytest.mark.slow
def test_one_crease_onsets_are_converged_in_the_step(tmp_path):
    """The step study (``step_check``, ``dersim check --step-study``) of the symmetric ramps: every
    fitted rate rerun under generalized-α at fixed h = 0.01, the window around the onset refined to h/4,
    h/8, h/16, and the finest window once more with h/2 outside it. Asserted as measured: the onsets
    converge monotonically in the window's step (each halving moves the onset less than the one before),
    the two order-2 Richardson onsets agree to the issue's 1e-4, the steps outside the window move the
    onset by less than that, and the symmetric delay law is fitted to the converged onsets. (Without the
    window, implicit Euler's and generalized-α's onsets at fixed h = 0.01, 0.005, 0.0025 do not converge
    monotonically at r = 0.5: the escape from the branch takes ~0.012 time units; docs/consistency.md.)"""
    report = check_scene(load_scene("annulus_1crease_switch"), tmp_path, step_check=True, variants=("symmetric",))
    (leg,) = report["legs"]
    steps = leg["step_convergence"]
    assert steps["integrator"] == "generalized_alpha"
    assert len(steps["rates"]) == len(leg["delay_law"]["symmetric"]["rates_fitted"]) >= 4
    for entry in steps["rates"]:
        k1, k2, k3 = entry["onsets"]
        assert abs(k3 - k2) < abs(k2 - k1), entry  # the halvings converge
        assert entry["relative_error"] <= 1e-4 and entry["base_change"] <= 1e-4, entry
    assert leg["checks"]["step_converged"], steps
    law = leg["delay_law_judged"]["symmetric"]
    assert law["onsets_from"].startswith("step-converged")
    assert sorted(law["rates"]) == sorted(e["rate"] for e in steps["rates"])
    assert law["onsets"] == pytest.approx([e["converged"] for e in sorted(steps["rates"], key=lambda e: -e["rate"])])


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
    # the discrete rod at the check's mesh loses stability at its own branch point (a crossing of λ_min)
    # and, continued past it on the symmetric branch, folds: each nearer its continuum counterpart than
    # the other continuum point
    crossing, fold = leg["discrete_special_points"]["symmetric"]
    assert crossing["vertices"] == 100 and (crossing["kind"], fold["kind"]) == ("crossing", "fold")
    specials = {sp["type"]: sp["value"] for sp in leg["static_special_points"]}
    assert crossing["kappa20a"] < fold["kappa20a"]
    assert abs(crossing["kappa20a"] - specials["branch"]) < abs(crossing["kappa20a"] - specials["fold"])
    assert abs(fold["kappa20a"] - specials["fold"]) < abs(fold["kappa20a"] - specials["branch"])
    assert "error" in leg["delay_law"]["symmetric"]  # two rates cannot fit a free exponent: said so
    dyn = leg["judgement"]["dynamics"]["symmetric"]
    assert not dyn["passed"] and "error" in dyn and not leg["checks"]["dynamics_symmetric"]
    assert not report["passed"]  # and the check does not pass without the fit


# The judgement on synthetic inputs (the one-crease cycle's leg 0 figures at 100 vertices: continuum
# branch point 7.01167 and fold 7.06997; discrete crossing 7.03624 and fold 7.08933).
CONTINUUM = [{"type": "branch", "value": 7.01167}, {"type": "fold", "value": 7.06997}]
DISCRETE = [{"kind": "crossing", "kappa20a": 7.03624}, {"kind": "fold", "kappa20a": 7.08933}]


def test_the_dynamics_are_judged_against_the_nearest_discrete_point():
    at_fold = match_dynamics({"kappa0": 7.0900}, DISCRETE, 0.002)
    assert at_fold["passed"] and at_fold["matched"]["kind"] == "fold"
    assert at_fold["relative_difference"] == pytest.approx(0.00067 / 7.08933, rel=1e-9)
    at_crossing = match_dynamics({"kappa0": 7.0300}, DISCRETE, 0.002)
    assert at_crossing["passed"] and at_crossing["matched"]["kind"] == "crossing"
    between = match_dynamics({"kappa0": 7.0628}, DISCRETE, 0.002)  # 0.37 % from either: neither
    assert not between["passed"]
    # the continuum fold is within 0.2 % of this κ0, but the dynamics of this mesh cannot tend to it
    assert abs(7.0628 - 7.06997) / 7.06997 < 0.002
    assert not match_dynamics({"error": "2 ramps"}, DISCRETE, 0.002)["passed"]
    assert not match_dynamics({"kappa0": 7.09}, {"error": "unstable start"}, 0.002)["passed"]


def test_the_discretisation_compares_points_of_the_same_kind():
    """A discrete crossing is a branch point: it is compared with the continuum branch point even where
    the continuum fold lies nearer; at its mesh it misses by 0.48 %, and a mesh study whose points
    converge at second order to the continuum's passes by its Richardson extrapolation."""
    crossing = {"kind": "crossing", "kappa20a": 7.0455, "vertices": 100}
    at_mesh = match_discretisation(crossing, CONTINUUM, 0.002)
    assert at_mesh["continuum"]["type"] == "branch" and at_mesh["same_kind"]
    assert at_mesh["relative_difference_at_mesh"] == pytest.approx((7.0455 - 7.01167) / 7.01167)
    assert not at_mesh["passed"]
    meshes = [100, 200, 400]
    study = {"vertices": meshes, "kappa20a": [7.01167 + 0.03383 * (100 / n) ** 2 for n in meshes]}
    judged = match_discretisation(crossing, CONTINUUM, 0.002, study)
    assert judged["mesh_study"]["order"] == pytest.approx(2.0, rel=1e-9)
    assert judged["mesh_study"]["extrapolated"] == pytest.approx(7.01167, rel=1e-12)
    assert judged["passed"] and not judged["passed_at_mesh"]
    # a study that stalls short of the continuum (the differences do not shrink) does not pass
    stalled = {"vertices": meshes, "kappa20a": [7.0455, 7.0400, 7.0345]}
    assert not match_discretisation(crossing, CONTINUUM, 0.002, stalled)["passed"]
    fold = {"kind": "fold", "kappa20a": 7.0750, "vertices": 400}
    assert match_discretisation(fold, CONTINUUM, 0.002)["passed"]  # 0.07 % from the continuum fold


def test_a_mesh_study_without_an_order_is_judged_on_its_finest_meshes():
    """The three-crease loop's leg 0 fold, measured (200, 400, 800 vertices: −2.620229, −2.668051,
    −2.666210 against the continuum's −2.668969): not monotone, so no Richardson; 1.83 % at the check's
    mesh, 0.034 % and 0.103 % on the two finest, which passes (b). A study whose finest mesh is still
    0.3 % off does not."""
    fold = {"kind": "fold", "kappa20a": -2.620229, "vertices": 200}
    continuum = [{"type": "fold", "value": -2.668969}, {"type": "branch", "value": -2.604171}]
    study = {"vertices": [200, 400, 800], "kappa20a": [-2.620229, -2.668051, -2.666210]}
    judged = match_discretisation(fold, continuum, 0.002, study)
    assert not judged["passed_at_mesh"] and judged["mesh_study"]["extrapolated"] is None
    assert judged["mesh_study"]["relative_difference_per_mesh"][1:] == pytest.approx([3.44e-4, 1.034e-3], rel=1e-2)
    assert judged["mesh_study"]["passed_on_finest_meshes"] and judged["passed"]
    off = {"vertices": [200, 400, 800], "kappa20a": [-2.620229, -2.668051, -2.660969]}
    assert not match_discretisation(fold, continuum, 0.002, off)["passed"]


def test_a_mesh_study_needs_one_refinement_ratio():
    assert mesh_extrapolation([200, 400, 600], [1.0, 0.5, 0.4])["extrapolated"] is None
    assert mesh_extrapolation([200, 400], [1.0, 0.5])["extrapolated"] is None


def test_step_convergence_by_richardson_at_the_scheme_order():
    """Onsets k(h) = k0 + a h + b h² at h, h/2, h/4 (implicit Euler, order 1): the two order-1 Richardson
    onsets differ by 3/8 b h², the step error; the measured one-crease onsets at rate 1 (h = 0.01)
    converge to 3.5×10⁻⁶."""
    k0, a, h = 7.10996, -0.49, 0.01
    for b, passes in ((1.0, True), (30.0, False)):  # step errors 5.3×10⁻⁶ and 1.6×10⁻⁴
        onsets = [k0 + a * x + b * x * x for x in (h, h / 2, h / 4)]
        got = step_convergence(onsets, 1.0, 1e-4)
        assert got["relative_error"] == pytest.approx(3.0 / 8.0 * b * h * h / abs(got["richardson"][1]), rel=1e-6)
        assert got["passed"] is passes
        assert got["converged"] == pytest.approx(k0 - b * h * h / 8.0, rel=1e-12)
    measured = step_convergence([7.1050546197, 7.1075193040, 7.1087392161], 1.0, 1e-4)
    assert measured["passed"] and measured["relative_error"] < 1e-5
    assert measured["observed_order"] == pytest.approx(1.0, abs=0.05)
    assert not step_convergence([7.105, None, 7.108], 1.0, 1e-4)["passed"]


def test_a_refined_window_takes_its_own_fixed_steps():
    """``run_ramp(refine=Refinement(t0, t1, h_f))``, what the step study refines the onset with: a window
    over the whole run is the run at fixed steps h_f (to round-off), a partial one adds exactly
    (t1 − t0)(1/h_f − 1/h) steps and frames (none seen twice at its edges), h_f apart inside it."""
    scene = step_scene(load_scene("annulus_1crease_switch", ["rod.vertices=40"]), "generalized_alpha", 0.01)
    ramp = dict(rate=1.0, kappa_max=0.25, hold=0.05, settle=0.1)  # 0.4 time units
    fine = run_ramp(step_scene(scene, "generalized_alpha", 0.005), **ramp)
    whole = run_ramp(scene, **ramp, refine=Refinement(0.0, 0.4, 0.005))
    assert whole.steps == fine.steps == 80 and np.abs(whole.q - fine.q).max() < 1e-12
    plain = run_ramp(scene, **ramp)
    part = run_ramp(scene, **ramp, refine=Refinement(0.15, 0.25, 0.005))
    assert plain.rejected == part.rejected == 0 and part.steps - plain.steps == 10
    assert len(part.trace) - len(plain.trace) == 10
    steps = np.diff(part.trace[:, 0])  # κ20a of every frame on the ramp (rate 1: κ20a steps = time steps)
    assert np.allclose(steps[(part.trace[1:, 0] > 0.05 + 1e-9) & (part.trace[1:, 0] < 0.15 - 1e-9)], 0.005)
    assert np.allclose(steps[(part.trace[1:, 0] > 0.15 + 1e-9) & (part.trace[1:, 0] < 0.25 - 1e-9)], 0.01)


def test_the_step_study_figure_is_drawn_only_for_a_step_study(tmp_path):
    rates, onsets = [1.0, 0.5, 0.25, 0.125], [7.1127, 7.09779, 7.08883, 7.08347]
    law = {"rates": rates, "onsets": onsets, "rates_fitted": rates, "kappa0": 7.07542, "c": 0.0372, "p": 0.737,
           "p_error": 4e-4}
    entries = [{"rate": r, "h": 0.01, "converged": k, "observed_order": 2.0,
                "runs": [{"h": 0.01, "h_window": 0.01 / d, "onset_kappa20a": k - 1e-4 / d ** 2} for d in (4, 8, 16)]}
               for r, k in zip(rates, onsets)]
    leg = {"leg": 0, "delay_law": {"symmetric": law}, "delay_law_judged": {"symmetric": law},
           "judgement": {"dynamics": {"symmetric": {"matched": {"kind": "fold", "kappa20a": 7.075581}}}},
           "step_convergence": {"integrator": "generalized_alpha", "tolerance": 1e-4, "rates": entries}}
    assert draw_step_study(tmp_path / "s.png", {"scene": "x", "legs": [leg]})
    assert (tmp_path / "s.png").stat().st_size > 0
    assert not draw_step_study(tmp_path / "none.png", {"scene": "x", "legs": [{**leg, "step_convergence": None}]})
    assert not (tmp_path / "none.png").exists()


def test_the_delay_law_uncertainty_is_honest():
    """κ_onset = κ0 + c r^p fitted with p free over five rates to onsets with a known scatter σ (the
    one-crease leg 0's law, σ = 2e-4, 300 draws): the errors propagated from σ match the spread of the
    fitted p and κ0, the 95 % Student-t intervals from the residual-scaled covariance (dof = 2) hold the
    true values in about 95 % of the draws, and χ² against σ averages its dof."""
    rates = np.array([1.0, 0.5, 0.25, 0.125, 0.0625])
    k0, c, p, sigma = 7.0756, 0.03, 2.0 / 3.0, 2e-4
    rng = np.random.default_rng(7)
    laws = [fit_delay_law(rates, k0 + c * rates ** p + rng.normal(0.0, sigma, rates.size), sigma=np.full(5, sigma))
            for _ in range(300)]
    fitted_p, fitted_k0 = np.array([law.p for law in laws]), np.array([law.kappa0 for law in laws])
    assert np.median([law.p_error_from_sigma for law in laws]) == pytest.approx(fitted_p.std(), rel=0.15)
    assert np.median([law.kappa0_error_from_sigma for law in laws]) == pytest.approx(fitted_k0.std(), rel=0.15)
    covered_p = np.mean([abs(law.p - p) <= law.p_confidence_95 for law in laws])
    covered_k0 = np.mean([abs(law.kappa0 - k0) <= law.kappa0_confidence_95 for law in laws])
    assert 0.9 <= covered_p <= 0.99 and 0.9 <= covered_k0 <= 0.99
    assert np.mean([law.chi2 for law in laws]) == pytest.approx(2.0, rel=0.25)
    assert all(law.dof == 2 and len(law.residuals) == 5 for law in laws)


def test_a_fifth_rate_fills_in_between_the_slowest_fitted_pair():
    """Four rates that follow the law (the one-crease leg 0: r = 0.0625 left early) get their geometric
    mean of the slowest pair; five or more, or no fit, get none."""
    assert fill_rates([1.0, 0.5, 0.25, 0.125]) == pytest.approx([0.125 * 2 ** 0.5])
    assert fill_rates([1.0, 0.5, 0.25, 0.125, 0.0625]) == [] and fill_rates([1.0, 0.5]) == []


def _ramp(rate: float, onset: float) -> RampResult:
    return RampResult(rate=rate, onset_kappa20a=onset, onset_t=None, from_label="inverted", to_label="folded",
                      settled_elastic=0.0, settled_kappa20a=0.0, q=np.zeros(1), d1=np.zeros((1, 3)), steps=0,
                      rejected=0, wall_seconds=0.0, trace=np.zeros((0, 3)))


def test_the_delay_law_report_puts_p_next_to_the_normal_forms():
    """The fit over five rates of a fold's law (p = 2/3, κ0 = the continuum fold) reports the rates it
    used, p in its standard errors from 2/3 and from 1/2, κ0 from the matched point, and with the step
    errors χ² and the weighted law; a slower onset that falls short of the law is excluded."""
    rates = [1.0, 0.5, 0.25, 0.125, 0.0625]
    wiggle = [1.5e-4, -1e-4, -0.5e-4, 1e-4, -1e-4]
    runs = [_ramp(r, 7.06997 + 0.035 * r ** (2.0 / 3.0) + w) for r, w in zip(rates, wiggle)]
    fit = _fit(runs, CONTINUUM, {r: 1e-4 for r in rates})
    assert fit["n_rates_fitted"] == 5 and fit["at_least_five_rates"] and fit["dof"] == 2
    assert fit["matched"]["type"] == "fold" and abs(fit["kappa0_minus_matched_sigma"]) < 3.0
    assert abs(fit["p_deviation_sigma"]["fold"]) < 3.0 < abs(fit["p_deviation_sigma"]["branch"])
    assert fit["p_confidence_95"] == pytest.approx(4.303 * fit["p_error"], rel=1e-3)
    assert fit["residuals"] == pytest.approx([o - (fit["kappa0"] + fit["c"] * r ** fit["p"])
                                              for r, o in zip(fit["rates"], fit["onsets"])], abs=1e-12)
    assert fit["chi2_step_errors"] == pytest.approx(sum((x / 1e-4) ** 2 for x in fit["residuals"]))
    assert fit["weighted_by_step_errors"]["p_error_from_sigma"] > 0.0
    short = _fit(runs[:4] + [_ramp(0.0625, 7.0450)], CONTINUUM)  # left early: another instability
    assert short["n_rates_fitted"] == 4 and not short["at_least_five_rates"]
    assert [e["rate"] for e in short["excluded"]] == [0.0625]


def test_a_slower_onset_later_than_the_fast_rates_law_is_fitted_not_excluded():
    """The three-crease loop's leg 1, imperfect ramps at 201 vertices (measured: `dersim check
    annulus_3crease_loop` with the scene's rates 1/4 … 1/64 and the fifth rate 0.0442): the four fastest
    give a law whose prediction the slower onsets overshoot by 4×10⁻⁴ (later along the ramp: the fast
    rates are not yet asymptotic), so all six are fitted, and κ0 lands on the imperfect scene's discrete
    fold 2.340436 within the check's 0.2 %; the law over the four fastest alone misses it by 0.2 %. An
    onset that falls short (earlier) is still excluded."""
    rates = [0.25, 0.125, 0.0625, 0.04419417382415922, 0.03125, 0.015625]
    onsets = [2.47062, 2.42078, 2.38908, 2.37823, 2.36980, 2.35825]
    fold = [{"type": "fold", "value": 2.340436, "energy": 0.0}]
    fit = _fit([_ramp(r, k) for r, k in zip(rates, onsets)], fold)
    assert fit["n_rates_fitted"] == 6 and fit["excluded"] == []
    assert fit["relative_difference"] < 1e-3
    fast = fit_delay_law(np.array(rates[:4]), np.array(onsets[:4]))
    assert abs(fast.kappa0 - 2.340436) / 2.340436 > 2e-3
    earlier = [{"type": "branch", "value": 2.30, "stable_before": True}] + fold
    short = _fit([_ramp(r, k) for r, k in zip(rates[:5], onsets[:4] + [2.3600])], earlier)
    assert short["n_rates_fitted"] == 4 and [e["rate"] for e in short["excluded"]] == [0.03125]


def test_a_slower_onset_short_of_the_law_is_kept_where_only_the_fold_can_trigger():
    """The four-crease switch's leg 0, symmetric ramps at 800 vertices (measured: `dersim check
    annulus_4crease_switch`): the onsets at 1/32 and 1/64 fall short of the four fastest rates' law, but
    the leg's only loss of stability before κ0 is its fold (the branch point −0.92436 comes after it
    along the branch, unstable before), so they left by the fold and are fitted: six rates, κ0 0.09 %
    from the discrete fold −3.110505 (0.19 % with the four)."""
    rates = [0.25, 0.125, 0.0625, 0.04419417382415922, 0.03125, 0.015625]
    onsets = [-3.3465, -3.25441, -3.19926, -3.18048, -3.16549, -3.14466]
    specials = [{"type": "fold", "value": -3.1121, "stable_before": True},
                {"type": "branch", "value": -0.92436, "stable_before": False}]
    fit = _fit([_ramp(r, k) for r, k in zip(rates, onsets)], specials)
    assert fit["n_rates_fitted"] == 6 and fit["excluded"] == []
    assert abs(fit["kappa0"] + 3.110505) / 3.110505 < 1e-3
    fast = fit_delay_law(np.array(rates[:4]), np.array(onsets[:4]))
    assert abs(fast.kappa0 + 3.110505) / 3.110505 > 1.5e-3


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", [
    ("annulus_1crease_cycle", []),
    # 800 vertices (the library's): the folds' discretisation is 0.05 % and 0.07 %; at 200 it was 0.33 % and
    # 1.04 % and failed the 0.2 % (docs/consistency.md); about 11 min
    ("annulus_4crease_switch", []),
    # 201 vertices (the library's, a mesh with the scene's C3) and the scene's check.rates 1/4 … 1/64:
    # about 5.5 min on an idle core (docs/consistency.md)
    ("annulus_3crease_loop", []),
])
def test_every_library_switch_passes_the_check(tmp_path, name, overrides):
    report = check_scene(load_scene(name, overrides), tmp_path)
    for leg in report["legs"]:
        assert leg["passed"], (leg["leg"], leg["checks"])
        _assert_leg_is_consistent(leg)
    assert report["passed"] and len(report["legs"]) == 2


def test_the_check_locates_the_three_crease_flowers_double_point(tmp_path):
    """The flower that the three-crease loop's deployment releases (a run to t = 29), bridged and
    continued in +κ20a at the check's steps (up to 0.2 in λ): the first loss of stability is the double
    branch point 2.40025, located (index 0 → 2), then the fold 2.44948. With those steps the locator's
    trials used to fail far from the point and leave it unlocated at 2.41001, the end of the step."""
    from dersim.run import run_scene
    from studies.consistency import static_branch
    from studies.from_run import bridge_frame

    scene = load_scene("annulus_3crease_loop", ["time.duration=29", 'output.logs=["mcap"]'])
    run_scene(scene, tmp_path / "run", progress=False)
    rs, report, result = bridge_frame(scene, tmp_path / "run")
    assert report["label_statics"] == "flower" and result.converged
    branch = static_branch(rs, result, 3.0, None)
    first, fold = branch.specials[:2]
    assert first["type"] == "branch" and first["multiplicity"] == 2 and first["located"]
    assert first["value"] == pytest.approx(2.40025, abs=1e-5)
    assert first["index_before"] == 0 and first["index_after"] == 2
    assert fold["type"] == "fold" and fold["value"] == pytest.approx(2.4494802, abs=1e-6)
