"""Hard cases that must stay numerically stable (issue 6, item 2; results in docs/hard_cases.md).

Every case runs the real adaptive loop (``Simulation.run``) under a time limit and must finish without
NaN, with the mechanical energy (stretch + bend + twist + kinetic) bounded by its input work at every
accepted step, and with some steps rejected and recovered from. The input work is the power of the
driven rest curvature integrated over the run: before each accepted step from t to t + h, the energy
change E(q_n; κ̄(t + h)) − E(q_n; κ̄(t)) of the rest-curvature change at the fixed step-start state
(zero when nothing is driven, so a damped undriven run must never gain energy). A case where no step
can succeed must stop with a clear SimulationError and a readable log, in bounded time.

"Energy ≤ input work" alone is met by any over-damping bug, so the implicit-Euler cases also close the
energy balance of the scheme exactly. A step from (q₀, v₀) to (q₁, v₁ = (q₁ − q₀)/h) solves
M(v₁ − v₀)/h + ∇E(q₁) + αMv₁ = 0 with α the scene's ``effects.damping_mass``; its dot product with
q₁ − q₀ gives ΔK + ΔE = −h α v₁ᵀMv₁ − ½|v₁ − v₀|²_M − R, R = ∇E(q₁)·(q₁ − q₀) − (E(q₁) − E(q₀)) (all
at the rest curvature of the step's end). The ledger books the damped work (the first term) and the
scheme's numerical dissipation (the other two) from the scene's α and the states alone, and the sum
E_end + damped + numerical − E_start − input work must vanish to 1e-7 of the energy turned over: each
step's error is Newton's residual times q₁ − q₀, and Newton stops at 1e-8 of the step's force scale
(10× margin; observed 2e-13 to 1.3e-8). A damping coefficient off by any fraction, or energy lost
elsewhere, breaks it by that fraction of the damped work (0.2–5 % of the energy turned over here).

A settled state must be an equilibrium with the expected stability: Newton on ε (inertia-free, the
six rigid modes pinned) from it reaches max|∂ε/∂q_i| ≤ 1e-14 · max|K_ii| · l (a residual force that
the stiffest DoF balances by a displacement of 10⁻¹⁴ l; the floating-point floor is ~2e-17) without
moving any vertex more than 10⁻³ l, and the Hessian on the free DoFs there is positive definite
(stable) or has a negative eigenvalue (the unstable circle).

Resolutions are chosen so each case is a real test (the crease resolved, the instability resolved,
the snap violent) yet takes seconds. ``DERSIM_HARD_REPORT=FILE`` writes each case's numbers to FILE
(JSON) for the table in docs/hard_cases.md.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest

import scipy.sparse as sp

from dersim.equilibrium import rigid_pins
from dersim.labels import covering_number, out_of_plane_extent, state_label
from dersim.simulation import Simulation, SimulationError
from scenarios.annulus import actuated_segments, annulus_data, creased_annulus
from scenarios.build import scene_from_dict
from scenarios.spec import ScheduleSpec
from studies.discrete_stability import discrete_stability

pytestmark = pytest.mark.hard

DAMPED = {"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 2.0}
EULER = {"duration": 3.0, "dt": 0.01, "integrator": "implicit_euler"}
NO_LOGS = {"logs": []}
PAPER_SHARPEST_C = 8.42e-4
BALANCE = 1e-7  # closure of the implicit-Euler energy balance, relative to the energy turned over
STATIONARY = 1e-14  # max |∂ε/∂q_i| at the relaxed equilibrium, relative to max |K_ii|·l
SETTLED_MOVE = 1e-3  # the settled state lies within this distance (× l) of the relaxed equilibrium
TIME_LIMIT_S = 120  # per case; every case takes seconds, so this only catches hangs
REPORT: dict[str, dict] = {}


@dataclass
class Outcome:
    """What a hard run did: counts, wall time, the energy ledger and the final state."""

    t_final: float
    steps: int
    rejected: int
    newton_iterations: int
    wall_seconds: float
    energy_start: float
    work: float
    energy_end: float
    elastic_end: float
    kinetic_end: float
    worst_excess: float
    error: str | None
    damped: float = math.nan
    numerical: float = math.nan
    balance_residual: float = math.nan

    @property
    def bound(self) -> float:
        return self.energy_start + self.work


def mechanical_energy(sim: Simulation) -> float:
    e = sim.energies()
    return sum(e.get(k, 0.0) for k in ("stretch", "bend", "twist", "gravity")) + e["kinetic"]


def potential_at(sim: Simulation, q: np.ndarray, t: float) -> float:
    sim.system.set_rest_kappa(sim.control.rest_kappa(t))
    return sum(sim.system.energy_terms(q).values())


class EnergyLedger:
    """Wraps ``sim.advance`` to integrate the input work and track the worst excess over the bound;
    for implicit Euler also the damped work and the scheme's numerical dissipation (module docstring)."""

    def __init__(self, sim: Simulation) -> None:
        self.sim, self._advance = sim, sim.advance
        self.start = mechanical_energy(sim)
        self.work, self.worst = 0.0, -math.inf
        self.balanced = (sim.scene.time.integrator == "implicit_euler" and sim.model.fixed_dofs.size == 0
                         and sim.scene.effects.damping_stiffness == 0.0)
        damping = "damping" in sim.scene.effects.enabled
        self.alpha = sim.scene.effects.damping_mass if damping else 0.0
        self.damped = self.numerical = 0.0
        sim.advance = self.advance

    def advance(self, h: float) -> float:
        sim = self.sim
        q, v, t = sim.q.copy(), sim.v.copy(), sim.t
        e_end_rest = potential_at(sim, q, t + h)
        dw = e_end_rest - potential_at(sim, q, t) if sim.scene.actuation else 0.0
        err = self._advance(h)  # raises on a rejected step: no work is booked
        self.work += dw
        self.worst = max(self.worst, mechanical_energy(sim) - self.start - self.work)
        if self.balanced:
            M = sim.model.mass_diagonal
            sim.system.set_rest_kappa(sim.control.rest_kappa(t + h))
            ev = sim.system.evaluate(sim.q, False)
            dq, dv = sim.q - q, sim.v - v
            self.damped += h * self.alpha * float(sim.v @ (M * sim.v))
            self.numerical += 0.5 * float(dv @ (M * dv)) + float(ev.gradient @ dq) - (ev.energy - e_end_rest)
        return err


