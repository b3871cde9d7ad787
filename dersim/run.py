"""``dersim run``: simulate a scene, record it, and write ``summary.json`` (DESIGN.md §5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dersim.simulation import Simulation, SimulationError
from scenarios.loader import scene_to_dict
from scenarios.spec import Scene

SUMMARY_FORMAT = 1


def run_meta(sim: Simulation):
    """The recorder's RunMeta for a simulation."""
    from logs.recorder import RunMeta

    scene, model = sim.scene, sim.model
    return RunMeta(scene_name=scene.name, scene=scene_to_dict(scene), closed=model.closed,
                   n_vertices=model.n_vertices, n_edges=model.n_edges, width=scene.section.width,
                   arclength=model.s, length=scene.rod.length,
                   crease_centres=[c.centre for c in scene.rest.creases],
                   crease_halfwidth=max([2.0 * c.C + 0.5 * c.plateau for c in scene.rest.creases]
                                        + [0.01 * scene.rod.length]),
                   actuated_segments=[(a.begin, a.end) for a in scene.actuation])


def make_frame(sim: Simulation):
    """The recorder Frame of the simulation's current state."""
    from logs.recorder import Frame

    d1, d2 = sim.material_frames()
    energies = sim.energies()
    scalars = {"elastic_energy": energies["elastic"], "kinetic_energy": energies["kinetic"],
               "stretch_energy": energies.get("stretch", 0.0), "newton_iterations": float(sim.last_newton),
               "dt": float(sim.h)}
    for k, value in enumerate(sim.control.kappa20a(sim.t)):
        scalars[f"kappa20a_{k}"] = float(value)
    return Frame(t=sim.t, q=sim.q.copy(), v=sim.v.copy(), d1=d1, d2=d2,
                 kappa20a=sim.control.kappa20a(sim.t), scalars=scalars,
                 extra=sim.system.restart_arrays())


def run_scene(scene: Scene, out_dir: Path, progress: bool = True) -> dict:
    """Run ``scene``, writing its logs and ``summary.json`` into ``out_dir``; return the summary."""
    from dersim.cli import write_json_atomic
    from logs.recorder import make_recorder

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    kinds = [k for k in scene.output.logs]
    recorder = make_recorder(kinds or ["null"], out_dir)
    sim = Simulation(scene, on_frame=lambda s: recorder.frame(make_frame(s)), progress=progress)
    recorder.open(run_meta(sim))
    error = None
    try:
        sim.run()
    except SimulationError as exc:
        error = str(exc)
    finally:
        recorder.close()
    summary = summarize(sim, error)
    write_json_atomic(out_dir / "summary.json", summary)
    if error is not None:
        raise SimulationError(f"{error}; partial logs and summary.json are in {out_dir}")
    return summary


def summarize(sim: Simulation, error: str | None) -> dict:
    """The summary.json payload (keys are stable; add, don't rename)."""
    from dersim.labels import state_label

    energies = sim.energies()
    stats = sim.stats
    return {
        "format": SUMMARY_FORMAT,
        "scene": sim.scene.name,
        "parameters": scene_to_dict(sim.scene),
        "status": "failed" if error else "completed",
        "error": error,
        "vertices": sim.model.n_vertices,
        "dofs": sim.model.n_dof,
        "effects": list(sim.model.effects),
        "t_final": sim.t,
        "steps": stats.steps,
        "rejected": stats.rejected,
        "newton_iterations": stats.newton_iterations,
        "frames": stats.frames,
        "wall_seconds": stats.wall_seconds,
        "final_elastic_energy": energies["elastic"],
        "final_kinetic_energy": energies["kinetic"],
        "final_energy_terms": {k: v for k, v in energies.items()},
        "final_state": state_label(sim.model, sim.q),
        "events": stats.events,
        "final_max_speed": float(np.max(np.abs(sim.v))) if sim.v.size else 0.0,
    }
