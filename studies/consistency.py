"""``dersim check``: static-vs-dynamic consistency of every switch an actuated scene makes.

A scene's κ20a schedule (every actuated segment shares it) is cut into **legs**: each excursion of
κ20a away from 0 is one switch, in the direction of its extreme value (the one-crease cycle has a +
and a − leg; the three-crease loop a deployment and a looping leg). Every leg is checked the same way,
and the state the previous leg landed in, released, is where the next one starts:

1. **Start.** The discrete state (the scene's initial state settled with κ20a = 0, or the previous
   leg's released landing) is converged to a continuum equilibrium by the bridge (``studies.bridge``),
   named by the shared vocabulary from both engines.
2. **Statics.** That equilibrium is continued in κ20a in the leg's direction to its first two special
   points; the first loss of stability (a fold, or a symmetry-breaking branch point) is what a slow
   ramp must find. Both kinds are reported.
3. **Dynamics.** κ20a is ramped from the same discrete state at each rate (after a fast approach that
   ends ``MEASURED_RAMP_TIME`` before the static loss, at most at ``approach_fraction`` of it, so the
   ringing the measured ramp's start excites has died out before the instability), once exactly as it is
   (*symmetric*: only round-off breaks its symmetry) and once with the first actuated segment shifted
   by ``imperfection`` × l along s (*imperfect*: a structural imperfection that breaks every symmetry of
   the actuation pattern, mirrors about the creases and rotations between equal segments). The onset (the elastic-energy maximum before the
   kinetic peak, located between steps by dense output) is fitted by κ_onset = κ_0 + c r^p with p free
   (normal forms: 2/3 at a fold, 1/2 at a noise-seeded branch point) over the fastest rates that
   follow one law (slower ones that leave earlier went through another instability and are reported
   as excluded); κ_0 is matched with the nearest static special point (relative difference, tolerance
   ``Tolerances.onset`` — tight enough to tell a branch point from a fold 0.8 % later). With
   ``step_check`` every fitted symmetric rate is rerun under generalized-α at fixed steps with the
   window around its onset refined (``_step_study``) and the law refitted to the onsets as h → 0.
4. **Landing.** The state each ramp settles in at κ_max is itself bridged to a continuum equilibrium
   (it must converge, be stable by the conjugate-point test, lie within ``Tolerances.shape`` of the
   discrete state); then released (κ20a → 0, with the structural imperfection), settled and bridged
   again: the released state must carry
   another name than the start (the switch happened), both engines must name every state alike, and
   it is the next leg's start.

Writes ``consistency.json`` (every figure above, per leg and run), with a step study ``step_study.png``
(``studies.step_study_plot``), and ``consistency.png`` (per leg:
the dynamic ε(κ20a) traces of the symmetric and imperfect runs over the static branches of the start
and of the landing state, stable black, unstable grey, special points marked).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dersim.equilibrium import relax_state
from dersim.initial import edge_tangents, orthonormalize
from dersim.labels import state_label
from dersim.model import build_model
from dersim.ramps import Approach, RampResult, Refinement, fit_delay_law, run_ramp
from dersim.simulation import Simulation, SimulationError
from logs.jsonio import write_json
from scenarios.spec import Scene, ScheduleSpec
from statics.cli import special_points
from statics.continuation import Settings
from statics.route import RodStatics
from studies.bridge import BridgeResult, continuum_from_discrete, discrete_state
from studies.consistency_judge import match_discretisation, match_dynamics, relative, step_convergence
from studies.consistency_plot import draw
from studies.step_study_plot import draw_step_study
from studies.discrete_continuation import DiscreteBranch, locate_discrete_specials
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)


LAW_WINDOW = 0.1
"""Onsets that overshoot the static loss of stability by more than this fraction of it are outside the
near-threshold regime of the delay law: the four-crease folds, at |κ20a| ≈ 1–3, overshoot by 20–26 % at
rate 1, where the local exponent is still drifting and a free-p fit misses the fold by 1 %."""
MEASURED_RAMP_TIME = 5.0
"""Time units the measured ramp runs before it reaches the static loss of stability: with the library's
mass damping (α = 2, amplitudes decay as e^(−t)) the ringing its start excites falls below 1 %. Ramps
that started at 0.8 or 0.9 of the four-crease fold at rate 0.25 left 1 % apart."""
MAX_EXTRA_RATES = 4
"""How many halvings below the requested slowest rate may replace ramps that were too fast."""
SCHEME_ORDER = {"implicit_euler": 1.0, "implicit_midpoint": 2.0, "generalized_alpha": 2.0}
"""The nominal order in h of each integrator, the order of the step study's Richardson extrapolations."""
STEP_MARGIN = 0.02
"""The step study's ramps end this fraction of the static loss past the onset at the scene's step, then
hold: up to the onset they are the full ramp, and the onset moves by ~10⁻³ between steps."""
STEP_HOLD = 6.0
"""Time units the step study's ramps hold after their end: the snap's kinetic peak comes within the
first, and the detector closes the event only once K < 10⁻⁵ ε has held for one time unit. Under
generalized-α (ρ∞ = 0.8) the folded state still rings at K/ε ≈ 2×10⁻⁵ three units after the end (the
one-crease switch at r = 0.5), so a hold of 3 ended every run with the event open and no onset."""
STEP_INTEGRATOR = "generalized_alpha"
"""The step study's integrator (second order; ``SCHEME_ORDER``)."""
WINDOW_BEFORE = 0.25
"""Time units before the onset at the scene's step where the step study's refined window begins: the
escape from the branch (onset to kinetic peak) takes ~0.012 on the one-crease switch, which steps of
0.01 do not resolve (h·σ ≈ 2.5 for its growth rate σ), while the slow passage before it, on the time
scale r^(−1/3) ≥ 1, is resolved."""
WINDOW_AFTER = 0.05
"""Time units past the onset where the refined window ends (past the kinetic peak)."""
WINDOW_DIVISORS = (4, 8, 16)
"""The refined window's steps h/4, h/8, h/16 (h the scene's dt), the Richardson ladder of the onset."""
@dataclass(frozen=True)
class Tolerances:
    """Agreement required: the extrapolated onset against the matched discrete special point, and that
    point against its continuum counterpart (relative, both), the landing's discrete-to-continuum
    distance (RMS, relative to l) and energy (relative to the larger of the landing's and the leg's start
    energy), and an onset's step error (relative: the two Richardson onsets of h, h/2, h/4)."""

    onset: float = 0.002
    shape: float = 0.01
    energy: float = 0.05
    step: float = 1e-4


