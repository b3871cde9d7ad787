"""The simulation loop: adaptive implicit steps, output frames, progress and the run summary.

A step is rejected and retried with half the step size when Newton fails, and, with ``time.adaptive``,
when its local error estimate exceeds ``time.error_tolerance``. For every integrator the estimate means
the same thing: the local error of the vertex positions over one step, ∞-norm, a length. Each scheme
estimates its own leading error term (``local_error``):
  implicit Euler (order 1):     ½ h ‖v_{n+1} − v_n‖ ≈ ½ h² ‖a‖ (its gap to the trapezoidal update);
  implicit midpoint (order 2):  h²/12 ‖F(a_{n+1} − a_n)‖ ≈ h³/12 ‖q‴‖, with a the acceleration
                                M⁻¹(−∇E − D v) evaluated at each step's end point;
  generalized-α (order 2):      |β − γ/2 + 1/12| h² ‖F(a_{n+1} − a_n)‖ with the scheme's own
                                accelerations (= |C/β|·‖corrected − predicted position‖, the predictor
                                taking a_{n+1} = a_n); C = 1/12 at ρ∞ = 1, 1/3 at ρ∞ = 0.
The second-order estimates are filtered, F = J⁻¹ c M with J = c M + w K + k D the step's own Newton
matrix (``ImplicitStepper.filtered``): a mode of frequency ω is kept where h·ω ≪ 1 and scaled by
~1/(h·ω)² where h·ω ≫ 1. Unfiltered, the accelerations of unresolved stiff modes (stretch at
EA/GJ = 10⁶, which ρ∞ < 1 damps only by ρ∞ per step) enter as (h·ω)² times their amplitude, far above
the position error they carry: forming a crease (hard_cases.md, ρ∞ = 0.8) the unfiltered estimate was
1.5–10× the filtered one, and error rejections fell from 37 to 12 with the filter. Implicit
Euler's estimate needs no filter: its velocity has no ringing stiff part. Where J is not positive
definite (inside an instability) the unfiltered estimate is used; a run without ``time.adaptive``
skips the filter (its estimate is not used).
A rejected step is retried at 0.9 (tol/err)^{1/(p+1)} of its size (p the order; at least 0.2×, at most
½×); accepted steps grow by that factor, at most 2×, up to ``time.dt_max`` (no limit when 0; without
``time.adaptive`` never past ``time.dt``). The estimate is checked on every converged step, so inside a
snap the step is set by the error, not only by where Newton fails (``RunStats`` counts the two kinds of
rejection apart). When the step would fall below ``time.dt_min`` the run stops with a
``SimulationError``; whatever was recorded up to then stays readable.

Each accepted step leaves its dense output (``dersim.dense``: the quintic Hermite interpolant of q, v and
the scheme's accelerations) in ``steps`` (the last two), so events can be located between steps
(``dense_energies``).

A step size at which Newton failed is not tried again at once (``StepBackoff``): growth stops for a
number of accepted steps that doubles with every repeated failure, so a run whose step
is limited by Newton (an instability resolved in time) does not alternate one success and one
expensive failure. Non-finite states are rejected before they are committed.

An adaptive implicit-midpoint or generalized-α run is also held to its energy bound (``EnergyGrowth``): a step that ends
with more mechanical energy than the initial energy plus the work of the driven rest curvature, by more
than ``ENERGY_GROWTH`` relative (twice the bound: divergence), is rejected, unless clamps move during it. The midpoint rule evaluates
forces at the step's midpoint only, so on violent stiff motion its end point can land where the energy
is far higher (across the bending energy's fold barrier); unchecked, such a run gains energy step after
step until Newton fails.
"""

from __future__ import annotations

import math
import time as wallclock
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from dersim.control import Control
from dersim.dense import HermiteStep
from dersim.frame_clock import FrameClock
from dersim.initial import build_initial_state
from dersim.integrator import ImplicitStepper, NewtonOptions, StepFailure
from dersim.model import Model, build_model
from dersim.system import RodSystem
from scenarios.spec import Scene


class SimulationError(RuntimeError):
    """A run that cannot continue (no step size down to time.dt_min succeeds)."""


class ErrorTooLarge(StepFailure):
    """A converged step whose local error estimate exceeds time.error_tolerance."""

    def __init__(self, error: float, tolerance: float) -> None:
        super().__init__(f"error estimate {error:.3g} above time.error_tolerance = {tolerance:g}")
        self.error = error