@contextlib.contextmanager
def time_limit(seconds: int):
    """Fail the test (instead of hanging the suite) when the body runs longer than ``seconds``."""
    def expire(signum, frame):
        raise TimeoutError(f"hard case still running after {seconds} s")
    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def run_case(name: str, sim: Simulation, expect_error: bool = False) -> Outcome:
    ledger = EnergyLedger(sim)
    error = None
    start = time.perf_counter()
    with time_limit(TIME_LIMIT_S):
        try:
            sim.run()
        except SimulationError as exc:
            if not expect_error:
                raise
            error = str(exc)
    wall = time.perf_counter() - start
    e = sim.energies()
    end = mechanical_energy(sim)
    balance = {}
    if ledger.balanced:
        balance = dict(damped=ledger.damped, numerical=ledger.numerical,
                       balance_residual=end + ledger.damped + ledger.numerical - ledger.start - ledger.work)
    out = Outcome(t_final=sim.t, steps=sim.stats.steps, rejected=sim.stats.rejected,
                  newton_iterations=sim.stats.newton_iterations, wall_seconds=wall,
                  energy_start=ledger.start, work=ledger.work, energy_end=end,
                  elastic_end=e["elastic"], kinetic_end=e["kinetic"], worst_excess=ledger.worst, error=error,
                  **balance)
    REPORT[name] = {**asdict(out), "bound": out.bound, "vertices": sim.model.n_vertices}
    return out


def assert_stable(sim: Simulation, out: Outcome) -> None:
    """Finished, finite, energy within its input work at every step, rejected steps recovered from."""
    assert out.error is None
    assert sim.t == pytest.approx(sim.scene.time.duration, rel=1e-12)
    assert np.all(np.isfinite(sim.q)) and np.all(np.isfinite(sim.v))
    slack = 1e-9 * (abs(out.energy_start) + abs(out.work)) + 1e-12
    assert out.energy_end <= out.bound + slack
    assert out.worst_excess <= slack
    assert out.rejected > 0 and out.steps > 0


def settled(sim: Simulation, out: Outcome, fraction: float = 1e-6) -> bool:
    """At rest: kinetic energy a negligible fraction of the energy released."""
    return out.kinetic_end < fraction * max(out.energy_start, out.bound)


def assert_balance_closes(name: str, out: Outcome) -> None:
    """The implicit-Euler energy balance (module docstring) closes to ``BALANCE`` of the energy turned
    over, and the damping did real work (a run with the damping switched off would book none)."""
    turned_over = out.energy_start + abs(out.work) + out.damped + abs(out.numerical)
    REPORT[name]["balance_relative"] = out.balance_residual / turned_over
    assert abs(out.balance_residual) <= BALANCE * turned_over, (out.balance_residual, turned_over)
    assert out.damped > 0.0


def relaxed_equilibrium(sim: Simulation, iterations: int = 20) -> tuple[np.ndarray, float, np.ndarray]:
    """Plain Newton on ∇ε = 0 (no inertia, no line search, so a saddle stays a saddle; rest curvature
    of the final time; the six rigid modes pinned; frames committed every iterate) from the final
    state, each step a least-squares solve that drops the modes softer than 1e-12 of the stiffest
    (the uncreased ring's shape sliding along its own arclength is neutral). Returns the relaxed q, its
    max|∂ε/∂q_i| on the free DoFs relative to max|K_ii|·l, and the three lowest eigenvalues of the
    free-DoF Hessian there."""
    system, n = sim.system, sim.model.n_dof
    system.set_rest_kappa(sim.control.rest_kappa(sim.t))
    free = np.setdiff1d(np.arange(n), rigid_pins(sim.model))
    q = sim.q.copy()
    for _ in range(iterations + 1):
        ev = system.evaluate(q, True)
        K = sp.csr_matrix((ev.hessian_data, system.indices, system.indptr), shape=(n, n)).toarray()
        K = K[np.ix_(free, free)]
        g = ev.gradient[free]
        gradient = float(np.abs(g).max()) / (float(np.abs(np.diag(K)).max()) * sim.scene.rod.length)
        if gradient <= 0.1 * STATIONARY:
            break
        q[free] -= np.linalg.lstsq(K, g, rcond=1e-12)[0]
        system.commit(q)
    return q, gradient, np.linalg.eigvalsh(0.5 * (K + K.T))[:3]