@dataclass
class Leg:
    """One switch: the sign of its κ20a excursion and the extreme scheduled value."""

    index: int
    extreme: float


@dataclass
class StaticBranch:
    """A static branch in κ20a: (κ20a, ε, stable) per point and its special points."""

    label: str
    kappa: NDArray[np.float64]
    energy: NDArray[np.float64]
    stable: NDArray[np.bool_]
    specials: list[dict] = field(default_factory=list)
    wall_seconds: float = 0.0
    stop_reason: str = ""
    states: list[NDArray[np.float64]] = field(default_factory=list)  # the collocation X of every point


def schedule_legs(scene: Scene) -> list[Leg]:
    """The excursions of the shared κ20a schedule away from 0, each with its extreme value."""
    if not scene.actuation:
        raise ValueError(f"scene {scene.name!r} has no [[actuation]] segment: nothing to switch")
    schedules = {seg.kappa20a for seg in scene.actuation}
    if len(schedules) > 1:
        raise ValueError(f"scene {scene.name!r}: dersim check needs one κ20a schedule shared by every "
                         "actuated segment (the statics continues one κ20a)")
    sched = scene.actuation[0].kappa20a
    legs, current = [], 0.0
    for v in sched.values:
        if v == 0.0:
            if current:
                legs.append(Leg(len(legs), current))
            current = 0.0
        elif current == 0.0 or math.copysign(1.0, v) == math.copysign(1.0, current):
            current = v if abs(v) > abs(current) else current
        else:
            legs.append(Leg(len(legs), current))
            current = v
    if current:
        legs.append(Leg(len(legs), current))
    if not legs:
        raise ValueError(f"scene {scene.name!r}: its actuation schedule never leaves κ20a = 0")
    return legs


def _quiet(scene: Scene, kappa: ScheduleSpec, duration: float, own_initial: bool = True) -> Scene:
    """The scene with every segment on schedule ``kappa``, no logs, and (unless ``own_initial``) a
    plain circle as the initial state, for simulations whose state is replaced at once."""
    actuation = tuple(dataclasses.replace(seg, kappa20a=kappa) for seg in scene.actuation)
    if not own_initial:
        scene = dataclasses.replace(scene, initial=dataclasses.replace(scene.initial, shape="circle",
                                                                       perturbation=0.0))
    return dataclasses.replace(scene, actuation=actuation,
                               time=dataclasses.replace(scene.time, duration=duration),
                               output=dataclasses.replace(scene.output, logs=()))


def settle(scene: Scene, duration: float, start: tuple[NDArray, NDArray] | None = None,
           release_from: float = 0.0, release_rate: float = 1.0) -> Simulation:
    """Simulate the scene with κ20a going from ``release_from`` to 0 at ``release_rate`` (or held at 0),
    from its initial state or ``start`` = (q, d1), for ``duration`` more time units."""
    t_rel = abs(release_from) / release_rate
    sched = ScheduleSpec(times=(0.0, max(t_rel, 1e-9)), values=(release_from, 0.0))
    sim = Simulation(_quiet(scene, sched, t_rel + duration, own_initial=start is None))
    if start is not None:
        sim.reset_state(start[0], None, start[1])
    sim.run()
    return sim


def bridge_sim(scene: Scene, sim: Simulation) -> tuple[RodStatics, BridgeResult, dict]:
    """The simulation's current state as a continuum equilibrium, with both engines' names and the
    continuum analysis (ε, stability, index)."""
    d1, d2 = sim.material_frames()
    kappa = sim.control.kappa20a(sim.t)
    rs = RodStatics(scene)
    res = continuum_from_discrete(rs, discrete_state(sim.model, sim.q, d1, d2, kappa))
    info = rs.analyse(rs.continuer("kappa20a", res.p), res.X, res.p[2]) if res.converged else {}
    report = {"label_dynamics": state_label(sim.model, sim.q, d1, d2),
              "label_statics": rs.label(res.X) if res.converged else None,
              "stable": info.get("stable"), "index": info.get("index"), "kappa20a": float(res.p[2]),
              **res.report()}
    return rs, res, report


def static_branch(rs: RodStatics, res: BridgeResult, to: float, stop_after: int | None) -> StaticBranch:
    """Continue the bridged state in κ20a towards ``to`` (to its first ``stop_after`` special points)."""
    t0 = time.perf_counter()
    rs.settings = Settings(ds=0.05, ds_max=0.5, dlam_max=0.2)
    p = res.p.copy()
    cont = rs.continuer("kappa20a", p)
    start = cont.start_point(res.X, p[2], math.copysign(1.0, to - p[2]))
    bounds = tuple(sorted((p[2] - 1e-9 * math.copysign(1.0, to - p[2]), to)))
    label = rs.label(res.X)
    if stop_after is not None:
        br = cont.run(start, label, "kappa20a", lam_bounds=bounds, stop_after=stop_after)
    else:
        br = cont.run(start, label, "kappa20a", lam_bounds=bounds, to=to)
    pts = br.points
    return StaticBranch(label=label, kappa=np.array([pt.lam for pt in pts]),
                        energy=np.array([pt.info.get("energy", np.nan) for pt in pts]),
                        stable=np.array([bool(pt.info.get("stable", False)) for pt in pts]),
                        specials=special_points([br]), wall_seconds=time.perf_counter() - t0,
                        stop_reason=br.stop_reason, states=[pt.X for pt in pts])


def imperfect_scene(scene: Scene, amplitude: float) -> Scene:
    """The scene with its first actuated segment shifted along s by ``amplitude`` × l and the others
    where they were: a structural imperfection that breaks every symmetry of the actuation pattern —
    the mirror symmetries about the creases and, where several equal segments sit at equal spacings,
    the rotations that map one onto the next — so the ramp seeds every symmetry-breaking mode at every
    instant. (Shifting every segment alike keeps the rotations: on the three-crease loop's D3-symmetric
    meshes its double branch point, whose critical modes break the rotations, stayed a double crossing
    of λ_min; a perturbation of the initial state would not do either: the start is stable, so it
    decays long before the ramp reaches the instability.) With one segment it is the whole shift."""
    shift = amplitude * scene.rod.length
    first, *rest = scene.actuation
    actuation = (dataclasses.replace(first, begin=first.begin + shift, end=first.end + shift), *rest)
    return dataclasses.replace(scene, actuation=actuation)


MAX_HANDOVERS = 3
"""How many times the check follows the dynamics past a static loss of stability they do not leave at."""
PROBE_REACH = 1.0 + LAW_WINDOW
"""The probe ramp goes to this multiple of a static loss of stability and holds there. No onset beyond
the delay law's window is judged, and a probe that went further could snap at a later instability of a
branch the rod went on along quietly: the three-crease loop's leg 0 passes its double branch point
(−2.31845) onto a stable bifurcating branch that folds at −2.66897, 15 % past it, which a probe to
1.25 × the point overshot."""


