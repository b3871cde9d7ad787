"""The figure of ``dersim check --step-study``: the onsets' convergence in the step, and the delay law.

Per leg with a step study, two panels: (left) each fitted rate's onset error |κ(h_w) − κ_∞| / |κ_∞| against
the refined window's step h_w (κ_∞ the finer Richardson onset; h/4, h/8, h/16), log-log with an h² guide and the check's step tolerance; (right) the
delay κ_onset − κ_fold against the rate r, log-log, for the onsets at the scene's step and the converged
ones, with the fitted law κ_0 + c r^p of the converged onsets and an r^(2/3) guide (κ_fold the discrete
special point the symmetric dynamics matched). κ20a in radians, r in radians per time unit.

``python -m studies.step_study_plot consistency.json step_study.png`` redraws it from a check's report.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402


def _convergence(ax, steps: dict, tolerance: float) -> None:
    for entry in steps["rates"]:
        if "converged" not in entry:
            continue
        runs = [r for r in entry["runs"] if r["h"] == entry["h"]]
        hw = np.array([r["h_window"] for r in runs])
        err = np.array([abs(r["onset_kappa20a"] - entry["converged"]) / abs(entry["converged"]) for r in runs])
        ax.loglog(hw, err, "o-", label=f"r = {entry['rate']:g} (order {entry['observed_order']:.2f})")
    lo, hi = ax.get_xlim()
    guide = np.array([lo, hi])
    ref = ax.get_ylim()[1] / 3.0
    ax.loglog(guide, ref * (guide / hi) ** 2, "k:", lw=1, label="∝ h²")
    ax.axhline(tolerance, color="0.5", ls="--", lw=1, label=f"tolerance {tolerance:g}")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks(hw, [f"{x:g}" for x in hw])
    ax.set_xlabel("step in the onset's window h_w")
    ax.set_ylabel("|κ(h_w) − κ_∞| / κ_∞")
    ax.set_title(f"{steps['integrator']}, h = {steps['rates'][0]['h']:g} outside the window", fontsize=9)
    ax.legend(fontsize=7)


def _delay(ax, leg: dict) -> None:
    matched = leg["judgement"]["dynamics"]["symmetric"].get("matched")
    if matched is None:
        ax.set_title("no discrete special point matched", fontsize=9)
        return
    k_fold, sign = matched["kappa20a"], np.sign(matched["kappa20a"])
    for key, style, name in (("delay_law", "s", "scene's step"), ("delay_law_judged", "o", "step-converged")):
        fit = leg[key]["symmetric"]
        r, k = np.array(fit.get("rates", [])), np.array(fit.get("onsets", []))
        keep = sign * (k - k_fold) > 0.0
        ax.loglog(r[keep], sign * (k[keep] - k_fold), style, label=name)
    fit = leg["delay_law_judged"]["symmetric"]
    if "kappa0" in fit:
        rr = np.geomspace(min(fit["rates_fitted"]), max(fit["rates_fitted"]), 50)
        delay = sign * (fit["kappa0"] + fit["c"] * rr ** fit["p"] - k_fold)
        ax.loglog(rr[delay > 0], delay[delay > 0], "-", color="tab:orange",
                  label=f"κ0 + c r^p: p = {fit['p']:.4f} ± {fit['p_error']:.4f}")
        ax.loglog(rr, delay[-1] * (rr / rr[-1]) ** (2.0 / 3.0), "k:", lw=1, label="∝ r^(2/3)")
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xticks([1.0, 0.5, 0.25, 0.125, 0.0625], ["1", "0.5", "0.25", "0.125", "0.0625"])
    ax.set_xlabel("ramp rate r")
    ax.set_ylabel(f"|κ_onset − discrete {matched['kind']} {k_fold:.6g}|")
    ax.legend(fontsize=7)


def draw_step_study(path: Path, report: dict) -> bool:
    """Write the figure for every leg of ``report`` (a ``consistency.json``) that ran a step study;
    False (nothing written) when none did."""
    legs = [leg for leg in report["legs"] if leg.get("step_convergence")]
    if not legs:
        return False
    fig, axes = plt.subplots(len(legs), 2, figsize=(10, 4 * len(legs)), squeeze=False)
    for row, leg in zip(axes, legs):
        _convergence(row[0], leg["step_convergence"], leg["step_convergence"]["tolerance"])
        _delay(row[1], leg)
        row[0].set_title(f"leg {leg['leg']}: {row[0].get_title()}", fontsize=9)
    fig.suptitle(f"{report['scene']}: onsets converged in the step, and the delay law", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m studies.step_study_plot CONSISTENCY_JSON OUT_PNG")
    if not draw_step_study(Path(sys.argv[2]), json.loads(Path(sys.argv[1]).read_text())):
        sys.exit(f"{sys.argv[1]}: no leg ran a step study")
