"""Slow-ramp experiments: the dynamic snap onset of an actuated scene at a given ramp rate.

A scene's actuation schedules are replaced by a settling hold at κ20a = 0 (``settle`` time units, so
that an initial state mapped from the continuum statics relaxes onto the discrete equilibrium), one
linear ramp of κ20a from 0 to ``kappa_max`` at ``rate`` (radians of added turning per unit time), then
a hold while the rod settles. The snap detector
of ``dersim.events`` reports the onset (where the rod leaves its branch: the elastic-energy maximum
before the kinetic-energy peak) and the settled state. Frames are taken at every accepted step and the
onset is located between steps by dense output (``dersim.events``), so ``RampResult.onset_kappa20a``
is κ20a(t) at the located energy maximum, not at a step. Near a saddle-node the onset lags the static
fold by ∝ rate^{2/3}, so ``extrapolate_onset`` fits κ_onset(r) = κ_0 + c r^{2/3} over several rates and returns κ_0.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import curve_fit
from scipy.stats import t as student_t

from dersim.events import SimulationDense, SnapDetector
from dersim.labels import released_label
from dersim.simulation import Simulation
from scenarios.spec import Scene, ScheduleSpec


@dataclass
class RampResult:
    """One ramp run: the first snap's onset κ20a (radians; the elastic-energy maximum before the
    kinetic peak, located between steps) and time, labels, and the settled state."""

    rate: float
    onset_kappa20a: float | None
    onset_t: float | None
    from_label: str
    to_label: str
    settled_elastic: float
    settled_kappa20a: float
    q: NDArray[np.float64]
    d1: NDArray[np.float64]  # (E, 3): the reference directors the twist angles of q are measured from
    steps: int
    rejected: int
    wall_seconds: float
    trace: NDArray[np.float64]  # (frames, 3): κ20a, ε, kinetic


@dataclass(frozen=True)
class Approach:
    """Fast stretches around the measured ramp: κ20a goes 0 → ``kappa`` at ``rate``, is held for
    ``hold`` (the transient decays), ramps on at the measured rate to ``kappa_max``, and then (if
    ``finish`` is given) on to ``finish`` at ``rate`` again. The delay of a slow passage depends on the
    rate at which the instability is crossed, so the fast stretches save time without changing the
    onset, as long as ``kappa`` lies safely before it and ``kappa_max`` safely after it."""

    kappa: float
    rate: float = 1.0
    hold: float = 3.0
    finish: float | None = None


def ramp_scene(scene: Scene, rate: float, kappa_max: float, hold: float, settle: float = 0.0,
               approach: Approach | None = None) -> Scene:
    """The scene with every actuated segment held at 0 for ``settle``, driven 0 → kappa_max at
    ``rate`` (after the ``approach``, if given), then held for ``hold``."""
    if not scene.actuation:
        raise ValueError(f"scene {scene.name!r} has no [[actuation]] segment to ramp")
    if rate <= 0.0:
        raise ValueError(f"ramp rate = {rate!r} must be positive")
    times, values = [0.0], [0.0]
    if settle > 0.0:
        times.append(settle)
        values.append(0.0)
    if approach is not None:
        if not 0.0 < approach.kappa / kappa_max < 1.0:
            raise ValueError(f"approach to κ20a = {approach.kappa}: must lie between 0 and {kappa_max}")
        times += [times[-1] + abs(approach.kappa) / approach.rate, times[-1] + abs(approach.kappa)
                  / approach.rate + approach.hold]
        values += [approach.kappa, approach.kappa]
    times.append(times[-1] + abs(kappa_max - values[-1]) / rate)
    values.append(kappa_max)
    if approach is not None and approach.finish is not None:
        times.append(times[-1] + abs(approach.finish - kappa_max) / approach.rate)
        values.append(approach.finish)
    schedule = ScheduleSpec(times=tuple(times), values=tuple(values))
    actuation = tuple(dataclasses.replace(seg, kappa20a=schedule) for seg in scene.actuation)
    time = dataclasses.replace(scene.time, duration=times[-1] + hold)
    output = dataclasses.replace(scene.output, stride=1, logs=())
    return dataclasses.replace(scene, actuation=actuation, time=time, output=output)


@dataclass(frozen=True)
class Refinement:
    """Fixed steps of ``h`` on [``t_from``, ``t_to``] (the ramp scene's time), the scene's own steps
    elsewhere: the snap's escape from its branch takes ~0.01 time units (onset to kinetic peak on the
    one-crease switch), which steps of 0.01 do not resolve, while the slow passage before it is resolved."""

    t_from: float
    t_to: float
    h: float


def run_ramp(scene: Scene, rate: float, kappa_max: float, hold: float, settle: float = 5.0,
             approach: Approach | None = None, start: tuple[NDArray, NDArray] | None = None,
             refine: Refinement | None = None) -> RampResult:
    """Run one ramp and return its first snap (None onsets when it never snaps) — with an
    ``approach``, its first departure from the branch on the measured ramp, a snap or a transient (a
    jump to a state of the same name). The detector starts watching when the settling hold ends. ``start`` = (q, d1) replaces the scene's initial
    state (d1 (E, 3) the directors the twist angles of q are measured from); ``refine`` integrates one
    time window at other (fixed) steps."""
    if start is not None:  # the initial state is replaced at once: build the cheapest one
        scene = dataclasses.replace(scene, initial=dataclasses.replace(scene.initial, shape="circle",
                                                                       perturbation=0.0))
    sim = Simulation(ramp_scene(scene, rate, kappa_max, hold, settle, approach))
    if start is not None:  # copies: the caller's start must be the same for every ramp it runs
        sim.reset_state(np.array(start[0], dtype=np.float64), None, np.array(start[1], dtype=np.float64))
    dense = SimulationDense(sim)
    detector = SnapDetector()
    events: list[dict] = []
    trace: list[tuple[float, float, float]] = []
    last_t = [-math.inf]

    def observe(s: Simulation) -> None:
        if s.t < settle or (trace and s.t <= last_t[0]):  # a run resumed at a window's edge: seen
            return
        last_t[0] = s.t
        energies = s.energies()
        kappa = s.control.kappa20a(s.t)
        trace.append((float(kappa[0]), energies["elastic"], energies["kinetic"]))
        event = detector.update(s.t, energies["kinetic"], energies["elastic"], kappa,
                                lambda: released_label(s), dense)
        if event is not None:
            events.append(event)

    sim.on_frame = observe
    if refine is None:
        stats = sim.run()
    else:
        own = sim.scene
        wall = sim.run(until=refine.t_from).wall_seconds
        sim.scene = dataclasses.replace(own, time=dataclasses.replace(own.time, dt=refine.h, dt_max=refine.h,
                                                                      adaptive=False))
        sim.h = refine.h
        wall += sim.run(until=refine.t_to).wall_seconds
        sim.scene, sim.h = own, min(own.time.dt, own.time.dt_max or own.time.dt)
        stats = sim.run()
        stats.wall_seconds += wall
    snap = next((e for e in events if e["kind"] == "snap" or (approach is not None and _beyond(e, approach))),
                None)
    final = released_label(sim) if snap is None else ""
    onset = None if snap is None else np.ravel(snap["kappa20a"])[0]  # every segment shares the ramp
    return RampResult(rate=rate, onset_kappa20a=None if onset is None else float(onset),
                      onset_t=None if snap is None else snap["t"],
                      from_label=snap["from"] if snap else final,
                      to_label=snap["to"] if snap else final,
                      settled_elastic=sim.energies()["elastic"],
                      settled_kappa20a=float(sim.control.kappa20a(sim.t)[0]), q=sim.q.copy(),
                      d1=sim.system.frames.reference.u.numpy().copy(),
                      steps=stats.steps, rejected=stats.rejected, wall_seconds=stats.wall_seconds,
                      trace=np.array(trace))


@dataclass
class DelayLaw:
    """κ_onset(r) = κ_0 + c r^p fitted to onsets at rates r; ``p`` is free (the saddle-node normal form
    gives 2/3, a noise-seeded pitchfork 1/2). Units: κ in radians, r in radians per time unit.

    ``*_error`` are standard errors from the fit's covariance scaled by the residual variance
    (Σ residual² / ``dof``, ``dof`` = rates − 3), ``*_confidence_95`` the half-widths of the 95 %
    Student-t intervals with ``dof`` degrees of freedom (few rates: t = 4.30 at dof 2, 3.18 at dof 3),
    ``residuals`` onset − law per rate (in the order given). With ``sigma`` (each onset's own absolute
    error, e.g. its step error) the fit is weighted by it, ``chi2`` = Σ (residual/σ)², and
    ``*_error_from_sigma`` propagate the σ alone (absolute): where χ²/dof ≫ 1 the scatter is not the
    onsets' error but a law that does not fit them."""

    kappa0: float
    c: float
    p: float
    kappa0_error: float
    c_error: float
    p_error: float
    residual_rms: float
    residuals: list[float] = field(default_factory=list)
    dof: int = 0
    kappa0_confidence_95: float = math.nan
    p_confidence_95: float = math.nan
    chi2: float | None = None
    kappa0_error_from_sigma: float | None = None
    p_error_from_sigma: float | None = None