def _holder(scene: Scene, kappa: float, q: NDArray, d1: NDArray) -> Simulation:
    """A simulation holding the state (q, d1) at κ20a = ``kappa`` (for the bridge; never run)."""
    sim = Simulation(_quiet(scene, ScheduleSpec(times=(0.0,), values=(kappa,)), 1.0, own_initial=False))
    sim.reset_state(q, None, d1)
    return sim


def probe_past(scene: Scene, rate: float, k_loss: float, approach_fraction: float,
              start: tuple[NDArray, NDArray], say) -> Simulation | None:
    """Ramp at ``rate`` to ``PROBE_REACH`` × the static loss of stability and hold: None when the rod
    leaves its branch on the way (the usual case), else the rod at rest there, on the branch it went on
    along."""
    kappa_max = PROBE_REACH * k_loss
    probe = run_ramp(scene, rate, kappa_max, 8.0, settle=1.0,
                     approach=Approach(kappa=approach_fraction * k_loss), start=start)
    energy = probe.trace[:, 1] if probe.trace.size else np.zeros(1)
    kinetic = probe.trace[:, 2] if probe.trace.size else np.zeros(1)
    # a departure is a detected event, or a snap still under way when the probe ends; a rod at rest
    # at κ_max without an event passed quietly (an exchange of stability) or by a jump too small for
    # the detector to call a snap — either way it is on another branch now, which the statics follow
    snapped = probe.onset_kappa20a is not None and probe.from_label != probe.to_label
    if snapped or kinetic[-1] > 1e-3 * energy.max():
        return None
    drop = float(energy.max() - energy[-1])
    jump = ("" if probe.onset_kappa20a is None else
            f", a jump to another {probe.to_label} state at κ20a = {probe.onset_kappa20a:.5g}")
    say(f"probe ramp at rate {rate:g}: no snap up to κ20a = {kappa_max:.5g} (ε fell by {drop:.3g} from its "
        f"maximum on the way{jump})")
    return _holder(scene, kappa_max, probe.q, probe.d1)


def check_scene(scene: Scene, out_dir: Path, rates: tuple[float, ...] | None = None,
                imperfection: float = 1e-3, approach_fraction: float = 0.9, settle_time: float = 10.0,
                hold: float = 8.0, tolerances: Tolerances = Tolerances(), step_check: bool = False,
                variants: tuple[str, ...] = ("symmetric", "imperfect"), mesh_study: tuple[int, ...] | None = None,
                progress=None, judge=None, step_integrator: str = STEP_INTEGRATOR) -> dict:
    """Check every leg of ``scene``; write consistency.json and consistency.png; return the report.
    ``variants`` are the ramps run at every rate ("symmetric" is always among them); ``judge`` (rs, X, p,
    continuum index → dict with "stable", e.g. ``studies.dynamic_stability.check_judge``) judges the
    landing and the released state, recorded as their "judges" and required stable; ``step_check``
    reruns the symmetric fitted rates under ``step_integrator`` at fixed steps h, h/2, h/4 and judges the
    step error (off by default: it costs as much again as the rest of the check; implicit Euler's onsets
    are not in their asymptotic range at h ≤ 0.01 and do not meet its 1e-4, generalized-α's do,
    docs/consistency.md); ``mesh_study`` (vertex counts refined by one
    ratio, e.g. (200, 400, 800)) judges the discretisation by Richardson over those meshes as well as at
    the scene's own; by default (None) a leg whose discrete point misses the continuum's by more than the
    tolerance at the scene's mesh is judged over ``automatic_mesh_study`` (N, 2N, 4N); () never.
    ``rates`` (None: the scene's ``check.rates``) are the ramp rates of the delay law."""
    rates = tuple(scene.check.rates if rates is None else rates)
    if mesh_study and len(mesh_study) < 3:
        raise ValueError(f"mesh_study = {mesh_study}: three or more vertex counts refined by one ratio")
    if "symmetric" not in variants or not set(variants) <= {"symmetric", "imperfect"}:
        raise ValueError(f"variants = {variants}: 'symmetric', optionally with 'imperfect'")
    if step_integrator not in SCHEME_ORDER:
        raise ValueError(f"step_integrator = {step_integrator!r}: one of {', '.join(SCHEME_ORDER)}")
    say = progress or (lambda msg: None)
    legs = schedule_legs(scene)
    t0 = time.perf_counter()
    say(f"settling the initial state ({settle_time:g} time units, κ20a = 0)")
    sim = settle(scene, settle_time)
    reports, figures = [], []
    for leg in legs:
        try:
            rep, fig = _check_leg(scene, leg, sim, rates, imperfection, approach_fraction, settle_time, hold,
                                  tolerances, step_check, variants, mesh_study, say, judge, step_integrator)
        except ValueError as exc:  # this leg cannot be checked: said in the report, the rest is kept
            say(f"leg {leg.index}: {exc}")
            reports.append({"leg": leg.index, "scheduled_extreme": leg.extreme, "error": str(exc),
                            "passed": False})
            break
        reports.append(rep)
        figures.append(fig)
        sim = fig["released_sim"]
        if sim is None and leg.index + 1 < len(legs):
            say(f"leg {leg.index}: no released landing state to start the next leg from")
            break
    report = {"scene": scene.name, "legs": reports, "tolerances": dataclasses.asdict(tolerances),
              "wall_seconds": time.perf_counter() - t0,
              "passed": bool(reports) and len(reports) == len(legs) and all(r["passed"] for r in reports)}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    draw(out_dir / "consistency.png", scene, figures, report)
    draw_step_study(out_dir / "step_study.png", report)
    write_json(out_dir / "consistency.json", report)
    return report


def _state(sim: Simulation) -> tuple[NDArray, NDArray]:
    return sim.q.copy(), sim.system.frames.reference.u.numpy().copy()


@dataclass
class StaticPath:
    """Where the statics say a leg's switch must happen: the branches followed from the start (one
    more after each loss of stability the dynamics pass without leaving), the last one's first loss
    of stability ``loss`` (a ``special_points`` entry) at κ20a = ``kappa_loss``, the RodStatics
    and bridged equilibrium of that last branch's start, and the discrete state (q, d1) it was bridged
    from at κ20a = ``start_kappa`` (the leg's start, or where the dynamics were after the last loss
    they passed)."""

    branches: list[StaticBranch]
    loss: dict
    kappa_loss: float
    statics: RodStatics
    bridged: BridgeResult
    start_kappa: float
    start_state: tuple[NDArray, NDArray]

    @property
    def first(self) -> StaticBranch:
        return self.branches[-1]


