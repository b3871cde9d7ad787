"""The state atlas: for each crease count n_c, every branch of equilibria in O_c that discovery reaches.

For each n_c (l = n_c, equal creases of angle γ):

1. **discover** states at a few O_c seeds (``studies.discovery``), the states found at one seed being
   restarted at the next as known states;
2. **continue** each discovered state in O_c both ways over [from, to] (pseudo-arclength, folds and
   branch points located, the conjugate-point test at every point), unless it already lies on a computed
   branch (same ε at the same O_c and the same shape modulo rigid motion, reflection and cyclic
   relabelling); every half-branch is followed a few points at a time and cut where it starts to run
   over a computed branch, its other half or itself modulo the symmetries (``studies.atlas_follow``);
3. **switch** at every located branch point onto the bifurcating branch (both directions), to a depth
   of ``switch_depth``; a switched half-branch that lies on a computed branch as soon as it has left the
   branch point (a symmetric copy, or the parent itself) is dropped after those few points;
4. **label** every point by the shared vocabulary (``RodStatics.label``) and collect the stable states
   at the sample values.

ε is the paper's normalized energy ε = ½∫[a(κ1 − κ10)² + b(κ2 − κ20)² + τ²] ds (docs/design.md §3); O_c is
dimensionless; γ in degrees at the interface.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray

from statics.continuation import Branch, Continuer, Point, switched_branch_name
from statics.route import RodStatics
from statics.symmetry import classify
from studies.atlas_follow import DEDUP, Coverage, Curve, Followed, follow
from studies.discovery import QUICK, DiscoverySettings, DiscreteStart, FoundState, discover, same_state, \
    statics_for
from studies.dynamic_stability import judge_state

Progress = Callable[[str], None]


@dataclass(frozen=True)
class AtlasConfig:
    """What to compute: crease counts, crease angle γ (degrees), the O_c range [lo, hi], the discovery
    seeds and the sample values (O_c), the discovery starts (``quick``: ``discovery.QUICK``), the
    points per continuation run, the branch-switching depth, and where the sample states get the
    dynamic judge (``dynamic_stability.judge_state``: "disputed", "always", "never")."""

    creases: tuple[int, ...] = (1, 2, 3, 4, 5, 6)
    angle_deg: float = 90.0
    lo: float = 0.3
    hi: float = 3.5
    seeds: tuple[float, ...] = (0.5, 0.7, 1.5, 3.0)  # 0.5: inverted branches that fold below 0.7
    samples: tuple[float, ...] = (0.7, 1.5, 3.0)
    quick: bool = False
    max_steps: int = 400
    switch_depth: int = 1
    dynamics: str = "disputed"

    def __post_init__(self) -> None:
        if not self.creases or any(n < 1 for n in self.creases):
            raise ValueError(f"creases = {list(self.creases)}: must be a non-empty list of integers ≥ 1")
        if not 0.0 < self.angle_deg < 360.0 or self.angle_deg == 180.0:
            raise ValueError(f"angle = {self.angle_deg}: must be in (0, 360) degrees and not 180 (flat)")
        if not 0.0 < self.lo < self.hi:
            raise ValueError(f"from = {self.lo}, to = {self.hi}: need 0 < from < to")
        for name, vals in (("seeds", self.seeds), ("samples", self.samples)):
            bad = [v for v in vals if not self.lo <= v <= self.hi]
            if bad or not vals:
                raise ValueError(f"{name} = {list(vals)}: must be non-empty and inside [from, to] = "
                                 f"[{self.lo}, {self.hi}]")
        if self.dynamics not in ("disputed", "always", "never"):
            raise ValueError(f"dynamics = {self.dynamics!r}: allowed are 'disputed', 'always', 'never'")
        if self.max_steps < 2 or self.switch_depth < 0:
            raise ValueError(f"max_steps = {self.max_steps}, switch_depth = {self.switch_depth}: need "
                             "max_steps ≥ 2 and switch_depth ≥ 0")

    @property
    def discovery(self) -> DiscoverySettings:
        return QUICK if self.quick else DiscoverySettings()


@dataclass
class AtlasBranch:
    """One computed branch: its points in increasing arclength, its continuum problem and continuer (the
    base parameters it was continued about), located special points, where it came from, and per-point labels."""

    name: str
    cont_rs: RodStatics
    cont: Continuer
    points: list[Point]
    specials: list[dict]
    origin: str
    labels: list[str] = field(default_factory=list)
    stop: list[str] = field(default_factory=list)

    def values(self) -> NDArray:
        return np.array([p.lam for p in self.points])

    def energies(self) -> NDArray:
        return np.array([p.info["energy"] for p in self.points])

    def label(self) -> str:
        """The most common label among the stable points (among all when none is stable)."""
        stable = [lab for lab, p in zip(self.labels, self.points) if p.info.get("stable")]
        return Counter(stable or self.labels).most_common(1)[0][0]

    def stable_at(self, lam: float) -> bool:
        """Whether a segment of the branch between two stable points crosses O_c = lam."""
        v = self.values()
        st = [bool(p.info.get("stable")) for p in self.points]
        return any((v[i] - lam) * (v[i + 1] - lam) <= 0 and st[i] and st[i + 1] for i in range(len(v) - 1))

    def record(self) -> dict:
        return {"name": self.name, "label": self.label(), "origin": self.origin, "stop": self.stop,
                "values": self.values().tolist(), "energy": self.energies().tolist(),
                "stable": [bool(p.info.get("stable")) for p in self.points],
                "index": [int(p.info.get("index", -1)) for p in self.points], "labels": self.labels}


def _specials(br: Branch) -> list[dict]:
    out = []
    for sp in br.specials:
        before = br.points[sp.index - 1].info if sp.index >= 1 else {}
        after = br.points[sp.index].info if sp.index < len(br.points) else {}
        out.append({"type": sp.kind, "value": float(sp.point.lam), "energy": float(sp.point.info.get("energy")),
                    "stable_before": before.get("stable"), "stable_after": after.get("stable"),
                    "located": bool(sp.point.info.get("located", True)),
                    "multiplicity": int(sp.point.info.get("multiplicity", sp.multiplicity)), "point": sp.point})
    return out


def _special_list(br: AtlasBranch) -> str:
    return ", ".join(f"{s['type']} {s['value']:.5g}" for s in br.specials)


class NcAtlas:
    """The atlas of one crease count (see the module docstring)."""

    def __init__(self, n_c: int, cfg: AtlasConfig, progress: Progress | None = None):
        self.n_c, self.cfg, self.progress = n_c, cfg, progress
        self.branches: list[AtlasBranch] = []
        self.discovered: list[dict] = []
        self.timing = {"discovery": 0.0, "continuation": 0.0, "switching": 0.0, "samples": 0.0}
        self.cpu_timing = dict.fromkeys(self.timing, 0.0)
        self.statics: dict[float, RodStatics] = {}
        self.P = cfg.discovery.vertices_per_length * n_c
        self.s_uniform = np.arange(self.P) * (n_c / self.P)
        self.coverage = Coverage(n_c, self.s_uniform)
        self.follow_log: list[dict] = []

    def log(self, msg: str) -> None:
        if self.progress:
            self.progress(f"[n_c = {self.n_c}] {msg}")

    def rs_at(self, oc: float) -> RodStatics:
        if oc not in self.statics:
            self.statics[oc] = statics_for(self.n_c, self.cfg.angle_deg, oc)
        return self.statics[oc]

    def centreline(self, rs: RodStatics, X: NDArray) -> NDArray:
        return self.coverage.centreline(rs, X)

    def curves(self, skip: AtlasBranch | None = None) -> list[Curve]:
        return [Curve(br.name, br.cont_rs, br.points) for br in self.branches if br is not skip]

    # ---- coverage --------------------------------------------------------------------------------
    def on_branch(self, rs: RodStatics, X: NDArray, lam: float, energy: float, skip: AtlasBranch | None = None
                  ) -> AtlasBranch | None:
        """The computed branch the state (X, λ, ε) lies on, if any (``Coverage.lies_on``: the branch's
        own state at exactly this O_c, so that a curved ε(O_c) between two long steps cannot hide a
        state that lies on it)."""
        for br in self.branches:
            if br is not skip and self.coverage.lies_on(rs, X, lam, energy, Curve(br.name, br.cont_rs, br.points),
                                                        cfg=DEDUP) is not None:
                return br
        return None

    # ---- continuation ------------------------------------------------------------------------------
    def _follow(self, cont: Continuer, rs: RodStatics, start: Point, name: str, other: list[Curve]) -> Followed:
        """The half-branch from ``start``, cut where it repeats a computed branch, ``other`` or itself
        (``studies.atlas_follow``)."""
        fol = follow(cont, rs, start, name, (self.cfg.lo, self.cfg.hi), self.cfg.max_steps, self.coverage,
                     self.curves() + other, self.log)
        self.follow_log.append({"half": name, "points": len(fol.branch.points), "repeats": fol.repeats,
                                "novel": fol.novel, "checks": fol.checks})
        return fol

    def _finish(self, name: str, rs: RodStatics, cont: Continuer, halves: list[Branch], origin: str
                ) -> AtlasBranch:
        pts: list[Point] = []
        specials: list[dict] = []
        if len(halves) == 2:
            down, up = halves
            pts = down.points[::-1] + up.points[1:]
            specials = _specials(down) + _specials(up)
        else:
            pts = halves[0].points
            specials = _specials(halves[0])
        br = AtlasBranch(name, rs, cont, pts, specials, origin, stop=[h.stop_reason for h in halves])
        br.labels = [rs.label(p.X) for p in pts]
        return br

    def continue_state(self, f: FoundState, oc: float) -> AtlasBranch:
        rs = self.rs_at(oc)
        cont = rs.continuer("overcurvature", f.p)
        halves: list[Branch] = []
        for direction in (-1.0, 1.0):
            start = cont.start_point(f.X, float(f.p[0]), direction)
            other = [Curve("its other half", rs, halves[0].points)] if halves else []
            halves.append(self._follow(cont, rs, start, f"{f.label}@{oc}{'-' if direction < 0 else '+'}",
                                       other).branch)
        t = time.perf_counter()
        br = self._finish(f"b{len(self.branches)}", rs, cont, halves, f"discovered at O_c = {oc}: {f.source}")
        self.log(f"branch {br.name} ({br.label()}): {len(br.points)} points over O_c ∈ "
                 f"[{br.values().min():.4g}, {br.values().max():.4g}], {len(br.specials)} special points "
                 f"({_special_list(br)}) "
                 f"[labels {time.perf_counter() - t:.1f} s]")
        return br

    def switch_starts(self, br: AtlasBranch, sp: dict, k: int) -> list[tuple[str, Callable[[], Point]]]:
        """(name, start) of every half-branch to follow from the branch point ``sp`` (the k-th of ``br``):
        both directions at a simple point; at a double point of a D_n-symmetric state one start per
        half-line class (``statics.symmetry.classify``), or both directions of each of the two kernel
        modes where the classes cannot be computed."""
        bp = sp["point"]
        if int(bp.info.get("multiplicity", 1)) == 1:
            return [(switched_branch_name(br.name, k, sgn), lambda sgn=sgn: br.cont.branch_start(bp, sgn))
                    for sgn in (1.0, -1.0)]
        try:
            ks = classify(br.cont, bp)
        except (ValueError, np.linalg.LinAlgError) as err:
            self.log(f"double point at O_c = {sp['value']:.6g}: no symmetry classes ({err}); both kernel modes")
            return [(f"{switched_branch_name(br.name, k, sgn)}m{mode}",
                     lambda sgn=sgn, mode=mode: br.cont.branch_start(bp, sgn, mode=mode))
                    for mode in range(int(bp.info["multiplicity"])) for sgn in (1.0, -1.0)]
        sp["symmetry"] = ks.summary()
        return [(switched_branch_name(br.name, k, sgn, cls),
                 lambda line=line, sgn=sgn: br.cont.branch_start(bp, sgn, direction=ks.classes[line].direction))
                for line, sgn, cls in ks.starts()]

    def switch(self, br: AtlasBranch, depth: int) -> None:
        if depth <= 0:
            return
        for k, sp in enumerate(s for s in br.specials if s["type"] == "branch" and s["located"]):
            if br.origin.startswith("switched") and abs(sp["value"] - br.points[0].lam) < 1e-5:
                continue  # the branch point this branch was switched from
            for name, make in self.switch_starts(br, sp, k):
                try:
                    fol = self._follow(br.cont, br.cont_rs, make(), name, [])
                except (RuntimeError, ValueError, np.linalg.LinAlgError) as err:
                    self.log(f"switch {name} at O_c = {sp['value']:.6g} failed: {err}")
                    continue
                if fol.repeats not in (None, "itself") and not fol.novel:
                    self.log(f"switch {name}: lies on {fol.repeats} after {len(fol.branch.points)} points, dropped")
                    continue
                new = self._finish(name, br.cont_rs, br.cont, [fol.branch],
                                   f"switched at the branch point O_c = {sp['value']:.6g} of {br.name}")
                if len(new.points) < 3 or (fol.repeats is None and self._repeats(new)):
                    self.log(f"switch {new.name}: repeats a computed branch (or stopped at once), dropped")
                    continue
                self.branches.append(new)
                self.log(f"branch {new.name} ({new.label()}): {len(new.points)} points, "
                         f"{len(new.specials)} special points, from the branch point at {sp['value']:.6g}")
                self.switch(new, depth - 1)

    def _repeats(self, new: AtlasBranch) -> bool:
        """Whether a point of ``new`` well away from its start lies on a computed branch."""
        pts = new.points[2:]
        pick = [p for p in pts if not p.info.get("critical")][len(pts) // 2:len(pts) // 2 + 1] or pts[-1:]
        p = pick[0]
        return self.on_branch(new.cont_rs, p.X, p.lam, p.info["energy"], skip=new) is not None

    # ---- the whole atlas of this n_c ----------------------------------------------------------------
    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Add the wall time (``timing``) and this process's CPU time (``cpu_timing``) of the block to
        the phase ``name``: on a loaded machine the two differ by the share of a core the run got."""
        t, c = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.timing[name] += time.perf_counter() - t
            self.cpu_timing[name] += time.process_time() - c

    def compute(self) -> dict:
        t0 = time.perf_counter()
        known: list[DiscreteStart] = []
        seeds = self.cfg.seeds
        for n, oc in enumerate(seeds):
            rs = self.rs_at(oc)
            t = time.perf_counter()
            with self.phase("discovery"):
                found = discover(self.n_c, self.cfg.angle_deg, oc, self.cfg.discovery, known, rs,
                                 progress=self.progress)
            self.log(f"discovery at O_c = {oc}: {len(found)} states in {time.perf_counter() - t:.1f} s: "
                     + ", ".join(f"{f.label} ε={f.energy:.4g} {'S' if f.stable else 'U'}" for f in found))
            restart: list[DiscreteStart] = []
            for f in found:
                rec = f.summary()
                hit = self.on_branch(rs, f.X, oc, f.energy)
                rec["branch"] = hit.name if hit else None
                if hit is None:
                    with self.phase("continuation"):
                        br = self.continue_state(f, oc)
                    self.branches.append(br)
                    rec["branch"] = br.name
                    with self.phase("switching"):
                        self.switch(br, self.cfg.switch_depth)
                    hit = br
                else:
                    self.log(f"  {f.label} at O_c = {oc} lies on branch {hit.name}: not continued again")
                self.discovered.append(rec)
                if n + 1 < len(seeds) and f.start is not None and not hit.stable_at(seeds[n + 1]):
                    restart.append(f.start)
            known = restart
            if n + 1 < len(seeds):
                self.log(f"  {len(restart)} of {len(found)} states restarted at O_c = {seeds[n + 1]} (the others' "
                         "branches are stable there: a restart would land on them)")
        with self.phase("samples"):
            stable, thumbs, judged = self.sample_states()
        wall = time.perf_counter() - t0
        self.log(f"done in {wall:.1f} s: {len(self.branches)} branches")
        specials = [{k: v for k, v in s.items() if k != "point"} | {"branch": br.name}
                    for br in self.branches for s in br.specials]
        return {"n_c": self.n_c, "branches": [b.record() for b in self.branches], "special_points": specials,
                "stable_states": stable, "judged": judged, "thumbnails": thumbs, "discovered": self.discovered,
                "timing": self.timing, "cpu_timing": self.cpu_timing, "follow": self.follow_log, "wall_s": wall}

    def sample_states(self) -> tuple[dict, dict, list[dict]]:
        """Stable states at each sample value: every crossing of a branch with O_c = v next to a point the
        continuum calls stable, solved there, deduplicated, and judged (``judge_state``: the
        conjugate-point index, the discrete index, and the dynamics where those two disagree); a state
        is listed when the judges call it stable. Returns (stable, thumbnails, judged), ``judged`` one
        row per distinct candidate with every judge's verdict."""
        stable: dict[str, list[dict]] = {}
        thumbs: dict[str, list[dict]] = {}
        judged: list[dict] = []
        cfg = DiscoverySettings()
        for v in self.cfg.samples:
            seen: list[tuple[float, NDArray]] = []
            stable[str(v)], thumbs[str(v)] = [], []
            for br in self.branches:
                lams = br.values()
                for i in range(len(lams) - 1):
                    if (lams[i] - v) * (lams[i + 1] - v) > 0 or lams[i] == lams[i + 1]:
                        continue
                    if not (br.points[i].info.get("stable") or br.points[i + 1].info.get("stable")):
                        continue
                    w = (v - lams[i]) / (lams[i + 1] - lams[i])
                    guess = np.append((1 - w) * br.points[i].X + w * br.points[i + 1].X, v)
                    u, ok = br.cont.solve_fixed(guess)
                    if not ok:
                        continue
                    info = br.cont_rs.analyse(br.cont, u[:-1], v)
                    c = self.centreline(br.cont_rs, u[:-1])
                    if any(same_state(info["energy"], c, e, c2, self.n_c, float(self.n_c), cfg) for e, c2 in seen):
                        continue
                    seen.append((info["energy"], c))
                    label = br.cont_rs.label(u[:-1])
                    t = time.perf_counter()
                    verdict = judge_state(br.cont_rs, u[:-1], br.cont.params(v), int(info["index"]), self.n_c,
                                          dynamics=self.cfg.dynamics)
                    judged.append({"value": v, "branch": br.name, "label": label, "energy": float(info["energy"]),
                                   **verdict})
                    self.log(f"O_c = {v}: {label} ε = {info['energy']:.4g} on {br.name}: continuum index "
                             f"{verdict['continuum_index']}, discrete {verdict['discrete_index']}"
                             f"{'' if verdict['discrete_converged'] else ' (not converged)'}, dynamics "
                             f"{verdict['dynamic_index']} → {'stable' if verdict['stable'] else 'unstable'} "
                             f"({verdict['decided_by']}) [{time.perf_counter() - t:.1f} s]")
                    if not verdict["stable"]:
                        continue
                    stable[str(v)].append({"label": label, "energy": float(info["energy"]), "branch": br.name,
                                           "decided_by": verdict["decided_by"], "judges_agree": verdict["agree"]})
                    s = np.linspace(0.0, self.n_c, 240, endpoint=False)
                    _, x, _, d2 = br.cont_rs.state_arrays(u[:-1], s)
                    thumbs[str(v)].append({"label": label, "energy": float(info["energy"]),
                                           "x": x.tolist(), "d2": d2.tolist()})
            order = np.argsort([e["energy"] for e in stable[str(v)]])
            stable[str(v)] = [stable[str(v)][k] for k in order]
            thumbs[str(v)] = [thumbs[str(v)][k] for k in order]
        return stable, thumbs, judged


def atlas_for(n_c: int, cfg: AtlasConfig, progress: Progress | None = None) -> dict:
    """The JSON-able atlas of one crease count."""
    return NcAtlas(n_c, cfg, progress).compute()


def config_record(cfg: AtlasConfig) -> dict:
    d = asdict(cfg)
    d["param"] = "overcurvature"
    return d


__all__ = ["AtlasBranch", "AtlasConfig", "NcAtlas", "atlas_for", "config_record"]
