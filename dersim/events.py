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

The event is a "snap" when the state's label changed, otherwise a "transient" (the energy alone cannot
tell: releasing an actuation lowers ε without any snap). A state's identity only changes in a snap, so labels are asked for
(through ``label``, which may be costly: an actuated state is labelled by releasing its actuation, see
``dersim.labels.released_label``) only when the detector starts and after each snap has settled.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


def _kappa_value(kappa20a: list[float]) -> float | list[float]:
    return kappa20a[0] if len(kappa20a) == 1 else kappa20a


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

    def update(self, t: float, kinetic: float, elastic: float, kappa20a: np.ndarray,
               label: Callable[[], str]) -> dict | None:
        """Feed one frame; return the finished event (a JSON-able dict) or None."""
        kappa = [float(k) for k in kappa20a]
        if not self._primed:
            self._primed = True
            self._label, self._elastic_rest = label(), elastic
            self._window = [(t, kappa, elastic, kinetic)]
            return None
        self._window.append((t, kappa, elastic, kinetic))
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

    def _finish(self, t: float, elastic: float, label: Callable[[], str]) -> dict:
        self.moving = False
        peak = max(range(len(self._window)), key=lambda i: self._window[i][3])
        onset = max(range(peak + 1), key=lambda i: self._window[i][2])
        t_onset, kappa_onset, elastic_onset, _ = self._window[onset]
        new_label = label()
        kind = "snap" if new_label != self._label else "transient"
        event = {"t": t_onset, "kind": kind, "kappa20a": _kappa_value(kappa_onset),
                 "from": self._label, "to": new_label, "t_settled": t,
                 "kappa20a_trigger": _kappa_value(self._trigger),
                 "t_peak": self._window[peak][0], "kappa20a_peak": _kappa_value(self._window[peak][1]),
                 "peak_kinetic": self._window[peak][3], "elastic_before": self._elastic_rest,
                 "elastic_onset": elastic_onset, "elastic_after": elastic}
        self._label, self._elastic_rest = new_label, elastic
        self._window = [self._window[-1]]
        return event