def static_path(scene: Scene, leg: Leg, sim: Simulation, rs: RodStatics, res: BridgeResult, start: dict,
                probe_rate: float, approach_fraction: float, say, probe_scene: Scene | None = None) -> StaticPath:
    """Continue the bridged start (rs, res) in the leg's direction to its first loss of stability; where
    a probe ramp at ``probe_rate`` passes it without leaving, continue the statics from where the
    dynamics are (at most ``MAX_HANDOVERS`` times). ``scene`` carries the ramps' step cap; the probe
    ramps run ``probe_scene`` (default ``scene``; the check gives its imperfect scene). ValueError
    when the branch shows no loss of stability or loses it beyond the leg's extreme."""
    sign = math.copysign(1.0, leg.extreme)
    start_state = branch_state = _state(sim)
    branch_kappa = 0.0
    path: list[StaticBranch] = []
    for _ in range(MAX_HANDOVERS + 1):
        first = static_branch(rs, res, sign * 50.0, stop_after=2)
        path.append(first)
        loss = next((sp for sp in first.specials if sp["stable_before"] and not sp["stable_after"]), None)
        if loss is None:
            seen = ", ".join(f"{sp['type']} at {sp['value']:.5g} (index {sp['index_before']} → "
                             f"{sp['index_after']})" for sp in first.specials) or "no special point"
            raise ValueError(f"the static {first.label} branch (start: index {start['index']}) shows no "
                             f"loss of stability from κ20a = {first.kappa[0]:.5g} to {first.kappa[-1]:.5g} "
                             f"({seen}; continuation: {first.stop_reason}), so there is no static point "
                             "to compare a snap with")
        k_loss = float(loss["value"])
        if abs(k_loss) > abs(leg.extreme):
            raise ValueError(f"the {first.label} branch first loses stability at κ20a = {k_loss:.5g}, beyond "
                             f"the schedule's extreme {leg.extreme:g}: this leg switches nothing")
        handed = probe_past(probe_scene or scene, probe_rate, k_loss, approach_fraction, start_state, say)
        if handed is None:
            break
        # the rod went on quietly past this loss of stability (an exchange of stability with a branch
        # that crosses here): the statics continue from where the dynamics are
        rs, res, _ = bridge_sim(scene, handed)
        branch_kappa, branch_state = PROBE_REACH * k_loss, _state(handed)
        say(f"leg {leg.index}: the dynamics pass the static {loss['type']} at κ20a = {k_loss:.5g} without "
            f"leaving; continuing the statics from their state ({rs.label(res.X)}, ε = "
            f"{res.energy_continuum:.6g}) at κ20a = {res.p[2]:.5g}")
    return StaticPath(path, loss, k_loss, rs, res, branch_kappa, branch_state)


def ramp_scene_of(scene: Scene) -> Scene:
    """The scene with steps no longer than its dt: an adaptive step that grows on the quasi-static
    stretches of a slow ramp turns implicit Euler into a static solve and takes the delay out of the
    onset."""
    return dataclasses.replace(scene, time=dataclasses.replace(scene.time, dt_max=scene.time.dt))


