"""Fixed-pattern sparse assembly.

The CSR pattern is computed once, as the union of every active effect's DoF stencils plus the full
diagonal (so inertia, damping or clamp rows can be added in place).  Each effect gets an int32 map
``positions[s, i, j]`` → index into the CSR data array, so its kernel ``wp.atomic_add``-s Hessian
entries straight into the data; gradients go into a dense array and energies into one float64 slot per
effect.  On the CPU, :meth:`Assembly.csr` is a scipy view that shares the data array (zero-copy).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import warp as wp

from dersim.effects.base import Buffers, Effect, fused_terms


class Assembly:
    """CSR pattern and buffers for a list of bound effects.

    Attributes:
        n_dof: matrix size.
        effects: the effects, in energy-slot order.
        indptr: (n_dof+1,) int32.  indices: (nnz,) int32 column indices, sorted within each row.
        diagonal: (n_dof,) int32 data positions of the diagonal entries.
    """

    def __init__(self, n_dof: int, effects: list[Effect], device: str | None = None):
        self.n_dof = int(n_dof)
        self.effects = list(effects)
        self.device = wp.get_device(device)
        self._host_views: dict[int, tuple] = {}
        n = self.n_dof
        keys = [np.arange(n, dtype=np.int64) * (n + 1)]  # the diagonal
        self._keys: dict[int, np.ndarray] = {}
        for eff in self.effects:
            dofs = eff.dof_stencils()
            if dofs is None or len(dofs) == 0:
                continue
            d = np.asarray(dofs, dtype=np.int64)
            if d.min() < 0 or d.max() >= n:
                raise ValueError(f"effect {eff.name!r} has DoFs outside [0, {n})")
            k = d[:, :, None] * n + d[:, None, :]
            self._keys[id(eff)] = k
            keys.append(k.ravel())
        allk = np.unique(np.concatenate(keys))
        rows = allk // n
        self.indices = (allk % n).astype(np.int32)
        self.indptr = np.searchsorted(rows, np.arange(n + 1)).astype(np.int32)
        self.nnz = len(allk)
        self._all_keys = allk
        self.diagonal = np.searchsorted(allk, keys[0]).astype(np.int32)
        for slot, eff in enumerate(self.effects):
            eff.bind(self, slot)
        self._keys.clear()
        self.fused = fused_terms(self.effects)

    def positions(self, effect: Effect) -> np.ndarray | None:
        """(n_stencils, n_local, n_local) int32 CSR data positions of effect's stencils (at bind)."""
        k = self._keys.get(id(effect))
        if k is None:
            return None
        return np.searchsorted(self._all_keys, k).astype(np.int32)

    def new_buffers(self) -> Buffers:
        """Zeroed output buffers for this pattern."""
        dev = self.device
        return Buffers(energy=wp.zeros(max(len(self.effects), 1), dtype=wp.float64, device=dev),
                       grad=wp.zeros(self.n_dof, dtype=wp.float64, device=dev),
                       hess=wp.zeros(self.nnz, dtype=wp.float64, device=dev))

    def launchers(self, effects: list[Effect] | None = None) -> list:
        """What evaluates ``effects`` (default: all), in order: each fused launcher
        (``dersim.effects.base.FUSED_EFFECTS``) whose members are all asked for, in their place, then
        the other effects. Each has ``accumulate(geometry, rest_kappa, buffers, hessian)`` and
        ``capturable``."""
        active = self.effects if effects is None else effects
        out, done = [], []
        for fused in self.fused:
            if all(any(m is a for a in active) for m in fused.members):
                out.append(fused)
                done.extend(fused.members)
        return out + [e for e in active if not any(e is d for d in done)]

    def evaluate(self, geometry, rest_kappa, buffers: Buffers, hessian: bool = True,
                 effects: list[Effect] | None = None) -> Buffers:
        """Zero ``buffers`` and accumulate the given effects (default: all) at ``geometry``."""
        self.zero(buffers)
        for launcher in self.launchers(effects):
            launcher.accumulate(geometry, rest_kappa, buffers, hessian)
        return buffers

    def zero(self, buffers: Buffers) -> None:
        """``buffers.zero()``; on the CPU through cached numpy views of the same memory (a numpy fill is
        a few hundred ns where each Warp ``zero_`` costs several µs of Python, three per evaluation)."""
        if not self.device.is_cpu:
            buffers.zero()
            return
        hit = self._host_views.get(id(buffers))
        if hit is None or hit[0] is not buffers:
            hit = (buffers, buffers.energy.numpy(), buffers.grad.numpy(), buffers.hess.numpy())
            self._host_views[id(buffers)] = hit  # keeps buffers alive, so its id is not reused
        for view in hit[1:]:
            view.fill(0.0)

    def csr(self, buffers: Buffers) -> sp.csr_matrix:
        """scipy CSR matrix over buffers.hess (shares memory on the CPU; a copy elsewhere)."""
        data = buffers.hess.numpy()
        m = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n_dof, self.n_dof),
                          copy=False)
        return m

    def energies(self, buffers: Buffers) -> dict[str, float]:
        """Per-effect energies {name: value} from buffers.energy."""
        e = buffers.energy.numpy()
        return {eff.name: float(e[i]) for i, eff in enumerate(self.effects)}
