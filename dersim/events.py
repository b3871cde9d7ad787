"""Snap detection: the rod leaves the neighbourhood of one equilibrium and settles near another.

The detector watches the kinetic energy K and the elastic energy ε at every output frame. The rod is
*at rest* while K < ``rest_fraction``·ε_ref and *moving* once K > ``snap_fraction``·ε_ref, with ε_ref
the elastic energy the last time it was at rest (floored at ``energy_floor``). A snap starts at the
first moving frame (its time and κ20a are the event's ``t`` and ``kappa20a``, the dynamic onset); it
ends when the rod has been at rest for ``settle_time`` (and at least two frames) without moving again. The event is a "snap" when
the state label changed or ε dropped by more than ``drop_fraction``·ε_ref, otherwise a "transient".
Labels are those of ``dersim.labels`` (rigid-motion invariant).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class SnapDetector:
    rest_fraction: float = 1e-5
    snap_fraction: float = 1e-3
    settle_time: float = 1.0
    drop_fraction: float = 1e-2
    energy_floor: float = 1e-8
    moving: bool = False
    _label: str = ""
    _elastic_rest: float = 0.0
    _onset: dict = field(default_factory=dict)
    _peak: float = 0.0
    _quiet_since: float | None = None
    _quiet_frames: int = 0
    _primed: bool = False

    def update(self, t: float, kinetic: float, elastic: float, kappa20a: np.ndarray,
               label: Callable[[], str]) -> dict | None:
        """Feed one frame; return the finished event (a JSON-able dict) or None."""
        ref = max(self._elastic_rest, self.energy_floor)
        if not self._primed:
            self._primed = True
            self._label, self._elastic_rest = label(), elastic
            return None
        if not self.moving:
            if kinetic > self.snap_fraction * ref:
                self.moving = True
                self._quiet_since, self._quiet_frames = None, 0
                self._peak = kinetic
                self._onset = {"t": t, "kappa20a": [float(k) for k in kappa20a]}
            elif kinetic < self.rest_fraction * ref:
                self._elastic_rest = elastic
            return None
        self._peak = max(self._peak, kinetic)
        if kinetic < self.rest_fraction * ref:
            self._quiet_since = t if self._quiet_since is None else self._quiet_since
            self._quiet_frames += 1
        else:
            self._quiet_since, self._quiet_frames = None, 0
        if self._quiet_frames < 2 or t - self._quiet_since < self.settle_time:
            return None
        self.moving = False
        drop = self._elastic_rest - elastic
        new_label = label()
        changed = new_label != self._label
        kind = "snap" if changed or drop > self.drop_fraction * ref else "transient"
        k20a = self._onset["kappa20a"]
        event = {"t": self._onset["t"], "kind": kind,
                 "kappa20a": k20a[0] if len(k20a) == 1 else k20a,
                 "from": self._label, "to": new_label, "t_settled": t,
                 "elastic_before": self._elastic_rest, "elastic_after": elastic,
                 "peak_kinetic": self._peak}
        self._label, self._elastic_rest = new_label, elastic
        return event
