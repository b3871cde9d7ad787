"""Pictures of the vocabulary's states for docs/images/.

``python -m studies.vocabulary_images DIR``: each state is found by discovery (``studies.discovery``,
the quick starts) at an (n_c, O_c) where it exists for γ = 90°, and drawn as a ribbon; the file is
named after the label the continuum state gets.

``python -m studies.vocabulary_images DIR --from-atlas ATLAS_DIR``: the stable sample states of an
atlas run (ATLAS_DIR/states.json, written by ``dersim atlas`` and ``studies.atlas_merge``), one
picture per label, from the lowest n_c and sample value that has it; no new computation.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from studies.atlas_cli import draw_ribbon  # noqa: E402
from studies.discovery import QUICK, discover, statics_for  # noqa: E402

WHERE = ((1, 0.7), (1, 3.0), (2, 3.0), (3, 0.7), (5, 1.5), (6, 0.7))
"""(n_c, O_c) pairs whose discovered states cover the vocabulary's names."""


def picture(out: Path, label: str, n_c: int, oc: float, energy: float, stable: bool, x: np.ndarray,
            d2: np.ndarray) -> None:
    """out/vocabulary_{label}.png: the ribbon x ± (w/2) d2, w = 0.06 n_c, titled with n_c, O_c and ε."""
    fig = plt.figure(figsize=(3, 3))
    ax = fig.add_subplot(projection="3d")
    draw_ribbon(ax, x, d2, 0.06 * n_c)
    ax.set_title(f"{label}: $n_c$ = {n_c}, $O_c$ = {oc}, ε = {energy:.3g}\n{'stable' if stable else 'unstable'}",
                 fontsize=8)
    fig.savefig(out / f"vocabulary_{label}.png", dpi=110)
    plt.close(fig)
    print(f"{label}: n_c = {n_c}, O_c = {oc}, ε = {energy:.5g}", file=sys.stderr, flush=True)


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    done: set[str] = set()
    for n_c, oc in WHERE:
        rs = statics_for(n_c, 90.0, oc)
        for f in discover(n_c, 90.0, oc, QUICK, rs=rs):
            if f.label in done:
                continue
            done.add(f.label)
            s = np.linspace(0.0, n_c, 300, endpoint=False)
            _, x, _, d2 = rs.state_arrays(f.X, s)
            picture(out, f.label, n_c, oc, f.energy, f.stable, x, d2)


def from_atlas(out: Path, atlas_dir: Path) -> None:
    """One picture per label among the stable sample states of atlas_dir/states.json."""
    thumbs = json.loads((atlas_dir / "states.json").read_text())
    out.mkdir(parents=True, exist_ok=True)
    done: set[str] = set()
    for n in sorted(thumbs, key=int):
        for v in sorted(thumbs[n], key=float):
            for t in thumbs[n][v]:
                if t["label"] not in done:
                    done.add(t["label"])
                    picture(out, t["label"], int(n), float(v), t["energy"], True, np.array(t["x"]), np.array(t["d2"]))


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--from-atlas" in args:
        k = args.index("--from-atlas")
        from_atlas(Path(args[0] if k > 0 else "docs/images"), Path(args[k + 1]))
    else:
        main(Path(args[0] if args else "docs/images"))
