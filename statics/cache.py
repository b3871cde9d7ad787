"""Cache of static states by their parameters, and the function the dynamics calls to start from one.

A state is stored as ``<dir>/<name>-<key>.npz`` (``allow_pickle=False`` on reading; nothing but float and
integer arrays and a JSON text inside) with the collocation mesh, the unknowns, the parameters and the
mesh settings, so it is reproduced exactly on load. The key is a SHA-256 of everything that determines
the equilibrium: length, a, b, every crease (centre, angle, C, plateau, sign), every actuated segment
(begin, end, C) with the κ20a value at t = 0, the overcurvature, the mesh settings (with the order of the
D_n-symmetric mesh where the scene has one) and a format version.
The directory is ``$DERSIM_STATICS_CACHE``, else ``~/.cache/dersim/statics``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from scenarios.spec import Scene
from statics.rest import rest_curvature
from statics.route import MeshSettings, RodStatics, mesh_symmetry, paper_route

FORMAT = 3  # 3: unequal creases keep their own angles in the statics (crease_weights)
STATE_NAMES = ("folded", "inverted", "circle", "cone_plus", "cone_minus")


def cache_dir(path: str | os.PathLike[str] | None = None) -> Path:
    d = Path(path or os.environ.get("DERSIM_STATICS_CACHE", Path.home() / ".cache" / "dersim" / "statics"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def scene_key(scene: Scene, ms: MeshSettings) -> str:
    rest = rest_curvature(scene)
    data = {
        "format": FORMAT, "length": scene.rod.length, "a": scene.section.a, "b": scene.section.b,
        "creases": [[c.centre, c.angle, c.C, c.plateau, c.sign] for c in scene.rest.creases],
        "actuation": [[a.begin, a.end, a.C] for a in scene.actuation], "kappa20a": rest.kappa20a,
        "overcurvature": scene.rest.overcurvature, "mesh": _mesh_key(scene, ms),
    }
    text = json.dumps(data, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _mesh_key(scene: Scene, ms: MeshSettings) -> dict:
    """The mesh settings as the key sees them: ``symmetric`` as the order n of the D_n-symmetric mesh
    where the scene gets one ("dihedral"), absent where it does not, so the keys of the other scenes
    are those from before the symmetric mesh."""
    out = {k: v for k, v in asdict(ms).items() if k != "symmetric"}
    n = mesh_symmetry(scene, ms)
    if n:
        out["dihedral"] = n
    return out


def _path(scene: Scene, name: str, ms: MeshSettings, directory) -> Path:
    return cache_dir(directory) / f"{name}-{scene_key(scene, ms)}.npz"


def save_state(path: Path, rs: RodStatics, name: str, X: NDArray, p: NDArray) -> None:
    meta = json.dumps({"name": name, "mesh_settings": asdict(rs.mesh_settings), "format": FORMAT})
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, t=rs.mesh.t, m=np.array(rs.mesh.m), X=X, p=p, meta=np.array(meta))
    os.replace(tmp, path)


def load_state(path: Path) -> tuple[NDArray, NDArray, NDArray, dict]:
    with np.load(path, allow_pickle=False) as f:
        return f["t"], f["X"], f["p"], json.loads(str(f["meta"]))


def compute_states(scene: Scene, ms: MeshSettings = MeshSettings(), directory=None, progress=None
                   ) -> dict[str, tuple[RodStatics, NDArray, NDArray]]:
    """Run the paper's route for ``scene`` and cache the states at the scene's parameters."""
    rs = RodStatics(scene, ms, progress=progress)
    res = paper_route(rs, states_only=True)
    target = rs.rod.scene_params()
    out = {}
    for name, (X, p) in _vocabulary_names(rs, res.states).items():
        if np.allclose(p, target, rtol=0, atol=1e-12):
            save_state(_path(scene, name, ms, directory), rs, name, X, p)
            out[name] = (rs, X, p)
    return out


def _vocabulary_names(rs: RodStatics, states: dict) -> dict:
    """The route's creased end states renamed by the shared vocabulary (``RodStatics.label``), so that
    "folded" and "inverted" mean the same state to the statics and the dynamics for every n_c; a state
    the vocabulary names otherwise (or two states it names alike) keeps the route's name."""
    route = {k: v for k, v in states.items() if k in ("folded", "inverted")}
    labels = {k: rs.label(X) for k, (X, _) in route.items()}
    if len(set(labels.values())) != len(labels) or not set(labels.values()) <= set(route) | {"folded", "inverted"}:
        return states
    renamed = {k: v for k, v in states.items() if k not in route}
    renamed.update({labels[k]: v for k, v in route.items()})
    return renamed


def static_solution(scene: Scene, name: str, ms: MeshSettings = MeshSettings(), directory=None,
                    progress=None) -> tuple[RodStatics, NDArray, NDArray]:
    """(RodStatics, X, p) of the named state at the scene's parameters, from the cache or computed."""
    if name not in STATE_NAMES:
        raise ValueError(f"initial.state = {name!r} is not one of {STATE_NAMES}")
    path = _path(scene, name, ms, directory)
    if path.exists():
        t, X, p, meta = load_state(path)
        rs = RodStatics(scene, MeshSettings(**meta["mesh_settings"]), progress=progress)
        if rs.mesh.t.shape == t.shape and np.allclose(rs.mesh.t, t, rtol=0, atol=1e-14):
            return rs, X, p
    if name == "circle":
        rs = RodStatics(scene, ms, progress=progress)
        if scene.rest.creases or scene.actuation:
            raise ValueError("initial.state = 'circle' exists only without creases and actuation")
        p = rs.rod.scene_params()
        X, ok, _ = rs.col.newton(rs.circle_X(p[0]), p)
        save_state(path, rs, name, X, p)
        return rs, X, p
    try:
        states = compute_states(scene, ms, directory, progress)
    except RuntimeError as err:
        raise ValueError(f"static state {name!r} of scene {scene.name!r}: the route failed ({err})") from None
    if name not in states:
        oc = scene.rest.overcurvature
        raise ValueError(f"static state {name!r} was not reached at overcurvature {oc} for scene "
                         f"{scene.name!r} (its branch has a fold before this value; states found: "
                         f"{sorted(states)})")
    return states[name]


def equilibrium_state(scene: Scene, name: str, s: NDArray | None = None,
                      mesh: MeshSettings = MeshSettings(), directory=None, progress=None
                      ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """The named static state of ``scene`` at its parameters as (s, positions, d1, d2).

    s (n,) are the collocation mesh points (refined at the creases) unless given; positions, d1, d2 are
    (n, 3) in the clamp frame (s = 0 at the origin with d1 = z, d2 = −y, d3 = x), d1 along the width, d2
    along the thickness (the crease direction). ``name`` is "folded", "inverted" (creased scenes),
    "cone_plus", "cone_minus" or "circle" (uncreased). Computed by the paper's route on first use and
    cached (see the module docstring).
    """
    rs, X, _ = static_solution(scene, name, mesh, directory, progress)
    return rs.state_arrays(X, s)


def state_summary(scene: Scene, name: str, **kw) -> dict:
    """Energy, μ and the conjugate-point label of a cached state (for reports)."""
    rs, X, p = static_solution(scene, name, **kw)
    cont = rs.continuer("overcurvature", p)
    info = rs.analyse(cont, X, p[0])
    info["params"] = {"overcurvature": float(p[0]), "crease_angle_deg": math.degrees(p[1]),
                      "kappa20a": float(p[2])}
    return info
