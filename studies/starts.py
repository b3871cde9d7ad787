"""Static starts: the continuum states that ``[initial] shape = "static"`` scenes begin from.

The engine (``dersim.initial``) does not import the statics; this module registers the statics' cached
equilibria (``statics.cache.equilibrium_state``, computed by the paper's route on first use) as its
source of static states when it is imported. The command line, the studies, the benchmarks and the
tests import it; a Python user who builds a static-start ``Simulation`` imports it too.
"""

from __future__ import annotations

import sys

import numpy as np
from numpy.typing import NDArray

from dersim.initial import register_static_shape
from dersim.model import Model
from scenarios.spec import Scene
from statics.cache import cache_dir, equilibrium_state, scene_key
from statics.continuation import stderr_progress
from statics.route import MeshSettings


def static_shape(model: Model, scene: Scene) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Positions at the vertices and d1 at the edge midpoints of the scene's named static state,
    evaluated by the statics' own collocation polynomials (not interpolated between its nodes, which
    would kink the rod). When the state is not cached yet, one line on stderr says that it is being
    computed and where it will be cached."""
    cached = cache_dir() / f"{scene.initial.state}-{scene_key(scene, MeshSettings())}.npz"
    if not cached.exists():
        print(f"dersim: computing the static start {scene.initial.state!r} of {scene.name!r} once (it will be "
              f"cached in {cached.parent})", file=sys.stderr, flush=True)
    s_mid = model.s[model.edge_vertices[:, 0]] + 0.5 * model.rest_length
    n = model.n_vertices
    _, x, d1, _ = equilibrium_state(scene, scene.initial.state, s=np.concatenate([model.s, s_mid]),
                                    progress=stderr_progress)
    return x[:n], d1[n:]


register_static_shape(static_shape)