def assert_equilibrium(name: str, sim: Simulation, stable: bool = True, neutral: int = 0) -> np.ndarray:
    """The final state relaxes, without moving, to a stationary point of the expected stability
    (``neutral`` modes of a continuous symmetry skipped: their eigenvalue must be ~0); returns the
    relaxed q."""
    relaxed, gradient, lowest = relaxed_equilibrium(sim)
    moved = float(np.abs(sim.model.positions(relaxed) - sim.model.positions(sim.q)).max())
    REPORT[name].update(relaxed_gradient=gradient, relaxed_move=moved, lowest_eigenvalues=lowest.tolist())
    assert gradient <= STATIONARY
    assert moved <= SETTLED_MOVE * sim.scene.rod.length
    assert (lowest[neutral] > 0.0) == stable, lowest
    if neutral:
        assert abs(lowest[0]) < 1e-5 * lowest[1], lowest
    return relaxed


def assert_is_the_static_state(name: str, sim: Simulation, relaxed: np.ndarray) -> None:
    """The relaxed final state of a one-crease run is the discrete equilibrium that the statics' state
    of the same name relaxes to on this mesh and section (studies.discrete_stability: the continuum
    state placed on the vertices, Newton on ∇ε = 0): ε equal to 1e-8 (observed ~1e-15)."""
    d1, d2 = sim.material_frames()
    label = state_label(sim.model, sim.q, d1, d2)
    assert label in ("folded", "inverted")
    static = discrete_stability(sim.scene, label, vertices=sim.model.n_vertices)
    assert static.converged and static.stable
    sim.system.set_rest_kappa(sim.control.rest_kappa(sim.t))
    terms = sim.system.energy_terms(relaxed)
    relaxed_eps = terms["bend"] + terms["twist"]
    REPORT[name].update(label=label, relaxed_energy=relaxed_eps, static_energy=static.energy)
    assert relaxed_eps == pytest.approx(static.energy, rel=1e-8)


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    path = os.environ.get("DERSIM_HARD_REPORT")
    if path and REPORT:
        old = json.loads(Path(path).read_text()) if Path(path).exists() else {}
        Path(path).write_text(json.dumps({**old, **REPORT}, indent=1, sort_keys=True))


def one_crease(**kw) -> Simulation:
    """The library's bistable annulus (n_c = 1, O_c = 0.7, γ = 90°) from a perturbed circle, damped."""
    tables = {"initial": {"perturbation": 0.01, "seed": 1}, "effects": DAMPED, "time": EULER,
              "output": NO_LOGS}
    extra = kw.pop("tables", {})
    for key, value in extra.items():
        if key != "section":
            tables[key] = {**tables.get(key, {}), **value}
    data = annulus_data(1, 0.7, 90.0, **kw, **tables)
    if "a" in extra.get("section", {}):  # a and b given directly replace w/t, ν, λ
        data["section"] = {}
    data["section"].update(extra.get("section", {}))
    return Simulation(scene_from_dict(data, name="hard_one_crease"))


# -- sharp creases, loops, many creases --------------------------------------------------------------

def test_sharpest_crease_of_the_paper():
    """C = 8.42×10⁻⁴ on a mesh graded to that spacing at the crease (the crease is resolved, its
    cells 12× smaller than the rest): the crease forms from the circle in a violent grid-scale burst,
    then damping settles the rod."""
    sim = one_crease(C=PAPER_SHARPEST_C, vertices=100,
                     tables={"rod": {"mesh": "graded", "grading_min_spacing": PAPER_SHARPEST_C}})
    assert sim.model.rest_length.min() < 1.2 * PAPER_SHARPEST_C
    out = run_case("sharpest crease C = 8.42e-4", sim)
    assert_stable(sim, out)
    assert_balance_closes("sharpest crease C = 8.42e-4", out)
    assert settled(sim, out)
    assert_equilibrium("sharpest crease C = 8.42e-4", sim)
    assert out.elastic_end < 0.01 * out.energy_start


def test_overcurvature_three_settles_into_a_triply_covered_loop():
    """Plain annulus at O_c = 3 (κ10 = 6π) from a perturbed circle: it must pass through itself (no
    contact) into the multiply covered loop, which at O_c = 3 is the stress-free triple circle."""
    sim = Simulation(creased_annulus(0, 3.0, 180.0, vertices=120, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 4.0}, output=NO_LOGS))
    out = run_case("overcurvature 3", sim)
    assert_stable(sim, out)
    assert_balance_closes("overcurvature 3", out)
    assert_equilibrium("overcurvature 3", sim)
    assert covering_number(np.array(sim.model.positions(sim.q))) == 3
    assert out.elastic_end < 1e-3 * out.energy_start