def _check_leg(scene, leg, sim, rates, imperfection, approach_fraction, settle_time, hold, tol,
               step_check, variants, mesh_study, say, judge=None,
               step_integrator: str = STEP_INTEGRATOR) -> tuple[dict, dict]:
    sign = math.copysign(1.0, leg.extreme)
    say(f"leg {leg.index} ({'+' if sign > 0 else '−'}κ20a): bridging the start state")
    rs, res, start = bridge_sim(scene, sim)
    if not res.converged:
        raise ValueError(f"leg {leg.index}: the start state did not converge to a continuum equilibrium")
    say(f"leg {leg.index}: start {start['label_statics']} (ε = {res.energy_continuum:.6g}); statics to the "
        "first loss of stability")
    scene = ramp_scene_of(scene)
    # the probe runs the imperfect scene, as a real strip would (and as the release does): on a mesh with
    # the scene's rotations a symmetric probe keeps its symmetry through a branch point that breaks it,
    # and the statics would be handed over to the unstable symmetric branch
    sp_path = static_path(scene, leg, sim, rs, res, start, rates[0], approach_fraction, say,
                          probe_scene=imperfect_scene(scene, imperfection))
    path, loss, k_loss, first = sp_path.branches, sp_path.loss, sp_path.kappa_loss, sp_path.first
    kappa_max = 1.25 * k_loss
    # the delay law is a near-threshold law: an onset more than LAW_WINDOW past the static loss belongs to
    # a ramp too fast for it, and a slower rate takes its place in the ladder
    window = (1.0 + LAW_WINDOW) * abs(k_loss)
    # the slow ramp ends past the loss of stability; the scene's own extreme (where its designer drives
    # the switch) is then reached fast, and the landing state is taken there
    finish = leg.extreme if abs(leg.extreme) > abs(kappa_max) else None

    # the losses of stability the dynamics pass quietly lie behind the approach: the jump there to a
    # neighbouring branch is not this leg's snap (at 201 vertices the detector took the three-crease
    # loop's jump at κ20a = −1.326 for the onset of the imperfect rate-0.5 ramp, which measured across it)
    passed = abs(sp_path.start_kappa / k_loss)

    def approach(rate: float) -> Approach:
        """The fast approach ends where the measured ramp still has MEASURED_RAMP_TIME to go before the
        static loss (at most at ``approach_fraction`` of it, at least where the statics were last handed
        over): the start of the measured ramp rings the modes, and the ringing must die out before the
        rod reaches the instability, or the onset depends on where the ramp started."""
        fraction = max(min(approach_fraction, max(1.0 - rate * MEASURED_RAMP_TIME / abs(k_loss), 1e-3)), passed)
        return Approach(kappa=fraction * k_loss, finish=finish)

    kappa_end = kappa_max if finish is None else finish
    runs: dict[str, list[RampResult]] = {v: [] for v in variants}
    start_state = _state(sim)
    scenes = {"symmetric": scene, "imperfect": imperfect_scene(scene, imperfection)}
    failed: list[dict] = []
    ladders: dict[str, list[float]] = {}
    for variant in variants:
        ladder = ladders[variant] = list(rates)
        i = 0
        while i < len(ladder):
            rate = ladder[i]
            i += 1
            say(f"leg {leg.index}: {variant} ramp at rate {rate:g}")
            try:
                run = run_ramp(scenes[variant], rate, kappa_max, hold, settle=1.0, approach=approach(rate),
                               start=start_state)
            except SimulationError as exc:  # one ramp that cannot go on does not end the check
                say(f"leg {leg.index}: {variant} ramp at rate {rate:g} failed: {exc}")
                failed.append({"variant": variant, "rate": rate, "error": str(exc)})
                continue
            runs[variant].append(run)
            too_fast = run.onset_kappa20a is not None and abs(run.onset_kappa20a) > window
            if too_fast and len(ladder) < len(rates) + MAX_EXTRA_RATES:
                ladder.append(ladder[-1] / 2.0)
    if not runs["symmetric"]:
        raise ValueError(f"leg {leg.index}: every symmetric ramp failed ({failed[0]['error']})")
    slowest = runs["symmetric"][-1]
    land_sim = _holder(scene, kappa_end, slowest.q, slowest.d1)
    say(f"leg {leg.index}: bridging the landing state at κ20a = {kappa_end:.5g}")
    rs_l, res_l, landing = bridge_sim(scene, land_sim)
    land_branch = static_branch(rs_l, res_l, 0.0, stop_after=None) if res_l.converged else None
    say(f"leg {leg.index}: releasing the landing state (κ20a → 0) and bridging it")
    # released with the structural imperfection, as a real strip would be: on a symmetric branch that
    # turns unstable on the way down, a perfectly symmetric release could not leave it
    release_scene = scenes["imperfect"] if "imperfect" in variants else scene
    released_sim = settle(release_scene, settle_time, _state(land_sim), release_from=kappa_end)
    rs_r, res_r, released = bridge_sim(scene, released_sim)
    for name, rs_j, res_j, rep_j in (("landing", rs_l, res_l, landing), ("released", rs_r, res_r, released)):
        if judge is not None and res_j.converged:
            say(f"leg {leg.index}: judging the {name} state (continuum, discrete, dynamics)")
            rep_j["judges"] = judge(rs_j, res_j.X, res_j.p, rep_j["index"])
    # an onset past the window is outside the near-threshold law (past κ_max, in the fast finish, it is
    # another instability's)
    in_window = {v: [r for r in rr if r.onset_kappa20a is not None and abs(r.onset_kappa20a) <= window]
                 for v, rr in runs.items()}
    fits = {v: _fit(rs_runs, first.specials) for v, rs_runs in in_window.items()}
    # the law over at least five rates: where only four follow it (a slower ramp left through another
    # instability first), rates between the fitted ones fill in
    for variant in variants:
        extra = fill_rates(fits[variant].get("rates_fitted", []))
        for rate in extra:
            say(f"leg {leg.index}: {variant} ramp at rate {rate:.4g} (a fifth rate for the delay law)")
            ladders[variant].append(rate)
            try:
                runs[variant].append(run_ramp(scenes[variant], rate, kappa_max, hold, settle=1.0,
                                              approach=approach(rate), start=start_state))
            except SimulationError as exc:
                failed.append({"variant": variant, "rate": rate, "error": str(exc)})
        if extra:
            in_window[variant] = [r for r in runs[variant]
                                  if r.onset_kappa20a is not None and abs(r.onset_kappa20a) <= window]
            fits[variant] = _fit(in_window[variant], first.specials)
    handovers = [{"label": br.label, "kappa20a_from": float(br.kappa[0]), "specials": br.specials}
                 for br in path[:-1]]
    # the onsets as h → 0: the rates the symmetric law was fitted over, again at h/2 and h/4
    judged_fits = {v: dict(fit) for v, fit in fits.items()}
    steps = None
    if step_check and "rates_fitted" in fits["symmetric"]:
        steps = _step_study(scene, in_window["symmetric"], fits["symmetric"]["rates_fitted"], k_loss, approach,
                            start_state, tol.step, say, leg.index, failed, step_integrator)
        converged_runs, step_errors = steps.pop("converged_runs"), steps.pop("step_errors")
        if converged_runs:
            judged_fits["symmetric"] = {**_fit(converged_runs, first.specials, step_errors),
                                        "onsets_from": f"step-converged ({step_integrator}, Richardson in h)"}
    judged_fits["symmetric"].setdefault("onsets_from", "the scene's step")
    # (a) each variant's dynamics against the discrete equilibrium of its own scene at the check's mesh
    discrete = {v: _discrete_specials(scenes[v], sp_path, k_loss, say, f"leg {leg.index} {v}") for v in variants}
    dynamics = {v: match_dynamics(judged_fits[v], discrete[v], tol.onset) for v in variants}
    # (b) the discrete point the symmetric dynamics tend to against the continuum's
    matched = dynamics["symmetric"].get("matched")
    if matched is None and isinstance(discrete["symmetric"], list) and discrete["symmetric"]:
        matched = {k: discrete["symmetric"][0][k] for k in ("kind", "kappa20a")}
    study = (None if not mesh_study or matched is None else
             _mesh_study(scene, sp_path, mesh_study, matched["kind"], k_loss, say, leg.index))
    matched_here = None if matched is None else {**matched, "vertices": scene.rod.vertices}
    discretisation = match_discretisation(matched_here, first.specials, tol.onset, study)
    # the check's one mesh misses the continuum point the dynamics met by more than the tolerance: its
    # discretisation is judged by the same point over the mesh refined twice by 2 (unless a study was
    # asked for or refused; without a delay law there is no such point, and the leg fails in (a))
    if (mesh_study is None and dynamics["symmetric"].get("matched") is not None
            and discretisation.get("passed_at_mesh") is False):
        meshes = automatic_mesh_study(scene.rod.vertices)
        say(f"leg {leg.index}: the discrete {matched['kind']} misses the continuum's by "
            f"{100 * discretisation['relative_difference_at_mesh']:.3g} % at {scene.rod.vertices} vertices; "
            f"mesh study over {meshes}")
        study = {**_mesh_study(scene, sp_path, meshes, matched["kind"], k_loss, say, leg.index), "automatic": True}
        discretisation = match_discretisation(matched_here, first.specials, tol.onset, study)
    checks = {
        "dynamics_symmetric": dynamics["symmetric"]["passed"],
        **({"dynamics_imperfect": dynamics["imperfect"]["passed"]} if "imperfect" in variants else {}),
        "discretisation": discretisation["passed"],
        **({"step_converged": bool(steps and steps["passed"])} if step_check else {}),
        "landing_converged": bool(res_l.converged),
        "landing_stable": bool(landing.get("stable")),
        "landing_shape": bool(res_l.converged and landing["distance_rms"] <= tol.shape),
        # relative to the leg's energy scale: a landing near ε = 0 makes a plain ratio meaningless
        "landing_energy": bool(res_l.converged and abs(res_l.energy_continuum - res_l.energy_discrete)
                               <= tol.energy * max(res_l.energy_continuum, res.energy_continuum)),
        "ramps_completed": all(len(runs[v]) == len(ladders[v]) for v in variants),
        "names_agree": all(r["label_dynamics"] == r["label_statics"] for r in (start, landing, released)),
        "switched": bool(res_r.converged and released["label_statics"] != start["label_statics"]),
    }
    if judge is not None:
        checks["judged_stable"] = all(r.get("judges", {}).get("stable", False) for r in (landing, released))
    judgement = {
        "rule": JUDGEMENT_RULE, "dynamics": dynamics, "discretisation": discretisation,
        # the former single judgement, kept as figures: κ0 against the nearest continuum special point
        "continuum": {v: {k: judged_fits[v].get(k) for k in ("kappa0", "matched", "relative_difference")}
                      for v in variants},
    }
    report = {"leg": leg.index, "direction": sign, "scheduled_extreme": leg.extreme, "start": start,
              "static_first_instability": {"type": loss["type"], "kappa20a": k_loss,
                                           "energy": loss["energy"], "located": loss.get("located")},
              "static_special_points": first.specials, "passed_quietly": handovers,
              "kappa_max": kappa_max, "kappa_end": kappa_end, "law_window_kappa20a": math.copysign(window, k_loss),
              "approach_kappa20a": [[r, approach(r).kappa] for r in ladders["symmetric"]],
              "runs": {v: [_run_entry(r) for r in rr] for v, rr in runs.items()}, "failed_runs": failed,
              "delay_law": fits, "delay_law_judged": judged_fits, "discrete_special_points": discrete,
              "step_convergence": steps, "judgement": judgement, "landing": landing, "released": released,
              "static_wall_seconds": sum(br.wall_seconds for br in path)
              + (land_branch.wall_seconds if land_branch else 0.0),
              "checks": checks, "passed": all(checks.values())}
    figure = {"leg": leg, "first": first, "path": path, "landing_branch": land_branch, "runs": runs, "report": report,
              "released_sim": released_sim if res_r.converged else None}
    return report, figure


