"""The judgement of ``dersim check``: a dynamic onset against the statics, in two parts.

A ramp of the dynamic engine integrates the *discrete* rod, so the slowest-ramp limit κ_0 of its onsets
can only tend to a special point of the discrete equilibrium at the same mesh; how far that point lies
from the continuum's is the discretisation error, which has nothing to do with the dynamics and shrinks
with the mesh. The comparison with the continuum is therefore split:

(a) **dynamics**: each variant's κ_0 (symmetric ramps; imperfect ramps, whose discrete equilibrium is
    that of the imperfect scene) against the nearest special point of its own discrete branch — a
    crossing of λ_min (a discrete branch point) or a fold — relative difference ≤ ``tolerance``;
(b) **discretisation**: the discrete special point the symmetric dynamics matched, against the
    continuum special point of the same kind (crossing ↔ branch point, fold ↔ fold), either at the
    leg's own mesh or, when a mesh study was run, by the Richardson extrapolation of the same point over
    the study's meshes (``dersim.convergence``: observed order from three meshes refined by one ratio),
    relative difference ≤ ``tolerance``.

A leg's onset passes when both parts do. The tolerance is the check's one 0.2 %: it still tells a
branch point from a fold 0.8 % later, now at the discrete level where both points exist on the same
mesh. The old single comparison (κ_0 against the nearest continuum point) is kept as a reported figure.

:func:`step_convergence` judges an onset's convergence in the step size h from onsets at h, h/2, h/4.
All κ20a in radians (each actuated segment's added turning).
"""

from __future__ import annotations

import math

from dersim.convergence import extrapolate, observed_order

CONTINUUM_KIND = {"crossing": "branch", "fold": "fold"}
"""The continuum special point a discrete one corresponds to: a sign change of λ_min on a continuing
branch is a branch point, an end of the branch a fold."""


def relative(a: float, b: float) -> float:
    """|a − b| / |b|."""
    return abs(a - b) / abs(b)


def match_dynamics(fit: dict, discrete: list[dict] | dict, tolerance: float) -> dict:
    """Part (a) for one variant: its delay law's κ_0 (``fit["kappa0"]``) against the nearest of its
    discrete special points (each {kind, kappa20a}); ``passed`` when within ``tolerance``. An entry with
    "error" (no fit, no discrete point) does not pass and says why."""
    if "kappa0" not in fit:
        return {"passed": False, "error": fit.get("error", "no delay law")}
    if isinstance(discrete, dict) or not discrete:
        reason = discrete.get("error") if isinstance(discrete, dict) else "no discrete special point"
        return {"passed": False, "kappa0": fit["kappa0"], "error": reason}
    best = min(discrete, key=lambda d: abs(d["kappa20a"] - fit["kappa0"]))
    diff = relative(fit["kappa0"], best["kappa20a"])
    return {"kappa0": fit["kappa0"], "kappa0_error": fit.get("kappa0_error"),
            "matched": {"kind": best["kind"], "kappa20a": best["kappa20a"]},
            "relative_difference": diff,
            "all_discrete_points": [{"kind": d["kind"], "kappa20a": d["kappa20a"],
                                     "relative_difference": relative(fit["kappa0"], d["kappa20a"])}
                                    for d in discrete],
            "passed": bool(diff <= tolerance)}


def continuum_counterpart(kind: str, kappa: float, continuum: list[dict]) -> dict | None:
    """The continuum special point (a ``special_points`` entry: type, value) of the kind a discrete
    ``kind`` corresponds to, nearest to ``kappa``; the nearest of any type when none of that kind is
    among them; None when there are none."""
    if not continuum:
        return None
    same = [sp for sp in continuum if sp["type"] == CONTINUUM_KIND[kind]]
    return min(same or continuum, key=lambda sp: abs(sp["value"] - kappa))


def mesh_extrapolation(vertices: list[int], kappas: list[float]) -> dict:
    """Observed order and Richardson extrapolation of a discrete special point over meshes refined by one
    ratio (the last three); ``extrapolated`` None with a ``note`` when the sequence does not converge
    monotonically or the ratios differ."""
    if len(kappas) < 3:
        return {"order": None, "extrapolated": None, "note": f"{len(kappas)} meshes; Richardson needs 3"}
    n1, n2, n3 = vertices[-3:]
    ratio = n2 / n1
    if ratio <= 1.0 or abs(n3 / n2 - ratio) > 1e-9 * ratio:
        return {"order": None, "extrapolated": None,
                "note": f"meshes {n1}, {n2}, {n3} are not refined by one ratio above 1"}
    k1, k2, k3 = kappas[-3:]
    d12, d23 = k1 - k2, k2 - k3
    if d12 == 0.0 or d23 == 0.0 or d12 / d23 <= 0.0:
        return {"order": None, "extrapolated": None, "ratio": ratio, "note": "not monotone in the mesh"}
    order = observed_order(k1, k2, k3, ratio)
    if order <= 0.0:
        return {"order": order, "extrapolated": None, "ratio": ratio, "note": "the differences do not shrink"}
    return {"order": order, "extrapolated": extrapolate(k2, k3, order, ratio), "ratio": ratio}


