"""Why the delay law's exponent is not 2/3: the fold's normal-form coefficients measured on the discrete
branch of a switch scene, and the exponent and lag the damped, inertial normal form then predicts
(``studies.delay_normal_form``) at the check's rates.

The scene's start state is continued in κ20a (every actuated segment alike, ``DiscreteBranch``: the
elastic terms, rigid modes pinned) towards the fold; at each point near it the generalized eigenvalue
λ = ω² of the mode that vanishes there (the smallest positive one of H v = λ M v with the dynamics' mass)
is computed. λ² = 4ab(κ_f − κ) is fitted over the points within ``--quadratic`` of the fold: its slope is
a·b and its zero the fold κ_f. The Rayleigh damping α is the scene's ``effects.damping_mass``.

    python benchmarks/delay_exponent.py annulus_1crease_switch --toward 7.08 --onsets 1:7.0977785,...

writes benchmarks/results/delay_exponent_<scene>.json. With ``--onsets`` (rate:κ pairs, e.g. the check's
step-converged symmetric onsets) the measured lags κ − κ_f are set beside the predicted ones.

``--damping 20,200 --approach 6.9 --dt 0.0025`` also runs the symmetric ramps of the scene with its
Rayleigh α replaced by each value (generalized-α at the fixed step ``--dt``; κ20a brought to
``--approach`` at rate 1 and held 3 time units first, as ``dersim.ramps.Approach``), fits the free-p
delay law to their onsets and the exponent of their lags against this κ_f: the experiment that tells
whether inertia sets the exponent (the normal form's p → 2/3 as α grows).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

import studies.starts  # noqa: F401  (registers the continuum static start of the scenes' initial states)
from dersim.device import init_warp
from dersim.ramps import Approach, fit_delay_law, run_ramp
from dersim.simulation import Simulation
from scenarios.loader import load_scene
from studies.delay_normal_form import (fold_coefficient, inertia_parameter, local_exponent,
                                       mass_weighted_eigenvalues, predicted_lag)
from studies.discrete_continuation import DiscreteBranch

RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or Path(__file__).resolve().parent / "results")


def free_hessian(branch: DiscreteBranch, q: np.ndarray) -> sp.csc_matrix:
    """The free-DoF Hessian of ``branch``'s rod at q (at the κ20a of its last solve)."""
    ev = branch.system.evaluate(q, True)
    n = branch.model.n_dof
    H = sp.csr_matrix((ev.hessian_data.copy(), branch.system.indices, branch.system.indptr), shape=(n, n))
    return H[branch.free][:, branch.free].tocsc()


def march_to_fold(branch: DiscreteBranch, toward: float, step: float, closest: float) -> list[tuple[float, float]]:
    """(κ20a, λ of the fold mode) along the branch from its start at κ20a = 0 towards ``toward``, halving
    the step when Newton finds no equilibrium, until the step falls below ``closest`` (the fold lies
    within it)."""
    state = (branch.q, branch.u)
    sign = math.copysign(1.0, toward)
    mass = branch.model.mass_diagonal[branch.free]
    kappa, h, points = 0.0, step, []
    while h >= closest:
        trial = kappa + sign * h
        try:
            state = branch.solve(trial, *state)
        except ValueError:
            h *= 0.5
            continue
        kappa = trial
        lam = mass_weighted_eigenvalues(free_hessian(branch, state[0]), mass)
        positive = lam[lam > 0.0]
        points.append((kappa, float(positive.min()) if positive.size else math.nan))
        print(f"κ20a = {kappa:.6f}: λ = {lam}", file=sys.stderr, flush=True)
        if abs(toward - kappa) < 4.0 * h:
            h *= 0.5
    return points


