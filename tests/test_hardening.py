"""Hardening (issue 13): every bad input is a one-line error, never a traceback; JSON is strict.

Property-based suites (hypothesis) feed arbitrary bytes, arbitrary TOML documents and arbitrary
``--set`` overrides into the scene loader, arbitrary argument lists into every subcommand's parser and
arbitrary nested data into the JSON writer. One subprocess test per traceback issue 13 listed checks
the message, the exit status 2 and that nothing was left half-written.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scenarios.errors import SceneError
from scenarios.library import library_path, scene_names
from scenarios.loader import load_scene, load_scene_file
from scenarios.schema import SUBTABLES, TABLES, TOP_ARRAYS, TOP_TABLES
from scenarios.spec import Scene

EXAMPLES = 300
"""Examples per property (each a cheap, in-process call)."""

PROPERTY = settings(max_examples=EXAMPLES, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ---------------------------------------------------------------- a TOML writer for the generated data

def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        code = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_string(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(doc: dict) -> str:
    """A TOML document for nested dicts: every top-level value as ``"key" = value`` (inline tables)."""
    return "".join(f"{_toml_string(k)} = {_toml_value(v)}\n" for k, v in doc.items())


# ---------------------------------------------------------------- strategies

SCHEMA_KEYS = sorted({k for t in TABLES.values() for k in t} | {"times", "values", "smooth", "period"})
TOP = list(TOP_TABLES) + list(TOP_ARRAYS)
finite = st.floats(allow_nan=False, allow_infinity=False)
scalars = st.one_of(st.booleans(), st.integers(min_value=-2 ** 63, max_value=2 ** 63 - 1),
                    st.integers(min_value=-3, max_value=1000), st.floats(), finite,
                    st.floats(min_value=-10, max_value=400), st.text(max_size=12),
                    st.sampled_from(["circle", "static", "file", "folded", "x.npz", "uniform", "graded",
                                     "implicit_euler", "generalized_alpha", "mcap", "start", "end"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.one_of(st.sampled_from(SCHEMA_KEYS), st.text(max_size=6)), inner, max_size=4)),
    max_leaves=12)
tables = st.dictionaries(st.one_of(st.sampled_from(SCHEMA_KEYS), st.text(max_size=6)), values, max_size=6)
documents = st.dictionaries(st.one_of(st.sampled_from(TOP), st.text(max_size=6)),
                            st.one_of(tables, st.lists(tables, max_size=3), values), max_size=6)


def _library_docs() -> list[tuple[str, dict]]:
    docs = []
    for name in scene_names():
        with open(library_path(name), "rb") as f:
            docs.append((name, tomllib.load(f)))
    return docs


LIBRARY = _library_docs()


@st.composite
def mutated_library_scene(draw) -> dict:
    """A library scene with a few keys set to arbitrary values (reaches the cross-field checks)."""
    import copy

    _, doc = draw(st.sampled_from(LIBRARY))
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        top = draw(st.sampled_from(TOP))
        if top in TOP_ARRAYS:
            entries = doc.setdefault(top, [{}])
            if not isinstance(entries, list) or not entries:
                entries = doc[top] = [{}]
            node, schema = draw(st.sampled_from(entries)), TABLES[top]
        else:
            node, schema = doc.setdefault(top, {}), TABLES[top]
            sub = SUBTABLES.get(top, {})
            if sub and draw(st.booleans()):
                name = draw(st.sampled_from(sorted(sub)))
                entries = node.setdefault(name, [{}]) or [{}]
                node[name] = entries
                node, schema = draw(st.sampled_from(entries)), TABLES[sub[name]]
        key = draw(st.sampled_from(sorted(schema)))
        node[key] = draw(values)
    return doc


def _scene_or_scene_error(load) -> None:
    try:
        scene = load()
    except SceneError as err:
        assert "\n" not in str(err), f"a multi-line error: {err}"
        return
    assert isinstance(scene, Scene)


# ---------------------------------------------------------------- the loader: Scene or SceneError

def test_toml_writer_round_trips():
    """The property tests reach the validator only if the generated TOML parses as written."""
    doc = {"rod": {"vertices": 60, "closed": True}, "rest": {"crease": [{"centre": 0.5, "angle_deg": 90.0}]},
           "actuation": [{"times": [0.0, 1.0], "values": [0.0, -2.5e-3]}], "scene": {"name": "a\"b\\c\x7f"}}
    assert tomllib.loads(to_toml(doc)) == doc


@PROPERTY
@given(data=st.binary(max_size=400))
def test_arbitrary_bytes_give_a_scene_or_a_scene_error(tmp_path, data):
    path = tmp_path / "scene.toml"
    path.write_bytes(data)
    _scene_or_scene_error(lambda: load_scene_file(path))


@PROPERTY
@given(doc=documents)
def test_arbitrary_toml_documents_give_a_scene_or_a_scene_error(tmp_path, doc):
    text = to_toml(doc)
    assert tomllib.loads(text) == doc or any(isinstance(v, float) and math.isnan(v) for v in _leaves(doc))
    path = tmp_path / "scene.toml"
    path.write_text(text, encoding="utf-8")
    _scene_or_scene_error(lambda: load_scene_file(path))


@PROPERTY
@given(doc=mutated_library_scene())
def test_mutated_library_scenes_give_a_scene_or_a_scene_error(tmp_path, doc):
    path = tmp_path / "scene.toml"
    path.write_text(to_toml(doc), encoding="utf-8")
    _scene_or_scene_error(lambda: load_scene_file(path))


overrides = st.one_of(
    st.text(max_size=40),
    st.builds(lambda t, k, v: f"{t}.{k}={v}", st.sampled_from(TOP + ["rest.crease[0]", "actuation[0]",
                                                                     "actuation[9]", "boundary.clamp[0]"]),
              st.sampled_from(SCHEMA_KEYS), st.one_of(st.text(max_size=12), values.map(_toml_value))))


@PROPERTY
@given(name=st.sampled_from(sorted(scene_names())), sets=st.lists(overrides, max_size=3))
def test_arbitrary_overrides_give_a_scene_or_a_scene_error(name, sets):
    _scene_or_scene_error(lambda: load_scene(name, sets))


def _leaves(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _leaves(v)
    elif isinstance(x, list):
        for v in x:
            yield from _leaves(v)
    else:
        yield x


@PROPERTY
@given(name=st.text(max_size=30))
def test_arbitrary_scene_names_give_a_scene_or_a_scene_error(name):
    _scene_or_scene_error(lambda: load_scene(name))


# ---------------------------------------------------------------- every subcommand's parser

def _subparsers() -> dict[str, argparse.ArgumentParser]:
    from dersim.cli import build_parser
    from statics.cli import build_parser as statics_parser

    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    parsers = {f"dersim {name}": p for name, p in action.choices.items()}
    parsers["python -m statics.cli"] = statics_parser()
    return parsers


SUBPARSERS = _subparsers()


def _tokens(parser: argparse.ArgumentParser):
    options = sorted(parser._option_string_actions)
    choices = sorted({str(c) for a in parser._actions if a.choices and not isinstance(a.choices, dict)
                      for c in a.choices})
    numbers = st.one_of(st.floats(), st.integers()).map(str)
    return st.one_of(st.sampled_from(options), st.sampled_from(choices or ["x"]), numbers,
                     st.text(max_size=10), st.sampled_from(["--", "-", "=", "nan", "-inf", "1,0.5", "a,b",
                                                            "1e999", "0x10", ",", "1,,2"]),
                     st.builds(lambda o, v: f"{o}={v}", st.sampled_from(options), st.text(max_size=8)))


@st.composite
def command_lines(draw):
    name = draw(st.sampled_from(sorted(SUBPARSERS)))
    parser = SUBPARSERS[name]
    return name, draw(st.lists(_tokens(parser), max_size=8))


@PROPERTY
@given(case=command_lines())
def test_arbitrary_arguments_give_a_namespace_or_a_clean_usage_error(case):
    import contextlib
    import io

    name, argv = case
    parser = SUBPARSERS[name]
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            parser.parse_args(argv)
        except SystemExit as exc:
            code = exc.code
        else:
            return
    if code == 0:  # --help
        assert "usage:" in out.getvalue()
        return
    assert code == 2, (argv, code, err.getvalue())
    text = err.getvalue()  # the usage, then one line "PROG: error: …" (which echoes the argument)
    assert text.startswith("usage:") and f"\n{parser.prog}: error: " in text, text
    assert "Traceback" not in text


def test_every_subcommand_is_fuzzed():
    names = {n.split()[-1] for n in SUBPARSERS}
    assert {"run", "statics", "check", "replay", "scenes", "bench", "sweep"} <= names


# ---------------------------------------------------------------- strict JSON

json_data = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=8),
              st.floats().map(lambda x: __import__("numpy").float64(x)),
              st.integers(-2 ** 31, 2 ** 31 - 1).map(lambda x: __import__("numpy").int32(x)),
              st.lists(st.floats(), max_size=4).map(lambda x: __import__("numpy").array(x, dtype=float))),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.tuples(inner, inner),
                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
    max_leaves=20)


@PROPERTY
@given(payload=json_data)
def test_json_written_by_the_project_is_strict(tmp_path, payload):
    from logs.jsonio import dumps, loads_strict, strict, write_json

    text = dumps(payload)
    assert loads_strict(text) == strict(payload)
    path = tmp_path / "x.json"
    write_json(path, payload)
    assert loads_strict(path.read_text(encoding="utf-8")) == strict(payload)
    assert not list(tmp_path.glob("*.tmp"))


def test_strict_json_writes_null_for_non_finite_numbers():
    import numpy as np

    from logs.jsonio import dumps, loads_strict

    doc = loads_strict(dumps({"nan": float("nan"), "inf": np.inf, "arr": np.array([1.0, -np.inf]),
                              "ok": np.float32(0.5)}))
    assert doc == {"nan": None, "inf": None, "arr": [1.0, None], "ok": 0.5}
    with pytest.raises(ValueError, match="not strict JSON"):
        loads_strict('{"a": NaN}')
    with pytest.raises(TypeError, match="set"):
        dumps({"a": {1, 2}})


# ---------------------------------------------------------------- one test per traceback of issue 13

SMALL = ["--set", "rod.vertices=40", "--set", "time.duration=0.05", "--quiet"]


def dersim_main(capsys, *argv) -> tuple[int, str]:
    """Run ``dersim.cli.main`` in this process: (exit status, stderr)."""
    from dersim.cli import main

    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    return code, capsys.readouterr().err


def one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err


def usage_error(code: int, err: str, option: str, needle: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    assert err.startswith("usage:") and f"error: argument {option}: " in err and needle in err, err


def test_a_non_utf8_scene_file_is_one_line(tmp_path, capsys):
    scene = tmp_path / "latin1.toml"
    scene.write_bytes('[scene]\ndescription = "Größe"\n'.encode("latin-1"))
    one_line_error(*dersim_main(capsys, "run", str(scene), "--out", str(tmp_path / "o")), "not UTF-8",
                   "latin1.toml")
    assert not (tmp_path / "o").exists()


def test_a_binary_scene_file_is_one_line(tmp_path, capsys):
    scene = tmp_path / "binary.toml"
    scene.write_bytes(bytes(range(256)))
    one_line_error(*dersim_main(capsys, "run", str(scene)), "binary.toml", "not UTF-8")


def test_a_directory_as_the_scene_is_one_line(tmp_path, capsys):
    (tmp_path / "d.toml").mkdir()
    one_line_error(*dersim_main(capsys, "run", str(tmp_path / "d.toml")), "is a directory")
    one_line_error(*dersim_main(capsys, "check", str(tmp_path)), "is a directory")


@pytest.mark.parametrize("where", ["under_a_file", "proc", "existing_file", "dev_null"])
def test_an_unusable_out_is_one_line_and_creates_nothing(tmp_path, capsys, where):
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    out = {"under_a_file": a_file / "sub" / "run", "proc": Path("/proc/dersim-hardening/run"),
           "existing_file": a_file, "dev_null": Path("/dev/null")}[where]
    needle = "cannot create" if where in ("under_a_file", "proc") else "is not a directory"
    one_line_error(*dersim_main(capsys, "run", "annulus_1crease_bistable", *SMALL, "--out", str(out)),
                   "--out", needle)
    assert a_file.read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def _foreign_mcap(path: Path) -> None:
    """A valid MCAP that some other program wrote: one JSON channel, no dersim metadata."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/other", "json", sid)
        w.add_message(cid, log_time=0, data=b"{}", publish_time=0)
        w.finish()