def match_discretisation(matched: dict | None, continuum: list[dict], tolerance: float,
                         mesh_study: dict | None = None) -> dict:
    """Part (b): the discrete special point the symmetric dynamics matched (``matched``: kind, kappa20a,
    vertices) against its continuum counterpart, at the leg's mesh and, when ``mesh_study`` holds the
    same kind of point over three or more meshes ({vertices, kappa20a} lists), extrapolated (Richardson,
    observed order) — or, where the sequence has no observed order (not monotone: the three-crease
    loop's folds move with where the creases fall in their cells as much as with h), on each of the two
    finest meshes. ``passed`` when one of these is within ``tolerance``."""
    if matched is None:
        return {"passed": False, "error": "the dynamics matched no discrete special point"}
    sp = continuum_counterpart(matched["kind"], matched["kappa20a"], continuum)
    if sp is None:
        return {"passed": False, "error": "no continuum special point to compare with"}
    at_mesh = relative(matched["kappa20a"], sp["value"])
    out = {"discrete": matched, "continuum": {"type": sp["type"], "kappa20a": sp["value"]},
           "same_kind": sp["type"] == CONTINUUM_KIND[matched["kind"]],
           "relative_difference_at_mesh": at_mesh, "passed_at_mesh": bool(at_mesh <= tolerance)}
    passed = out["passed_at_mesh"]
    if mesh_study is not None:
        study = dict(mesh_study)
        if "kappa20a" in study:
            study.update(mesh_extrapolation(study["vertices"], study["kappa20a"]))
            study["relative_difference_per_mesh"] = [relative(k, sp["value"]) for k in study["kappa20a"]]
            if study.get("extrapolated") is not None:
                study["relative_difference"] = relative(study["extrapolated"], sp["value"])
                study["passed"] = bool(study["relative_difference"] <= tolerance)
            elif len(study["kappa20a"]) >= 3:
                # not in the asymptotic range (no observed order): the point itself on the two finest
                # meshes, each within the tolerance, is what the discretisation error is judged by
                study["passed_on_finest_meshes"] = bool(max(study["relative_difference_per_mesh"][-2:]) <= tolerance)
                study["passed"] = study["passed_on_finest_meshes"]
        study.setdefault("passed", False)
        out["mesh_study"] = study
        passed = passed or study["passed"]
    out["passed"] = bool(passed)
    return out


def step_convergence(onsets: list[float | None], order: float, tolerance: float, ratio: float = 2.0) -> dict:
    """An onset's convergence in the step: ``onsets`` at h, h/ratio, h/ratio² (None where a ramp did not
    leave) of a scheme of nominal ``order`` (implicit Euler 1, generalized-α 2). The Richardson onsets of
    (h, h/r) and (h/r, h/r²) at that order, and as the step error of the finer one their relative
    difference (with the order observed from the same three values both would coincide, so they could
    not judge anything); ``passed`` when that is ≤ ``tolerance``. ``converged`` is the finer Richardson
    onset (the onset as h → 0), ``observed_order`` is reported beside the nominal one."""
    out: dict = {"onsets": list(onsets), "nominal_order": order, "change_half_step": None}
    if len(onsets) < 2 or None in onsets[:2]:
        return {**out, "passed": False, "error": "a ramp did not leave its branch"}
    out["change_half_step"] = relative(onsets[1], onsets[0])
    if len(onsets) < 3 or onsets[2] is None:
        return {**out, "passed": False, "error": "no third step size"}
    k1, k2, k3 = onsets[:3]
    observed = observed_order(k1, k2, k3, ratio)
    r1, r2 = extrapolate(k1, k2, order, ratio), extrapolate(k2, k3, order, ratio)
    err = relative(r1, r2)
    return {**out, "observed_order": None if math.isnan(observed) else observed, "richardson": [r1, r2],
            "converged": r2, "relative_error": err, "passed": bool(err <= tolerance)}


__all__ = ["match_dynamics", "match_discretisation", "mesh_extrapolation", "step_convergence",
           "continuum_counterpart", "CONTINUUM_KIND"]