def test_six_creases():
    """n_c = 6 (l = 6), O_c = 0.7, γ = 90°, 30 vertices per facet, 5 time units: the six-crease
    annulus has soft modes that α = 2 damps slowly, hence the longer run."""
    sim = Simulation(creased_annulus(6, 0.7, 90.0, vertices=180, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 5.0}, output=NO_LOGS))
    out = run_case("six creases", sim)
    assert_stable(sim, out)
    assert_balance_closes("six creases", out)
    assert settled(sim, out)
    assert_equilibrium("six creases", sim)


# -- stiffness ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("a", [1.0, 1e2, 1e4])
def test_stiffness_ratio(a):
    """a/b from 1 (isotropic) to 10⁴ (w/t ≈ 120), b = 1."""
    sim = one_crease(vertices=100, tables={"section": {"a": a, "b": 1.0}})
    out = run_case(f"a/b = {a:g}", sim)
    assert_stable(sim, out)
    assert_balance_closes(f"a/b = {a:g}", out)
    assert settled(sim, out)
    assert_equilibrium(f"a/b = {a:g}", sim)


@pytest.mark.parametrize("k", [1e6, 1e8])
def test_stretch_stiffness(k):
    """EA/GJ up to 10⁸: the stretch modes are 10⁸× stiffer than twist (condition number ~10¹⁴)."""
    sim = one_crease(vertices=100, tables={"section": {"stretch_stiffness": k}})
    out = run_case(f"stretch stiffness {k:g}", sim)
    assert_stable(sim, out)
    assert_balance_closes(f"stretch stiffness {k:g}", out)
    assert settled(sim, out, 1e-5)
    name = f"stretch stiffness {k:g}"
    relaxed = assert_equilibrium(name, sim)
    if k <= 1e6:  # it ends where the gentlest setting does: Newton on the statics' state of its name
        assert_is_the_static_state(name, sim, relaxed)
        return
    # EA = 10⁸ (from the continuum state placed on the mesh, Newton on ∇ε does not converge here): its
    # state, handed to the same case at EA = 10⁶ and relaxed there, is an equilibrium of that case
    # within 10⁻⁴ l whose ε differs by the stretch compliance only, O(|F|²/EA) (observed: 5e-6 l and 2e-5)
    gentle = one_crease(vertices=100)
    d1, _ = sim.material_frames()
    q = relaxed.copy()
    sim.model.thetas(q)[:] = 0.0
    gentle.reset_state(q, None, d1)
    again, gradient, lowest = relaxed_equilibrium(gentle)
    moved = float(np.abs(gentle.model.positions(again) - sim.model.positions(relaxed)).max())
    gentle.system.set_rest_kappa(gentle.control.rest_kappa(0.0))
    stiff_eps, gentle_eps = (sum(system.energy_terms(x)[t] for t in ("bend", "twist"))
                             for system, x in ((sim.system, relaxed), (gentle.system, again)))
    REPORT[name].update(gentle_move=moved, gentle_relative_energy=gentle_eps / stiff_eps - 1)
    assert gradient <= STATIONARY and lowest[0] > 0.0
    assert moved < 1e-4 and abs(gentle_eps / stiff_eps - 1) < 1e-4


# -- fast actuation ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def settled_one_crease():
    """A stable state of the one-crease annulus (q with θ = 0 and its material d1), made by dynamics."""
    sim = one_crease(vertices=100)
    with time_limit(TIME_LIMIT_S):
        sim.run()
    q = sim.q.copy()
    d1, _ = sim.material_frames()
    sim.model.thetas(q)[:] = 0.0
    return q, d1


def test_ramp_faster_than_the_snap(settled_one_crease):
    """κ20a ramped to −8 on the half opposite the crease (annulus_1crease_switch's segment) in
    0.02 time units and held: the state snaps while the rest curvature is still moving, and the snap
    (kinetic energy above 10 % of its peak) lasts several ramp times. The energy stays below the
    start plus the work done by the driven rest curvature."""
    ramp = 0.02
    sched = ScheduleSpec(times=(0.0, ramp), values=(0.0, -8.0))
    sim = Simulation(creased_annulus(1, 0.7, 90.0, vertices=100, effects=DAMPED,
                                     actuation=actuated_segments(1, 1, 0.5, sched),
                                     time={**EULER, "duration": 2.0}, output={**NO_LOGS, "stride": 1}))
    q, d1 = settled_one_crease
    sim.reset_state(q, None, d1)
    elastic_start = sim.energies()["elastic"]
    trace = []
    sim.on_frame = lambda s: trace.append((s.t, s.kinetic_energy()))
    out = run_case("ramp in 0.02 (snap)", sim)
    assert_stable(sim, out)
    t, kinetic = np.array(trace).T
    snapping = t[kinetic > 0.1 * kinetic.max()]
    REPORT["ramp in 0.02 (snap)"].update(elastic_start=elastic_start, kinetic_peak=kinetic.max(),
                                         snap_duration=snapping.max() - snapping.min())
    assert snapping.max() - snapping.min() > 3 * ramp
    assert kinetic.max() > 1.0  # a real snap, not a creep
    assert out.work > 1.0
    assert abs(out.elastic_end - elastic_start) > 1.0  # it ended in another state
    assert settled(sim, out, 1e-5)
    assert_balance_closes("ramp in 0.02 (snap)", out)
    assert_equilibrium("ramp in 0.02 (snap)", sim)  # stable under the held κ20a = −8