#: Relative excess of E + kinetic over (initial energy + work of the driven rest curvature) at which an
#: adaptive implicit-midpoint or generalized-α step is rejected. Physically the excess is never positive; this is a
#: divergence detector, not an accuracy control (the midpoint rule's bounded energy error in a
#: conservative run stays far below it).
ENERGY_GROWTH = 1.0


class EnergyGrowth(StepFailure):
    """A converged second-order step that ends above the run's energy bound: the initial energy
    plus the work of the driven rest curvature (a relative ``ENERGY_GROWTH`` allowed)."""

    def __init__(self, energy: float, bound: float) -> None:
        super().__init__(f"energy {energy:.9g} above the run's bound {bound:.9g} (initial + input work): "
                         "the integrator is creating energy")
        self.energy, self.bound = energy, bound


#: Order of accuracy of each integrator (sets the exponent of the step-size controller).
ORDER = {"implicit_euler": 1, "implicit_midpoint": 2, "generalized_alpha": 2}


@dataclass
class RunStats:
    """Counts of one run. ``rejected`` = ``rejected_error`` (error estimate above tolerance) +
    ``rejected_newton`` (Newton failures, non-finite states, energy-bound violations)."""

    steps: int = 0
    rejected: int = 0
    rejected_error: int = 0
    rejected_newton: int = 0
    newton_iterations: int = 0
    wall_seconds: float = 0.0
    frames: int = 0
    events: list[dict] = field(default_factory=list)


@dataclass
class StepBackoff:
    """Memory of Newton failures (exponential backoff). After a failure the retried step (half the
    failed one) is not grown for ``hold`` accepted steps. ``hold`` doubles, up to ``max_hold``, when a
    failure comes while the step is held or within ``hold`` steps of its release, and resets to
    ``initial_hold`` otherwise. A step size that Newton cannot take is thus retried O(n / max_hold)
    times over n steps, not every other step. The state is three integers (saved by a restartable run).
    """

    initial_hold: int = 4
    max_hold: int = 64
    hold: int = 0
    remaining: int = 0
    since_lift: int = -1

    def failed(self, h: float | None = None) -> None:
        recent = self.remaining > 0 or 0 <= self.since_lift <= self.hold
        self.hold = min(self.max_hold, 2 * self.hold) if recent and self.hold else self.initial_hold
        self.remaining, self.since_lift = self.hold, -1

    def accepted(self) -> None:
        if self.remaining > 0:
            self.remaining -= 1
            self.since_lift = 0 if self.remaining == 0 else -1
        elif self.since_lift >= 0:
            self.since_lift += 1

    def limit(self, h_next: float, h: float) -> float:
        """The step after an accepted step h for which ``h_next`` was proposed: h while held."""
        return min(h_next, h) if self.remaining > 0 else h_next


class Progress:
    """The engine's own progress (``Simulation(progress=True)``) in the one style of ``dersim.progress``:
    simulated time out of the duration with the steps, rejected steps, Newton iterations and the step
    size; a bar on a terminal, a line per tenth otherwise. ``dersim run`` replaces it with its own
    (``dersim.run.RunProgress``, which adds κ20a and the state)."""

    def __init__(self, total: float, enabled: bool) -> None:
        from dersim.progress import ProgressBar

        self.bar = ProgressBar(total, "run", unit="t", enabled=enabled and total > 0)

    def update(self, t: float, stats: RunStats, h: float, force: bool = False) -> None:
        self.bar.update_to(t, steps=stats.steps, rejected=stats.rejected, newton=stats.newton_iterations,
                           dt=float(h))

    def close(self) -> None:
        self.bar.close()


