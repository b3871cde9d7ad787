"""Damped implicit time stepping: one residual, an inertial term that depends on the scheme.

Every scheme advances (q_n, v_n[, a_n]) to (q_{n+1}, v_{n+1}[, a_{n+1}]) by minimising an incremental
potential in the unknown z = q_{n+1}:

    Φ(z) = (c/2) (z − q̂)ᵀ M (z − q̂) + E(q_n + w (z − q_n)) / w
           + (k/2) (z − q_n)ᵀ D (z − q_n) + bᵀ D (z − q_n),

with Rayleigh damping D = α M + β K(q_n), which acts on the velocity v_D = k (z − q_n) + b:
  implicit Euler:    c = 1/h², w = 1, q̂ = q_n + h v_n, k = 1/h, b = 0, v_{n+1} = (z − q_n)/h
                     (first order, dissipative);
  implicit midpoint: c = 2/h², w = ½, q̂ = q_n + h v_n, k = 1/h, b = 0,
                     v_{n+1} = 2(z − q_n)/h − v_n (second order, symplectic);
  generalized-α (Chung & Hulbert 1993) with the internal force at the step's end (α_f = 0, the
  Wood–Bossak–Zienkiewicz member of the family), spectral radius ρ∞ ∈ [0, 1] at h·ω → ∞:
      α_m = (ρ∞ − 1)/(ρ∞ + 1), γ = ½ − α_m, β = ¼(1 − α_m)²,
      M a_{n+1−α_m} + ∇E(q_{n+1}) + D v_{n+1} = 0,   a_{n+1−α_m} = (1 − α_m) a_{n+1} + α_m a_n,
      q_{n+1} = q_n + h v_n + h²((½ − β) a_n + β a_{n+1}),  v_{n+1} = v_n + h((1 − γ) a_n + γ a_{n+1});
    c = (1 − α_m)/(β h²), w = 1, q̂ = q_n + h v_n + h²(½ − β − α_m β/(1 − α_m)) a_n, k = γ/(β h),
    b = v_{n+1}(z = q_n). Second order for every ρ∞; ρ∞ = 1 is the non-dissipative trapezoidal rule,
    ρ∞ < 1 damps only the modes with h·ω ≫ 1.
    Why the force sits at the end point (α_f = 0) and not at (1 − α_f) ∇E(q_{n+1}) + α_f ∇E(q_n)
    (Chung–Hulbert's α_f = ρ∞/(ρ∞ + 1), the HHT form): the α_f part is an explicit force of the
    step-start configuration. Under stiff nonlinear motion (near-inextensible edges rotating,
    EA/GJ = 10⁶) it does work the end configuration does not store, and the run gains energy:
    forming a crease from the perturbed circle, the mechanical energy rose 1.2×10³ above its start
    (ρ∞ = 0.8; with α_f = 0 it stays below, in 0.4× the steps and 0.33× the Newton iterations), and the
    one-crease snap at h = 0.01 took 1.4× as long.
    With the force at the end point Φ is c/2 |z − q̂|²_M + E(z) plus damping, the same minimisation
    as implicit Euler's, whose end-point force cannot gain energy where E is convex along the step.
    Evaluating the force at an interpolated configuration instead shortens rotating edges, which is
    what makes the midpoint rule slow and fragile at EA/GJ = 10⁶. The price of α_f = 0 is a little
    more dissipation of the resolved modes at the same ρ∞ (still third order in h·ω).
∇Φ = 0 is exactly the discrete equation of motion in force units (for the first two,
M(v_{n+1} − v_n)/h = −∇E(q_eval) − D v_D; for generalized-α M a_{n+1−α_m} = −∇E(q_{n+1}) − D v_{n+1});
its Hessian c M + w K(q_eval) + k D is the Newton matrix. Without inertia (c = 0, D = 0, w = 1) the
same residual is the static equilibrium problem. Newton steps are globalised by a
backtracking line search on Φ; an indefinite Newton matrix is shifted by a multiple of its diagonal
until the step descends.

A step ends in one of three ways (see ``NewtonOptions``): converged (residual below tolerance, or at
its floating-point floor where Φ can no longer resolve a decrease), or ``StepFailure``
when the iteration budget is spent or Newton has stalled (Φ and the residual stop decreasing: typically
a step much longer than the growth time of an instability, whose shifted directions are vanishingly
short). Failing early lets the caller shrink the step instead of spending the whole budget.

Prescribed DoFs (clamps, rigid-mode pins) are set before the solve and eliminated by identity rows; under
generalized-α their velocity and acceleration follow the same Newmark update as the free DoFs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np
from numpy.typing import NDArray


class Evaluation(Protocol):
    energy: float
    gradient: NDArray[np.float64]
    hessian_data: NDArray[np.float64]


class System(Protocol):
    """What the integrator needs: energy, gradient and Hessian on a fixed CSR pattern."""

    n_dof: int
    indptr: NDArray[np.int32]
    indices: NDArray[np.int32]
    diagonal_index: NDArray[np.int64]

    def evaluate(self, q: NDArray[np.float64], hessian: bool) -> Evaluation: ...

    def solve_pd(self, data: NDArray[np.float64], rhs: NDArray[np.float64],
                 diagonal: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """Solve with the CSR values ``data`` plus ``diagonal`` (n_dof,) on the diagonal when given, not
        changing ``data``; None when the matrix is not positive definite."""


SCHEMES = ("implicit_euler", "implicit_midpoint", "generalized_alpha")


@dataclass(frozen=True)
class AlphaParameters:
    """Generalized-α parameters from the spectral radius at infinity ρ∞ ∈ [0, 1] (Chung & Hulbert's
    family with α_f = 0, the internal force at the step's end; module docstring)."""

    rho_inf: float
    alpha_m: float
    alpha_f: float
    gamma: float
    beta: float

    @classmethod
    def from_rho(cls, rho_inf: float) -> "AlphaParameters":
        if not 0.0 <= rho_inf <= 1.0:
            raise ValueError(f"time.rho_inf = {rho_inf!r} must be in [0, 1]")
        am = (rho_inf - 1.0) / (rho_inf + 1.0)
        return cls(rho_inf, am, 0.0, 0.5 - am, 0.25 * (1.0 - am) ** 2)

    @property
    def error_constant(self) -> float:
        """C of the local position error C h³ q‴: β − γ/2 + 1/12 (the Newmark position update with
        a_n approximating the acceleration at t_n + (α_m − α_f) h); 1/12 at ρ∞ = 1, 1/3 at ρ∞ = 0."""
        return self.beta - 0.5 * self.gamma + 1.0 / 12.0


@dataclass(frozen=True)
class StepCoefficients:
    """One step's Φ: inertia weight ``c`` (1/time²) and target ``q_hat``, force point weight ``w``,
    damping velocity v_D = ``k`` (z − q_n) + ``b`` (None: zero)."""

    c: float
    w: float
    q_hat: NDArray[np.float64]
    k: float
    b: NDArray[np.float64] | None = None


class StepFailure(RuntimeError):
    """A step whose Newton iteration did not converge (the caller may retry with a smaller step)."""


@dataclass
class StepResult:
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    newton_iterations: int
    energy: float
    residual: float
    a: NDArray[np.float64] | None = None  # generalized-α: the algorithmic acceleration a_{n+1}
    hessian: NDArray[np.float64] | None = None  # CSR data of K(q_eval) at the converged end point


@dataclass
class NewtonOptions:
    """``tolerance``: residual ∞-norm relative to the force scale; ``max_iterations``: the budget per
    step; ``stall_window``: Newton has stalled when, over this many iterations, the residual did not
    halve and either Φ fell by less than ``stall_decrease``·(1 + |Φ|), or every Newton matrix was
    indefinite (Levenberg–Marquardt shifted) and Φ fell by less than ``slow_decrease``·(1 + |Φ|);
    ``roundoff``: when the predicted decrease rᵀJ⁻¹r is below ``roundoff``·(1 + |Φ| + |E|/w), Φ cannot
    resolve it and the full Newton step is judged by the residual instead; when that no longer
    falls under a positive-definite matrix, the residual is at its floating-point floor (which may lie
    above ``tolerance`` when the stiffness is large) and the step has converged. ``force_scale``: the
    force the tolerance is relative to; None takes the step start's 1 + max|∇E| + max|c M (z₀ − q̂)|,
    a positive number fixes it (1: an absolute tolerance, in force units)."""

    tolerance: float = 1e-8
    max_iterations: int = 25
    max_line_search: int = 30
    stall_window: int = 5
    stall_decrease: float = 1e-12
    slow_decrease: float = 1e-8
    roundoff: float = 1e-14
    force_scale: float | None = None


@dataclass
class ImplicitStepper:
    """One implicit step of the chosen scheme with Newton and line search (STYLE item 2, 6).

    ``mass`` (n_dof,) is the lumped diagonal mass; ``fixed`` the prescribed DoF indices;
    ``alpha`` (1/time) and ``beta`` (time) the Rayleigh coefficients (0 when damping is off);
    ``rho_inf`` the generalized-α spectral radius at infinity (unused by the other schemes).
    """

    system: System
    mass: NDArray[np.float64]
    fixed: NDArray[np.int64]
    scheme: str = "implicit_midpoint"
    alpha: float = 0.0
    beta: float = 0.0
    rho_inf: float = 0.8
    options: NewtonOptions = field(default_factory=NewtonOptions)
    on_iteration: Callable[[], None] | None = None

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"time.integrator = {self.scheme!r} must be one of {list(SCHEMES)}")
        self.alpha_parameters = AlphaParameters.from_rho(self.rho_inf)
        self._free = np.ones(self.system.n_dof, dtype=bool)
        self._free[self.fixed] = False
        self._prescribed = np.nonzero(~self._free)[0]  # the fixed DoFs, sorted and unique
        self._fixed_entries = self._entries_touching(self.fixed)
        self._fixed_diagonal = self.system.diagonal_index[self.fixed]
        self._matrix = np.empty(len(self.system.indices))  # the Newton matrix's CSR values, reused

    def _entries_touching(self, dofs: NDArray[np.int64]) -> NDArray[np.int64]:
        """CSR data positions in the rows or columns of ``dofs``."""
        sys = self.system
        mark = np.zeros(sys.n_dof, dtype=bool)
        mark[dofs] = True
        rows = np.repeat(np.arange(sys.n_dof), np.diff(sys.indptr))
        return np.nonzero(mark[rows] | mark[sys.indices])[0]

    def coefficients(self, q_n: NDArray[np.float64], v_n: NDArray[np.float64], h: float,
                     a_n: NDArray[np.float64] | None = None) -> StepCoefficients:
        """The scheme's Φ for a step of size h from (q_n, v_n, a_n) (a_n: generalized-α only; module
        docstring)."""
        if self.scheme == "implicit_euler":
            return StepCoefficients(1.0 / (h * h), 1.0, q_n + h * v_n, 1.0 / h)
        if self.scheme == "implicit_midpoint":
            return StepCoefficients(2.0 / (h * h), 0.5, q_n + h * v_n, 1.0 / h)
        if a_n is None:
            raise ValueError("generalized-α needs the acceleration at the step start")
        p = self.alpha_parameters
        am, g, b = p.alpha_m, p.gamma, p.beta
        q_hat = q_n + h * v_n + (h * h * (0.5 - b - am * b / (1.0 - am))) * a_n
        v_off = v_n + (h * (1.0 - g - g * (0.5 - b) / b)) * a_n - (g / b) * v_n
        return StepCoefficients((1.0 - am) / (b * h * h), 1.0, q_hat, g / (b * h), v_off)

    def newmark_update(self, z: NDArray[np.float64], q_n: NDArray[np.float64], v_n: NDArray[np.float64],
                       a_n: NDArray[np.float64], h: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Generalized-α's v_{n+1}, a_{n+1} for the end point z = q_{n+1}."""
        p = self.alpha_parameters
        a = (z - q_n - h * v_n - (h * h * (0.5 - p.beta)) * a_n) / (p.beta * h * h)
        return v_n + h * ((1.0 - p.gamma) * a_n + p.gamma * a), a

    def step(self, q_n: NDArray[np.float64], v_n: NDArray[np.float64], h: float,
             q_fixed_next: NDArray[np.float64] | None = None, hessian_n: NDArray[np.float64] | None = None,
             a_n: NDArray[np.float64] | None = None) -> StepResult:
        """Advance by h. ``q_fixed_next`` gives the prescribed values of the fixed DoFs at t + h;
        ``hessian_n`` the CSR data of K(q_n) for stiffness-proportional damping (needed if β > 0);
        ``a_n`` the acceleration at the step start (generalized-α only)."""
        co = self.coefficients(q_n, v_n, h, a_n)
        c, w, q_hat = co.c, co.w, co.q_hat
        M = self.mass
        damping_data = None
        if self.beta > 0.0:
            if hessian_n is None:
                raise ValueError("stiffness-proportional damping needs the Hessian at the step start")
            damping_data = self.beta * co.k * hessian_n
        damping_diag = self.alpha * co.k * M
        offset_force = None  # D b: the constant part of the residual
        if co.b is not None and (self.alpha > 0.0 or damping_data is not None):
            offset_force = self.alpha * M * co.b
            if damping_data is not None:
                offset_force = offset_force + self.beta * self._csr_matvec(hessian_n, co.b)

        # Newton starts from q_n + h v_n, not from q̂: under generalized-α q̂ carries h² a_n, which in
        # unresolved stiff modes (stretch, twist with its small inertia) is (ωh)² times their amplitude.
        z = q_n + h * v_n
        alpha = self.system.step_bound(q_n, z - q_n)  # contact: a start that no motion from q_n crosses to
        if alpha < 1.0:
            z = q_n + alpha * (z - q_n)
        if self.fixed.size:
            z[self.fixed] = q_n[self.fixed] if q_fixed_next is None else q_fixed_next

        inertia = c * M
        diagonal = inertia + damping_diag  # added to the diagonal of w K in every Newton matrix
        prescribed = self._prescribed

        def potential_parts(z_: NDArray[np.float64], want_hessian: bool):
            dq = z_ - q_n
            ev = self.system.evaluate(q_n + dq if w == 1.0 else q_n + w * dq, want_hessian)
            dz = z_ - q_hat
            damping_force = damping_diag * dq
            phi = 0.5 * c * float(dz @ (M * dz)) + ev.energy / w + 0.5 * float(dq @ damping_force)
            r = inertia * dz
            r += ev.gradient
            r += damping_force
            if offset_force is not None:
                phi += float(offset_force @ dq)
                r += offset_force
            if damping_data is not None:
                Ddq = self._csr_matvec(damping_data, dq)
                phi += 0.5 * float(dq @ Ddq)
                r += Ddq
            if prescribed.size:
                r[prescribed] = 0.0
            return phi, r, ev

        phi, r, ev = potential_parts(z, True)
        opts = self.options
        scale = (self._force_scale(ev.gradient, c * M * (z - q_hat)) if opts.force_scale is None
                 else opts.force_scale)
        history: list[tuple[float, float, bool]] = []
        res = float(np.abs(r).max())
        if not (math.isfinite(phi) and math.isfinite(res)):
            raise StepFailure(f"non-finite energy or residual at the step start (h = {h:.3g})")
        for it in range(1, opts.max_iterations + 1):
            if self.on_iteration is not None:
                self.on_iteration()
            if w == 1.0 and damping_data is None and not prescribed.size:
                data, shift = ev.hessian_data, diagonal  # J = K + diag: the solver adds the diagonal
            else:
                data, shift = self._matrix, None  # J in the stepper's buffer, the system's left untouched
                if w == 1.0:
                    np.copyto(data, ev.hessian_data)
                else:
                    np.multiply(ev.hessian_data, w, out=data)
                data[self.system.diagonal_index] += diagonal
                if damping_data is not None:
                    data += damping_data
            dz, shifted, slope = self._descent_direction(data, r, shift)
            history.append((phi, res, shifted))
            if -slope <= opts.roundoff * (1.0 + abs(phi) + abs(ev.energy) / w):
                # Φ cannot resolve this step's decrease: judge the full Newton step by the residual.
                z_try = z + dz
                phi_try, r_try, ev_try = potential_parts(z_try, True)
                res_try = float(np.abs(r_try).max())
                if not (math.isfinite(phi_try) and res_try < res):
                    if shifted:
                        raise StepFailure(f"Newton stalled at iteration {it} on an indefinite matrix "
                                          f"(residual {res:.3g}, h = {h:.3g})")
                    # the residual's floating-point floor: converged as far as float64 allows
                    return self._result(z, q_n, v_n, a_n, h, it, ev.energy, res, ev.hessian_data.copy())
            else:
                z_try, (phi_try, r_try, ev_try) = self._line_search(z, dz, phi, slope, potential_parts, it, h)
            z, phi, r, ev = z_try, phi_try, r_try, ev_try
            res = float(np.abs(r).max())
            if not math.isfinite(res):
                raise StepFailure(f"non-finite residual (h = {h:.3g})")
            if res <= opts.tolerance * scale:
                return self._result(z, q_n, v_n, a_n, h, it, ev.energy, res, ev.hessian_data.copy())
            if len(history) >= opts.stall_window:
                phi_old, res_old, _ = history[-opts.stall_window]
                all_shifted = all(sh for _, _, sh in history[-opts.stall_window:])
                stagnant = phi_old - phi <= opts.stall_decrease * (1.0 + abs(phi))
                slow = phi_old - phi <= opts.slow_decrease * (1.0 + abs(phi))
                if (stagnant or (all_shifted and slow)) and res > 0.5 * res_old:
                    raise StepFailure(f"Newton stalled at iteration {it} (residual {res:.3g}, h = {h:.3g}; "
                                      "the step is long against an instability's growth time)")
        raise StepFailure(f"Newton did not converge in {opts.max_iterations} iterations "
                          f"(residual {res:.3g}, h = {h:.3g})")

    def _line_search(self, z, dz, phi, slope, potential_parts, it, h):
        """Backtracking (Armijo) along dz from z, starting at the largest step that continuous collision
        detection allows (the system's ``step_bound``): the accepted point and its (Φ, residual, evaluation)."""
        t = self.system.step_bound(z, dz)
        for _ in range(self.options.max_line_search):
            z_try = z + t * dz
            parts = potential_parts(z_try, True)
            if math.isfinite(parts[0]) and parts[0] <= phi + 1e-4 * t * slope + 1e-14 * abs(phi):
                return z_try, parts
            t *= 0.5
        raise StepFailure(f"line search failed at Newton iteration {it} (h = {h:.3g})")

    def _result(self, z, q_n, v_n, a_n, h, iterations, energy, residual, hessian) -> StepResult:
        if self.scheme == "implicit_euler":
            return StepResult(z, (z - q_n) / h, iterations, energy, residual, hessian=hessian)
        if self.scheme == "implicit_midpoint":
            return StepResult(z, 2.0 * (z - q_n) / h - v_n, iterations, energy, residual, hessian=hessian)
        v, a = self.newmark_update(z, q_n, v_n, a_n, h)
        return StepResult(z, v, iterations, energy, residual, a, hessian)

    def newton_weights(self, h: float) -> tuple[float, float, float]:
        """(c, w, k) of the step's Newton matrix c M + w K + k D for a step of size h."""
        if self.scheme == "implicit_euler":
            return 1.0 / (h * h), 1.0, 1.0 / h
        if self.scheme == "implicit_midpoint":
            return 2.0 / (h * h), 0.5, 1.0 / h
        p = self.alpha_parameters
        return (1.0 - p.alpha_m) / (p.beta * h * h), 1.0, p.gamma / (p.beta * h)

    def starting_acceleration(self, a: NDArray[np.float64], hessian: NDArray[np.float64], h: float,
                              hessian_n: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Generalized-α's a_n for a state that carries no algorithmic acceleration (the start, a
        reset, a restart): the consistent acceleration ``a`` = M⁻¹(−∇E − D v) (1/time² · DoF units)
        filtered by the first step's Newton matrix, F a = J⁻¹ c M a (``filtered``; ``hessian``: K(q_n)).

        Why not ``a`` itself: a mode of frequency ω with h·ω ≫ 1 that starts away from its equilibrium
        (a crease's rest curvature switched on at the circle) has a = −ω² q, and the Newmark update
        turns it into a velocity ∝ (h·ω)² ω q: one step multiplies that mode's energy by
        ~(1 − γ − γ(½ − β)/β)² (h·ω)² (×626 at ρ∞ = 0.5, h·ω = 400; ×67 at ρ∞ = 0.8). The filter
        keeps the resolved modes' acceleration (relative change β(h·ω)²/(1 − α_m), so the local error
        stays O(h³) in v and O(h⁴) in q) and sets the unresolved ones to ≈ c/ω² of theirs, which the
        scheme's own algorithmic acceleration would have after a few steps: their energy then never
        exceeds its start (it may oscillate below it, by at most 1.4 % of a mode's energy at ρ∞ = 0.5
        and 5 % at 0.8, in modes with h·ω ≈ 1). ρ∞ = 1 keeps ``a``: there 1 − γ − γ(½ − β)/β = 0,
        no overshoot, and the consistent start conserves a linear mode's energy exactly. Falls back
        to ``a`` where J is not positive definite."""
        if self.alpha_parameters.rho_inf == 1.0:
            return a
        smooth = self.filtered(a, hessian, h, hessian_n)
        return a if smooth is None else smooth

    def filtered(self, x: NDArray[np.float64], hessian: NDArray[np.float64], h: float,
                 hessian_n: NDArray[np.float64] | None = None) -> NDArray[np.float64] | None:
        """J⁻¹ c M x with J = c M + w K + k D the Newton matrix of a converged step of size h
        (``hessian``: K at its force point, ``StepResult.hessian``; ``hessian_n``: K(q_n) for
        stiffness-proportional damping), prescribed DoFs zero; None when J is not positive definite.

        A mode of frequency ω is scaled by 1/(1 + w ω² / c): resolved modes (ω²/c ≪ 1) keep their
        value, modes with h·ω ≫ 1 are scaled down by ~c/ω² (the filtered error estimate of stiff
        integrators, Hairer & Wanner, Solving ODEs II, IV.8)."""
        c, w, k = self.newton_weights(h)
        M = self.mass
        data = w * hessian
        data[self.system.diagonal_index] += c * M + self.alpha * k * M
        if self.beta > 0.0 and hessian_n is not None:
            data += self.beta * k * hessian_n
        data[self._fixed_entries] = 0.0
        data[self._fixed_diagonal] = 1.0
        rhs = c * M * x
        rhs[~self._free] = 0.0
        out = self.system.solve_pd(data, rhs)
        if out is None or not np.isfinite(out).all():
            return None
        out[~self._free] = 0.0
        return out

    @staticmethod
    def _force_scale(gradient: NDArray[np.float64], inertia: NDArray[np.float64]) -> float:
        return 1.0 + float(np.abs(gradient).max()) + float(np.abs(inertia).max())

    def _csr_matvec(self, data: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
        import scipy.sparse as sp

        sys = self.system
        return sp.csr_matrix((data, sys.indices, sys.indptr), shape=(sys.n_dof, sys.n_dof)) @ x

    def _descent_direction(self, data: NDArray[np.float64], r: NDArray[np.float64],
                           shift: NDArray[np.float64] | None = None
                           ) -> tuple[NDArray[np.float64], bool, float]:
        """Newton direction −J⁻¹r with prescribed DoFs eliminated, whether J had to be shifted, and the
        slope rᵀ dz; J is the CSR values ``data`` plus ``shift`` on the diagonal when given (``data`` then
        is the system's Hessian buffer, and there are no prescribed DoFs).

        When J is not positive definite (an unstable configuration and a step long against its growth
        time), the diagonal is shifted by τ·|J_ii| with τ = 10⁻⁸, 10⁻⁶, … until the Cholesky
        succeeds and the direction descends (Levenberg–Marquardt on the incremental potential).
        """
        prescribed = self._prescribed
        if prescribed.size:
            data[self._fixed_entries] = 0.0
            data[self._fixed_diagonal] = 1.0
        diag_free = scale = None
        tau = 0.0
        for _ in range(14):
            trial, trial_shift = data, shift
            if tau > 0.0:
                if diag_free is None:
                    diag_free = self.system.diagonal_index[self._free]
                    if shift is not None:  # J itself, as the copy path builds it
                        data = data.copy()
                        data[self.system.diagonal_index] += shift
                        shift = None
                    scale = np.abs(data[diag_free]) + 1e-12
                trial, trial_shift = data.copy(), None
                trial[diag_free] += tau * scale
            dz = self.system.solve_pd(trial, -r, trial_shift)
            if dz is not None:
                if prescribed.size:
                    dz[prescribed] = 0.0
                slope = float(r @ dz)
                if np.isfinite(dz).all() and slope <= 0.0:
                    return dz, tau > 0.0, slope
            tau = 1e-8 if tau == 0.0 else 100.0 * tau
        raise StepFailure("no descent direction found")
