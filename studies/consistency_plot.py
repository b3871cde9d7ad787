"""The figure of ``dersim check``: one panel per leg, the dynamic ε(κ20a) traces over the static branches."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _branch(ax, br, name: str) -> None:
    for stable in (True, False):
        mask = br.stable == stable
        ax.plot(np.where(mask, br.kappa, np.nan), np.where(mask, br.energy, np.nan), "-",
                color="black" if stable else "0.6", lw=2.0 if stable else 1.4, zorder=2)
    ax.annotate(name, (br.kappa[-1], br.energy[-1]), fontsize=7)
    for sp in br.specials:
        ax.plot([sp["value"]], [sp["energy"]], "o", ms=5, zorder=4,
                color="black" if sp["type"] == "branch" else "0.5")


def _delay(ax, f: dict) -> None:
    """Onset against ramp rate (log scale) for both variants, the fitted laws, the static points."""
    rep = f["report"]
    for variant, colour in (("symmetric", "tab:blue"), ("imperfect", "tab:red")):
        raw = rep["delay_law"].get(variant)
        if not raw or not raw.get("rates"):
            continue
        ax.plot(raw["rates"], raw["onsets"], "o", color=colour, ms=4, label=f"{variant} onsets at the scene's step")
        # the judged law: for the symmetric ramps over the onsets converged in the step, when computed
        fit = rep.get("delay_law_judged", {}).get(variant, raw)
        r, k = np.array(fit.get("rates", raw["rates"])), np.array(fit.get("onsets", raw["onsets"]))
        if fit is not raw and fit.get("onsets_from", "").startswith("step-converged"):
            ax.plot(r, k, "x", color=colour, ms=6, label=f"{variant} onsets, h → 0 (Richardson)")
        if "kappa0" in fit:
            rr = np.geomspace(r.min() / 4, r.max(), 100)
            ax.plot(rr, fit["kappa0"] + fit["c"] * rr ** fit["p"], "-", color=colour, lw=1,
                    label=f"κ0 + c r^p: κ0 = {fit['kappa0']:.5g} ± {fit['kappa0_error']:.1g}, "
                          f"p = {fit['p']:.2f} ± {fit['p_error']:.2f}")
    for sp in rep["static_special_points"]:
        ax.axhline(sp["value"], color="black" if sp["type"] == "branch" else "0.5", ls=":", lw=1,
                   label=f"continuum {sp['type']} {sp['value']:.5g}")
    for variant, colour in (("symmetric", "tab:blue"), ("imperfect", "tab:red")):
        points = rep.get("discrete_special_points", {}).get(variant)
        for dp in points if isinstance(points, list) else []:
            ax.axhline(dp["kappa20a"], color=colour, ls="-." if dp["kind"] == "fold" else "--", lw=0.8,
                       label=f"discrete {dp['kind']} ({variant}, {dp['vertices']} vertices) {dp['kappa20a']:.5g}")
    ax.set_xscale("log")
    ax.set_xlabel("ramp rate r (rad per time unit)")
    ax.set_ylabel("onset κ20a")
    ax.legend(fontsize=6)


RATE_COLOURS = "viridis"
RATE_RANGE = (0.0, 0.6)
"""Runs are coloured by ramp rate along viridis from 0 to 0.6 (dark violet through blue to teal: every
shade keeps a contrast of at least 3:1 against the white background, the WCAG minimum for graphics;
the light green and yellow end is left out)."""
VARIANT_STYLES = {"symmetric": "-", "imperfect": "--"}


def rate_colour(i: int, n: int):
    """The colour of the i-th of n ramp rates."""
    lo, hi = RATE_RANGE
    return plt.get_cmap(RATE_COLOURS)(lo + (hi - lo) * i / max(n - 1, 1))


def draw(path: Path, scene, figures: list[dict], report: dict) -> None:
    """Write ``figure`` to ``path`` (PNG)."""
    fig = figure(scene, figures, report)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure(scene, figures: list[dict], report: dict):
    """The check's figure: per leg the static path (the start branch to its first special points,
    and any branch the dynamics went on along past a static loss of stability), the landing
    branch (from κ_max back to 0), the runs (colour: ramp rate, ``rate_colour``; solid symmetric,
    dashed imperfect), the static special points (black: branch point, grey: fold) and the
    extrapolated onsets; below, the onsets against the rate with the fitted delay laws, the continuum
    special points (dotted) and each variant's discrete special points at the check's mesh (its colour;
    dashed: a λ_min crossing, dash-dotted: a fold)."""
    n = max(len(figures), 1)
    fig, axes = plt.subplots(2, n, figsize=(6.0 * n, 8.4), squeeze=False,
                             gridspec_kw={"height_ratios": [1.3, 1.0]})
    for ax, f in zip(axes[1], figures):
        _delay(ax, f)
    for ax, f in zip(axes[0], figures):
        rep = f["report"]
        for k, br in enumerate(f["path"]):
            _branch(ax, br, f"{'start' if k == 0 else 'then'}: {br.label}")
        if f["landing_branch"] is not None:
            _branch(ax, f["landing_branch"], f"landing: {f['landing_branch'].label}")
        for variant, style in VARIANT_STYLES.items():
            runs = f["runs"].get(variant, [])
            for i, r in enumerate(runs):
                if r.trace.size:
                    ax.plot(r.trace[:, 0], r.trace[:, 1], style, lw=0.9, color=rate_colour(i, len(runs)),
                            label=f"{variant}, rate {r.rate:g}", zorder=1)
            fit = rep.get("delay_law_judged", rep["delay_law"]).get(variant, {})
            if "kappa0" in fit:
                ax.axvline(fit["kappa0"], color="tab:red", ls=style, lw=1,
                           label=f"{variant} κ0 = {fit['kappa0']:.5g}, p = {fit['p']:.2f}")
        ax.set_xlabel("κ20a (added turning per segment, rad)")
        ax.set_ylabel("elastic energy ε")
        ax.set_title(f"leg {rep['leg']}: {'passed' if rep['passed'] else 'FAILED'}", fontsize=9)
        ax.legend(fontsize=5.5, ncol=2)
    fig.suptitle(f"{scene.name}: {'passed' if report['passed'] else 'FAILED'}", fontsize=10)
    fig.tight_layout()
    return fig