JUDGEMENT_RULE = (
    "A leg's onset passes when (a) each variant's delay-law kappa0 lies within the onset tolerance of the "
    "nearest special point of the discrete equilibrium of its own scene at the check's mesh (a ramp "
    "integrates the discrete rod and can only tend to where it loses stability: a lambda_min crossing "
    "or a fold; the imperfect scene's branch point is unfolded into a fold) and (b) the discrete point "
    "the symmetric dynamics matched lies within the same tolerance of the continuum special point of "
    "its kind (crossing: branch point, fold: fold), at the check's mesh or extrapolated over a mesh "
    "study (Richardson, observed order of three meshes); the symmetric kappa0 is fitted to onsets "
    "converged in the step (Richardson of h, h/2, h/4 at the scheme's order) whose step error must be "
    "within the step tolerance. The continuum comparison of kappa0 is reported, not judged.")


def _run_entry(r: RampResult) -> dict:
    return {"rate": r.rate, "onset_kappa20a": r.onset_kappa20a, "from": r.from_label, "to": r.to_label,
            "settled_energy": r.settled_elastic, "steps": r.steps, "rejected": r.rejected,
            "wall_seconds": r.wall_seconds}


def _loss_entry(dl) -> dict:
    return {"vertices": dl.vertices, "kind": dl.kind, "kappa20a": dl.kappa20a, "bracket": list(dl.bracket),
            "energy": dl.energy, "symmetry_order": dl.symmetry_order, "wall_seconds": dl.wall_seconds}


def _discrete_specials(scene: Scene, sp_path: StaticPath, k_loss: float, say, what: str) -> list[dict] | dict:
    """The special points of the discrete equilibrium of ``scene`` at its mesh, continued from the
    discrete state the leg's last static branch was bridged from (``sp_path``): its first loss of
    stability and, past a crossing, the fold (``locate_discrete_specials``); {"error"} when there is
    none up to 1.6 × the continuum's loss."""
    say(f"{what}: the discrete rod's special points at {scene.rod.vertices} vertices")
    try:
        found = locate_discrete_specials(DiscreteBranch(scene, *sp_path.start_state), sp_path.start_kappa,
                                         1.6 * k_loss)
    except ValueError as exc:
        return {"error": str(exc)}
    return [_loss_entry(dl) for dl in found]


def sampled_state(rs: RodStatics, X: NDArray, scene: Scene, kappa: float = 0.0) -> tuple[NDArray, NDArray]:
    """The continuum state X of ``rs`` (at κ20a = ``kappa``) as a discrete equilibrium of ``scene``'s
    mesh: (q, d1) with the positions of the collocation polynomials at the vertices and d1 at the edge
    midpoints (made normal to the edges), relaxed by Newton at that κ20a (``relax_state``; the sampled
    state is not yet one: the discrete crease is not the continuum's kink, and its forces there are
    ~10³), twist angles 0 from the relaxed material directors."""
    held = tuple(dataclasses.replace(seg, kappa20a=ScheduleSpec(times=(0.0,), values=(kappa,)))
                 for seg in scene.actuation)
    model = build_model(dataclasses.replace(scene, actuation=held))
    s_mid = model.s[model.edge_vertices[:, 0]] + 0.5 * model.rest_length
    _, x, d1, _ = rs.state_arrays(X, np.concatenate([model.s, s_mid]))
    q = np.zeros(model.n_dof)
    model.positions(q)[:] = x[:model.n_vertices]
    return relax_state(model, q, orthonormalize(d1[model.n_vertices:], edge_tangents(model, x[:model.n_vertices])))


MESH_STUDY_START = 0.8
"""The mesh study's discrete continuations start from the leg's last static branch at this fraction of
its loss of stability (or at the branch's start, if that is nearer the loss): the discrete loss lies
within a few percent of the continuum's (4.4 % before it, the most seen), and continuing every mesh
from κ20a = 0 cost most of the study (leg 1 of the three-crease loop: 12 min at 201 vertices)."""