class Simulation:
    """A scene's model, system, stepper and state; ``run()`` integrates to ``time.duration``.

    ``state``: q, v (n_dof,) at time ``t``. ``on_frame`` receives (simulation) at every output frame.
    """

    def __init__(self, scene: Scene, on_frame: Callable[["Simulation"], None] | None = None,
                 progress: bool = False) -> None:
        self.scene = scene
        self.model: Model = build_model(scene)
        init = build_initial_state(self.model, scene)
        self.system = RodSystem(self.model, init.q, init.d1)
        self.control = Control.from_initial(self.model, init.q)
        self.q: NDArray[np.float64] = init.q
        self.v: NDArray[np.float64] = init.v
        self.t = 0.0
        self.stats = RunStats()
        self.on_frame = on_frame
        self.progress = Progress(scene.time.duration, progress)
        ts = scene.time
        eff = scene.effects
        damping = "damping" in eff
        self.stepper = ImplicitStepper(
            system=self.system, mass=self.model.mass_diagonal, fixed=self.model.fixed_dofs,
            scheme=ts.integrator, alpha=eff.damping_mass if damping else 0.0,
            beta=eff.damping_stiffness if damping else 0.0, rho_inf=ts.rho_inf,
            options=NewtonOptions(tolerance=ts.newton_tolerance, max_iterations=ts.newton_max_iterations))
        self.h = ts.dt
        self.backoff = StepBackoff()
        self.last_newton = 0
        self.control.drive(self.system, 0.0)
        self.energy_start, self.work_done = self.mechanical_energy(), 0.0
        self.steps: deque[HermiteStep] = deque(maxlen=2)
        self._accel: tuple | None = None  # (q, v, t, a) of the current state

    def reset_state(self, q: NDArray[np.float64], v: NDArray[np.float64] | None = None,
                    d1: NDArray[np.float64] | None = None) -> None:
        """Replace the state at the current time: q, v (n_dof,), and the director field d1 (E, 3)
        from which the twist angles in q are measured (default: the current reference directors, so
        a q taken from this simulation keeps its material frames). Clamps and pins are re-anchored."""
        if d1 is None:  # keep measuring θ from the current reference directors
            d1 = self.system.frames.reference.u.numpy().copy()
        self.q = np.array(q, dtype=np.float64)
        self.v = np.zeros_like(self.q) if v is None else np.array(v, dtype=np.float64)
        self.system.reinitialize(self.q, d1)
        self.control = Control.from_initial(self.model, self.q)
        self.energy_start, self.work_done = self.mechanical_energy(), 0.0
        self.steps.clear()
        self._accel = None

    # -- energies ------------------------------------------------------------------------------
    def kinetic_energy(self) -> float:
        return 0.5 * float(self.v @ (self.model.mass_diagonal * self.v))

    def energies(self) -> dict[str, float]:
        """Energy per term at the current state (ε = bend + twist is the paper's normalized energy)."""
        self.control.drive(self.system, self.t)
        terms = self.system.energy_terms(self.q)
        terms["elastic"] = terms.get("bend", 0.0) + terms.get("twist", 0.0)
        terms["kinetic"] = self.kinetic_energy()
        return terms

    def dense_energies(self, step: HermiteStep, t: float) -> tuple[float, float]:
        """Elastic ε (bend + twist, at the rest curvature of time t) and kinetic energy of the dense
        output of ``step`` (one of ``self.steps``) at t ∈ [step.t0, step.t1]."""
        self.control.drive(self.system, t)
        terms = self.system.energy_terms(step.q(t))
        v = step.v(t)
        return (terms.get("bend", 0.0) + terms.get("twist", 0.0),
                0.5 * float(v @ (self.model.mass_diagonal * v)))

    # -- stepping ------------------------------------------------------------------------------
    def acceleration(self, q: NDArray[np.float64], v: NDArray[np.float64], t: float,
                     hessian: NDArray[np.float64] | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """a = M⁻¹(−∇E(q; κ̄(t)) − D v) on the free DoFs, 0 on the prescribed ones (1/time² · DoF
        units), and ∇E(q; κ̄(t)). ``hessian``: CSR data of K for the stiffness-proportional damping
        (K(q) when None)."""
        self.control.drive(self.system, t)
        st = self.stepper
        ev = self.system.evaluate(q, st.beta > 0.0 and hessian is None)
        gradient = ev.gradient.copy()
        force = -gradient - st.alpha * self.model.mass_diagonal * v
        if st.beta > 0.0:
            force -= st.beta * st._csr_matvec(ev.hessian_data if hessian is None else hessian, v)
        a = force / self.model.mass_diagonal
        a[self.model.fixed_dofs] = 0.0
        return a, gradient

    def _start_acceleration(self, hessian_n: NDArray[np.float64] | None, h: float) -> NDArray[np.float64]:
        """The acceleration belonging to the current (q, v, t): carried over from the last step, or,
        when the state was set from outside (initial, reset, restart), the consistent one; under
        generalized-α that one is filtered for a first step of size h
        (``ImplicitStepper.starting_acceleration``: unresolved stiff modes would gain energy)."""
        if self._accel is not None:
            q, v, t, a = self._accel
            if t == self.t and np.array_equal(q, self.q) and np.array_equal(v, self.v):
                return a
        a, _ = self.acceleration(self.q, self.v, self.t, hessian_n)
        if self.scene.time.integrator != "generalized_alpha":
            self._accel = (self.q.copy(), self.v.copy(), self.t, a)
            return a
        stiffness = hessian_n if hessian_n is not None else self.system.evaluate(self.q, True).hessian_data
        return self.stepper.starting_acceleration(a, stiffness, h, hessian_n)

    def local_error(self, h: float, v_n: NDArray[np.float64], v_next: NDArray[np.float64],
                    a_n: NDArray[np.float64] | None, a_next: NDArray[np.float64] | None,
                    hessian: NDArray[np.float64] | None = None,
                    hessian_n: NDArray[np.float64] | None = None) -> float:
        """The scheme's estimate of the step's local position error (module docstring), a length.
        ``hessian``: the step's K at its force point, for the filter (unfiltered when None)."""
        pos = self.model.positions
        scheme = self.scene.time.integrator
        if scheme == "implicit_euler":
            return 0.5 * h * float(np.max(np.abs(pos(v_next) - pos(v_n))))
        const = (1.0 / 12.0 if scheme == "implicit_midpoint"
                 else abs(self.stepper.alpha_parameters.error_constant))
        jump = h * h * (a_next - a_n)
        smooth = None if hessian is None else self.stepper.filtered(jump, hessian, h, hessian_n)
        return const * float(np.max(np.abs(pos(jump if smooth is None else smooth))))

    def advance(self, h: float) -> float:
        """Try one step of size h; return its error estimate, or raise StepFailure to retry."""
        ts = self.scene.time
        scheme = ts.integrator
        hessian_n = None
        if self.stepper.beta > 0.0:
            self.control.drive(self.system, self.t)
            hessian_n = self.system.evaluate(self.q, True).hessian_data.copy()
        a_n = self._start_acceleration(hessian_n, h) if scheme != "implicit_euler" else None
        t_eval = self.t + (0.5 * h if scheme == "implicit_midpoint" else h)
        self.control.drive(self.system, t_eval)
        fixed_next = self.control.fixed_values(self.t + h) if self.model.fixed_dofs.size else None
        guard = self._energy_guarded(fixed_next)
        work = self._rest_work(h, t_eval) if guard else 0.0
        result = self.stepper.step(self.q, self.v, h, fixed_next, hessian_n, a_n)
        self.stats.newton_iterations += result.newton_iterations
        if not (np.all(np.isfinite(result.q)) and np.all(np.isfinite(result.v))):
            raise StepFailure(f"non-finite state after a converged step (h = {h:.3g})")
        a_next = result.a
        if scheme == "implicit_midpoint":
            a_next, _ = self.acceleration(result.q, result.v, self.t + h, hessian_n)
        err = self.local_error(h, self.v, result.v, a_n, a_next, result.hessian if ts.adaptive else None,
                               hessian_n)
        if not math.isfinite(err):
            raise StepFailure(f"non-finite error estimate after a converged step (h = {h:.3g})")
        if ts.adaptive and err > ts.error_tolerance:
            raise ErrorTooLarge(err, ts.error_tolerance)
        if guard:
            self.control.drive(self.system, self.t + h)
            energy = (self.system.evaluate(result.q, False).energy
                      + 0.5 * float(result.v @ (self.model.mass_diagonal * result.v)))
            start, done = self.energy_start, self.work_done + work
            bound = start + done + ENERGY_GROWTH * (abs(start) + abs(done)) + 1e-12
            if energy > bound:
                raise EnergyGrowth(energy, bound)
            self.work_done = done
        self.system.commit(result.q)
        self.steps.append(self._dense_step(h, result.q, result.v, a_n, a_next))
        self.q, self.v = result.q, result.v
        self.t += h
        if a_next is not None:
            self._accel = (self.q.copy(), self.v.copy(), self.t, a_next)
        self.last_newton = result.newton_iterations
        self.stats.steps += 1
        return err

    def _dense_step(self, h: float, q1: NDArray[np.float64], v1: NDArray[np.float64],
                    a_n: NDArray[np.float64] | None, a_next: NDArray[np.float64] | None) -> HermiteStep:
        """The accepted step's dense output (``dersim.dense``) from the current state to (q1, v1): the
        quintic with the scheme's accelerations and the times at which they are second order —
        generalized-α's a_n, a_{n+1} at t_n + α_m h_{n−1}, t_{n+1} + α_m h_n (t_n for a start's), the
        other schemes' mean accelerations (v_{n+1} − v_n)/h at the midpoints of this step and the
        last (this step's alone after a start)."""
        last = self.steps[-1] if self.steps and self.steps[-1].t1 == self.t else None
        if self.scene.time.integrator == "generalized_alpha":
            a0, ta0 = a_n, (last.ta1 if last is not None else self.t)
            a1, ta1 = a_next, self.t + h * (1.0 + self.stepper.alpha_parameters.alpha_m)
            if ta1 == ta0:
                a0, ta0 = a1, ta1 - h
        else:
            a1, ta1 = (v1 - self.v) / h, self.t + 0.5 * h
            a0, ta0 = (last.a1, last.ta1) if last is not None else (a1, ta1 - h)
        return HermiteStep(self.t, h, self.q, self.v, q1, v1, a0, a1, ta0, ta1)

    def _energy_guarded(self, fixed_next: NDArray[np.float64] | None) -> bool:
        """Whether this step is checked against the energy bound (adaptive second-order schemes,
        clamps at rest: their work is not booked)."""
        ts = self.scene.time
        return (ts.adaptive and ts.integrator != "implicit_euler"
                and (fixed_next is None or np.array_equal(fixed_next, self.q[self.model.fixed_dofs])))

    def _rest_work(self, h: float, t_eval: float) -> float:
        """Work of what is driven (the rest curvature, scheduled loads) over a step from t to t + h, at
        the step-start q; leaves the time inputs set for t_eval."""
        if not self.control.time_dependent_energy:
            return 0.0
        self.control.drive(self.system, self.t)
        before = self.system.evaluate(self.q, False).energy
        self.control.drive(self.system, self.t + h)
        after = self.system.evaluate(self.q, False).energy
        self.control.drive(self.system, t_eval)
        return after - before

    def mechanical_energy(self) -> float:
        """E (every active energy term) + kinetic at the current state and time."""
        self.control.drive(self.system, self.t)
        return self.system.evaluate(self.q, False).energy + self.kinetic_energy()

    def run(self, until: float | None = None) -> RunStats:
        """Integrate from the current time to ``until`` (default ``time.duration``), the last step
        shortened to land on it; a frame at the start, at the steps ``dersim.frame_clock`` chooses
        (``output.stride``, ``output.every``) and at the end."""
        ts = self.scene.time
        end = ts.duration if until is None else until
        h_max = ts.dt_max if ts.dt_max > 0.0 else math.inf
        if not ts.adaptive:
            h_max = min(h_max, ts.dt)
        order = ORDER[ts.integrator]
        start = wallclock.perf_counter()
        clock = FrameClock(self.scene.output, self.t)
        self._emit_frame()
        try:
            while self.t < end * (1.0 - 1e-12):
                event = bool(getattr(self.on_frame, "event_under_way", False))  # a snap detector's
                h = min(self.h, end - self.t, clock.to_next(self.t, event))
                try:
                    err = self.advance(h)
                except StepFailure as failure:
                    self.stats.rejected += 1
                    too_large = isinstance(failure, ErrorTooLarge)
                    shrink = growth_factor(failure.error, ts.error_tolerance, order) if too_large else 0.5
                    if too_large:
                        self.stats.rejected_error += 1
                    else:
                        self.stats.rejected_newton += 1
                        self.backoff.failed(h)
                    self.h = min(0.5, shrink) * h
                    if self.h < ts.dt_min:
                        raise SimulationError(
                            f"no step succeeds at t = {self.t:.6g}: the step fell below time.dt_min = "
                            f"{ts.dt_min:g} ({failure})") from None
                    continue
                if not np.all(np.isfinite(self.q)):
                    raise SimulationError(f"non-finite state at t = {self.t:.6g}")
                grow = growth_factor(err, ts.error_tolerance, order) if ts.adaptive else 2.0
                self.backoff.accepted()
                self.h = self.backoff.limit(min(h_max, h * grow), h) if h == self.h else self.h
                if clock.due(self.t, self.stats.steps, event) or self.t >= end * (1.0 - 1e-12):
                    self._emit_frame()
                self.progress.update(self.t, self.stats, h)
        finally:
            self.stats.wall_seconds = wallclock.perf_counter() - start
            self.progress.update(self.t, self.stats, self.h, force=True)
            self.progress.close()
        return self.stats

    def _emit_frame(self) -> None:
        self.stats.frames += 1
        if self.on_frame is not None:
            self.on_frame(self)

    # -- geometry for output -------------------------------------------------------------------
    def material_frames(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Material directors d1 (surface normal) and d2 (width) per edge, (E, 3) each."""
        return self.system.material_frames(self.q)


def growth_factor(err: float, tol: float, order: int = 1) -> float:
    """Step-size factor 0.9 (tol/err)^{1/(order+1)} from a local error estimate (clipped to [0.2, 2])."""
    if err <= 0.0:
        return 2.0
    return min(2.0, max(0.2, 0.9 * (tol / err) ** (1.0 / (order + 1))))
