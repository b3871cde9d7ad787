"""Snap detection: the rod leaves the neighbourhood of one equilibrium and settles near another.

The detector watches the kinetic energy K and the elastic energy ε at every output frame. With
ε_ref = max(ε at the last rest, ε now), the rod is *moving* once K > ``snap_fraction``·ε_ref and *at rest*
again when K < ``rest_fraction``·ε_ref has held for ``settle_time`` (and at least two frames).

The onset of a snap is where the rod leaves its branch: the frame of largest ε between the previous
settled state and the kinetic-energy peak. Along a branch driven towards its loss of stability ε rises;
at the snap it falls as energy turns kinetic. This is scale-free — a fast ramp whose quasi-static
motion alone crosses the kinetic threshold still reports its onset at the energy maximum — and tends
to the static fold or branch point as the ramp slows. The event's ``t`` and ``kappa20a`` are the
onset's; ``kappa20a_trigger`` is κ20a where K first crossed the threshold.

**Location in time.** With ``dense`` (``SimulationDense``: frames at every accepted step, and each step's
dense output from ``dersim.dense``: q(t), v(t) from q, v and the scheme's own accelerations at both
ends), the onset and the kinetic peak are located between steps: when a frame is a discrete running
maximum of ε (or of K) and the next frame is lower, ε(t) = ε(q(t); κ̄(t)) (or K(t) = ½ v(t)ᵀ M v(t))
is maximised over the two steps around it (bounded Brent, to 10⁻⁷ of the step), and ``t``,
``kappa20a`` (κ20a(t) of the schedule, exact), ``elastic_onset``, ``t_peak``, ``kappa20a_peak``,
``peak_kinetic`` are the located values; ``t_frame``, ``kappa20a_frame`` and ``t_peak_frame`` keep the
frame-resolved ones and ``located`` says which ("dense" or "frame"). q(t), v(t) and dv/dt keep the
integrator's order (second under generalized-α and midpoint, first under implicit Euler), so the
located onset and the peak's time and height converge at that order whatever the step (a maximum of
K needs dv/dt: the cubic of q alone leaves it O(h) off and puts the peak on a step node).
``peak_positions`` holds the vertex positions (N, 3) at the last finished event's kinetic peak (the
dense output's where it was located, else None).

The event is a "snap" when the state's label changed, otherwise a "transient" (the energy alone cannot
tell: releasing an actuation lowers ε without any snap). A state's identity only changes in a snap, so labels are asked for
(through ``label``, which may be costly: an actuated state is labelled by releasing its actuation, see
``dersim.labels.released_label``) only when the detector starts and after each snap has settled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from scipy.optimize import minimize_scalar

#: Relative position tolerance (of the step) of the maximisation between steps.
LOCATE_XTOL = 1e-7


def _kappa_value(kappa20a: list[float]) -> float | list[float]:
    return kappa20a[0] if len(kappa20a) == 1 else kappa20a


class SimulationDense:
    """Dense output of a running ``dersim.simulation.Simulation`` for the detector: its last two
    accepted steps (``steps``), ε and K between steps (``energies``) and the schedule's κ20a(t)."""

    def __init__(self, sim: Any) -> None:
        self.sim = sim

    @property
    def steps(self) -> list:
        return list(self.sim.steps)

    def energies(self, step: Any, t: float) -> tuple[float, float]:
        return self.sim.dense_energies(step, t)

    def kappa20a(self, t: float) -> list[float]:
        return [float(k) for k in self.sim.control.kappa20a(t)]

    def positions(self, step: Any, t: float) -> np.ndarray:
        """Vertex positions (N, 3) of the dense output of ``step`` at t."""
        return self.sim.model.positions(step.q(t)).copy()


def _maximise(f: Callable[[float], float], intervals: list[tuple[float, float]]) -> tuple[float, float]:
    """(t, f(t)) of the largest value of f over the closed intervals (bounded Brent on each)."""
    best_t, best_f = math.nan, -math.inf
    for a, b in intervals:
        res = minimize_scalar(lambda x: -f(x), bounds=(a, b), method="bounded",
                              options={"xatol": LOCATE_XTOL * (b - a)})
        for t in (a, float(res.x), b):
            value = f(t)
            if value > best_f:
                best_t, best_f = t, value
    return best_t, best_f