def _mesh_study(scene: Scene, sp_path: StaticPath, meshes: tuple[int, ...], kind: str, k_loss: float, say,
                index: int) -> dict:
    """The discrete special point of ``kind`` over ``meshes``: at each, the leg's last static branch
    sampled on the mesh (``sampled_state``) at its point nearest ``MESH_STUDY_START`` × the loss (not
    before the branch's start) and continued discretely from there; where that sampled state is already
    unstable on a mesh, from the branch's start. Returns {vertices, kappa20a} of the meshes where that
    kind of point was found (all of them, or the study carries a note: it stops at the first mesh
    without one, where no extrapolation can be made), every mesh's points, the κ20a started from and
    the wall time."""
    t0 = time.perf_counter()
    rs, branch = sp_path.statics, sp_path.first
    starts = [(sp_path.bridged.X, float(sp_path.bridged.p[2]))]
    if branch.states:
        reach = np.abs(branch.kappa) <= MESH_STUDY_START * abs(k_loss)
        i = int(np.flatnonzero(reach)[-1]) if reach.any() else 0
        if abs(branch.kappa[i]) > abs(starts[0][1]):
            starts.insert(0, (branch.states[i], float(branch.kappa[i])))
    points, found = [], []
    for n in meshes:
        say(f"leg {index}: mesh study, {n} vertices")
        scene_n = dataclasses.replace(scene, rod=dataclasses.replace(scene.rod, vertices=n))
        for X, kappa0 in starts:
            try:
                dls = locate_discrete_specials(DiscreteBranch(scene_n, *sampled_state(rs, X, scene_n, kappa0)),
                                               kappa0, 1.6 * k_loss)
                error = None
                break
            except ValueError as exc:
                error = str(exc)
        if error is not None:
            points.append({"vertices": n, "error": error})
            break
        points.append({"vertices": n, "from_kappa20a": kappa0, "points": [_loss_entry(dl) for dl in dls]})
        same = [dl for dl in dls if dl.kind == kind]
        if not same:  # no extrapolation can be made: the finer meshes would cost without judging
            break
        found.append((n, same[0].kappa20a))
    out = {"kind": kind, "meshes": list(meshes), "points": points, "wall_seconds": time.perf_counter() - t0}
    if len(found) == len(meshes):
        out.update(vertices=[n for n, _ in found], kappa20a=[k for _, k in found])
    else:
        out["note"] = f"a {kind} was found at {len(found)} of {len(meshes)} meshes"
    return out


MESH_STUDY_RATIO = 2
"""The refinement ratio of the automatic mesh study (the check's mesh, then twice refined by it)."""


def automatic_mesh_study(vertices: int) -> tuple[int, int, int]:
    """The meshes a leg's discretisation is judged over when its one mesh misses the continuum by more
    than the tolerance: the check's, refined twice by ``MESH_STUDY_RATIO`` (a multiple of the mesh keeps
    every cyclic symmetry it has: ``studies.discrete_symmetry.mesh_rotations``)."""
    return vertices, MESH_STUDY_RATIO * vertices, MESH_STUDY_RATIO ** 2 * vertices


def step_scene(scene: Scene, integrator: str, h: float) -> Scene:
    """The scene at fixed steps ``h`` under ``integrator``: no error control (a step that Newton fails is
    still halved), so that h is the step everywhere the onset depends on. With the error control on, the
    steps near the onset are cut to its tolerance whatever h is, and the onsets cannot converge in h."""
    return dataclasses.replace(scene, time=dataclasses.replace(scene.time, integrator=integrator, dt=h, dt_max=h,
                                                               adaptive=False))


def _step_study(scene: Scene, runs: list[RampResult], rates: list[float], k_loss: float, approach, start,
                tolerance: float, say, index: int, failed: list[dict], integrator: str) -> dict:
    """Each of ``rates`` (its run at the scene's step h among ``runs``, onset at t_on) rerun under
    ``integrator`` at fixed steps h, refined to h/4, h/8, h/16 (``WINDOW_DIVISORS``) on the window
    [t_on − ``WINDOW_BEFORE``, t_on + ``WINDOW_AFTER``] around the onset; the ramp ends ``STEP_MARGIN`` ×
    |k_loss| past the onset and holds ``STEP_HOLD`` (up to the onset it is the full ramp). Per rate
    ``step_convergence`` of the three onsets at the integrator's nominal order, and the onset with the
    finest window at h/2 outside it (``base_change``: what the steps outside the window still move;
    it must be within the tolerance too). Returns the per-rate entries (each run's steps, rejections and
    wall time), whether every one passed, the wall time, ``converged_runs`` (copies of the runs with the
    step-converged onsets, for the fit; empty unless every rate converged) and ``step_errors`` (rate →
    the absolute error of its converged onset: the Richardson disagreement plus the base change)."""
    t0 = time.perf_counter()
    order = SCHEME_ORDER[integrator]
    h = scene.time.dt
    entries, converged, errors = [], [], {}
    for rate in rates:
        base = next(r for r in runs if r.rate == rate)
        end = base.onset_kappa20a + math.copysign(STEP_MARGIN * abs(k_loss), k_loss)
        ramp_approach = dataclasses.replace(approach(rate), finish=None)
        onsets: list[float | None] = []
        ladder: list[dict] = []
        for h_base, div in [(h, d) for d in WINDOW_DIVISORS] + [(h / 2.0, WINDOW_DIVISORS[-1])]:
            window = Refinement(base.onset_t - WINDOW_BEFORE, base.onset_t + WINDOW_AFTER, h / div)
            say(f"leg {index}: rate {rate:g}, {integrator} at {h_base:g}, around the onset at h/{div}")
            try:
                run = run_ramp(step_scene(scene, integrator, h_base), rate, end, STEP_HOLD, settle=1.0,
                               approach=ramp_approach, start=start, refine=window)
            except SimulationError as exc:
                failed.append({"variant": f"{integrator} {h_base:g}, window h/{div}", "rate": rate, "error": str(exc)})
                onsets.append(None)
                continue
            onsets.append(run.onset_kappa20a)
            ladder.append({"h": h_base, "h_window": window.h, "onset_kappa20a": run.onset_kappa20a,
                           "steps": run.steps, "rejected": run.rejected, "wall_seconds": run.wall_seconds})
        entry = {"rate": rate, "h": h, "integrator": integrator, "window": [-WINDOW_BEFORE, WINDOW_AFTER],
                 "window_divisors": list(WINDOW_DIVISORS), "runs": ladder, "onset_scene_step": base.onset_kappa20a,
                 **step_convergence(onsets[:3], order, tolerance)}
        finest, half_base = onsets[2], onsets[3]
        if finest is not None and half_base is not None and "converged" in entry:
            entry["base_change"] = relative(half_base, finest)
            entry["passed"] = bool(entry["passed"] and entry["base_change"] <= tolerance)
        else:
            entry["passed"] = False
        entries.append(entry)
        if "base_change" in entry:  # converged, whether within the tolerance or not (judged apart)
            converged.append(dataclasses.replace(base, onset_kappa20a=entry["converged"]))
            errors[rate] = (entry["relative_error"] + entry["base_change"]) * abs(entry["converged"])
    passed = bool(entries) and all(e["passed"] for e in entries)
    complete = len(converged) == len(rates)
    return {"rates": entries, "passed": passed, "tolerance": tolerance, "integrator": integrator,
            "wall_seconds": time.perf_counter() - t0,
            "converged_runs": converged if complete else [], "step_errors": errors if complete else {}}


