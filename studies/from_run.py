"""``dersim statics SCENE --from-run DIR_OR_MCAP [--frame K] --param P --to X``: continue from a dynamic state.

The frame (the last one unless ``--frame K``; negative K counts from the end) of a recorded run is
turned into a continuum equilibrium of SCENE by the bridge (``studies.bridge``), and that equilibrium
is continued in P like any static state (``statics.cli.run_statics``). Besides the statics' files the
output directory gets ``bridge.json``: the frame, its time and κ20a, the state's name in the shared
vocabulary from each engine, Newton's iterations and the discrete-to-continuum distances and energies.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dersim.labels import state_label
from dersim.model import build_model
from logs.jsonio import write_json
from logs.mcap_reader import read_run
from logs.recorder import FILE_NAMES
from scenarios.spec import Scene
from statics.cli import run_statics
from statics.route import RodStatics
from studies.bridge import BridgeError, continuum_from_discrete, discrete_state


def recorded_frame(path: str | Path, frame: int = -1):
    """The lossless frame ``frame`` of a run directory's trajectory.mcap or of an MCAP file."""
    path = Path(path)
    mcap = path / FILE_NAMES["mcap"] if path.is_dir() else path
    if not mcap.is_file():
        raise BridgeError(f"--from-run {str(path)!r}: no {FILE_NAMES['mcap']} there (a run directory or an "
                          "MCAP file is needed)")
    try:
        run = read_run(mcap)
    except Exception as exc:  # a file that is not an MCAP at all
        raise BridgeError(f"--from-run {str(mcap)!r}: not a readable dersim MCAP ({exc})") from None
    if not run.frames:
        raise BridgeError(f"--from-run {str(mcap)!r}: the recording holds no complete frame")
    n = len(run.frames)
    if not -n <= frame < n:
        raise BridgeError(f"--frame {frame}: the recording has {n} frames (allowed: {-n} … {n - 1})")
    return run.frames[frame]


def bridge_frame(scene: Scene, path: str | Path, frame: int = -1) -> tuple[RodStatics, dict, object]:
    """(RodStatics, bridge report, BridgeResult) of one recorded frame posed in ``scene``."""
    fr = recorded_frame(path, frame)
    model = build_model(scene)
    if np.asarray(fr.q).shape != (model.n_dof,):
        raise BridgeError(f"--from-run: the recorded state has {np.asarray(fr.q).size} DoFs, scene "
                          f"{scene.name!r} has {model.n_dof} (give the run's own --set overrides, e.g. "
                          "rod.vertices)")
    kappa = np.atleast_1d(np.asarray(fr.kappa20a, dtype=float))
    st = discrete_state(model, np.asarray(fr.q), np.asarray(fr.d1), np.asarray(fr.d2), kappa)
    rs = RodStatics(scene)
    result = continuum_from_discrete(rs, st)
    report = {"frame": int(fr.index), "t": float(fr.t), "kappa20a": kappa.tolist(),
              "label_dynamics": state_label(model, np.asarray(fr.q), np.asarray(fr.d1), np.asarray(fr.d2)),
              "label_statics": rs.label(result.X), **result.report()}
    if not result.converged:
        raise BridgeError(f"--from-run: Newton did not converge from frame {fr.index} (t = {fr.t:.6g}): the "
                          "state is not close to an equilibrium of the scene (let the run settle, or pick "
                          "a later --frame)")
    return rs, report, result


def statics_from_run(scene: Scene, path: str | Path, param: str, to: float, out_dir: str | Path,
                     frame: int = -1, switch: bool = True, progress=None) -> dict:
    """Bridge the frame, continue it in ``param`` to ``to``, write the statics' files and bridge.json."""
    rs, report, result = bridge_frame(scene, path, frame)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = report["label_statics"]
    summary = run_statics(scene, param, to, out, switch=switch, progress=progress,
                          starts=[(name, rs, result.X, result.p)])
    write_json(out / "bridge.json", report)
    summary["bridge"] = report
    summary["files"]["bridge.json"] = str(out / "bridge.json")
    return summary
