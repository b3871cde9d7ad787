"""The library API (docs/api.md): every example in the docs runs, and the API's own contracts."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

import dersim
from scenarios.errors import SceneError

DOCS = Path(__file__).resolve().parents[1] / "docs" / "api.md"
EXAMPLES = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)


def test_the_docs_have_examples() -> None:
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_docs_example_runs(index: int) -> None:
    exec(compile(EXAMPLES[index], f"docs/api.md example {index}", "exec"), {"__name__": "example"})


def test_the_package_exports_only_the_documented_names() -> None:
    table = DOCS.read_text().split("## ", 1)[0]
    for name in dersim.__all__:
        assert f"`{name}" in table, name
    with pytest.raises(AttributeError):
        dersim.not_a_name  # noqa: B018


def open_rod(**tables):
    base = {"rod": {"closed": False, "length": 1.0, "vertices": 21},
            "section": {"a": 20.0, "b": 1.0, "stretch_stiffness": 1e4},
            "boundary": {"clamp": [{"end": "start"}]},
            "effects": {"enabled": ["stretch", "bend", "twist", "gravity"], "gravity": [0.0, -0.03, -0.1]},
            "time": {"duration": 1.0, "dt": 0.01, "integrator": "implicit_midpoint"},
            "output": {"logs": []}}
    for k, v in tables.items():
        base[k] = {**base.get(k, {}), **v}
    return dersim.make_scene(**base)


@pytest.mark.parametrize("tables, toml, key", [
    ({"section": {"a": 1.0}}, "[section]\na = 1.0\n", "section.b"),
    ({"time": {"dt": 2.0}}, "[time]\ndt = 2.0\n", "time.dt"),
    ({"effects": {"enabled": ("bend", "warp")}}, '[effects]\nenabled = ["bend", "warp"]\n',
     "effects.enabled[1]"),
    ({"rod": {"bogus": 1}}, "[rod]\nbogus = 1\n", "rod.bogus"),
])
def test_code_and_toml_give_the_same_errors(tmp_path: Path, tables: dict, toml: str, key: str) -> None:
    with pytest.raises(SceneError) as in_code:
        dersim.make_scene(**tables)
    path = tmp_path / "s.toml"
    path.write_text(toml)
    with pytest.raises(SceneError) as from_file:
        dersim.load_scene(path)
    assert in_code.value.key == key == from_file.value.key
    assert str(from_file.value) == f"{path}: {in_code.value}"


def test_numpy_values_are_accepted_like_toml_ones() -> None:
    a = dersim.make_scene(rod={"vertices": np.int64(30)}, effects={"gravity": np.array([0.0, 0.0, -1.0])})
    b = dersim.make_scene(rod={"vertices": 30}, effects={"gravity": [0.0, 0.0, -1.0]})
    assert a == b


def test_advance_to_lands_on_the_time_and_frames_equal_advances() -> None:
    times = [0.0, 0.13, 0.13, 0.4, 1.0]
    framed = [st for st in dersim.Simulation(open_rod()).frames(times)]
    assert [st.t for st in framed] == times
    stepped = dersim.Simulation(open_rod())
    for t, st in zip(times, framed):
        again = stepped.advance_to(t)
        np.testing.assert_array_equal(again.positions, st.positions)
        np.testing.assert_array_equal(again.velocities, st.velocities)
    assert np.abs(framed[-1].positions - framed[0].positions).max() > 0.01


def test_time_only_runs_forward() -> None:
    sim = dersim.Simulation(open_rod())
    sim.advance_to(0.2)
    with pytest.raises(ValueError, match=r"advance_to: t = 0.1 is before the current time 0.2"):
        sim.advance_to(0.1)
    with pytest.raises(ValueError, match=r"frames: times\[1\] = 0.3 is before times\[0\] = 0.5"):
        list(sim.frames([0.5, 0.3]))
    with pytest.raises(ValueError, match="must be a finite number"):
        sim.advance_to(math.nan)


def test_state_round_trips_through_set_state() -> None:
    """Setting the state a run reached (positions, directors, velocities, spins) changes nothing: the
    energies are the same and the continued run follows the uninterrupted one."""
    ref = dersim.Simulation(open_rod())
    ref.advance_to(0.3)
    st = ref.state()
    energies = ref.energies()
    copy = dersim.Simulation(open_rod())
    copy.advance_to(0.3)
    copy.set_state(st.positions, directors=st.d1, velocities=st.velocities, spin=st.spin)
    after = copy.state()
    for name in ("positions", "velocities", "d1", "d2", "spin"):
        np.testing.assert_allclose(getattr(after, name), getattr(st, name), atol=1e-12)
    for k, v in copy.energies().items():
        assert v == pytest.approx(energies[k], rel=1e-9, abs=1e-12)


def test_set_state_twist_turns_the_frames() -> None:
    sim = dersim.Simulation(open_rod(effects={"enabled": ["stretch", "bend", "twist"]}))
    st = sim.state()
    angle = np.linspace(0.0, 1.0, st.d1.shape[0])
    sim.set_state(st.positions, twist=angle)
    d1 = sim.state().d1
    np.testing.assert_allclose(np.sum(d1 * st.d1, axis=1), np.cos(angle), atol=1e-12)
    np.testing.assert_allclose(np.sum(d1 * st.d2, axis=1), np.sin(angle), atol=1e-12)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"positions": np.zeros((5, 3))}, "set_state: positions has shape (5, 3): this rod needs (21, 3)"),
    ({"positions": "x"}, "set_state: positions: must be an array of numbers of shape (21, 3)"),
    ({"positions": np.zeros((21, 3))}, "set_state: positions: two neighbouring vertices coincide"),
    ({"directors": np.tile([1.0, 0.0, 0.0], (20, 1))}, "set_state: directors: a director is parallel"),
    ({"velocities": np.full((21, 3), np.inf)}, "set_state: velocities: entry [0, 0] is not finite"),
    ({"spin": np.zeros(3)}, "set_state: spin has shape (3,): this rod needs (20,)"),
])
def test_set_state_refuses_bad_arrays_in_one_line(kwargs: dict, fragment: str) -> None:
    sim = dersim.Simulation(open_rod())
    args = {"positions": sim.state().positions, **kwargs}
    with pytest.raises(ValueError) as err:
        sim.set_state(**args)
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_a_library_name_with_overrides() -> None:
    sim = dersim.Simulation("cantilever_vibration", ["rod.vertices=11", "output.logs=[]"])
    assert sim.scene.rod.vertices == 11 and sim.state().positions.shape == (11, 3)