# -- long steps ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("adaptive", [True, False])
def test_steps_100x_the_default(adaptive):
    """dt = 1, 100× the library scenes' 0.01, for 10 time units. Adaptive: the error control shrinks
    it through the crease's formation and grows it back. Not adaptive: only Newton failures shrink it,
    and it returns to dt (never beyond)."""
    sim = one_crease(vertices=100, tables={"time": {"dt": 1.0, "duration": 10.0, "adaptive": adaptive}})
    name = f"dt = 1 (100x), adaptive = {adaptive}"
    out = run_case(name, sim)
    assert_stable(sim, out)
    assert_balance_closes(name, out)
    assert settled(sim, out)
    # Which stable state the long steps reach depends on their path; whichever it is, it must be the
    # statics' state of the same name
    assert_is_the_static_state(name, sim, assert_equilibrium(name, sim))


# -- an unstable equilibrium ----------------------------------------------------------------------------

def planar_circle(perturbation: float, duration: float) -> Simulation:
    """The uncreased annulus at O_c = 1.5 (past the branch point near 1), started on its planar circle:
    an equilibrium by symmetry, unstable to out-of-plane (lateral-torsional) buckling at every scale
    down to the grid, with growth times ~4×10⁻⁵ at 100 vertices."""
    return Simulation(creased_annulus(0, 1.5, 180.0, vertices=100,
                                      initial={"perturbation": perturbation, "seed": 1}, effects=DAMPED,
                                      time={**EULER, "duration": duration}, output=NO_LOGS))


def test_unstable_circle_without_perturbation_stays_finite():
    """Exactly on the symmetric circle the out-of-plane modes have zero amplitude and stay zero. Steps
    longer than the instability's growth time have no minimiser of the incremental potential on the
    circle, so Newton stalls and the step is cut; the backoff keeps those failures to a handful."""
    sim = planar_circle(0.0, 0.03)
    out = run_case("unstable circle, no perturbation", sim)
    assert_stable(sim, out)
    assert_balance_closes("unstable circle, no perturbation", out)
    assert out_of_plane_extent(np.array(sim.model.positions(sim.q))) < 1e-12
    assert out.rejected < 0.1 * out.steps
    assert_equilibrium("unstable circle, no perturbation", sim, stable=False)  # still on the saddle


def test_unstable_circle_with_tiny_perturbation_leaves_and_settles():
    sim = planar_circle(1e-9, 3.0)
    out = run_case("unstable circle, perturbation 1e-9", sim)
    assert_stable(sim, out)
    assert_balance_closes("unstable circle, perturbation 1e-9", out)
    assert out_of_plane_extent(np.array(sim.model.positions(sim.q))) > 0.01
    assert out.elastic_end < 0.02 * out.energy_start
    assert settled(sim, out)
    # stable; the uncreased ring (uniform rest curvature) has one neutral mode, the shape sliding along
    # its own arclength, whose eigenvalue the mesh lifts only to ~1e-7
    assert_equilibrium("unstable circle, perturbation 1e-9", sim, neutral=1)


# -- no step can succeed ---------------------------------------------------------------------------------

UNSTABLE_SCENE = """\
[scene]
name = "hard_unstable_circle"
description = "uncreased annulus at O_c = 1.5 on its planar circle; dt_min forbids resolving the instability"
[rod]
closed = true
length = 1.0
vertices = 100
[rest]
overcurvature = 1.5
[initial]
shape = "circle"
[effects]
enabled = ["stretch", "bend", "twist", "damping"]
damping_mass = 2.0
[time]
duration = 1.0
dt = 0.01
dt_min = 0.002
integrator = "implicit_euler"
[output]
logs = ["mcap"]
"""


def test_no_step_can_succeed_stops_cleanly_with_a_readable_log(tmp_path):
    """The unstable circle with dt_min = 0.002, fifty times the instability's growth time: no allowed
    step has a minimiser of the incremental potential, so the run must stop at once with a clear error
    naming dt_min and the Newton failure, a failed summary.json and an MCAP that reads back."""
    scene = tmp_path / "hard_unstable_circle.toml"
    scene.write_text(UNSTABLE_SCENE)
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "dersim.cli", "run", str(scene), "--out", str(tmp_path / "run"),
                          "--quiet"], capture_output=True, text=True, timeout=TIME_LIMIT_S)
    wall = time.perf_counter() - start
    assert out.returncode == 2, out.stderr
    assert "time.dt_min" in out.stderr and "Newton" in out.stderr and "Traceback" not in out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "failed" and "dt_min" in summary["error"]
    assert summary["steps"] == 0 and summary["rejected"] >= 2
    from logs.mcap_reader import read_run

    run = read_run(tmp_path / "run" / "trajectory.mcap")
    assert len(run.frames) >= 1 and np.all(np.isfinite(run.frames[0].q))
    REPORT["no step can succeed (CLI)"] = {"steps": summary["steps"], "rejected": summary["rejected"],
                                          "newton_iterations": summary["newton_iterations"],
                                          "wall_seconds": wall, "error": summary["error"]}


