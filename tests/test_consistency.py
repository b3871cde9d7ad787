"""Static-vs-dynamic consistency on the one-crease switch (issue 5): slow ramps of κ20a on the half
opposite the crease snap the inverted state onto the folded branch where the statics say it first
loses stability, and settle on the stable static branch."""

import json

from dersim.consistency import check_scene, kabsch_distance
from scenarios.loader import load_scene

import numpy as np


def test_kabsch_distance_removes_rigid_motion():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    assert kabsch_distance(x, x @ q.T + np.array([1.0, -2.0, 3.0])) < 1e-12
    assert kabsch_distance(x, x + 0.1 * rng.normal(size=x.shape)) > 0.05


def test_one_crease_switch_agrees_with_statics(tmp_path):
    report = check_scene(load_scene("annulus_1crease_switch"), tmp_path, rates=(1.0, 0.5, 0.25))
    loss = report["static_first_instability"]["kappa20a"]
    onset = report["extrapolated_onset"]["kappa20a"]
    assert abs(onset - loss) / loss < 0.02
    onsets = [o["kappa20a"] for o in report["dynamic_onsets"]]
    assert all(k > loss for k in onsets)  # the ramped system overshoots the static point
    assert onsets == sorted(onsets, reverse=True)  # and less so when slower
    for run in report["settled"]:
        assert run["from"] == "inverted" and run["to"] == "folded"
        assert run["nearest_static"]["state"] == "folded"
        assert run["energy_error"] < 0.01
        assert run["nearest_static"]["shape_distance"] < 0.02
    assert report["passed"]
    on_disk = json.loads((tmp_path / "consistency.json").read_text())
    assert on_disk["passed"] and (tmp_path / "consistency.png").stat().st_size > 0