def fill_rates(fitted: list[float], needed: int = 5) -> list[float]:
    """Rates that bring a delay law fitted over ``fitted`` (four or more, fastest first) to ``needed``:
    the geometric means of consecutive fitted rates, the slowest pair first (where the law's asymptotic
    regime is); none when there is no fit or it has enough."""
    if len(fitted) < 4:
        return []
    slow_first = sorted(fitted)
    means = [math.sqrt(a * b) for a, b in zip(slow_first, slow_first[1:])]
    return means[:max(0, needed - len(fitted))]


def _earlier_loss(specials: list[dict], kappa0: float, lag_sign: float) -> bool:
    """Whether a loss of stability other than the special point nearest ``kappa0`` comes before it along
    the ramp (``lag_sign``: the sign of the onsets' lag); True when no special points are known."""
    if not specials:
        return True
    nearest = min(specials, key=lambda sp: abs(sp["value"] - kappa0))
    return any(sp is not nearest and sp.get("stable_before", True) and (sp["value"] - kappa0) * lag_sign < 0.0
               for sp in specials)


def _fit(runs: list[RampResult], specials: list[dict], step_errors: dict[float, float] | None = None) -> dict:
    """The delay law over the fastest rates that follow one law: the four fastest first, then each
    slower rate unless it left through another instability. That is a slower onset that falls short of
    the law's prediction (comes earlier along the ramp, the side of −c) by more than max(3 × the fit's
    residual, 10⁻⁴ |κ|) *and* could have: it shows no lag behind the law's κ0, or a loss of stability
    other than the special point nearest κ0 (``stable_before``) comes before κ0 along the ramp — a
    symmetry-breaking mode seeded by round-off or the imperfection, which needs time to grow (the
    one-crease switch's branch point before its fold). Such an onset and the rates after it are reported
    as ``excluded``, with the special point they lie nearest. Any other slower onset is kept and the law
    refitted with it: off the prediction only because the faster rates were not yet in the law's
    asymptotic range (inertia raises the local exponent towards 4/5 at fast rates,
    ``studies.delay_normal_form``: the three-crease loop's leg 0 gives p = 0.82 over the rates 1 … 1/16
    and 0.65 over 1/4 … 1/64, and the four-crease switch's slow onsets fall short of its fast rates' law
    with only its fold to leave by), which the slower rates correct. Without ``specials`` every onset
    that falls short is excluded.

    Reported beside the law (``DelayLaw``: standard errors from the covariance scaled by the residuals,
    the residuals, 95 % Student-t half-widths): how many rates it was fitted over (the issue asks for at
    least five), p's distance from the normal forms' 2/3 (fold) and 1/2 (noise-seeded branch point) in
    its standard errors, and κ_0's from the matched special point. ``step_errors`` (rate → absolute
    error of its onset, from the step study) add χ² of the residuals against them and the law fitted
    with them as weights, its errors propagated from them alone."""
    snapped = sorted((r for r in runs if r.onset_kappa20a is not None), key=lambda r: -r.rate)
    out: dict = {"rates": [r.rate for r in snapped], "onsets": [r.onset_kappa20a for r in snapped]}
    if len(snapped) < 4:
        out["error"] = f"{len(snapped)} ramps left their branch before κ_max; the fit needs 4"
        return out
    rates, onsets = np.array(out["rates"]), np.array(out["onsets"])
    used = 4
    law = fit_delay_law(rates[:used], onsets[:used])
    while used < rates.size:
        predicted = law.kappa0 + law.c * rates[used] ** law.p
        tolerance = max(3.0 * law.residual_rms, 1e-4 * abs(predicted))
        short = -(onsets[used] - predicted) * np.sign(law.c)
        lag = (onsets[used] - law.kappa0) * np.sign(law.c)
        if short > tolerance and (lag <= tolerance or _earlier_loss(specials, law.kappa0, np.sign(law.c))):
            break
        used += 1
        law = fit_delay_law(rates[:used], onsets[:used])
    out.update(dataclasses.asdict(law))
    out["rates_fitted"] = rates[:used].tolist()
    out["n_rates_fitted"] = used
    out["at_least_five_rates"] = used >= 5
    out["normal_form_p"] = {"fold": 2.0 / 3.0, "branch": 0.5}
    out["p_deviation_sigma"] = {kind: (law.p - p_nf) / law.p_error if law.p_error > 0.0 else None
                                for kind, p_nf in out["normal_form_p"].items()}
    if step_errors and all(float(r) in step_errors for r in rates[:used]):
        sigma = np.array([step_errors[float(r)] for r in rates[:used]])
        weighted = fit_delay_law(rates[:used], onsets[:used], sigma=sigma)
        out["step_errors"] = sigma.tolist()
        out["chi2_step_errors"] = float(np.sum((np.array(law.residuals) / np.maximum(sigma, 1e-300)) ** 2))
        out["weighted_by_step_errors"] = {k: getattr(weighted, k) for k in (
            "kappa0", "c", "p", "kappa0_error_from_sigma", "p_error_from_sigma", "chi2", "dof")}
    if specials:
        best = min(specials, key=lambda sp: abs(sp["value"] - law.kappa0))
        out["matched"] = {"type": best["type"], "kappa20a": best["value"]}
        out["relative_difference"] = abs(law.kappa0 - best["value"]) / abs(best["value"])
        out["kappa0_minus_matched_sigma"] = ((law.kappa0 - best["value"]) / law.kappa0_error
                                             if law.kappa0_error > 0.0 else None)
        out["all_special_points"] = [{"type": sp["type"], "kappa20a": sp["value"],
                                      "relative_difference": abs(law.kappa0 - sp["value"]) / abs(sp["value"])}
                                     for sp in specials]
        out["excluded"] = [{"rate": float(r), "onset": float(k),
                            "nearest": min(specials, key=lambda sp: abs(sp["value"] - k))["type"]}
                           for r, k in zip(rates[used:], onsets[used:])]
    return out


__all__ = ["Tolerances", "check_scene", "schedule_legs", "settle", "bridge_sim", "static_branch"]