@pytest.mark.parametrize("kind, needle", [("empty", "is empty"), ("text", "not an MCAP file"),
                                          ("foreign", "not a dersim MCAP"), ("directory", "directory")])
def test_replay_of_what_is_not_a_dersim_mcap_is_one_line(tmp_path, capsys, kind, needle):
    path = tmp_path / "x.mcap"
    if kind == "empty":
        path.touch()
    elif kind == "text":
        path.write_text("hello\n")
    elif kind == "foreign":
        _foreign_mcap(path)
    else:
        path.mkdir()
    one_line_error(*dersim_main(capsys, "replay", str(path)), needle)
    assert not list(tmp_path.glob("*.rrd"))


def test_statics_bogus_param_is_one_line(tmp_path, capsys):
    out = tmp_path / "o"
    one_line_error(*dersim_main(capsys, "statics", "annulus_1crease_bistable", "--param", "bogus", "--to", "1",
                                "--out", str(out)), "--param 'bogus'", "overcurvature, crease_angle")
    assert not out.exists()


@pytest.mark.parametrize("param, to, needle", [("crease_angle", "400", "(0, 360)"),
                                               ("overcurvature", "-1", "[0, 1000]"),
                                               ("delta", "0.1", "open rods")])
def test_statics_target_out_of_range_is_one_line(tmp_path, capsys, param, to, needle):
    one_line_error(*dersim_main(capsys, "statics", "annulus_1crease_bistable", "--param", param, "--to", to,
                                "--out", str(tmp_path / "o")), needle)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("to", ["nan", "inf", "-inf", "abc"])
