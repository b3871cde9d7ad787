"""State discovery at one (n_c, γ, O_c): multi-start dynamics, deduplication, the bridge, stability.

Starts (each a damped dynamic run from the planar circle of the creased annulus, settled to rest):

* **perturbations**: the circle with a seeded smooth random displacement (``seeds`` × ``amplitudes``);
* **tilts**: the circle with every material frame turned by ±α about the tangent, a lampshade of either
  orientation (the dynamic counterpart of the two cones the paper's route starts from), so the creases
  fold either with the lampshade or against it;
* **pulses**: a short actuation κ20a = ±A (radians of added turning per segment) on one segment midway
  between two creases, or on every gap, ramped on, held, ramped off, then released and settled;
* **known states**: discrete states found at a neighbouring O_c (their vertex positions and reference
  directors), restarted at this O_c;
* **the paper's route** (``statics.cache.static_solution``: the cones deformed into the folded and the
  inverted state), at seeds O_c ≤ ``route_max`` only: continuum states directly, no dynamics (the n_c = 4
  inverted state at O_c = 0.5 is reached by no dynamic start tried).

A start whose run fails (``SimulationError``: n_c = 1 at O_c = 3 from the circle perturbed by
seed 1, amplitude 0.02, did at its first step) is skipped with a message. Each settled state is labelled (``dersim.labels.state_label``), deduplicated modulo rigid motion,
reflection and the cyclic relabelling of equal creases (energy plus an orthogonal-Procrustes distance
over the n_c cyclic shifts of s by the facet length l/n_c and over the reversal s → −s), handed to the
bridge (``studies.bridge``), and the converged continuum states are deduplicated once more and
analysed: ε (the paper's normalized energy), the conjugate-point index and stability
(``RodStatics.analyse``), and the continuum label (``RodStatics.label``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dersim.labels import state_label
from dersim.simulation import Simulation, SimulationError
from scenarios.build import scene_from_dict
from scenarios.spec import Scene
from scenarios.vocabulary import periodic_interp
from statics.cache import static_solution
from statics.route import RodStatics
from studies.bridge import BridgeError, continuum_from_discrete, discrete_energy, discrete_state
import studies.starts  # noqa: F401  (registers the continuum static starts with the engine)


@dataclass(frozen=True)
class DiscoverySettings:
    """The starts and the dynamics. Vertices per unit length (a facet has length 1), damped implicit
    Euler with mass-proportional damping ``damping_mass`` (1/time), run for ``duration`` (time units),
    with a local error tolerance ``error_tolerance`` (a length per step: the runs only have to come to
    rest in the right basin; at 10⁻² and at the engine's 10⁻³ the same starts reach the same states, in
    1.04× less time: ``benchmarks/discovery_settling.py``, n_c = 3, O_c = 1.5, six starts — the cost is
    in the evaluations of the first violent time unit, not in the step count); ``route``: the route's
    states tried at seeds O_c ≤ ``route_max``.

    A run stops before ``duration`` once it is at rest (``at_rest``): checked every time unit from
    ``rest_after`` time units past the end of its actuation, at rest when the kinetic energy is below
    ``rest_kinetic``·(1 + |E|) and E moved by less than that over the last time unit (E the elastic
    energy in the engine's units). Two perturbations (seeds 1, 3 at amplitude 0.02), not six: of the
    six that seeds 1, 2, 3 × amplitudes 0.02, 0.1 gave, every state the full run of the last round
    logged (n_c = 1…4 at every seed, n_c = 6 at 0.5) was also reached by seed 1 or 3 at 0.02, a tilt,
    a pulse or the route (docs/atlas.md)."""

    seeds: tuple[int, ...] = (1, 3)
    amplitudes: tuple[float, ...] = (0.02,)
    tilts: tuple[float, ...] = (0.6, -0.6)
    pulse_values: tuple[float, ...] = (6.0, -6.0)
    pulse_length: float = 0.5
    pulse_times: tuple[float, float, float, float] = (0.0, 2.0, 4.0, 6.0)
    pulse_gaps: str = "one+all"
    vertices_per_length: int = 40
    duration: float = 20.0
    dt: float = 0.01
    dt_max: float = 0.05
    damping_mass: float = 2.0
    error_tolerance: float = 1e-2
    rest_kinetic: float = 1e-8
    rest_after: float = 4.0
    energy_tolerance: float = 2e-3
    distance_tolerance: float = 2e-2
    route: tuple[str, ...] = ("folded", "inverted")
    route_max: float = 1.0

    def __post_init__(self) -> None:
        if self.pulse_gaps not in ("one", "all", "one+all"):
            raise ValueError(f"pulse_gaps = {self.pulse_gaps!r}: allowed are 'one', 'all', 'one+all'")
        if self.vertices_per_length < 8:
            raise ValueError(f"vertices_per_length = {self.vertices_per_length}: must be ≥ 8")


QUICK = DiscoverySettings(seeds=(1,), amplitudes=(0.05,), tilts=(0.6, -0.6), pulse_values=(6.0, -6.0),
                          pulse_gaps="one")
"""Fewer starts: one perturbation, both tilts, a pulse of either sign on one gap."""


@dataclass(frozen=True)
class DiscreteStart:
    """A settled discrete state to restart from: DoFs q and the reference directors (E, 3) its twist
    angles are measured from, on a mesh of ``n_vertices`` vertices."""

    q: NDArray[np.float64]
    reference: NDArray[np.float64]
    n_vertices: int


@dataclass
class FoundState:
    """A converged continuum equilibrium: collocation unknowns X at p = (O_c, γ, κ20a) of ``rs``, its
    label, ε, conjugate-point index and stability; the discrete label and ε it came from, the start
    that found it, and the discrete state (to restart from at a neighbouring O_c; None for a state of
    the route, which has no discrete counterpart)."""

    label: str
    energy: float
    stable: bool
    index: int
    X: NDArray[np.float64]
    p: NDArray[np.float64]
    source: str
    discrete_label: str
    discrete_energy: float | None
    bridge: dict
    start: DiscreteStart | None
    centreline: NDArray[np.float64] = field(repr=False, default_factory=lambda: np.zeros((0, 3)))

    def summary(self) -> dict:
        return {"label": self.label, "energy": self.energy, "stable": self.stable, "index": self.index,
                "overcurvature": float(self.p[0]), "source": self.source,
                "discrete_label": self.discrete_label, "discrete_energy": self.discrete_energy,
                "bridge": self.bridge}


def annulus_data(n_c: int, angle_deg: float, overcurvature: float) -> dict:
    """The scene tables (TOML structure) of the closed annulus with n_c equal creases, l = n_c."""
    if n_c < 1:
        raise ValueError(f"n_c = {n_c}: the atlas treats creased annuli, n_c ≥ 1")
    return {"rod": {"closed": True, "length": float(n_c)},
            "rest": {"overcurvature": float(overcurvature), "count": int(n_c), "angle_deg": float(angle_deg)}}


def statics_for(n_c: int, angle_deg: float, overcurvature: float, **kw) -> RodStatics:
    """The continuum problem of the annulus at this O_c (the continuer's base parameters)."""
    return RodStatics(scene_from_dict(annulus_data(n_c, angle_deg, overcurvature)), **kw)


def dynamic_scene(n_c: int, angle_deg: float, overcurvature: float, cfg: DiscoverySettings,
                  seed: int = 0, amplitude: float = 0.0, pulse: tuple[list[tuple[float, float]], float] | None
                  = None) -> Scene:
    """The damped dynamic scene of one start; ``pulse`` = (segments as (begin, end), κ20a)."""
    d = annulus_data(n_c, angle_deg, overcurvature)
    d["rod"]["vertices"] = cfg.vertices_per_length * n_c
    d["initial"] = {"shape": "circle", "perturbation": float(amplitude), "seed": int(seed)}
    d["effects"] = {"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": cfg.damping_mass}
    d["time"] = {"duration": cfg.duration, "dt": cfg.dt, "integrator": "implicit_euler", "dt_max": cfg.dt_max,
                 "error_tolerance": cfg.error_tolerance}
    d["output"] = {"logs": []}
    if pulse is not None:
        segments, value = pulse
        t = list(cfg.pulse_times)
        d["actuation"] = [{"begin": b, "end": e, "times": t, "values": [0.0, value, value, 0.0]}
                          for b, e in segments]
    return scene_from_dict(d)


def pulse_segments(n_c: int, cfg: DiscoverySettings) -> list[tuple[str, list[tuple[float, float]]]]:
    """(name, segments) of the pulses: one segment centred midway between the creases at s = n_c − ½
    and s = ½ (the gap holding s = 0, written past the seam), and/or one in every gap."""
    h = 0.5 * cfg.pulse_length
    out = []
    if cfg.pulse_gaps in ("one", "one+all"):
        out.append(("gap0", [(n_c - h, n_c + h)]))
    if cfg.pulse_gaps in ("all", "one+all") and n_c > 1:
        out.append(("all", [(n_c - h, n_c + h)] + [(k - h, k + h) for k in range(1, n_c)]))
    return out


def _tilt(sim: Simulation, alpha: float) -> None:
    """Turn every reference director by α (radians) about its edge tangent (right-handed)."""
    x = np.asarray(sim.model.positions(sim.q))
    e = np.roll(x, -1, axis=0) - x
    t = e / np.linalg.norm(e, axis=1, keepdims=True)
    u = sim.system.frames.reference.u.numpy().copy()
    sim.reset_state(sim.q, None, math.cos(alpha) * u + math.sin(alpha) * np.cross(t, u))


@dataclass
class Settled:
    """One settled discrete state and where it came from."""

    source: str
    sim: Simulation
    label: str
    energy: float
    centreline: NDArray[np.float64]


def at_rest(sim: Simulation, cfg: DiscoverySettings, energy_before: float) -> tuple[bool, float]:
    """(whether the run is at rest, its elastic energy E now, engine units, at the rest curvature the
    last step was driven to): the kinetic energy and the change of E since the last check both below
    ``rest_kinetic``·(1 + |E|)."""
    energy = float(sim.system.evaluate(sim.q, False).energy)
    scale = cfg.rest_kinetic * (1.0 + abs(energy))
    return sim.kinetic_energy() < scale and abs(energy - energy_before) < scale, energy


def run_to_rest(sim: Simulation, cfg: DiscoverySettings) -> float:
    """Run the settling dynamics until at rest (checked every time unit from ``rest_after`` past the
    last actuation time) or to ``duration``; returns the time reached."""
    end = sim.scene.time.duration
    drive_end = max((a.kappa20a.times[-1] for a in sim.scene.actuation), default=0.0)
    t = min(end, drive_end + cfg.rest_after)
    sim.run(until=t)
    energy = math.inf
    while t < end:
        rest, energy = at_rest(sim, cfg, energy)
        if rest:
            break
        t = min(end, t + 1.0)
        sim.run(until=t)
    return sim.t


def settle(sim: Simulation, source: str, cfg: DiscoverySettings) -> Settled:
    """Run ``sim`` to rest (``run_to_rest``) and record its label, ε and centreline (resampled at the
    scene's vertex count)."""
    run_to_rest(sim, cfg)
    d1, d2 = sim.material_frames()
    st = discrete_state(sim.model, sim.q, d1, d2, np.zeros(len(sim.scene.actuation)))
    return Settled(source, sim, state_label(sim.model, sim.q, d1, d2),
                   discrete_energy(st, sim.scene.section.a, sim.scene.section.b),
                   resample(np.asarray(sim.model.s), st.x, st.length, sim.scene.rod.vertices))


def resample(s: NDArray, x: NDArray, length: float, count: int) -> NDArray:
    """Positions (count, 3) at s = k·l/count (periodic linear interpolation of the samples (s, x))."""
    return periodic_interp(s, x, length, np.arange(count) * (length / count))


def shape_distance(a: NDArray, b: NDArray, n_c: int, length: float) -> float:
    """Smallest RMS distance (relative to l) between two closed centrelines sampled at the same P
    uniform arclengths (P a multiple of n_c), over rigid motions and reflections (orthogonal
    Procrustes), the n_c cyclic shifts of s by l/n_c, and the reversal s → −s."""
    P = a.shape[0]
    if b.shape[0] != P or P % max(n_c, 1):
        raise ValueError(f"centrelines of {a.shape[0]} and {b.shape[0]} samples: need equal counts, a "
                         f"multiple of n_c = {n_c}")
    A = a - a.mean(axis=0)
    B0 = b - b.mean(axis=0)
    best = math.inf
    for Bv in (B0, np.roll(B0[::-1], 1, axis=0)):
        for k in range(max(n_c, 1)):
            B = np.roll(Bv, k * (P // max(n_c, 1)), axis=0)
            U, _, Vt = np.linalg.svd(B.T @ A)
            d = np.sqrt(np.mean(np.sum((B @ (U @ Vt) - A) ** 2, axis=1)))
            best = min(best, float(d))
    return best / length


def same_state(e1: float, c1: NDArray, e2: float, c2: NDArray, n_c: int, length: float,
               cfg: DiscoverySettings) -> bool:
    """Equal energies (relative ``energy_tolerance``, absolute 1e-6) and shapes (``distance_tolerance``)."""
    if abs(e1 - e2) > cfg.energy_tolerance * max(abs(e1), abs(e2)) + 1e-6:
        return False
    return shape_distance(c1, c2, n_c, length) < cfg.distance_tolerance


def dynamic_starts(n_c: int, angle_deg: float, overcurvature: float, cfg: DiscoverySettings,
                   known: Sequence[DiscreteStart] = ()) -> list[tuple[str, Callable[[], Simulation]]]:
    """(name, factory) of every start; a factory builds the simulation ready to run."""
    starts: list[tuple[str, Callable[[], Simulation]]] = []

    def plain(seed: int, amp: float) -> Callable[[], Simulation]:
        return lambda: Simulation(dynamic_scene(n_c, angle_deg, overcurvature, cfg, seed, amp))

    for seed in cfg.seeds:
        for amp in cfg.amplitudes:
            starts.append((f"perturbation seed {seed} amplitude {amp}", plain(seed, amp)))

    def tilted(alpha: float) -> Callable[[], Simulation]:
        def make() -> Simulation:
            sim = Simulation(dynamic_scene(n_c, angle_deg, overcurvature, cfg, cfg.seeds[0], 1e-3))
            _tilt(sim, alpha)
            return sim
        return make

    for alpha in cfg.tilts:
        starts.append((f"tilt {alpha:+g} rad", tilted(alpha)))

    def pulsed(segments: list[tuple[float, float]], value: float) -> Callable[[], Simulation]:
        return lambda: Simulation(dynamic_scene(n_c, angle_deg, overcurvature, cfg, cfg.seeds[0], 1e-3,
                                                (segments, value)))

    for name, segs in pulse_segments(n_c, cfg):
        for value in cfg.pulse_values:
            starts.append((f"pulse {name} kappa20a {value:+g}", pulsed(segs, value)))

    def restart(k: DiscreteStart) -> Callable[[], Simulation]:
        def make() -> Simulation:
            sim = Simulation(dynamic_scene(n_c, angle_deg, overcurvature, cfg))
            if sim.model.n_vertices != k.n_vertices:
                raise ValueError(f"known state on {k.n_vertices} vertices, this mesh has "
                                 f"{sim.model.n_vertices}")
            sim.reset_state(k.q, None, k.reference)
            return sim
        return make

    for i, k in enumerate(known):
        starts.append((f"known state {i}", restart(k)))
    return starts


def discover(n_c: int, angle_deg: float, overcurvature: float, cfg: DiscoverySettings = DiscoverySettings(),
             known: Sequence[DiscreteStart] = (), rs: RodStatics | None = None,
             progress: Callable[[str], None] | None = None) -> list[FoundState]:
    """The distinct converged continuum states found from every start (see the module docstring),
    lowest ε first. ``rs`` is the continuum problem at this O_c (built if not given)."""
    rs = rs or statics_for(n_c, angle_deg, overcurvature)
    length = float(n_c)
    P = cfg.vertices_per_length * n_c
    settled: list[Settled] = []
    for name, make in dynamic_starts(n_c, angle_deg, overcurvature, cfg, known):
        try:
            st = settle(make(), name, cfg)
        except SimulationError as err:  # one start that the integrator cannot take is not the atlas's end
            if progress:
                progress(f"  n_c = {n_c}, O_c = {overcurvature}: {name}: the run failed ({err}); start skipped")
            continue
        dup = any(same_state(st.energy, st.centreline, o.energy, o.centreline, n_c, length, cfg)
                  for o in settled)
        if progress:
            progress(f"  n_c = {n_c}, O_c = {overcurvature}: {name} → {st.label}, ε = {st.energy:.5g}"
                     f"{' (seen)' if dup else ''}")
        if not dup:
            settled.append(st)
    found: list[FoundState] = []
    s_uniform = np.arange(P) * (length / P)
    for st in settled:
        sim = st.sim
        d1, d2 = sim.material_frames()
        try:
            res = continuum_from_discrete(rs, discrete_state(sim.model, sim.q, d1, d2,
                                                             np.zeros(len(sim.scene.actuation))))
        except BridgeError as err:
            if progress:
                progress(f"  {st.source}: bridge refused: {err}")
            continue
        if not res.converged:
            if progress:
                progress(f"  {st.source}: Newton did not converge from the {st.label} state")
            continue
        cont = rs.continuer("overcurvature", res.p)
        info = rs.analyse(cont, res.X, float(res.p[0]))
        centre = rs.state_arrays(res.X, s_uniform)[1]
        if any(same_state(info["energy"], centre, f.energy, f.centreline, n_c, length, cfg) for f in found):
            continue
        found.append(FoundState(label=rs.label(res.X), energy=float(info["energy"]), stable=bool(info["stable"]),
                                index=int(info["index"]), X=res.X, p=res.p, source=st.source,
                                discrete_label=st.label, discrete_energy=st.energy, bridge=res.report(),
                                start=DiscreteStart(np.array(sim.q), sim.system.frames.reference.u.numpy().copy(),
                                                    sim.model.n_vertices),
                                centreline=centre))
        if progress:
            f = found[-1]
            progress(f"  → continuum {f.label}: ε = {f.energy:.5g}, {'stable' if f.stable else 'unstable'} "
                     f"(index {f.index}), bridge Newton {res.iterations} iterations")
    if overcurvature <= cfg.route_max:
        for name in cfg.route:
            f = route_state(n_c, angle_deg, overcurvature, name, rs, s_uniform, progress)
            if f is not None and not any(same_state(f.energy, f.centreline, o.energy, o.centreline, n_c, length,
                                                    cfg) for o in found):
                found.append(f)
                if progress:
                    progress(f"  route {name} → new continuum {f.label}: ε = {f.energy:.5g}, "
                             f"{'stable' if f.stable else 'unstable'} (index {f.index})")
    return sorted(found, key=lambda f: f.energy)


def route_state(n_c: int, angle_deg: float, overcurvature: float, name: str, rs: RodStatics, s_uniform: NDArray,
                progress: Callable[[str], None] | None = None) -> FoundState | None:
    """The route's state ``name`` ("folded", "inverted") at this O_c, analysed in ``rs``; None where the
    route does not reach it."""
    try:
        rs_route, X, p = static_solution(scene_from_dict(annulus_data(n_c, angle_deg, overcurvature)), name)
    except ValueError as err:
        if progress:
            progress(f"  route {name}: {err}")
        return None
    if rs_route.mesh.t.shape != rs.mesh.t.shape or not np.allclose(rs_route.mesh.t, rs.mesh.t):
        return None
    info = rs.analyse(rs.continuer("overcurvature", p), X, float(p[0]))
    return FoundState(label=rs.label(X), energy=float(info["energy"]), stable=bool(info["stable"]),
                      index=int(info["index"]), X=X, p=p, source=f"route {name}", discrete_label="",
                      discrete_energy=None, bridge={}, start=None,
                      centreline=rs.state_arrays(X, s_uniform)[1])


__all__ = ["DiscoverySettings", "DiscreteStart", "FoundState", "QUICK", "Settled", "annulus_data", "at_rest",
           "discover", "dynamic_scene", "dynamic_starts", "pulse_segments", "resample", "run_to_rest", "same_state",
           "settle", "shape_distance", "statics_for"]
