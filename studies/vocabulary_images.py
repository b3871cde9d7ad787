"""Pictures of the vocabulary's states for docs/images/ (``python -m studies.vocabulary_images DIR``).

Each state is found by discovery (``studies.discovery``, the quick starts) at an (n_c, O_c) where it
exists for γ = 90°, and drawn as a ribbon; the file is named after the label the continuum state gets.
"""

from __future__ import annotations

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
            fig = plt.figure(figsize=(3, 3))
            ax = fig.add_subplot(projection="3d")
            draw_ribbon(ax, x, d2, 0.06 * n_c)
            ax.set_title(f"{f.label}: $n_c$ = {n_c}, $O_c$ = {oc}, ε = {f.energy:.3g}"
                         f"\n{'stable' if f.stable else 'unstable'}", fontsize=8)
            fig.savefig(out / f"vocabulary_{f.label}.png", dpi=110)
            plt.close(fig)
            print(f"{f.label}: n_c = {n_c}, O_c = {oc}, ε = {f.energy:.5g}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/images"))