def test_statics_to_must_be_finite(tmp_path, capsys, to):
    usage_error(*dersim_main(capsys, "statics", "annulus_1crease_bistable", "--param", "overcurvature",
                             f"--to={to}", "--out", str(tmp_path / "o")), "--to", repr(to))
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("rates, needle", [("abc", "'abc' is not a number"), ("1", "two or more"),
                                           ("1,1", "distinct"), ("1,nan", "out of range"),
                                           ("1,0.001", "out of range"), ("1,,0.5", "'' is not a number")])
def test_check_rates_are_checked_by_the_parser(tmp_path, capsys, rates, needle):
    usage_error(*dersim_main(capsys, "check", "annulus_1crease_switch", "--rates", rates,
                             "--out", str(tmp_path / "o")), "--rates", needle)


def test_statics_from_run_bad_inputs_are_one_line(tmp_path, capsys):
    base = ["statics", "annulus_1crease_switch", "--param", "kappa20a", "--to", "1"]
    empty = tmp_path / "empty_run"
    empty.mkdir()
    one_line_error(*dersim_main(capsys, *base, "--from-run", str(empty), "--out", str(tmp_path / "a")),
                   "--from-run", "no trajectory.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("not a log")
    one_line_error(*dersim_main(capsys, *base, "--from-run", str(text), "--out", str(tmp_path / "b")),
                   "--from-run", "not an MCAP file")
    snap = Path(__file__).resolve().parents[1] / "examples" / "snap_1crease"
    one_line_error(*dersim_main(capsys, *base, "--from-run", str(snap), "--frame", "100000",
                                "--out", str(tmp_path / "c")), "--frame 100000", "allowed")
    usage_error(*dersim_main(capsys, *base, "--from-run", str(snap), "--frame", "last"), "--frame", "integer")
    one_line_error(*dersim_main(capsys, *base, "--frame", "3", "--out", str(tmp_path / "d")),
                   "--frame 3", "only with --from-run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty_run", "notes.mcap"]


def test_python_m_statics_cli_bad_inputs_are_one_line(tmp_path, capsys):
    from statics.cli import main

    assert main(["annulus_1crease_bistable", "--param", "bogus", "--to", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--param 'bogus'" in err and len(err.strip().splitlines()) == 1
    assert main([str(tmp_path), "--param", "oc", "--to", "1", "--out", str(tmp_path / "o")]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_resume_of_what_is_not_a_directory_is_one_line(tmp_path, capsys):
    one_line_error(*dersim_main(capsys, "run", "annulus_1crease_bistable", *SMALL, "--resume",
                                str(tmp_path / "missing")), "--resume", "not a directory")
    assert not (tmp_path / "missing").exists()


# ---------------------------------------------------------------- an earlier run's directory

def test_an_earlier_run_is_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"earlier": true}\n')
    (out / "trajectory.rrd").write_text("an earlier view")
    (out / "notes.txt").write_text("the user's own file")
    one_line_error(*dersim_main(capsys, "run", "annulus_1crease_bistable", *SMALL, "--out", str(out)),
                   "already holds summary.json, trajectory.rrd", "--force")
    assert (out / "summary.json").read_text() == '{"earlier": true}\n'

    code, err = dersim_main(capsys, "run", "annulus_1crease_bistable", *SMALL, "--set", 'output.logs=["mcap"]',
                            "--out", str(out), "--force")
    assert code == 0, err
    from logs.jsonio import loads_strict

    summary = loads_strict((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["vertices"] == 40
    assert not (out / "trajectory.rrd").exists(), "--force left the earlier run's view beside the new run"
    assert (out / "notes.txt").read_text() == "the user's own file"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "summary.json", "trajectory.mcap"]


def test_the_cli_end_to_end_exit_status_and_no_traceback(tmp_path):
    """The same as the in-process tests, through a real interpreter: status 2, one line, no traceback."""
    scene = tmp_path / "bad.toml"
    scene.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    out = subprocess.run([sys.executable, "-m", "dersim.cli", "run", str(scene)], capture_output=True,
                         text=True, cwd=tmp_path, timeout=300)
    one_line_error(out.returncode, out.stderr, "bad.toml", "not UTF-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


# ---------------------------------------------------------------- resource guards (issue 13 item 2)

def test_an_absurd_perturbation_is_refused_before_the_run(tmp_path, capsys):
    one_line_error(*dersim_main(capsys, "run", "annulus_1crease_bistable", *SMALL, "--set",
                                "initial.perturbation=1e6", "--out", str(tmp_path / "o")),
                   "initial.perturbation = 1e+06", "at most 0.1 × rod.length")
    assert not (tmp_path / "o").exists()


def test_a_run_that_cannot_fit_the_memory_is_refused_with_the_estimate():
    from dersim.budget import BudgetError, check

    scene = load_scene("annulus_1crease_bistable", ["rod.vertices=1000000"])
    with pytest.raises(BudgetError, match=r"rod.vertices = 1000000: the run needs 32.3 GB of memory, "
                                          r"8 GB are available \(at most about 240,000 vertices fit\)"):
        check(scene, memory=8e9)
    assert check(load_scene("annulus_1crease_bistable"), memory=8e9) == []


def test_costly_runs_are_warned_about_with_the_estimates():
    from dersim.budget import check

    scene = load_scene("annulus_1crease_bistable", ["rod.vertices=100000", "time.duration=10",
                                                    "time.dt=0.01", "output.stride=10"])
    warnings = check(scene, memory=4e9)
    assert any("3.52 GB of the 4 GB of memory" in w for w in warnings), warnings
    assert any("logs may reach 2.52 GB (101 frames of 100000 vertices" in w for w in warnings), warnings  # (200 + 50) B × 101 × 1e5
    assert any("may take 1.11 h (1e+03 steps" in w for w in warnings), warnings


def _run_sizes(tmp_path, name, duration):
    out = tmp_path / name
    code = main_quiet("run", "annulus_1crease_bistable", "--set", "rod.vertices=200", "--set",
                      f"time.duration={duration}", "--set", "time.dt=0.002", "--set", "time.adaptive=false",
                      "--set", "output.stride=1", "--quiet", "--out", str(out))
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    return summary["frames"], {k: (out / f"trajectory.{k}").stat().st_size for k in ("mcap", "rrd")}


def main_quiet(*argv) -> int:
    from dersim.cli import main

    return main(list(argv))


def test_the_output_estimate_matches_what_a_run_writes(tmp_path):
    """Bytes per frame of each log, measured as the difference of two runs (fixed costs cancel), within
    a factor 1.5 of the estimate's coefficients."""
    from dersim.budget import OUTPUT_PER_VERTEX_FRAME

    f1, s1 = _run_sizes(tmp_path, "short", 0.02)
    f2, s2 = _run_sizes(tmp_path, "long", 0.08)
    assert f2 > f1 + 20
    for kind in ("mcap", "rrd"):
        measured = (s2[kind] - s1[kind]) / (f2 - f1) / 200
        assert OUTPUT_PER_VERTEX_FRAME[kind] / 1.5 < measured < 1.5 * OUTPUT_PER_VERTEX_FRAME[kind], (kind, measured)


def test_output_max_bytes_stops_the_run_cleanly(tmp_path, capsys):
    out = tmp_path / "run"
    code, err = dersim_main(capsys, "run", "annulus_1crease_bistable", "--set", "rod.vertices=200", "--set",
                            "time.duration=5", "--set", "output.stride=1", "--set", "output.max_bytes=300000",
                            "--quiet", "--out", str(out))
    assert code == 1 and "stopped: the logs reached output.max_bytes = 300000 bytes" in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "stopped" and summary["t_final"] < 5.0
    from logs.mcap_reader import read_run

    run = read_run(out / "trajectory.mcap")
    assert not run.truncated and run.frames and run.frames[-1].t == pytest.approx(summary["t_final"])
    sizes = sum((out / f"trajectory.{k}").stat().st_size for k in ("mcap", "rrd"))
    assert sizes < 3 * 300000


def test_resume_names_the_keys_that_differ():
    from dersim.run import scene_differences
    from scenarios.loader import scene_to_dict

    a = scene_to_dict(load_scene("annulus_1crease_bistable"))
    b = scene_to_dict(load_scene("annulus_1crease_bistable", ["rest.overcurvature=0.8", "rod.vertices=64"]))
    diff = scene_differences(json.loads(json.dumps(a)), b)
    assert "rest.overcurvature: 0.7 → 0.8" in diff and "rod.vertices: 150 → 64" in diff
    assert all(d.startswith(("rest.", "rod.", "derived.")) for d in diff), diff
    assert scene_differences(a, a) == []


# ---------------------------------------------------------------- self-contained docs (issue 13 item 7)

# the paths of the design notes a user does not have, spelt so that this file does not cite them itself
FOREIGN_DOCS = ("../" + "shared/", "DESIGN" + ".md")


def test_nothing_in_the_repository_cites_the_design_outside_it():
    root = Path(__file__).resolve().parents[1]
    files = [p for ext in ("py", "md", "toml") for p in root.rglob(f"*.{ext}")
             if ".git" not in p.parts and "egg-info" not in str(p)]
    cites = [f"{p.relative_to(root)}" for p in files
             if any(s in p.read_text(encoding="utf-8", errors="replace") for s in FOREIGN_DOCS)]
    assert cites == [], cites
    assert (root / "docs" / "design.md").is_file()


# ---------------------------------------------------------------- small things (issue 13 item 9)

def test_the_packages_import_beside_unrelated_folders_of_the_same_names(tmp_path):
    """A working directory holding unrelated logs/, statics/ and scenarios/ folders (namespace packages
    on the path's first entry) must not shadow the installed packages (pyproject.toml's package-dir)."""
    for name in ("logs", "statics", "scenarios", "studies"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "notes.txt").write_text("not a package\n")
    code = ("import dersim, logs, scenarios, statics, studies\n"
            "from logs import read_run\nfrom scenarios.loader import load_scene\n"
            "from statics.cache import static_solution\n"
            "print(logs.__file__, scenarios.__file__, statics.__file__, studies.__file__)")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    root = Path(__file__).resolve().parents[1]
    assert all(Path(f).resolve().is_relative_to(root) for f in r.stdout.split()), r.stdout


def test_bench_quick_never_writes_the_committed_results(tmp_path, monkeypatch, capsys):
    """`dersim bench --quick` hands every benchmark script a results directory other than the committed
    one (runs/bench_quick by default), and refuses --out aimed at the committed results."""
    import runpy

    from dersim import cli

    committed = Path(cli.__file__).resolve().parents[1] / "benchmarks" / "results"
    before = {p.name: p.stat().st_mtime_ns for p in committed.iterdir()}
    seen = []

    def fake_run_path(path):
        return {"main": lambda argv: seen.append((Path(path).name, argv, os.environ["DERSIM_BENCH_RESULTS"]))}

    monkeypatch.setattr(runpy, "run_path", fake_run_path)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["bench", "--quick"]) == 0
    assert sorted(name for name, _, _ in seen) == sorted(cli.BENCHMARKS.values())
    assert {d for _, _, d in seen} == {str((tmp_path / "runs" / "bench_quick").resolve())}
    assert all(argv == ["--quick"] for _, argv, _ in seen)
    assert "DERSIM_BENCH_RESULTS" not in os.environ
    seen.clear()
    assert cli.main(["bench", "step_cost", "--quick", "--out", str(tmp_path / "mine")]) == 0
    assert seen == [("step_cost.py", ["--quick"], str((tmp_path / "mine").resolve()))]
    capsys.readouterr()
    assert cli.main(["bench", "--quick", "--out", str(committed)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "committed" in err and len(err.strip().splitlines()) == 1
    assert {p.name: p.stat().st_mtime_ns for p in committed.iterdir()} == before


def test_every_benchmark_script_writes_where_it_is_told():
    """Each script the bench command runs takes its results directory from DERSIM_BENCH_RESULTS."""
    from dersim import cli

    root = Path(cli.__file__).resolve().parents[1] / "benchmarks"
    for script in cli.BENCHMARKS.values():
        text = (root / script).read_text()
        assert 'os.environ.get("DERSIM_BENCH_RESULTS")' in text, script


# ---------------------------------------------------------------- progress a person can read (issue 13 item 4)

def _stderr_on_a_pty(args: list[str], cwd: Path) -> tuple[int, str]:
    """Run ``dersim ARGS`` with stderr on a fresh pseudo-terminal; (exit status, what it printed there)."""
    import pty
    import select

    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "dersim.cli", *args], cwd=cwd, stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    out = b""
    try:
        while True:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    chunk = os.read(master, 65536)
                except OSError:  # the child closed its end
                    break
                if not chunk:
                    break
                out += chunk
            elif proc.poll() is not None:
                break
    finally:
        os.close(master)
    return proc.wait(timeout=120), out.decode(errors="replace")


RUN_ARGS = ["run", "cantilever_vibration", "--set", "time.duration=0.3", "--set", "output.logs=[]"]


def test_the_run_progress_bar_is_drawn_on_a_terminal(tmp_path):
    """On a pseudo-terminal `dersim run` redraws one bar (carriage returns) with the simulated time out
    of the duration, the percentage, the state's label and the steps; no CUDA warning on a machine
    without a GPU."""
    code, err = _stderr_on_a_pty([*RUN_ARGS, "--out", str(tmp_path / "run")], tmp_path)
    assert code == 0, err
    assert "\r" in err and "100%|" in err and "0.3/0.3 t" in err, err[-2000:]
    assert "state straight" in err and "steps 30" in err, err[-2000:]
    assert "CUDA" not in err


def test_the_progress_stays_out_of_a_log(tmp_path):
    """With stderr a pipe (a log) the same run writes no bar: no carriage return, no cursor codes,
    a plain line per tenth of the duration and nothing else."""
    r = subprocess.run([sys.executable, "-m", "dersim.cli", *RUN_ARGS, "--out", str(tmp_path / "run")],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "\r" not in r.stderr and "\x1b" not in r.stderr and "|" not in r.stderr
    lines = r.stderr.splitlines()
    assert 5 <= len(lines) <= 11 and all(line.startswith("cantilever_vibration: ") for line in lines), lines
    assert lines[-1].startswith("cantilever_vibration: 100%") and "CUDA" not in r.stderr
    quiet = subprocess.run([sys.executable, "-m", "dersim.cli", *RUN_ARGS, "--out", str(tmp_path / "q"),
                            "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_summary_reports_the_wall_time_and_its_parts(tmp_path):
    from dersim.run import run_scene

    scene = load_scene("cantilever_vibration", ["time.duration=0.1"])
    summary = run_scene(scene, tmp_path / "run", progress=False)
    parts = json.loads((tmp_path / "run" / "summary.json").read_text())["wall_parts"]
    assert parts == summary["wall_parts"]
    assert set(parts) == {"total", "statics", "setup", "stepping", "logging"}
    assert all(v >= 0.0 for v in parts.values()) and parts["statics"] == 0.0  # a straight start
    assert parts["setup"] + parts["stepping"] + parts["logging"] <= parts["total"]
    assert parts["stepping"] <= summary["wall_seconds"]


def test_a_bar_not_on_a_terminal_writes_a_line_per_tenth():
    import io

    from dersim.progress import ProgressBar

    log = io.StringIO()
    bar = ProgressBar(2.0, "demo", unit="t", stream=log)
    assert not bar.on_terminal
    for k in range(201):
        bar.update_to(0.01 * k, steps=k)
    bar.message("a message")
    bar.close()
    lines = log.getvalue().splitlines()
    assert lines[-1] == "a message" and len(lines) == 11
    assert lines[0] == "demo: 10%  0.2/2 t  steps 20" and lines[-2].startswith("demo: 100%  2/2 t")


def test_statics_progress_speaks_the_users_units():
    from studies.progress import branch_in_words, parameter_in_user_units

    assert parameter_in_user_units("crease_angle", math.pi / 2) == "γ = 90°"
    assert parameter_in_user_units("overcurvature", 0.7) == "O_c = 0.7"
    assert branch_in_words("circle:bp0+") == "circle, switched at its branch point 1 (+ side)"
    assert branch_in_words("inverted:crease_angle") == "inverted, through γ"


def test_the_first_static_start_says_it_will_be_cached(tmp_path):
    """A static start not in the cache is announced in one line naming the state and the cache; the
    second run reads it silently."""
    env = {**os.environ, "DERSIM_STATICS_CACHE": str(tmp_path / "cache")}
    args = [sys.executable, "-m", "dersim.cli", "run", "annulus_1crease_switch", "--set", "time.duration=0.02",
            "--set", "output.logs=[]", "--quiet"]
    first = subprocess.run([*args, "--out", str(tmp_path / "a")], env=env, capture_output=True, text=True,
                           timeout=600)
    assert first.returncode == 0, first.stderr
    notice = [line for line in first.stderr.splitlines() if "computing the static start" in line]
    assert len(notice) == 1 and "'inverted'" in notice[0] and str(tmp_path / "cache") in notice[0]
    again = subprocess.run([*args, "--out", str(tmp_path / "b")], env=env, capture_output=True, text=True,
                           timeout=600)
    assert again.returncode == 0 and "computing the static start" not in again.stderr