@dataclass
class SnapDetector:
    rest_fraction: float = 1e-5
    snap_fraction: float = 1e-3
    settle_time: float = 1.0
    energy_floor: float = 1e-8
    moving: bool = False
    _label: str = ""
    _elastic_rest: float = 0.0
    _window: list[tuple[float, list[float], float, float]] = field(default_factory=list)
    _trigger: list[float] = field(default_factory=list)
    _quiet_since: float | None = None
    _quiet_frames: int = 0
    _primed: bool = False
    _located: dict[tuple[int, int], tuple[float, list[float], float, np.ndarray | None]] = field(
        default_factory=dict)
    _running: list[float] = field(default_factory=lambda: [-math.inf, -math.inf])
    peak_positions: np.ndarray | None = None

    def update(self, t: float, kinetic: float, elastic: float, kappa20a: np.ndarray,
               label: Callable[[], str], dense: SimulationDense | None = None) -> dict | None:
        """Feed one frame; return the finished event (a JSON-able dict) or None. ``dense``: the
        simulation's dense output, for frames taken at every accepted step (module docstring)."""
        kappa = [float(k) for k in kappa20a]
        if not self._primed:
            self._primed = True
            self._label, self._elastic_rest = label(), elastic
            self._window = [(t, kappa, elastic, kinetic)]
            self._located, self._running = {}, [-math.inf, -math.inf]
            return None
        self._window.append((t, kappa, elastic, kinetic))
        self._locate(dense)
        ref = max(self._elastic_rest, elastic, self.energy_floor)
        if not self.moving:
            if kinetic > self.snap_fraction * ref:
                self.moving = True
                self._quiet_since, self._quiet_frames = None, 0
                self._trigger = kappa
            elif kinetic < self.rest_fraction * ref:
                self._elastic_rest = elastic
            return None
        if kinetic < self.rest_fraction * ref:
            self._quiet_since = t if self._quiet_since is None else self._quiet_since
            self._quiet_frames += 1
        else:
            self._quiet_since, self._quiet_frames = None, 0
        if self._quiet_frames < 2 or t - self._quiet_since < self.settle_time:
            return None
        return self._finish(t, elastic, label)

    def _locate(self, dense: SimulationDense | None) -> None:
        """Locate between steps a running maximum of ε (column 2) or K (column 3) at the frame before
        last, when the two last steps of ``dense`` are exactly the two frame intervals around it."""
        w, j = self._window, len(self._window) - 1
        if j < 2:
            for col in (2, 3):
                self._running[col - 2] = max(self._running[col - 2], w[0][col])
            return
        steps = dense.steps if dense is not None else []
        for col in (2, 3):
            prev, mid, last = w[j - 2][col], w[j - 1][col], w[j][col]
            is_max = mid > self._running[col - 2] and mid > prev and mid >= last
            self._running[col - 2] = max(self._running[col - 2], prev)
            if not is_max or len(steps) < 2:
                continue
            a, b = steps[-2], steps[-1]
            span = b.t1 - a.t0
            if not (abs(a.t0 - w[j - 2][0]) <= 1e-12 * span and abs(b.t1 - w[j][0]) <= 1e-12 * span):
                continue
            def value(x: float, col: int = col) -> float:
                step = a if x <= a.t1 else b
                return dense.energies(step, x)[col - 2]
            t_best, v_best = _maximise(value, [(a.t0, a.t1), (b.t0, b.t1)])
            at = dense.positions(a if t_best <= a.t1 else b, t_best) if col == 3 else None
            self._located[(j - 1, col)] = (t_best, dense.kappa20a(t_best), v_best, at)

    def _finish(self, t: float, elastic: float, label: Callable[[], str]) -> dict:
        self.moving = False
        peak = max(range(len(self._window)), key=lambda i: self._window[i][3])
        onset = max(range(peak + 1), key=lambda i: self._window[i][2])
        t_onset, kappa_onset, elastic_onset, _ = self._window[onset]
        t_peak, kappa_peak, k_peak = self._window[peak][0], self._window[peak][1], self._window[peak][3]
        frame = {"t_frame": t_onset, "kappa20a_frame": _kappa_value(kappa_onset), "t_peak_frame": t_peak}
        located = (onset, 2) in self._located and (peak, 3) in self._located
        self.peak_positions = None
        if located:
            t_onset, kappa_onset, elastic_onset, _ = self._located[(onset, 2)]
            t_peak, kappa_peak, k_peak, self.peak_positions = self._located[(peak, 3)]
        new_label = label()
        kind = "snap" if new_label != self._label else "transient"
        event = {"t": t_onset, "kind": kind, "kappa20a": _kappa_value(kappa_onset),
                 "from": self._label, "to": new_label, "t_settled": t,
                 "kappa20a_trigger": _kappa_value(self._trigger),
                 "t_peak": t_peak, "kappa20a_peak": _kappa_value(kappa_peak),
                 "peak_kinetic": k_peak, "elastic_before": self._elastic_rest,
                 "elastic_onset": elastic_onset, "elastic_after": elastic,
                 "located": "dense" if located else "frame", **frame}
        self._label, self._elastic_rest = new_label, elastic
        last = self._window[-1]
        self._window = [last]
        self._located, self._running = {}, [last[2], last[3]]
        return event
