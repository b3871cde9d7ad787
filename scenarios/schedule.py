"""Time schedules of scalar controls (κ20a(t), clamp shortening and rotation).

A :class:`~scenarios.spec.ScheduleSpec` holds knots (t_k, v_k) with strictly increasing t_k. Between
knots the value is interpolated linearly (``smooth = False``) or with the C¹ smoothstep
v_k + (v_{k+1} − v_k)(3x² − 2x³), x = (t − t_k)/(t_{k+1} − t_k), whose slope vanishes at every knot.
Before the first knot and after the last the value is constant. With ``period`` P > 0 the pattern
repeats: t is first mapped to t_0 + ((t − t_0) mod P), so P must be at least t_last − t_0 and the value
stays at v_last from t_last until the next period starts. Times and values carry the units of the
quantity they drive (time nondimensional as in docs/design.md §3).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scenarios.spec import ScheduleSpec


def evaluate_many(schedule: ScheduleSpec, t: ArrayLike) -> NDArray[np.float64]:
    """The schedule's value at every time in ``t`` (any shape; float64 array of the same shape)."""
    times = np.asarray(schedule.times, dtype=np.float64)
    values = np.asarray(schedule.values, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if schedule.period > 0.0:
        t = times[0] + np.mod(t - times[0], schedule.period)
    if times.size == 1:
        return np.full(t.shape, values[0])
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
    x = np.clip((t - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)
    if schedule.smooth:
        x = x * x * (3.0 - 2.0 * x)
    return values[k] + (values[k + 1] - values[k]) * x


def evaluate(schedule: ScheduleSpec, t: float) -> float:
    """The schedule's value at time ``t``."""
    return float(evaluate_many(schedule, t))


def _checked(schedule: ScheduleSpec) -> ScheduleSpec:
    """``schedule`` if its knots are valid (as the scene loader requires), else ValueError."""
    t = schedule.times
    if len(t) != len(schedule.values) or not t or any(b <= a for a, b in zip(t, t[1:])):
        raise ValueError(f"schedule knots must be strictly increasing times with one value each: {schedule}")
    if 0.0 < schedule.period < t[-1] - t[0] or schedule.period < 0.0:
        raise ValueError(f"schedule period must be 0 or at least times[-1] − times[0]: {schedule}")
    return schedule


def constant(value: float) -> ScheduleSpec:
    """A schedule that is ``value`` at all times."""
    return ScheduleSpec(times=(0.0,), values=(float(value),))


def ramp(start: float, end: float, t0: float, t1: float, smooth: bool = False) -> ScheduleSpec:
    """``start`` until t0, then a ramp to ``end`` reached at t1 (> t0), then held."""
    return _checked(ScheduleSpec(times=(float(t0), float(t1)), values=(float(start), float(end)),
                                 smooth=smooth))


def hold_release(peak: float, rise: float, hold: float, fall: float, start: float = 0.0,
                 base: float = 0.0, smooth: bool = False) -> ScheduleSpec:
    """``base`` until ``start``, up to ``peak`` over ``rise``, held for ``hold``, back to ``base`` over
    ``fall`` (all durations > 0 except ``hold`` ≥ 0)."""
    t = [start, start + rise]
    v = [base, peak]
    if hold > 0.0:
        t.append(t[-1] + hold)
        v.append(peak)
    t.append(t[-1] + fall)
    v.append(base)
    return _checked(ScheduleSpec(times=tuple(float(x) for x in t), values=tuple(float(x) for x in v),
                                 smooth=smooth))


def cycle(levels: Sequence[float], ramp_time: float, hold_time: float, smooth: bool = False
          ) -> ScheduleSpec:
    """A periodic schedule visiting ``levels`` in turn: ramp to each over ``ramp_time``, hold it for
    ``hold_time``, and after the last level ramp back to the first; the period is
    len(levels)·(ramp_time + hold_time). E.g. levels (0, +k, 0, −k) switches a bistable annulus back
    and forth."""
    if not levels:
        raise ValueError("cycle: levels must not be empty")
    t: list[float] = [0.0]
    v: list[float] = [float(levels[0])]
    for i, level in enumerate(levels):
        if i > 0:
            t.append(t[-1] + ramp_time)
            v.append(float(level))
        if hold_time > 0.0:
            t.append(t[-1] + hold_time)
            v.append(float(level))
    t.append(t[-1] + ramp_time)
    v.append(float(levels[0]))
    return _checked(ScheduleSpec(times=tuple(t), values=tuple(v), smooth=smooth, period=t[-1]))