@pytest.mark.slow
def test_midpoint_on_the_sharpest_crease_fails_cleanly():
    """Implicit midpoint (symplectic, no numerical dissipation) forming the sharpest crease from the
    circle: the grid-scale bending modes of the crease cells (ω·h ≫ 1 at any affordable step) gain
    energy step after step. This is the midpoint rule's limit (implicit Euler passes this case); the
    engine's energy guard must keep it from diverging (H ≤ twice the bound at every step) and the run
    must stop with a SimulationError naming the energy bound, in bounded time."""
    sim = one_crease(C=PAPER_SHARPEST_C, vertices=100,
                     tables={"rod": {"mesh": "graded", "grading_min_spacing": PAPER_SHARPEST_C},
                             "time": {"integrator": "implicit_midpoint"}})
    out = run_case("sharpest crease, implicit midpoint", sim, expect_error=True)
    assert out.error is not None and "dt_min" in out.error and "bound" in out.error
    assert np.all(np.isfinite(sim.q))
    assert out.worst_excess <= out.bound * (1.0 + 1e-9)


# -- generalized-α -------------------------------------------------------------------------------------

ALPHA = {"integrator": "generalized_alpha", "rho_inf": 0.5}
ALPHA_CASES = {
    "EA = 1e6": dict(vertices=100),
    "EA = 1e8": dict(vertices=100, tables={"section": {"stretch_stiffness": 1e8}}),
    "dt = 1, adaptive": dict(vertices=100, tables={"time": {"dt": 1.0, "duration": 10.0}}),
    "sharpest crease": dict(C=PAPER_SHARPEST_C, vertices=100,
                            tables={"rod": {"mesh": "graded", "grading_min_spacing": PAPER_SHARPEST_C}}),
    "a/b = 1e4": dict(vertices=100, tables={"section": {"a": 1e4, "b": 1.0}}),
    "a/b = 1": dict(vertices=100, tables={"section": {"a": 1.0, "b": 1.0}}),
    "a/b = 1e2": dict(vertices=100, tables={"section": {"a": 1e2, "b": 1.0}}),
    "dt = 1, not adaptive": dict(vertices=100, tables={"time": {"dt": 1.0, "duration": 10.0, "adaptive": False}}),
}
GAUSS4 = np.polynomial.legendre.leggauss(4)


def alpha_transient(rho: float) -> float:
    """κ(ρ∞): the largest rise of one undamped mode's energy ½v² + ½ω²q² above its running minimum,
    over its initial energy, under generalized-α (α_f = 0) started with the filtered acceleration
    c/(c + ω²)·(−ω² q₀) (the consistent one at ρ∞ = 1;
    dersim.integrator.ImplicitStepper.starting_acceleration), over h·ω from
    10⁻² to 10³ and the starts (q₀, h v₀) = (1, 0), (0, h·ω), (1, h·ω) (time in units of h). The
    recurrence is written out here from Chung & Hulbert, not taken from the engine. A sum of modes whose energies start at E_i rises
    by at most κ Σ E_i, so κ·H₀ bounds what the scheme's own transients may add to H + damped work."""
    am = (rho - 1.0) / (rho + 1.0)
    g, b = 0.5 - am, 0.25 * (1.0 - am) ** 2
    c = (1.0 - am) / b
    worst = 0.0
    for wh in np.logspace(-2, 3, 201):
        w2 = wh * wh
        for q, v in ((1.0, 0.0), (0.0, wh), (1.0, wh)):
            a = -w2 * q * (c / (c + w2) if rho < 1.0 else 1.0)
            energy = [0.5 * (v * v + w2 * q * q)]
            for _ in range(200):
                pred = q + v + (0.5 - b) * a
                a_new = -(am * a + w2 * pred) / ((1.0 - am) + w2 * b)
                q, v, a = pred + b * a_new, v + (1.0 - g) * a + g * a_new, a_new
                energy.append(0.5 * (v * v + w2 * q * q))
            e = np.array(energy)
            worst = max(worst, float(np.max(e - np.minimum.accumulate(e)) / e[0]))
    return worst


