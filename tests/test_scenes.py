"""Scene files, validation, overrides, factories, the library and schedules."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios import (SceneError, actuated_segments, apply_overrides, creased_annulus, cycle, evaluate,
                       evaluate_many, hold_release, list_scenes, load_scene, load_scene_file, ramp,
                       scene_from_dict, scene_to_dict)
from scenarios.schema import DERIVED, REQUIRED, TABLES
from scenarios.spec import ScheduleSpec

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenes.md"

BASE = """
[scene]
name = "probe"
format = 1

[rod]
closed = true
length = 2.0
vertices = 64

[rest]
overcurvature = 0.7

[[rest.crease]]
centre = 0.5
angle_deg = 90.0

[[rest.crease]]
centre = 1.5
angle_deg = 120.0
sign = -1

[[actuation]]
begin = 1.75
end = 2.25
times = [0.0, 1.0]
values = [0.0, 4.0]
"""

OPEN = """
[rod]
closed = false
vertices = 20

[[boundary.clamp]]
end = "start"

[[boundary.clamp]]
end = "end"
shortening = { times = [0.0, 2.0], values = [0.0, 0.1] }
"""


def load_text(tmp_path: Path, text: str, overrides: tuple[str, ...] = ()):
    path = tmp_path / "probe.toml"
    path.write_text(text)
    return load_scene_file(path, overrides)


def raises_scene_error(key: str, *fragments: str):
    """pytest.raises for a SceneError whose message names ``key`` and every fragment."""
    pattern = re.escape(key) + ".*" + ".*".join(re.escape(f) for f in fragments)
    return pytest.raises(SceneError, match=pattern)


# --- the library -----------------------------------------------------------------------------------

REQUIRED_SCENES = ["annulus_1crease_bistable", "annulus_2crease", "annulus_1crease_switch",
                   "clamped_strip_buckling", "cantilever_vibration", "free_ring"]


def test_library_lists_the_required_scenes() -> None:
    names = [e.name for e in list_scenes()]
    assert set(REQUIRED_SCENES) <= set(names)
    for entry in list_scenes():
        assert entry.path.stem == entry.name
        assert entry.description and "\n" not in entry.description


@pytest.mark.parametrize("name", [e.name for e in list_scenes()])
def test_every_library_scene_loads(name: str) -> None:
    scene = load_scene(name)
    assert scene.name == name
    # modest: a library run stays seconds (the four-crease switch needs 800 vertices for its folds to be
    # within dersim check's 0.2 % of the continuum, and runs in the same 6.5 s as at 200)
    assert 3 <= scene.rod.vertices <= 1000, "library resolutions stay modest"
    json.dumps(scene_to_dict(scene))
    assert load_scene(f"{scene.source_dir}/{name}.toml") == scene


def test_library_annulus_equals_factory() -> None:
    scene = load_scene("annulus_1crease_bistable")
    built = creased_annulus(1, 0.7, 90.0, vertices=150, name=scene.name, description=scene.description,
                            initial={"shape": "circle", "perturbation": 0.01, "seed": 1},
                            effects={"enabled": ["stretch", "bend", "twist", "damping"],
                                     "damping_mass": 2.0},
                            time={"duration": 10.0, "dt": 0.01, "integrator": "implicit_euler"},
                            output={"stride": 10})
    assert dataclasses.replace(scene, source_dir="") == built


def test_switch_scene_actuates_the_half_opposite_the_crease() -> None:
    scene = load_scene("annulus_1crease_switch")
    (seg,) = scene.actuation
    assert (seg.begin, seg.end) == pytest.approx((0.75, 1.25))
    assert seg.C <= 0.1 * (seg.end - seg.begin)
    assert max(seg.kappa20a.values) > 0 and seg.kappa20a.values[-1] == 0.0
    assert scene.initial.shape == "static" and scene.initial.state == "inverted"


def test_validation_scenes() -> None:
    strip = load_scene("clamped_strip_buckling")
    assert not strip.rod.closed and strip.rod.length == 1.0 and not strip.rest.creases
    assert {c.end for c in strip.boundary.clamps} == {"start", "end"}
    assert evaluate(strip.boundary.clamps[1].shortening, strip.time.duration) > 0
    cantilever = load_scene("cantilever_vibration")
    assert [c.end for c in cantilever.boundary.clamps] == ["start"]
    assert "damping" not in cantilever.effects
    ring = load_scene("free_ring")
    assert ring.rod.closed and "damping" not in ring.effects and not ring.boundary.pin_rigid_modes


def test_load_scene_errors_name_the_scene() -> None:
    with raises_scene_error("scene", "no_such_scene", "annulus_2crease"):
        load_scene("no_such_scene")
    with raises_scene_error("scene", "missing.toml", "no such scene file"):
        load_scene("missing.toml")


# --- file parsing: unknown keys and ranges ---------------------------------------------------------

def test_base_scene(tmp_path: Path) -> None:
    scene = load_text(tmp_path, BASE)
    assert [c.centre for c in scene.rest.creases] == [0.5, 1.5]
    assert scene.rest.creases[1].turning == pytest.approx(-(math.pi - math.radians(120)))
    assert scene.rest.creases[0].plateau == pytest.approx(2e-4 * 0.002)
    assert scene.actuation[0].end == 2.25 and scene.actuation[0].kappa20a.values == (0.0, 4.0)
    assert scene.source_dir == str(tmp_path)


@pytest.mark.parametrize("text, key", [
    ("[rod]\nvertexes = 10\n", "rod.vertexes"),
    ("[rods]\nvertices = 10\n", "rods"),
    ("[[rest.crease]]\ncentre = 0.5\nangle_deg = 90.0\nwidth = 1.0\n", "rest.crease[0].width"),
    ("[[actuation]]\nbegin = 0.1\nend = 0.4\ntime = [0.0]\n", "actuation[0].time"),
    ("[effects]\ngravity_vector = [0.0, 0.0, 1.0]\n", "effects.gravity_vector"),
])
def test_unknown_keys_are_errors(tmp_path: Path, text: str, key: str) -> None:
    with raises_scene_error(key, "unknown"):
        load_text(tmp_path, text)


@pytest.mark.parametrize("override, key, value, allowed", [
    ("rod.vertices=2", "rod.vertices", "2", "[3, "),
    ("rod.length=-1.0", "rod.length", "-1.0", "(0, "),
    ("rest.crease[1].angle_deg=400.0", "rest.crease[1].angle_deg", "400.0", "(0, 360)"),
    ("rest.crease[0].sign=0", "rest.crease[0].sign", "0", "1 or -1"),
    ("rest.profile=\"gauss\"", "rest.profile", "gauss", "delta2"),
    ("section.poisson=0.6", "section.poisson", "0.6", "0.5]"),
    ("time.integrator=\"rk4\"", "time.integrator", "rk4", "implicit_euler"),
    ("effects.enabled=[\"bend\", \"friction\"]", "effects.enabled[1]", "friction", "plane"),
    ("effects.gravity=[0.0, 1.0]", "effects.gravity", "[0.0, 1.0]", "3 finite numbers"),
    ("rod.closed=1", "rod.closed", "1", "true or false"),
    ("time.newton_max_iterations=2.5", "time.newton_max_iterations", "2.5", "integer"),
    ("output.logs=[\"mcap\", \"mcap\"]", "output.logs[1]", "mcap", "distinct"),
    ("scene.format=2", "scene.format", "2", "[1, 1]"),
    ("rest.C=0.0", "rest.C", "0.0", "(0, "),
])
def test_out_of_range_errors_name_key_value_and_allowed(tmp_path: Path, override: str, key: str,
                                                        value: str, allowed: str) -> None:
    with raises_scene_error(key, value, allowed):
        load_text(tmp_path, BASE, (override,))


def test_error_carries_fields(tmp_path: Path) -> None:
    with pytest.raises(SceneError) as info:
        load_text(tmp_path, BASE, ("rest.crease[1].angle_deg=0.0",))
    err = info.value
    assert isinstance(err, ValueError)
    assert (err.key, err.value) == ("rest.crease[1].angle_deg", 0.0)
    assert "360" in err.allowed and str(tmp_path / "probe.toml") in str(err)


# --- overrides -------------------------------------------------------------------------------------

def test_overrides_set_keys(tmp_path: Path) -> None:
    scene = load_text(tmp_path, BASE, ("rod.vertices=400", 'time.integrator="implicit_euler"',
                                       "rest.crease[1].angle_deg=100", "actuation[0].values=[0, 8]",
                                       "effects.enabled=[\"bend\", \"damping\"]",
                                       "effects.damping_mass=0.5", "output.stride = 3"))
    assert scene.rod.vertices == 400 and scene.time.integrator == "implicit_euler"
    assert scene.rest.creases[1].angle == pytest.approx(math.radians(100))
    assert scene.actuation[0].kappa20a.values == (0.0, 8.0)
    assert scene.effects.enabled == ("bend", "damping") and scene.output.stride == 3


def test_override_bare_word_is_a_string(tmp_path: Path) -> None:
    """The shell eats the quotes of --set time.integrator="implicit_euler"."""
    scene = load_text(tmp_path, BASE, ("time.integrator=implicit_euler",))
    assert scene.time.integrator == "implicit_euler"


def test_override_of_a_nested_schedule(tmp_path: Path) -> None:
    scene = load_text(tmp_path, OPEN, ("boundary.clamp[1].shortening.values=[0.0, 0.2]",
                                       "boundary.clamp[0].rotation.values=[0.5]"))
    assert scene.boundary.clamps[1].shortening.values == (0.0, 0.2)
    assert scene.boundary.clamps[0].rotation.values == (0.5,)


@pytest.mark.parametrize("override, key, fragment", [
    ("rod.vertexes=10", "rod.vertexes", "unknown key"),
    ("mesh.vertices=10", "mesh.vertices", "no table"),
    ("actuation[3].begin=0.1", "actuation[3].begin", "1 entries"),
    ("actuation.begin=0.1", "actuation.begin", "actuation[i]"),
    ("rest.crease[7].angle_deg=10", "rest.crease[7].angle_deg", "2 entries"),
    ("rod=3", "--set", "table.key=value"),
    ("rod.vertices=[1,", "rod.vertices", "TOML value"),
    ("rod.vertices=\"many\"", "rod.vertices", "integer"),
    ("rest.crease[0].centre=5.0", "rest.crease[0].centre", "[0, 2]"),
])
def test_overrides_are_validated(tmp_path: Path, override: str, key: str, fragment: str) -> None:
    with raises_scene_error(key, fragment):
        load_text(tmp_path, BASE, (override,))


def test_apply_overrides_copies() -> None:
    data = {"rod": {"vertices": 10}}
    out = apply_overrides(data, ["rod.vertices=20", "time.dt=0.5"])
    assert data == {"rod": {"vertices": 10}} and out == {"rod": {"vertices": 20}, "time": {"dt": 0.5}}


def test_library_overrides() -> None:
    scene = load_scene("annulus_2crease", ["rod.vertices=80", "rest.overcurvature=1.5"])
    assert scene.rod.vertices == 80 and scene.kappa10 == pytest.approx(2 * math.pi * 1.5 / 2)


# --- cross-field physics ---------------------------------------------------------------------------

@pytest.mark.parametrize("text, overrides, key, fragment", [
    (OPEN, ('initial.shape="circle"',), "initial.shape", "open rod"),
    (BASE, ('initial.shape="straight"',), "initial.shape", "closed rod"),
    (BASE, ("actuation[0].end=3.75",), "actuation[0].end", "below l = 2"),
    (BASE, ("actuation[0].begin=2.5", "actuation[0].end=2.8"), "actuation[0].begin", "[0, l)"),
    (BASE, ("actuation[0].end=1.0",), "actuation[0].end", "must exceed"),
    (BASE, ("actuation[0].C=0.1",), "actuation[0].C", "boxcar"),
    (BASE, ("rest.crease[1].centre=0.506",), "rest.crease[1].centre", "overlaps"),
    (BASE, ("rest.crease[1].centre=1.998", "rest.crease[0].centre=0.002"), "rest.crease[0].centre",
     "overlaps"),
    (BASE, ("rest.count=2",), "rest.crease", "not both"),
    (BASE, ("time.dt=2.0",), "time.dt", "time.duration"),
    (BASE, ("time.dt_min=0.01",), "time.dt_min", "time.dt"),
    (BASE, ("time.dt_max=1e-4",), "time.dt_max", "at least time.dt"),
    (BASE, ('effects.enabled=["damping"]',), "effects.damping_mass", "positive"),
    (BASE, ("section.a=100.0",), "section.b", "together"),
    (BASE, ("section.a=100.0", "section.b=1.0", "section.poisson=0.3"), "section.poisson", "conflicts"),
    (BASE, ("actuation[0].times=[0.0, 0.0]",), "actuation[0].times[1]", "strictly increasing"),
    (BASE, ("actuation[0].values=[1.0]",), "actuation[0].values", "as many"),
    (BASE, ("actuation[0].period=0.5",), "actuation[0].period", "at least"),
    (BASE, ('initial.shape="static"',), "initial.state", "required"),
    (BASE, ('initial.state="folded"',), "initial.state", "only with"),
    (BASE, ('initial.shape="file"', 'initial.path="nowhere.npz"'), "initial.path", "existing file"),
    (BASE, ("boundary.pin_rigid_modes=true", "rod.closed=false", 'initial.shape="straight"',
            "actuation[0].begin=0.5", "actuation[0].end=1.0"), "boundary.pin_rigid_modes", "closed"),
    (BASE + '[[boundary.clamp]]\nend = "start"\n', (), "boundary.clamp", "open rods"),
    (OPEN + '[[boundary.clamp]]\nend = "end"\n', (), "boundary.clamp[2].end", "once"),
    (OPEN, ("boundary.clamp[1].shortening.times=[1.0, 0.5]",), "boundary.clamp[1].shortening.times[1]",
     "increasing"),
    ("[rest]\ncount = 3\n", (), "rest.angle_deg", "required"),
    ("[rod]\nlength = 1.0\n[rest]\ncount = 300\nangle_deg = 90.0\n", (), "rest.count", "overlaps"),
])
def test_cross_field_checks(tmp_path: Path, text: str, overrides: tuple[str, ...], key: str,
                            fragment: str) -> None:
    with raises_scene_error(key, fragment):
        load_text(tmp_path, text, overrides)


def test_initial_path_resolved_relative_to_the_scene_file(tmp_path: Path) -> None:
    (tmp_path / "states").mkdir()
    (tmp_path / "states" / "folded.npz").write_bytes(b"")
    scene = load_text(tmp_path, BASE, ('initial.shape="file"', 'initial.path="states/folded.npz"'))
    assert scene.initial.path == str(tmp_path / "states" / "folded.npz")


def test_defaults_and_derived_values(tmp_path: Path) -> None:
    scene = load_text(tmp_path, "[rest]\ncount = 3\nangle_deg = 120.0\n")
    assert scene.name == "probe" and scene.rod.length == 3.0
    assert [c.centre for c in scene.rest.creases] == [0.5, 1.5, 2.5]
    assert scene.initial.shape == "circle" and scene.effects.enabled == ("stretch", "bend", "twist")
    open_rod = load_text(tmp_path, "[rod]\nclosed = false\n")
    assert open_rod.initial.shape == "straight" and open_rod.rod.length == 1.0
    direct = load_text(tmp_path, "[section]\na = 100.0\nb = 2.0\n")
    assert (direct.section.a, direct.section.b) == (100.0, 2.0)


def test_every_schema_default_is_valid() -> None:
    for table, keys in TABLES.items():
        for name, key in keys.items():
            if key.default not in (REQUIRED, DERIVED) and key.kind != "schedule":
                from scenarios.schema import check_value
                default = list(key.default) if isinstance(key.default, tuple) else key.default
                check_value(f"{table}.{name}", key, default)


# --- factories -------------------------------------------------------------------------------------

@pytest.mark.parametrize("n_c", [1, 2, 3, 5])
def test_creased_annulus_geometry(n_c: int) -> None:
    scene = creased_annulus(n_c, 0.7, 90.0, vertices=60)
    assert scene.rod.closed and scene.rod.length == n_c
    assert [c.centre for c in scene.rest.creases] == pytest.approx([i - 0.5 for i in range(1, n_c + 1)])
    for c in scene.rest.creases:
        assert (c.C, c.plateau, c.angle, c.sign) == pytest.approx((0.002, 4e-7, math.pi / 2, 1))
    assert scene.kappa10 == pytest.approx(2 * math.pi * 0.7 / n_c)
    assert scene.section.a == pytest.approx(274.6, abs=0.1)
    assert scene.section.b == pytest.approx(0.6867, abs=1e-4)
    assert scene.section.a == pytest.approx(1.33 / (6 * 0.3228) * 400)
    assert scene.initial.shape == "circle"


def test_actuated_segments_between_creases() -> None:
    (one,) = actuated_segments(1, 1, 0.5)
    assert (one.begin, one.end) == pytest.approx((0.75, 1.25))
    two = actuated_segments(4, 2, 0.3)
    mids = sorted(((a.begin + a.end) / 2) % 4 for a in two)
    assert mids == pytest.approx([0.0, 2.0])
    three = actuated_segments(3, 3, 0.2, kappa20a=ramp(0.0, -5.0, 0.0, 1.0))
    assert sorted(((a.begin + a.end) / 2) % 3 for a in three) == pytest.approx([0.0, 1.0, 2.0])
    assert all(a.end - a.begin == pytest.approx(0.2) and a.kappa20a.values == (0.0, -5.0) for a in three)
    scene = creased_annulus(3, 1.5, 60.0, vertices=60, actuation=three)
    assert scene.actuation == three
    with raises_scene_error("actuation.segments", "divide"):
        actuated_segments(3, 2, 0.2)
    with raises_scene_error("actuation.length", "clear of the nominal crease regions"):
        actuated_segments(2, 2, 0.999)


def test_helper_form_in_a_file(tmp_path: Path) -> None:
    text = "[rest]\ncount = 4\nangle_deg = 90.0\n[[actuation]]\nsegments = 2\nlength = 0.3\n" \
           "times = [0.0, 1.0]\nvalues = [0.0, 3.0]\n"
    scene = load_text(tmp_path, text)
    assert [(a.begin, a.end) for a in scene.actuation] == \
        [(a.begin, a.end) for a in actuated_segments(4, 2, 0.3)]
    with raises_scene_error("actuation[0].segments", "conflicts"):
        load_text(tmp_path, text + "begin = 0.1\n")


# --- schedules -------------------------------------------------------------------------------------

def test_linear_schedule() -> None:
    s = ScheduleSpec(times=(1.0, 2.0, 4.0), values=(0.0, 2.0, -2.0))
    assert [evaluate(s, t) for t in (-5.0, 1.0, 1.5, 2.0, 3.0, 4.0, 9.0)] == \
        pytest.approx([0.0, 0.0, 1.0, 2.0, 0.0, -2.0, -2.0])
    t = np.linspace(-1, 6, 70).reshape(7, 10)
    assert evaluate_many(s, t).shape == (7, 10)
    np.testing.assert_allclose(evaluate_many(s, t), np.vectorize(lambda x: evaluate(s, x))(t))
    assert evaluate(ScheduleSpec(), 3.0) == 0.0


def test_smooth_schedule_is_c1() -> None:
    s = ScheduleSpec(times=(0.0, 1.0, 3.0), values=(0.0, 1.0, -1.0), smooth=True)
    h = 1e-6
    for knot in s.times:
        left = (evaluate(s, knot) - evaluate(s, knot - h)) / h
        right = (evaluate(s, knot + h) - evaluate(s, knot)) / h
        assert abs(left) < 1e-5 and abs(right) < 1e-5
        assert evaluate(s, knot - h) == pytest.approx(evaluate(s, knot + h), abs=1e-5)
    assert evaluate(s, 0.5) == pytest.approx(0.5) and evaluate(s, 2.0) == pytest.approx(0.0)
    t = np.linspace(-0.5, 3.5, 4001)
    slope = np.diff(evaluate_many(s, t)) / np.diff(t)
    assert np.max(np.abs(np.diff(slope))) < 1e-2, "no jumps in the slope"


def test_periodic_schedule() -> None:
    s = cycle([0.0, 5.0, 0.0, -5.0], ramp_time=1.0, hold_time=0.5)
    assert s.period == pytest.approx(6.0)
    t = np.linspace(-7.0, 20.0, 301)
    np.testing.assert_allclose(evaluate_many(s, t + s.period), evaluate_many(s, t), atol=1e-12)
    assert evaluate(s, 1.75) == pytest.approx(5.0) and evaluate(s, 4.75) == pytest.approx(-5.0)
    assert evaluate(s, 6.0) == pytest.approx(0.0) and evaluate(s, 7.75) == pytest.approx(5.0)
    assert evaluate(s, 1.0) == pytest.approx(2.5)


def test_schedule_helpers() -> None:
    r = ramp(0.0, 3.0, 1.0, 4.0)
    assert [evaluate(r, t) for t in (0.0, 2.5, 10.0)] == pytest.approx([0.0, 1.5, 3.0])
    hr = hold_release(8.0, rise=2.0, hold=1.0, fall=2.0, start=1.0)
    assert hr.times == (1.0, 3.0, 4.0, 6.0) and hr.values == (0.0, 8.0, 8.0, 0.0)
    assert hold_release(1.0, 1.0, 0.0, 1.0).times == (0.0, 1.0, 2.0)
    with pytest.raises(ValueError):
        cycle([], 1.0, 1.0)
    with pytest.raises(ValueError, match="increasing"):
        hold_release(1.0, rise=0.0, hold=1.0, fall=1.0)
    with pytest.raises(ValueError, match="increasing"):
        ramp(0.0, 1.0, 2.0, 2.0)


# --- hypothesis ------------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(n_c=st.integers(1, 6), o_c=st.floats(0.0, 5.0), gamma=st.floats(1.0, 359.0),
       C=st.floats(1e-4, 0.02), vertices=st.integers(3, 500))
def test_property_valid_annuli(n_c: int, o_c: float, gamma: float, C: float, vertices: int) -> None:
    scene = creased_annulus(n_c, o_c, gamma, C=C, vertices=vertices)
    assert scene.rod.vertices == vertices and len(scene.rest.creases) == n_c
    assert all(abs(c.turning) < math.pi for c in scene.rest.creases)
    assert scene.rest.creases[0].angle == pytest.approx(math.radians(gamma))
    assert json.loads(json.dumps(scene_to_dict(scene)))["rest"]["overcurvature"] == o_c


@settings(max_examples=60, deadline=None)
@given(key=st.sampled_from(["rod.vertices", "rest.angle_deg", "rest.C", "rest.overcurvature",
                            "time.dt", "output.stride", "initial.perturbation"]),
       value=st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                       st.booleans(), st.text(max_size=5)))
def test_property_overrides_valid_or_named(key: str, value: object) -> None:
    table, name = key.split(".")
    data = {"rest": {"count": 2, "angle_deg": 90.0}, "time": {"duration": 1e9}}
    data.setdefault(table, {})[name] = value
    try:
        scene = scene_from_dict(data)
    except SceneError as err:
        assert err.key.startswith(key) or err.key in ("rest.count", "time.dt_min")
        assert str(err).count("=") >= 1
        return
    resolved = {"rod.vertices": scene.rod.vertices, "output.stride": scene.output.stride,
                "time.dt": scene.time.dt, "initial.perturbation": scene.initial.perturbation,
                "rest.overcurvature": scene.rest.overcurvature, "rest.C": scene.rest.creases[0].C,
                "rest.angle_deg": math.degrees(scene.rest.creases[0].angle)}[key]
    assert resolved == pytest.approx(value)
    assert not isinstance(value, (bool, str)) and math.isfinite(value)


# --- docs ------------------------------------------------------------------------------------------

def test_docs_document_every_key() -> None:
    text = DOCS.read_text()
    for table, keys in TABLES.items():
        heading = f"### `[{table}]`" if table not in ("actuation", "load", "rest.crease", "boundary.clamp",
                                                      "bending.segment") \
            else f"### `[[{table}]]`"
        assert heading in text, heading
        section = text.split(heading, 1)[1].split("\n### ", 1)[0]
        for name in keys:
            assert f"| `{name}` |" in section, f"{table}.{name} is not documented"


def test_docs_list_every_library_scene() -> None:
    text = DOCS.read_text().split("## The library", 1)[1]
    for entry in list_scenes():
        assert f"| `{entry.name}` |" in text, entry.name


def test_docs_example_is_a_valid_scene(tmp_path: Path) -> None:
    example = DOCS.read_text().split("```toml\n", 1)[1].split("```", 1)[0]
    scene = load_text(tmp_path, example)
    assert scene.actuation and scene.rest.creases


def test_the_check_rates_are_a_scene_key_with_checked_values() -> None:
    """[check] rates: the library's three-crease loop names its slow rates, every other scene has the
    default ladder; a single rate or one out of range is refused with the key named."""
    assert load_scene("annulus_3crease_loop").check.rates == (0.25, 0.125, 0.0625, 0.03125, 0.015625)
    assert load_scene("annulus_1crease_switch").check.rates == (1.0, 0.5, 0.25, 0.125, 0.0625)
    with raises_scene_error("check.rates", "two or more distinct"):
        load_scene("annulus_1crease_switch", ["check.rates=[0.5, 0.5]"])
    with raises_scene_error("check.rates[0]", "0.01"):
        load_scene("annulus_1crease_switch", ["check.rates=[0.001, 1.0]"])
