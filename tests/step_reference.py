"""Short runs whose trajectories are stored as a fixture, so that a speedup of the engine can be checked
against the code before it (tests/test_step_reference.py).

The fixture ``tests/data/step_reference.npz`` was written by the engine of commit 3003129 (before the
step-cost work of issue 15) with

    git worktree add --detach /tmp/dersim_3003129 3003129
    PYTHONPATH=/tmp/dersim_3003129 python tests/step_reference.py

which prints the dersim it imported. Each case stores q and v after a short adaptive run and after
each fixed step that follows (``<case>_q``, ``<case>_v``, shape (1 + STEPS, n_dof)), and the Newton
iterations (of the whole run, then of each step: ``<case>_newton``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

FIXTURE = Path(__file__).resolve().parent / "data" / "step_reference.npz"
STEPS = 8


def annulus_scene(integrator: str, dt: float):
    """The step-cost benchmark's damped creased annulus (n_c = 2, O_c = 0.7, γ = 90°) at 60 vertices,
    from the perturbed circle, so the first steps fold the crease (large, nonlinear steps)."""
    from scenarios.annulus import creased_annulus

    return creased_annulus(2, 0.7, 90.0, vertices=60,
                           effects={"enabled": ["stretch", "bend", "twist", "damping"], "damping_mass": 5.0},
                           time={"dt": dt, "duration": 1.0, "integrator": integrator},
                           output={"logs": []})


def strip_scene():
    """An open strip clamped at its start, a tip load and gravity, stiffness-proportional damping
    (β > 0), implicit midpoint: the open-rod DoF layout, fixed DoFs and the damping Hessian."""
    from scenarios.build import scene_from_dict

    return scene_from_dict({"rod": {"closed": False, "length": 1.0, "vertices": 25},
                            "section": {"a": 50.0, "b": 1.0, "stretch_stiffness": 1e4},
                            "boundary": {"clamp": [{"end": "start"}]},
                            "load": [{"vertex": -1, "force": [0.0, 0.2, -1.0]}],
                            "effects": {"enabled": ["stretch", "bend", "twist", "gravity",
                                                    "damping"],
                                        "gravity": [0.0, 0.0, -1.0], "damping_mass": 0.5,
                                        "damping_stiffness": 1e-3},
                            "time": {"dt": 5e-3, "duration": 1.0, "integrator": "implicit_midpoint"},
                            "output": {"logs": []}})


def cases() -> dict[str, tuple]:
    """name → (scene, settle, step) of every stored run. The generalized-α annulus is the shortest: its
    twist angles are the most sensitive DoFs (stiff, with little rotary inertia), and round-off in them
    grows about tenfold in ten steps (4·10⁻¹³ at the end of this run, 5·10⁻¹² after 0.02 time units),
    which a longer run would have to tolerate."""
    return {"annulus_euler": (annulus_scene("implicit_euler", 1e-2), 0.02, 1e-3),
            "annulus_alpha": (annulus_scene("generalized_alpha", 1e-2), 0.003, 5e-4),
            "strip_midpoint": (strip_scene(), 0.02, 1e-3)}


def trajectory(scene, settle: float, step: float) -> dict[str, np.ndarray]:
    """The state after ``Simulation.run`` to t = settle (adaptive steps, rejected ones included), then
    q, v after each of STEPS fixed steps of ``step``, and the Newton iterations (of the whole run, then
    of each step)."""
    from dersim.simulation import Simulation

    sim = Simulation(scene)
    sim.run(until=settle)
    qs, vs, newton = [sim.q.copy()], [sim.v.copy()], [sim.stats.newton_iterations]
    for _ in range(STEPS):
        sim.advance(step)
        qs.append(sim.q.copy())
        vs.append(sim.v.copy())
        newton.append(sim.last_newton)
    return {"q": np.array(qs), "v": np.array(vs), "newton": np.array(newton)}


def main() -> None:
    import dersim

    print(f"dersim from {Path(dersim.__file__).parent}")
    arrays = {}
    for name, case in cases().items():
        for key, value in trajectory(*case).items():
            arrays[f"{name}_{key}"] = value
    FIXTURE.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(FIXTURE, **arrays)
    print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    sys.exit(main())