class BalanceLedger:
    """The energy balance H + W_D = H₀ + W_in − N of a mass-damped generalized-α run, booked at every
    accepted step: H mechanical energy, W_in the driven rest curvature's work (as ``EnergyLedger``),
    W_D the damped work ∫ α vᵀ M v dt along each step's dense output (its v is cubic in t, so vᵀMv is
    of degree 6: 4-point Gauss, exact to degree 7), and N ≥ 0 the integrator's numerical dissipation. ``excess`` is the largest
    H + W_D − H₀ − W_in (creation of energy, however much the damping removed), ``rise`` the largest
    rise of that sum above its running minimum (energy created after an earlier dissipation).

    The scheme's own balance closes it exactly, as ``EnergyLedger`` does for implicit Euler: the step's
    equation M a_m + ∇E(q₁) + αM v₁ = 0, a_m = (1 − α_m) a₁ + α_m a₀, dotted with Δq = q₁ − q₀ gives
    ΔK + ΔE = W_in,step − α Δqᵀ M v₁ − (Δqᵀ M a_m − ΔK) − R, R = ∇E(q₁)·Δq − (E(q₁) − E(q₀)) at the
    end's rest curvature: ``scheme_damped`` books the second term, ``scheme_numerical`` the other two,
    and ``closure`` is what is left (Newton's residual times Δq)."""

    def __init__(self, sim: Simulation) -> None:
        assert sim.stepper.beta == 0.0, "the ledger books mass-proportional damping only"
        assert sim.scene.time.integrator == "generalized_alpha"
        self.sim, self._advance = sim, sim.advance
        self.start = mechanical_energy(sim)
        self.work = self.damped = self.scheme_damped = self.scheme_numerical = 0.0
        self.excess = self.rise = -math.inf
        self._low = 0.0
        sim.advance = self.advance

    def advance(self, h: float) -> float:
        sim = self.sim
        q, v, t = sim.q.copy(), sim.v.copy(), sim.t
        a0 = sim._start_acceleration(None, h)  # the a_n this step starts from (cached or filtered)
        e_end_rest = potential_at(sim, q, t + h)
        dw = e_end_rest - potential_at(sim, q, t) if sim.scene.actuation else 0.0
        err = self._advance(h)
        step, mass, alpha = sim.steps[-1], sim.model.mass_diagonal, sim.stepper.alpha
        x, w = GAUSS4
        power = [float(u @ (mass * u)) for u in (step.v(step.t0 + 0.5 * step.h * (1.0 + xi)) for xi in x)]
        self.damped += alpha * 0.5 * step.h * float(w @ np.array(power))
        self.work += dw
        am = sim.stepper.alpha_parameters.alpha_m
        a_m = (1.0 - am) * sim._accel[3] + am * a0
        dq = sim.q - q
        sim.system.set_rest_kappa(sim.control.rest_kappa(t + h))
        ev = sim.system.evaluate(sim.q, False)
        kinetic_change = 0.5 * float(sim.v @ (mass * sim.v) - v @ (mass * v))
        self.scheme_damped += alpha * float(dq @ (mass * sim.v))
        self.scheme_numerical += (float(dq @ (mass * a_m)) - kinetic_change
                                  + float(ev.gradient @ dq) - (ev.energy - e_end_rest))
        balance = mechanical_energy(sim) + self.damped - self.start - self.work
        self.excess = max(self.excess, balance)
        self._low = min(self._low, balance)
        self.rise = max(self.rise, balance - self._low)
        return err

    @property
    def numerical_dissipation(self) -> float:
        return self.start + self.work - mechanical_energy(self.sim) - self.damped

    @property
    def closure(self) -> float:
        return (mechanical_energy(self.sim) + self.scheme_damped + self.scheme_numerical
                - self.start - self.work)


#: Closure of the generalized-α balance, relative to the energy turned over. Each step leaves Newton's
#: residual times Δq, and Newton stops at 1e-8 of the step's force scale, which under generalized-α
#: includes c M (z₀ − q̂) with q̂ carrying h² a_n (c = (1 − α_m)/(β h²), 3× implicit Euler's at
#: ρ∞ = 0.5): observed 3.6e-10 to 3.3e-7 (the ramped snap, whose steps converge at up to 18 iterations).
BALANCE_ALPHA = 1e-6


def assert_balance(ledger: BalanceLedger, rho: float) -> None:
    """The scheme's balance closes to ``BALANCE_ALPHA`` of the energy turned over; no energy created at
    any step with the damped work booked (to 10⁻⁹ H₀, round-off); no later rise above the scheme's own
    linear transient κ(ρ∞)·H₀."""
    scale = abs(ledger.start) + abs(ledger.work)
    turned_over = scale + abs(ledger.scheme_damped) + abs(ledger.scheme_numerical)
    assert abs(ledger.closure) <= BALANCE_ALPHA * turned_over, (ledger.closure, turned_over)
    assert ledger.excess <= 1e-9 * scale, (ledger.excess, scale)
    assert ledger.rise <= alpha_transient(rho) * scale, (ledger.rise, alpha_transient(rho), scale)


def report_balance(name: str, ledger: BalanceLedger) -> None:
    REPORT[name].update(damped_work=ledger.damped, balance_excess=ledger.excess, balance_rise=ledger.rise,
                        numerical_dissipation=ledger.numerical_dissipation, balance_closure=ledger.closure,
                        scheme_damped=ledger.scheme_damped, scheme_numerical=ledger.scheme_numerical)