def fit_delay_law(rates: NDArray[np.float64], onsets: NDArray[np.float64],
                  sigma: NDArray[np.float64] | None = None) -> DelayLaw:
    """Nonlinear least squares for κ_0, c, p (at least four rates); p starts at 2/3 and is bounded to
    (0.05, 3). ``sigma``: the onsets' absolute errors, to weight the fit and report χ² (``DelayLaw``)."""
    r = np.asarray(rates, dtype=np.float64)
    k = np.asarray(onsets, dtype=np.float64)
    if r.size < 4:
        raise ValueError(f"a delay law with free exponent needs at least 4 rates, got {r.size}")
    k0, c = extrapolate_onset(r, k)
    law = lambda rr, a, b, p: a + b * rr ** p  # noqa: E731
    lo = [-np.inf, -np.inf, 0.05]
    hi = [np.inf, np.inf, 3.0]
    weights = None if sigma is None else np.maximum(np.asarray(sigma, dtype=np.float64), 1e-300)
    popt, pcov = curve_fit(law, r, k, p0=[k0, c, 2.0 / 3.0], sigma=weights, bounds=(lo, hi), maxfev=20000)
    res = k - law(r, *popt)
    dof = int(r.size - 3)
    # curve_fit scales the covariance by the weighted residual variance: the standard errors of the fit
    err = np.sqrt(np.clip(np.diag(pcov), 0.0, None))
    t95 = float(student_t.ppf(0.975, dof))
    out = DelayLaw(kappa0=float(popt[0]), c=float(popt[1]), p=float(popt[2]), kappa0_error=float(err[0]),
                   c_error=float(err[1]), p_error=float(err[2]),
                   residual_rms=float(np.sqrt(np.mean(res ** 2))), residuals=[float(x) for x in res], dof=dof,
                   kappa0_confidence_95=t95 * float(err[0]), p_confidence_95=t95 * float(err[2]))
    if weights is not None:
        chi2 = float(np.sum((res / weights) ** 2))
        scale = chi2 / dof if chi2 > 0.0 else 1.0
        absolute = np.sqrt(np.clip(np.diag(pcov), 0.0, None) / scale)
        out.chi2, out.kappa0_error_from_sigma, out.p_error_from_sigma = chi2, float(absolute[0]), float(absolute[2])
    return out


def _beyond(event: dict, approach: Approach) -> bool:
    """Whether an event (a snap, or a transient: the rod left its branch for one of the same name) set
    off past the fast approach, i.e. on the measured ramp."""
    return abs(float(np.ravel(event["kappa20a"])[0])) > abs(approach.kappa)


def extrapolate_onset(rates: NDArray[np.float64], onsets: NDArray[np.float64]
                      ) -> tuple[float, float]:
    """Least-squares κ_0, c of κ_onset = κ_0 + c r^{2/3} (the slow passage through a saddle-node)."""
    r = np.asarray(rates, dtype=np.float64)
    k = np.asarray(onsets, dtype=np.float64)
    A = np.stack([np.ones_like(r), r ** (2.0 / 3.0)], axis=1)
    (k0, c), *_ = np.linalg.lstsq(A, k, rcond=None)
    return float(k0), float(c)
