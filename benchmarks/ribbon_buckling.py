"""SI §6's clamped–clamped ribbon with reduced-width creases, dynamics over statics (studies/ribbon.py).

For w_c/w = 1, 0.5, 0.1 with the linear moment law, and w_c/w = 0.5, 0.1 with the tanh law (κ_y = 5,
α = 0.05 on κ2): the library scene ``ribbon_reduced_width`` pushed in slowly to δ = 0.06 (202 vertices,
damped), its force P(δ) on the moving clamp, against the planar elastica's buckled branch; P_b from
each (the statics' branch point; the dynamics' fit of P(δ) over δ ∈ [0.01, 0.05] extrapolated to 0),
the same fit on the statics' branch (its own bias), and the largest relative difference of the two
curves over the fit window. Loads in units of 4π² b (b the full-width stiffness).
Writes benchmarks/results/ribbon_buckling.json and docs/images/ribbon_buckling.png.
Usage: python benchmarks/ribbon_buckling.py [--plot-only]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(os.environ.get("DERSIM_BENCH_RESULTS") or ROOT / "benchmarks" / "results")
IMAGES = ROOT / "docs" / "images"
CASES = [(1.0, "linear"), (0.5, "linear"), (0.1, "linear"), (0.5, "tanh"), (0.1, "tanh")]


def measure() -> dict:
    from studies.ribbon import compare

    runs = []
    for ratio, law in CASES:
        t0 = time.perf_counter()
        run = compare(ratio, (), law)
        run["wall_s"] = time.perf_counter() - t0
        runs.append(run)
        print(f"w_c/w = {ratio:g} {law:6s}  P_b statics {run['P_b_statics']:.6f}  dynamics "
              f"{run['P_b_dynamics']:.6f}  ({run['relative_error']:+.2e}; fit bias {run['fit_bias']:+.1e})"
              f"  curves within {run['curve_error_max']:.1e}  {run['wall_s']:.0f} s", flush=True)
    return {"benchmark": "ribbon_buckling", "machine": platform.node(), "runs": runs}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=False)
    colours = {1.0: "tab:blue", 0.5: "tab:orange", 0.1: "tab:green"}
    for ax, law in zip(axes, ("linear", "tanh")):
        for run in (r for r in result["runs"] if r["law"] == law):
            c = colours[run["wc_ratio"]]
            ax.plot(run["delta_statics"], run["P_statics"], "-", color=c, lw=1.5,
                    label=f"statics, w_c/w = {run['wc_ratio']:g}")
            ax.plot(run["delta_dynamics"][::3], run["P_dynamics"][::3], "o", color=c, ms=3.5, mfc="none",
                    label=f"dynamics, w_c/w = {run['wc_ratio']:g}")
            ax.plot([0.0], [run["P_b_statics"]], "o", color=c, ms=7)
        ax.set_xlim(0.0, 0.06)
        ax.set_xlabel("end shortening δ")
        ax.set_ylabel("P / (4π² b)")
        ax.set_title("f(κ) = κ" if law == "linear" else "f(κ) = κ_y tanh(κ/κ_y) + ακ  (κ_y = 5, α = 0.05)")
        ax.legend(fontsize=7, ncol=1)
    fig.suptitle("Clamped–clamped ribbon with reduced-width creases (SI §6): dynamics (202 vertices, "
                 "slow damped ramp) over the planar elastica; filled dots: P_b", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plot-only", action="store_true", help="redraw the figure from the results file")
    args = ap.parse_args()
    out = RESULTS / "ribbon_buckling.json"
    if args.plot_only:
        result = json.loads(out.read_text())
    else:
        result = measure()
        RESULTS.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1))
    IMAGES.mkdir(parents=True, exist_ok=True)
    plot(result, IMAGES / "ribbon_buckling.png")
    print(f"wrote {out} and {IMAGES / 'ribbon_buckling.png'}")


if __name__ == "__main__":
    main()