@pytest.mark.parametrize("case", list(ALPHA_CASES))
def test_generalized_alpha_forms_the_crease(case):
    """Generalized-α (ρ∞ = 0.5) on the crease-forming cases from the perturbed circle, the violent
    grid-scale burst included: finished, settled, and the energy balance with the damped work booked
    (``BalanceLedger``, ``assert_balance``). The sharpest crease and a/b = 10⁴ rose +644 and +8.5
    above H₀ in their first step while generalized-α started from the consistent acceleration: a
    crease cell's mode with h·ω ≈ 400 gains ~(h·ω)²/256 of its energy in that step at ρ∞ = 0.5
    (dersim/integrator.py, ``starting_acceleration``)."""
    kw = dict(ALPHA_CASES[case])
    tables = dict(kw.get("tables", {}))
    tables["time"] = {**tables.get("time", {}), **ALPHA}
    kw["tables"] = tables
    sim = one_crease(**kw)
    ledger = BalanceLedger(sim)
    out = run_case(f"generalized-α, {case}", sim)
    report_balance(f"generalized-α, {case}", ledger)
    assert_stable(sim, out)
    assert_balance(ledger, ALPHA["rho_inf"])
    assert settled(sim, out, 1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["overcurvature 3", "six creases"])
def test_generalized_alpha_loops_and_many_creases(case):
    """The triply covered loop at O_c = 3 and the six-crease annulus under generalized-α (ρ∞ = 0.5):
    the same checks as the crease-forming cases (slow: 4–5 time units of 120–180 vertices)."""
    time_table = {**EULER, **ALPHA, "duration": 4.0 if case == "overcurvature 3" else 5.0}
    scene = (creased_annulus(0, 3.0, 180.0, vertices=120, initial={"perturbation": 0.01, "seed": 1},
                             effects=DAMPED, time=time_table, output=NO_LOGS) if case == "overcurvature 3" else
             creased_annulus(6, 0.7, 90.0, vertices=180, initial={"perturbation": 0.01, "seed": 1},
                             effects=DAMPED, time=time_table, output=NO_LOGS))
    sim = Simulation(scene)
    ledger = BalanceLedger(sim)
    out = run_case(f"generalized-α, {case}", sim)
    report_balance(f"generalized-α, {case}", ledger)
    assert_stable(sim, out)
    assert_balance(ledger, ALPHA["rho_inf"])
    if case == "overcurvature 3":
        assert covering_number(np.array(sim.model.positions(sim.q))) == 3
    assert settled(sim, out, 1e-5)


def test_generalized_alpha_ramp_faster_than_the_snap(settled_one_crease):
    """The ramp to κ20a = −8 in 0.02 under generalized-α: a real snap, the energy balance with the
    damped work and the input work booked at every step (``assert_balance``), ending in the state implicit Euler reaches (ε 9.97 on this mesh; the same state the
    implicit-Euler case asserts is 'another state')."""
    sched = ScheduleSpec(times=(0.0, 0.02), values=(0.0, -8.0))
    sim = Simulation(creased_annulus(1, 0.7, 90.0, vertices=100, effects=DAMPED,
                                     actuation=actuated_segments(1, 1, 0.5, sched),
                                     time={**EULER, **ALPHA, "duration": 2.0}, output={**NO_LOGS, "stride": 1}))
    q, d1 = settled_one_crease
    sim.reset_state(q, None, d1)
    elastic_start = sim.energies()["elastic"]
    peak = []
    sim.on_frame = lambda s: peak.append(s.kinetic_energy())
    ledger = BalanceLedger(sim)
    out = run_case("generalized-α, ramp in 0.02 (snap)", sim)
    report_balance("generalized-α, ramp in 0.02 (snap)", ledger)
    assert_stable(sim, out)
    assert_balance(ledger, ALPHA["rho_inf"])
    assert max(peak) > 1.0 and out.work > 1.0
    assert abs(out.elastic_end - elastic_start) > 1.0
    assert settled(sim, out, 1e-5)


# -- finer resolutions (slow) ------------------------------------------------------------------------

@pytest.mark.slow
def test_sharpest_crease_fine_mesh():
    sim = one_crease(C=PAPER_SHARPEST_C, vertices=300,
                     tables={"rod": {"mesh": "graded", "grading_min_spacing": 0.5 * PAPER_SHARPEST_C}})
    out = run_case("sharpest crease C = 8.42e-4, 300 vertices", sim)
    assert_stable(sim, out)
    assert_balance_closes("sharpest crease C = 8.42e-4, 300 vertices", out)
    assert settled(sim, out)
    assert_equilibrium("sharpest crease C = 8.42e-4, 300 vertices", sim)


@pytest.mark.slow
def test_six_creases_fine_mesh():
    sim = Simulation(creased_annulus(6, 0.7, 90.0, vertices=600, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 5.0}, output=NO_LOGS))
    out = run_case("six creases, 600 vertices", sim)
    assert_stable(sim, out)
    assert_balance_closes("six creases, 600 vertices", out)
    assert settled(sim, out)
    assert_equilibrium("six creases, 600 vertices", sim)
