"""Finite-difference checks that assert (STYLE item 9).

Central differences D(ε) along random directions δ, over an ε sweep ε_k = ε_0 · 2^−k:

    gradient:  [E(q + εδ) − E(q − εδ)] / 2ε        vs  g(q)·δ
    Hessian:   [g(q + εδ) − g(q − εδ)] / 2ε        vs  H(q) δ

The central difference's error is c₂ε² + c₄ε⁴ + … (c₂ = f‴·δ³/6 for the gradient check); it is
measured relative to the linear prediction |g·δ| (or |Hδ|), which a random direction nearly
orthogonal to g makes small while c₂ keeps the configuration's size, so the sweep may end before
the ε² term falls below ``rtol``. Each pair of neighbouring steps therefore also gives the Richardson
extrapolation R(ε) = [4 D(ε/2) − D(ε)] / 3 (error O(ε⁴), the five-point stencil); like D it converges
to the true derivative, so a wrong derivative leaves the same bias in both. Its error counts with
its own estimate |R(ε) − R(ε/2)| added, so a truncation term that happens to cancel a wrong
derivative's bias at one ε does not pass.

The check passes when the best relative error over the sweep (central or extrapolated) is below
``rtol`` and the central error falls at second order (a fitted log-log slope ≥ ``min_order`` over the
sweep's truncation-dominated part), or is at round-off level already at the largest ε (the function
is locally quadratic/linear).

The DoF vector is perturbed *in place* (so callables that read a shared array, such as a Warp array
behind a numpy view, see the perturbation) and restored bit for bit afterwards; the check asserts that.
Frame-dependent energies must transport their frames from the same base state in every evaluation:
with :class:`dersim.frames.FrameTracker` that means calling ``update`` (never ``commit``) inside the
callables, after the tracker was committed at the base configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np


@dataclass
class FDReport:
    """Outcome of one check: per direction the ε sweep, relative errors and fitted order."""

    eps: np.ndarray
    rel_err: list[np.ndarray] = field(default_factory=list)
    order: list[float] = field(default_factory=list)
    #: per direction, |R(ε_k) − prediction| + |R(ε_k) − R(ε_{k+1})| (relative), k < n − 2
    rel_err_extrapolated: list[np.ndarray] = field(default_factory=list)

    @property
    def best(self) -> float:
        """Worst over directions of the best relative error over ε (central or extrapolated)."""
        return max(min(float(np.min(r)), float(np.min(x, initial=np.inf)))
                   for r, x in zip(self.rel_err, self.rel_err_extrapolated))


def _directions(n: int, n_dirs: int, rng, mask) -> list[np.ndarray]:
    out = []
    for _ in range(n_dirs):
        d = rng.standard_normal(n)
        if mask is not None:
            d *= mask
        out.append(d / np.linalg.norm(d))
    return out


def _fitted_order(eps: np.ndarray, err: np.ndarray, floor: float) -> float:
    """Slope of log err vs log ε over the leading points before round-off takes over."""
    k = 1
    while k < len(err) and err[k] > 10.0 * floor and err[k] < err[k - 1]:
        k += 1
    if k < 3:
        return float("nan")
    return float(np.polyfit(np.log(eps[:k]), np.log(err[:k]), 1)[0])


def _sweep(fun, lin, q, d, eps, scale):
    """Relative errors against the linear prediction lin of the central differences of fun along d at
    each ε, and of their Richardson extrapolations over neighbouring ε (ε_{k+1} = ε_k / 2)."""
    q0 = q.copy()
    central = []
    try:
        for h in eps:
            q[:] = q0 + h * d
            fp = np.array(fun(q), dtype=np.float64, copy=True)
            q[:] = q0 - h * d
            fm = np.array(fun(q), dtype=np.float64, copy=True)
            central.append(np.atleast_1d((fp - fm) / (2.0 * h)))
    finally:
        q[:] = q0
    assert np.array_equal(q, q0), "finite differences did not restore the DoFs"
    lin = np.atleast_1d(lin)
    rel = np.array([np.linalg.norm(c - lin) for c in central]) / scale
    richardson = [(4.0 * b - a) / 3.0 for a, b in zip(central, central[1:])]
    extrapolated = np.array([np.linalg.norm(r - lin) + np.linalg.norm(r - r_next)
                             for r, r_next in zip(richardson, richardson[1:])]) / scale
    return rel, extrapolated


def _check(fun, lin_of, q, n_dirs, eps0, n_eps, rtol, min_order, rng, mask, what):
    rng = np.random.default_rng(rng)
    eps = eps0 * 0.5 ** np.arange(n_eps)
    report = FDReport(eps=eps)
    for d in _directions(len(q), n_dirs, rng, mask):
        lin = np.array(lin_of(d), dtype=np.float64)
        scale = max(np.linalg.norm(np.atleast_1d(lin)), 1e-300)
        rel, extrapolated = _sweep(fun, lin, q, d, eps, scale)
        order = _fitted_order(eps, rel, floor=1e-13)
        report.rel_err.append(rel)
        report.rel_err_extrapolated.append(extrapolated)
        report.order.append(order)
        best = min(rel.min(), extrapolated.min(initial=np.inf))
        assert best < rtol, (f"{what}: best relative error {best:.3e} ≥ {rtol:g}; sweep {rel}; "
                             f"extrapolated {extrapolated}")
        exact = rel[0] < 1e-11  # already at round-off: locally polynomial of low degree
        assert exact or order >= min_order, (
            f"{what}: fitted order {order:.2f} < {min_order}; sweep {rel}")
    return report


def check_gradient(energy: Callable[[np.ndarray], float], gradient: Callable[[np.ndarray], np.ndarray],
                   q: np.ndarray, *, n_dirs: int = 3, eps0: float = 1e-2, n_eps: int = 8,
                   rtol: float = 1e-6, min_order: float = 1.8, rng=0, mask=None) -> FDReport:
    """Assert that ``gradient(q)`` matches central differences of ``energy`` along random directions.

    q: (n,) float64, perturbed in place and restored.  mask: optional (n,) 0/1 weights restricting
    the directions (e.g. to free DoFs).
    """
    g0 = np.array(gradient(q), dtype=np.float64, copy=True)
    return _check(energy, lambda d: g0 @ d, q, n_dirs, eps0, n_eps, rtol, min_order, rng, mask,
                  "gradient")


def check_hessian(gradient: Callable[[np.ndarray], np.ndarray], hessian: Callable[[np.ndarray], object],
                  q: np.ndarray, *, n_dirs: int = 3, eps0: float = 1e-2, n_eps: int = 8,
                  rtol: float = 1e-6, min_order: float = 1.8, rng=0, mask=None) -> FDReport:
    """Assert that ``hessian(q)`` (dense or scipy sparse) matches central differences of
    ``gradient`` along random directions.  Same conventions as :func:`check_gradient`."""
    H0 = hessian(q)
    H0 = H0.copy() if hasattr(H0, "copy") else np.array(H0)
    return _check(gradient, lambda d: H0 @ d, q, n_dirs, eps0, n_eps, rtol, min_order, rng, mask,
                  "Hessian")


def gradient_jacobian(gradient: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float = 1e-5
                      ) -> np.ndarray:
    """Dense central-difference Jacobian of ``gradient`` at q, column by column: J[:, i] =
    (g(q + h e_i) − g(q − h e_i)) / 2h, for checking a Hessian entry by entry (every block)."""
    q = np.asarray(q, dtype=np.float64)
    columns = []
    for i in range(q.size):
        step = np.zeros_like(q)
        step[i] = h
        forward = np.array(gradient(q + step), dtype=np.float64)
        columns.append((forward - np.asarray(gradient(q - step), dtype=np.float64)) / (2.0 * h))
    return np.stack(columns, axis=1)


def check_second_variation(energy: Callable[[np.ndarray], float], hessian, q: np.ndarray, *,
                           n_dirs: int = 3, eps0: float = 1e-2, n_eps: int = 6, rtol: float = 1e-5,
                           rng=0, mask=None) -> list[float]:
    """Assert δᵀHδ ≈ [E(q+εδ) − 2E(q) + E(q−εδ)]/ε² (the Hessian of the energy itself, not just the
    Jacobian of the gradient).  Returns the best relative error per direction (relative to
    max(|δᵀHδ|, 10⁻⁶(1 + |E|)), so a zero Hessian of a linear energy passes)."""
    rng = np.random.default_rng(rng)
    H0 = hessian(q)
    H0 = H0.copy() if hasattr(H0, "copy") else np.array(H0)
    q0 = q.copy()
    e0 = float(energy(q))
    eps = eps0 * 0.5 ** np.arange(n_eps)
    best = []
    try:
        for d in _directions(len(q), n_dirs, rng, mask):
            lin = float(d @ (H0 @ d))
            errs = []
            for h in eps:
                q[:] = q0 + h * d
                ep = float(energy(q))
                q[:] = q0 - h * d
                em = float(energy(q))
                errs.append(abs((ep - 2.0 * e0 + em) / h**2 - lin) / max(abs(lin), 1e-6 * (1.0 + abs(e0))))
            best.append(min(errs))
            assert best[-1] < rtol, f"second variation: best relative error {best[-1]:.3e}; {errs}"
    finally:
        q[:] = q0
    assert np.array_equal(q, q0), "finite differences did not restore the DoFs"
    return best
