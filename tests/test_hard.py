"""Hard cases that must stay numerically stable (issue 6, item 2; results in docs/hard_cases.md).

Every case runs the real adaptive loop (``Simulation.run``) under a time limit and must finish without
NaN, with the mechanical energy (stretch + bend + twist + kinetic) bounded by its input work at every
accepted step, and with some steps rejected and recovered from. The input work is the power of the
driven rest curvature integrated over the run: before each accepted step from t to t + h, the energy
change E(q_n; κ̄(t + h)) − E(q_n; κ̄(t)) of the rest-curvature change at the fixed step-start state
(zero when nothing is driven, so a damped undriven run must never gain energy). A case where no step
can succeed must stop with a clear SimulationError and a readable log, in bounded time.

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

from dersim.labels import covering_number, out_of_plane_extent
from dersim.simulation import Simulation, SimulationError
from scenarios.annulus import actuated_segments, annulus_data, creased_annulus
from scenarios.build import scene_from_dict
from scenarios.spec import ScheduleSpec

pytestmark = pytest.mark.hard

DAMPED = {"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 2.0}
EULER = {"duration": 3.0, "dt": 0.01, "integrator": "implicit_euler"}
NO_LOGS = {"logs": []}
PAPER_SHARPEST_C = 8.42e-4
STABLE_ONE_CREASE = (5.182, 13.214)  # ε of the two stable states of one_crease() at 100 vertices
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
    """Wraps ``sim.advance`` to integrate the input work and track the worst excess over the bound."""

    def __init__(self, sim: Simulation) -> None:
        self.sim, self._advance = sim, sim.advance
        self.start = mechanical_energy(sim)
        self.work, self.worst = 0.0, -math.inf
        sim.advance = self.advance

    def advance(self, h: float) -> float:
        sim = self.sim
        q, t = sim.q.copy(), sim.t
        dw = potential_at(sim, q, t + h) - potential_at(sim, q, t) if sim.scene.actuation else 0.0
        err = self._advance(h)  # raises on a rejected step: no work is booked
        self.work += dw
        self.worst = max(self.worst, mechanical_energy(sim) - self.start - self.work)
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
    out = Outcome(t_final=sim.t, steps=sim.stats.steps, rejected=sim.stats.rejected,
                  newton_iterations=sim.stats.newton_iterations, wall_seconds=wall,
                  energy_start=ledger.start, work=ledger.work, energy_end=mechanical_energy(sim),
                  elastic_end=e["elastic"], kinetic_end=e["kinetic"], worst_excess=ledger.worst, error=error)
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
    assert settled(sim, out)
    assert out.elastic_end < 0.01 * out.energy_start


def test_overcurvature_three_settles_into_a_triply_covered_loop():
    """Plain annulus at O_c = 3 (κ10 = 6π) from a perturbed circle: it must pass through itself (no
    contact) into the multiply covered loop, which at O_c = 3 is the stress-free triple circle."""
    sim = Simulation(creased_annulus(0, 3.0, 180.0, vertices=120, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 4.0}, output=NO_LOGS))
    out = run_case("overcurvature 3", sim)
    assert_stable(sim, out)
    assert covering_number(np.array(sim.model.positions(sim.q))) == 3
    assert out.elastic_end < 1e-3 * out.energy_start


def test_six_creases():
    """n_c = 6 (l = 6), O_c = 0.7, γ = 90°, 30 vertices per facet, 5 time units: the six-crease
    annulus has soft modes that α = 2 damps slowly, hence the longer run."""
    sim = Simulation(creased_annulus(6, 0.7, 90.0, vertices=180, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 5.0}, output=NO_LOGS))
    out = run_case("six creases", sim)
    assert_stable(sim, out)
    assert settled(sim, out)


# -- stiffness ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("a", [1.0, 1e2, 1e4])
def test_stiffness_ratio(a):
    """a/b from 1 (isotropic) to 10⁴ (w/t ≈ 120), b = 1."""
    sim = one_crease(vertices=100, tables={"section": {"a": a, "b": 1.0}})
    out = run_case(f"a/b = {a:g}", sim)
    assert_stable(sim, out)
    assert settled(sim, out)


@pytest.mark.parametrize("k", [1e6, 1e8])
def test_stretch_stiffness(k):
    """EA/GJ up to 10⁸: the stretch modes are 10⁸× stiffer than twist (condition number ~10¹⁴)."""
    sim = one_crease(vertices=100, tables={"section": {"stretch_stiffness": k}})
    out = run_case(f"stretch stiffness {k:g}", sim)
    assert_stable(sim, out)
    assert settled(sim, out, 1e-5)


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


# -- long steps ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("adaptive", [True, False])
def test_steps_100x_the_default(adaptive):
    """dt = 1, 100× the library scenes' 0.01, for 10 time units. Adaptive: the error control shrinks
    it through the crease's formation and grows it back. Not adaptive: only Newton failures shrink it,
    and it returns to dt (never beyond)."""
    sim = one_crease(vertices=100, tables={"time": {"dt": 1.0, "duration": 10.0, "adaptive": adaptive}})
    out = run_case(f"dt = 1 (100x), adaptive = {adaptive}", sim)
    assert_stable(sim, out)
    assert settled(sim, out)
    # One of the annulus's two stable states on this mesh (ε ≈ 5.18 and 13.21, the states that
    # dt = 0.01 and the ramp test reach); which one depends on the path the long steps take.
    assert min(abs(out.elastic_end / e - 1.0) for e in STABLE_ONE_CREASE) < 0.01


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
    assert out_of_plane_extent(np.array(sim.model.positions(sim.q))) < 1e-12
    assert out.rejected < 0.1 * out.steps


def test_unstable_circle_with_tiny_perturbation_leaves_and_settles():
    sim = planar_circle(1e-9, 3.0)
    out = run_case("unstable circle, perturbation 1e-9", sim)
    assert_stable(sim, out)
    assert out_of_plane_extent(np.array(sim.model.positions(sim.q))) > 0.01
    assert out.elastic_end < 0.02 * out.energy_start
    assert settled(sim, out)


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
}


@pytest.mark.parametrize("case", list(ALPHA_CASES))
def test_generalized_alpha_forms_the_crease(case):
    """Generalized-α (ρ∞ = 0.5) on the crease-forming cases from the perturbed circle, the violent
    grid-scale burst included: finished, energy never above its start at any accepted step, settled.
    (With the internal force interpolated between the step's ends, the Chung–Hulbert/HHT form, the
    EA = 10⁶ case rose 1.2×10³ above its start; dersim/integrator.py.) Not here because they still
    fail (docs/hard_cases.md, open): the sharpest crease (+644 above the start at ρ∞ = 0.5) and
    a/b = 10⁴ (+8.5)."""
    kw = dict(ALPHA_CASES[case])
    tables = dict(kw.get("tables", {}))
    tables["time"] = {**tables.get("time", {}), **ALPHA}
    kw["tables"] = tables
    sim = one_crease(**kw)
    out = run_case(f"generalized-α, {case}", sim)
    assert_stable(sim, out)
    assert settled(sim, out, 1e-5)


def test_generalized_alpha_ramp_faster_than_the_snap(settled_one_crease):
    """The ramp to κ20a = −8 in 0.02 under generalized-α: a real snap, energy within its input work at
    every step, ending in the state implicit Euler reaches (ε 9.97 on this mesh; the same state the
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
    out = run_case("generalized-α, ramp in 0.02 (snap)", sim)
    assert_stable(sim, out)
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
    assert settled(sim, out)


@pytest.mark.slow
def test_six_creases_fine_mesh():
    sim = Simulation(creased_annulus(6, 0.7, 90.0, vertices=600, initial={"perturbation": 0.01, "seed": 1},
                                     effects=DAMPED, time={**EULER, "duration": 5.0}, output=NO_LOGS))
    out = run_case("six creases, 600 vertices", sim)
    assert_stable(sim, out)
    assert settled(sim, out)