def damping_study(scene, alpha: float, rates: list[float], approach: float, dt: float, kappa_fold: float) -> dict:
    """Symmetric ramps of ``scene`` with Rayleigh α = ``alpha`` at fixed steps ``dt``: onsets, the
    free-p delay law and the exponent of the lags against ``kappa_fold``."""
    damped = load_scene(scene.name, ["output.logs=[]", f"effects.damping_mass={alpha}",
                                     "time.integrator=generalized_alpha", "time.adaptive=false", f"time.dt={dt}"])
    kappa_max = kappa_fold + 3.0 * (kappa_fold - approach)  # past the fold by thrice the approach gap
    onsets = []
    for r in rates:
        res = run_ramp(damped, r, kappa_max, hold=1.0, settle=2.0, approach=Approach(kappa=approach, rate=1.0, hold=3.0))
        onsets.append(res.onset_kappa20a)
        print(f"α = {alpha:g}, r = {r:g}: onset {res.onset_kappa20a} ({res.from_label} → {res.to_label}, "
              f"{res.steps} steps)", file=sys.stderr, flush=True)
    out = {"alpha": alpha, "dt": dt, "rates": rates, "onsets": onsets}
    ok = [(r, k) for r, k in zip(rates, onsets) if k is not None]
    if len(ok) >= 4:
        law = fit_delay_law(np.array([a for a, _ in ok]), np.array([b for _, b in ok]))
        out.update(kappa0=law.kappa0, kappa0_error=law.kappa0_error, p=law.p, p_error=law.p_error)
        lags = np.array([abs(k - kappa_fold) for _, k in ok])
        out["exponent_against_fold"] = float(np.polyfit(np.log([a for a, _ in ok]), np.log(lags), 1)[0])
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene")
    ap.add_argument("--toward", type=float, required=True, help="a κ20a just past the discrete fold (its sign: the ramp's)")
    ap.add_argument("--step", type=float, default=0.05, help="κ20a step far from the fold")
    ap.add_argument("--closest", type=float, default=2e-5, help="stop when the step falls below this")
    ap.add_argument("--quadratic", type=float, default=1e-3, help="fit λ² over the points this close to the fold")
    ap.add_argument("--rates", default="1,0.5,0.25,0.125,0.0625")
    ap.add_argument("--onsets", default="", help="measured onsets as rate:kappa pairs, comma separated")
    ap.add_argument("--set", action="append", default=[], help="scene override TABLE.KEY=VALUE")
    ap.add_argument("--damping", default="", help="Rayleigh α values to run the symmetric ramps at, comma separated")
    ap.add_argument("--approach", type=float, help="with --damping: the κ20a the fast approach goes to")
    ap.add_argument("--dt", type=float, default=0.0025, help="with --damping: the fixed step")
    args = ap.parse_args(argv)
    init_warp()
    scene = load_scene(args.scene, ["output.logs=[]"] + args.set)
    sim = Simulation(scene)
    branch = DiscreteBranch(scene, sim.q.copy(), sim.system.frames.reference.u.numpy().copy())
    points = march_to_fold(branch, args.toward, args.step, args.closest)
    kappas, lams = np.array([p[0] for p in points]), np.array([p[1] for p in points])
    # λ² linear in κ through the fold: its zero is κ_f (a first fit over the last points sets the window)
    near = np.argsort(np.abs(args.toward - kappas))[:6]
    kappa_fold = float(np.polyfit(lams[near] ** 2, kappas[near], 1)[1])
    window = np.abs(kappa_fold - kappas) <= args.quadratic
    kappa_fold = float(np.polyfit(lams[window] ** 2, kappas[window], 1)[1])
    fit = fold_coefficient(kappas[window], lams[window], kappa_fold)
    alpha = scene.effects.damping_mass
    rates = [float(r) for r in args.rates.split(",")]
    measured = dict((float(a), float(b)) for a, b in (pair.split(":") for pair in args.onsets.split(",") if pair))
    rows = []
    for r in rates:
        eps = inertia_parameter(fit["ab"], alpha, r)
        row = {"rate": r, "epsilon": eps, "local_exponent": local_exponent(eps),
               "predicted_lag": predicted_lag(fit["ab"], alpha, r)}
        if r in measured:
            row["measured_lag"] = abs(measured[r] - kappa_fold)
        rows.append(row)
    payload = {"scene": args.scene, "vertices": scene.rod.vertices, "alpha": alpha, "kappa_fold": kappa_fold,
               "fold_fit": fit, "points": [{"kappa20a": k, "lambda": l} for k, l in points], "rates": rows}
    if len(measured) >= 2:
        r_m = np.array(sorted(measured))
        lag = np.array([abs(measured[r] - kappa_fold) for r in r_m])
        payload["measured_exponent_against_fold"] = float(np.polyfit(np.log(r_m), np.log(lag), 1)[0])
    if args.damping:
        if args.approach is None:
            ap.error("--damping needs --approach")
        payload["damping_study"] = [damping_study(scene, float(a), rates, args.approach, args.dt, kappa_fold)
                                    for a in args.damping.split(",")]
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"delay_exponent_{args.scene}.json"
    out.write_text(json.dumps(payload, indent=1))
    print(f"κ_f = {kappa_fold:.7f}, a·b = {fit['ab']:.4g} (pointwise spread {fit['spread']:.2f}), α = {alpha}")
    for row in rows:
        extra = f", measured lag {row['measured_lag']:.5f}" if "measured_lag" in row else ""
        print(f"r = {row['rate']:g}: ε = {row['epsilon']:.3g}, local p = {row['local_exponent']:.4f}, "
              f"predicted lag {row['predicted_lag']:.5f}{extra}")
    if "measured_exponent_against_fold" in payload:
        print(f"measured exponent against this κ_f: {payload['measured_exponent_against_fold']:.4f}")
    for study in payload.get("damping_study", []):
        if "p" in study:
            print(f"α = {study['alpha']:g} (dt {study['dt']:g}): κ0 = {study['kappa0']:.6f} ± {study['kappa0_error']:.1g}, "
                  f"p = {study['p']:.3f} ± {study['p_error']:.3f}; exponent against κ_f {study['exponent_against_fold']:.3f}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
