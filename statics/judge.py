"""A second stability judge beside the conjugate-point index of the continuation (``dersim statics
--discrete-index``): its index at the points of every branch, and where the two disagree.

The judge itself is a callable ``index_of(rs, X, p) -> int | None`` (None: it could not decide, e.g. its
Newton did not converge); the discrete Hessian of ``studies.discrete_stability`` is the one the CLI
gives (it lives above both engines, so the statics only receive it). A point's ``info`` gains
``discrete_index``: the judge's index, or ``"unconverged"`` where it could not decide (never a label).

A disagreement is a judged point whose two indices differ. Near a fold or branch point the two
discretizations place the critical point differently (the discrete one moves with the vertex count), so
a disagreement within ``near`` (parameter units) of a special point of its branch, or of the branch
point a switched branch starts from, is reported with ``near_special`` true and is not a failure.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

from numpy.typing import NDArray

UNCONVERGED = "unconverged"


@dataclass
class Judge:
    """``index_of`` at every ``every``-th point of a branch, its last point and both neighbours of every
    special point; ``near`` the parameter distance from a special point inside which a disagreement is
    no failure."""

    index_of: Callable[[object, NDArray, NDArray], int | None]
    every: int = 1
    near: float = 3e-3

    def judge_branch(self, rs, cont, br, progress: Callable[[str], None] | None = None) -> None:
        """Put ``discrete_index`` into the info of the chosen points of ``br`` (a Branch of ``cont``)."""
        chosen = {i for i in range(0, len(br.points), self.every)} | {len(br.points) - 1}
        for sp in br.specials:
            chosen |= {sp.index - 1, sp.index}
        t0 = time.perf_counter()
        done = 0
        for i in sorted(j for j in chosen if 0 <= j < len(br.points)):
            pt = br.points[i]
            if pt.info.get("critical"):
                continue  # a branch point itself: no index to compare
            index = self.index_of(rs, pt.X, cont.params(pt.lam))
            pt.info["discrete_index"] = UNCONVERGED if index is None else int(index)
            done += 1
        if progress:
            progress(f"{br.name}: discrete index at {done} points in {time.perf_counter() - t0:.1f} s")

    def disagreements(self, branches, display: float = 1.0) -> list[dict]:
        """Every judged point whose indices differ: branch, point, value (display units), both indices,
        and near_special (within ``near`` of a special point: not a failure)."""
        out = []
        for br in branches:
            marks = [sp.point.lam for sp in br.specials]
            if br.points and br.points[0].info.get("critical"):
                marks.append(br.points[0].lam)
            for i, pt in enumerate(br.points):
                d = pt.info.get("discrete_index")
                if not isinstance(d, int) or d == pt.info.get("index"):
                    continue
                out.append({"branch": br.name, "point": i, "value": pt.lam * display,
                            "continuum_index": pt.info.get("index"), "discrete_index": d,
                            "near_special": any(abs(pt.lam - m) < self.near for m in marks)})
        return out


def unconverged(branches, display: float = 1.0) -> list[dict]:
    """The judged points where the judge could not decide: branch, point, value (display units)."""
    return [{"branch": br.name, "point": i, "value": pt.lam * display}
            for br in branches for i, pt in enumerate(br.points)
            if pt.info.get("discrete_index") == UNCONVERGED]
