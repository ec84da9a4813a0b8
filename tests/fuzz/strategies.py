"""Hypothesis strategies for the fuzzers: task files, mocap sessions, demonstrations.

Structure-aware: each strategy starts from a valid file and breaks it the way people and
tools do. Task files start from ``tasks/pour.yaml``'s data (keys deleted, renamed, added;
values of the wrong type or out of range; graph targets, the initial state and the finals
pointed elsewhere), are dumped to YAML and then damaged as text (syntax characters, tags,
anchors and aliases, merge keys, deep nesting, a second document) and as bytes (UTF-16,
Latin-1, a BOM, invalid UTF-8, NUL bytes, bit flips, truncation). Mocap sessions and
demonstrations start from a small valid recording and are rewritten with broken records
(wrong topics, schemas, encodings, JSON, missing objects, NaN/inf, millimetres, non-unit
quaternions, frame numbers) or damaged as bytes; Vicon CSV exports get broken headers,
units, ragged rows and unreadable cells.

:data:`FUZZ` is the settings every fuzz test uses: derandomized (the same examples on
every run, so CI is deterministic), no deadline, no example database in the working tree.
``FUZZ_SCALE=10`` multiplies the example counts for a longer local run.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from hypothesis import HealthCheck, Phase, event, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hal.demonstration import Demonstration
from hal.mocap.session import MocapSession
from hal.testing.demonstrations import random_demonstration
from orchestrator.schema.loader import include_file
from orchestrator.schema.yaml_reader import read_yaml

REPO = Path(__file__).resolve().parents[2]
TASKS = REPO / "tasks"
#: environment of a subprocess running this checkout's modules
REPO_ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p),
}
def _pour_data() -> dict[str, Any]:
    located = read_yaml(TASKS / "pour.yaml")
    include_file(located, TASKS / "pour.yaml", "scene")  # the scene file's data inline
    return located.data


#: tasks/pour.yaml's data with its scene file's inline, read as the loader reads them
#: (YAML 1.2: ``on`` is a key): mutations reach the scene too
POUR: dict[str, Any] = _pour_data()
SCALE = float(os.environ.get("FUZZ_SCALE", "1"))

FUZZ = settings(
    derandomize=True,
    deadline=None,
    database=None,
    phases=(Phase.explicit, Phase.generate, Phase.shrink),  # no explain: no patch files
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def examples(n: int) -> settings:
    """:data:`FUZZ` with ``n`` examples (times ``FUZZ_SCALE``)."""
    return settings(FUZZ, max_examples=max(1, round(n * SCALE)))


def read_or_refused(
    path: Path, raw: bytes, read: Callable[[Path], Any], error: type[Exception]
) -> Any:
    """``raw`` written to ``path`` and read back with ``read``: what it returns, or None
    when it raised ``error`` with a message that starts with the path (the only failure
    a reader may have); a hypothesis event names the outcome."""
    path.write_bytes(raw)
    try:
        result = read(path)
    except error as err:
        assert str(err).startswith(str(path)), err
        event(f"{error.__name__}: {str(err)[len(str(path)) + 2 :][:30]}")
        return None
    event("read")
    return result


# -- values ------------------------------------------------------------------------------
NAMES = ["grasp_bottle", "reach_glass", "pour", "done", "failed", "retry", "aborted"]
AWKWARD_STRINGS = [
    "", " ", "retry", "success", "failure", "yes", "no", "on", "off", "null", "~", "true",
    ".nan", ".inf", "-1", "1e999", "0x10", "bottle", "entry", "left_gripper", "../../etc",
    "demos/*/*.mcap", "/", "é", "\u202e", "a" * 300, "\t", "{}", "[]", "*", "&", "!!str",
]
NUMBERS = st.one_of(
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1, 0.0, -0.0, 1e-300, 1e300, 2**63, -(2**63) - 1]),
)
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    NUMBERS,
    st.sampled_from(AWKWARD_STRINGS + NAMES),
    st.text(max_size=12),
)
JUNK: st.SearchStrategy[Any] = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=8),
        st.dictionaries(st.sampled_from([*NAMES, "x", "from", "type", "on"]), inner, max_size=3),
    ),
    max_leaves=8,
)
KNOWN_KEYS = sorted(
    {
        "version", "name", "robot", "skills", "states", "initial", "final", "logging", "type",
        "rate_hz", "world", "bottle", "glass", "xy", "range", "liquid_ml", "workspace", "min",
        "max", "demos", "params", "skill", "arm", "goal", "from", "offset", "rotate", "axis",
        "deg", "frame", "follow", "tolerances", "timeout", "dwell", "on_enter", "on_exit",
        "checks", "check", "object", "monitors", "holding", "retries", "on", "mocap",
        "succeeded", "check_failed", "collision", "gripper", "side", "wait", "min_ml",
    }
)


SPECIAL_NUMBERS = st.sampled_from(
    [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, -0.0, 0, -1, 1e-320, 10**400,
     2**64, 0.5, 7]
)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _paths(data: Any, here: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path (keys and indices) in nested dicts and lists, the root excluded."""
    out = []
    if isinstance(data, dict):
        for k, v in data.items():
            out.append((*here, k))
            out.extend(_paths(v, (*here, k)))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out.append((*here, i))
            out.extend(_paths(v, (*here, i)))
    return out


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    for p in path[:-1]:
        data = data[p]
    return data


def _nudge(value: Any, factor: float) -> Any:
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        return type(value)(value * factor) if isinstance(value, float) else round(value * factor)
    if isinstance(value, list):
        return [_nudge(v, factor) for v in value]
    return value


@st.composite
def task_data(draw: st.DrawFn, max_mutations: int = 4) -> dict[str, Any]:
    """``tasks/pour.yaml``'s data with 0 to ``max_mutations`` structural mutations."""
    data = copy.deepcopy(POUR)
    for _ in range(draw(st.integers(0, max_mutations))):
        if draw(st.integers(0, 3)) == 0:  # a number leaf made NaN, inf, huge, negative...
            leaves = [p for p in _paths(data) if _is_number(_parent(data, p)[p[-1]])]
            if leaves:
                leaf = draw(st.sampled_from(leaves))
                _parent(data, leaf)[leaf[-1]] = draw(SPECIAL_NUMBERS)
            continue
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(data, path)
        key = path[-1]
        op = draw(
            st.sampled_from(["delete", "replace", "add_key", "rename", "graph", "nudge", "state"])
        )
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(JUNK)
        elif op == "add_key":
            target = parent if isinstance(parent, dict) else data
            target[draw(st.sampled_from([*KNOWN_KEYS, "colour", "Version", "states "]))] = draw(
                JUNK
            )
        elif op == "rename" and isinstance(parent, dict):
            new = draw(st.sampled_from([*KNOWN_KEYS, "Timeout", "on ", "", "0"]))
            parent[new] = parent.pop(key)
        elif op == "graph":
            states = data.get("states")
            if isinstance(states, dict) and states:
                name = draw(st.sampled_from(sorted(states, key=str)))
                state = states[name]
                target = draw(st.sampled_from([*NAMES, *AWKWARD_STRINGS[:8]]))
                where = draw(st.sampled_from(["on", "initial", "final", "skill"]))
                if where == "on" and isinstance(state, dict):
                    on = state.setdefault("on", {})
                    if isinstance(on, dict):
                        on[draw(st.sampled_from([*KNOWN_KEYS[-8:], "succeeded", "timeout"]))] = (
                            target
                        )
                elif where == "initial":
                    data["initial"] = target
                elif where == "final":
                    data["final"] = {target: draw(st.sampled_from(["success", "failure", "ok"]))}
                elif isinstance(state, dict):
                    state["skill"] = target
        elif op == "nudge":
            parent[key] = _nudge(parent[key], draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, 1e6])))
        elif op == "state":
            states = data.get("states")
            if isinstance(states, dict) and states:
                name = draw(st.sampled_from(sorted(states, key=str)))
                if draw(st.booleans()):
                    del states[name]
                else:
                    states[name + "_copy"] = copy.deepcopy(states[name])
    return data


@st.composite
def task_data_with_bad_numbers(draw: st.DrawFn) -> dict[str, Any]:
    """``tasks/pour.yaml``'s data, valid but for one to three numbers (NaN, inf, huge,
    negative, zero...): the files that pass the syntax and reach the semantic checks."""
    data = copy.deepcopy(POUR)
    leaves = [p for p in _paths(data) if _is_number(_parent(data, p)[p[-1]])]
    for leaf in draw(st.lists(st.sampled_from(leaves), min_size=1, max_size=3, unique=True)):
        value = draw(st.one_of(SPECIAL_NUMBERS, st.floats(-1e4, 1e4), st.integers(-50, 50)))
        _parent(data, leaf)[leaf[-1]] = value
    return data


def _dotted(path: tuple[Any, ...]) -> str:
    return ".".join(str(p) for p in path)


YAML_VALUES = [
    "1", "-1", "0", ".nan", ".inf", "1e400", "[", "]", "{a: 1}", "[0, 0, 0]", "[1, 2]", "null",
    "", "x", "true", "no", "retry", "done", "!!python/name:os.system", "*a", "&a 1", "'",
    "{from: bottle}", "[{gripper: open}]", "99999999999999999999999", "\x00",
]


@st.composite
def overrides(draw: st.DrawFn) -> list[str]:
    """``--set KEY=VALUE`` arguments: existing dotted keys (and list indices), new and
    malformed keys; YAML values of every kind, broken ones included."""
    keys = [_dotted(p) for p in _paths(POUR)]
    out = []
    for _ in range(draw(st.integers(1, 3))):
        key = draw(
            st.one_of(
                st.sampled_from(keys),
                st.sampled_from(keys).map(lambda k: k + draw(st.sampled_from([".x", ".0", ".-1"]))),
                st.sampled_from(["", ".", "states..timeout", "a.b.c", "version.x", "0", "="]),
            )
        )
        value = draw(st.one_of(st.sampled_from(YAML_VALUES), st.text(max_size=8)))
        out.append(draw(st.sampled_from([f"{key}={value}", key, f"{key}=={value}"])))
    return out


def _dump(data: Any, flow: bool | None, sort: bool) -> str:
    try:
        return yaml.safe_dump(data, default_flow_style=flow, sort_keys=sort, allow_unicode=True)
    except (yaml.YAMLError, TypeError, ValueError):
        return yaml.safe_dump(POUR)


TAGS = [
    "!!python/object/apply:os.system ['true'] ",
    "!!python/name:os.system ",
    "!!binary aGVsbG8= ",
    "!custom ",
    "!!set ",
    "!!omap ",
    "!!float ",
    "!!str ",
    "!!int ",
    "!!timestamp ",
    "!<tag:example.com,2000:x> ",
]
SNIPPETS = [
    ":", "- ", "[", "]", "{", "}", "&a ", "*a", "*undefined", "<<: *a\n", "? ", "|", ">",
    "#", "'", '"', "\t", "\n", "  ", "%", "@", "`", ",", "\x00", "\ufeff", "\r", "\x85",
    "\u2028", "---\n", "...\n", "%YAML 1.1\n---\n", "1e400", ".nan", "-.inf", "~",
    "0o17", "0x1F", "2001-12-14t21:59:43.10-05:00", "=", "\\", "\x1b[31m",
]


def alias_bomb(levels: int) -> str:
    """A "billion laughs" document of ``levels`` levels of 9 aliases each."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels):
        refs = ", ".join([f"*a{i - 1}"] * 9)
        lines.append(f"a{i}: &a{i} [{refs}]")
    return "\n".join(lines) + "\n"


@st.composite
def task_text(draw: st.DrawFn) -> str:
    """A task file's text: mutated data, dumped, then 0-3 text-level mutations."""
    text = _dump(
        draw(task_data()), draw(st.sampled_from([None, False, True])), draw(st.booleans())
    )
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3]))):
        op = draw(
            st.sampled_from(
                ["insert", "delete", "dup_line", "indent", "tag", "anchor", "nest", "bomb", "doc"]
            )
        )
        lines = text.splitlines(keepends=True) or [""]
        if op == "insert":
            i = draw(st.integers(0, len(text)))
            text = text[:i] + draw(st.sampled_from(SNIPPETS)) + text[i:]
        elif op == "delete" and text:
            i = draw(st.integers(0, len(text) - 1))
            text = text[:i] + text[i + draw(st.integers(1, 40)) :]
        elif op == "dup_line":
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(draw(st.integers(0, len(lines))), lines[i])
            text = "".join(lines)
        elif op == "indent":
            i = draw(st.integers(0, len(lines) - 1))
            lines[i] = draw(st.sampled_from([" ", "  ", "\t", ""])) + lines[i].lstrip(
                " " if draw(st.booleans()) else ""
            )
            text = "".join(lines)
        elif op == "tag":
            i = draw(st.integers(0, len(lines) - 1))
            head, sep, tail = lines[i].partition(": ")
            if sep:
                lines[i] = head + sep + draw(st.sampled_from(TAGS)) + tail
            text = "".join(lines)
        elif op == "anchor":
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            head, sep, tail = lines[i].partition(": ")
            if sep:
                lines[i] = head + sep + "&x " + tail
            head, sep, tail = lines[j].partition(": ")
            if sep:
                lines[j] = head + sep + draw(st.sampled_from(["*x", "*x\n", "{<<: *x}"])) + "\n"
            text = "".join(lines)
        elif op == "nest":
            depth = draw(st.sampled_from([10, 200, 1000, 5000]))
            i = draw(st.integers(0, len(lines)))
            lines.insert(i, "deep: " + "[" * depth + "]" * depth + "\n")
            text = "".join(lines)
        elif op == "bomb":
            text = alias_bomb(draw(st.integers(3, 9))) + text
        elif op == "doc":
            text = text + "---\n" + text
    return text


@st.composite
def task_bytes(draw: st.DrawFn) -> bytes:
    """A task file's bytes: :func:`task_text` in some encoding, maybe damaged."""
    text = draw(task_text())
    encoding = draw(st.sampled_from(["utf-8"] * 6 + ["utf-8-sig", "utf-16", "latin-1"]))
    raw = text.encode(encoding, errors="replace")
    for _ in range(draw(st.sampled_from([0, 0, 0, 0, 0, 1, 2]))):
        op = draw(st.sampled_from(["flip", "truncate", "bytes"]))
        if op == "flip" and raw:
            i = draw(st.integers(0, len(raw) - 1))
            raw = raw[:i] + bytes([raw[i] ^ (1 << draw(st.integers(0, 7)))]) + raw[i + 1 :]
        elif op == "truncate":
            raw = raw[: draw(st.integers(0, len(raw)))]
        else:
            i = draw(st.integers(0, len(raw)))
            junk = draw(st.sampled_from([b"\xff\xfe", b"\xc3", b"\x00", b"\xed\xa0\x80", b"\x80"]))
            raw = raw[:i] + junk + raw[i:]
    return raw


# -- mocap sessions ------------------------------------------------------------------------
MOCAP_OBJECTS = ("body", "elbow_right", "wrist_right")


def small_session(n: int = 24, rate_hz: float = 100.0) -> MocapSession:
    """A valid session: three objects, ``n`` frames, a dropout, metadata."""
    rng = np.random.default_rng(0)
    poses = {}
    for k, name in enumerate(MOCAP_OBJECTS):
        p = rng.uniform(-1.5, 1.5, (n, 3))
        q = Rotation.random(n, random_state=k).as_quat()
        poses[name] = np.hstack([p, q])
    poses["wrist_right"][3:5] = np.nan
    return MocapSession("fuzz", rate_hz, poses, {"operator": "fuzz", "seed": 1})


@st.composite
def session_arrays(draw: st.DrawFn) -> tuple[float, dict[str, np.ndarray], dict[str, Any]]:
    """Rate, per-object arrays and metadata of a session with 0-3 value-level faults
    (NaN/inf, millimetres, non-unit quaternions, missing objects, ragged lengths)."""
    s = small_session(draw(st.integers(1, 30)))
    poses = {k: v.copy() for k, v in s.poses.items()}
    rate: float = draw(st.sampled_from([100.0] * 6 + [120.0, 20.0, 0.0, -5.0, np.nan, np.inf]))
    meta: dict[str, Any] = dict(s.metadata)
    for _ in range(draw(st.integers(0, 3))):
        name = draw(st.sampled_from(sorted(poses))) if poses else None
        op = draw(
            st.sampled_from(["nan", "inf", "mm", "quat", "drop", "ragged", "invisible", "value"])
        )
        if name is None:
            break
        arr = poses[name]
        n = len(arr)
        if n == 0:
            continue
        k = draw(st.integers(0, n - 1))
        c = draw(st.integers(0, 6))
        if op == "nan":
            arr[k, c] = np.nan
        elif op == "inf":
            arr[k, c] = draw(st.sampled_from([np.inf, -np.inf, 1e308]))
        elif op == "mm":
            with np.errstate(over="ignore", invalid="ignore"):  # an earlier 1e308 may overflow
                arr[:, :3] *= 1000.0
        elif op == "quat":
            with np.errstate(over="ignore", invalid="ignore"):
                arr[k, 3:] *= draw(st.sampled_from([0.0, 0.5, 1.01, 2.0, -1.0]))
        elif op == "drop":
            del poses[name]
        elif op == "ragged":
            poses[name] = arr[: draw(st.integers(0, n))]
        elif op == "invisible":
            arr[:] = np.nan
        else:
            arr[k, c] = draw(st.floats(allow_nan=True, allow_infinity=True, width=64))
    return rate, poses, meta


def write_mcap_records(
    objects: dict[str, list[Any]],
    metadata: dict[str, str] | None,
    schema: tuple[str, str] = ("mocap.Pose", "jsonschema"),
    message_encoding: str = "json",
    topic_prefix: str = "/mocap/",
    times: Callable[[int], int] = lambda k: k * 10_000_000,
) -> bytes:
    """An MCAP file of ``objects[name] = [message body (bytes or JSON-able), ...]``."""
    from mcap.writer import Writer

    with io.BytesIO() as stream:
        writer = Writer(stream)
        writer.start(profile="", library="fuzz")
        sid = writer.register_schema(schema[0], schema[1], b"{}")
        for name, messages in objects.items():
            ch = writer.register_channel(topic_prefix + name, message_encoding, sid)
            for k, body in enumerate(messages):
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
                writer.add_message(ch, times(k), data, times(k))
        if metadata is not None:
            writer.add_metadata("mocap_session", metadata)
        writer.finish()
        return stream.getvalue()


MESSAGE_FAULTS = [
    lambda m: {**m, "frame": "x"},
    lambda m: {**m, "frame": -m["frame"] - 1},
    lambda m: {**m, "frame": 10**12},
    lambda m: {**m, "frame": 1.5},
    lambda m: {**m, "frame": None},
    lambda m: {k: v for k, v in m.items() if k != "frame"},
    lambda m: {**m, "pose": (m["pose"] or [0.0] * 7)[:5]},
    lambda m: {**m, "pose": "abcdefg"},
    lambda m: {**m, "pose": [["x"]] * 7},
    lambda m: {**m, "pose": {"x": 1}},
    lambda m: {**m, "pose": 3},
    lambda m: {**m, "pose": [True] * 7},
    lambda m: {**m, "visible": "yes"},
    lambda m: {**m, "visible": True, "pose": None},
    lambda m: [m],
    lambda m: "just a string",
    lambda m: None,
    lambda m: b"\xff\xfe not json",
    lambda m: b"{" * 3000,
    lambda m: b'{"frame": 1, "pose": [NaN, Infinity, 0, 0, 0, 0, 1], "visible": true}',
    lambda m: b'{"frame": 1e999, "pose": null}',
]
META_FAULTS: list[Callable[[dict[str, str]], dict[str, str] | None]] = [
    lambda d: None,
    lambda d: {k: v for k, v in d.items() if k != "rate_hz"},
    lambda d: {**d, "rate_hz": "not json"},
    lambda d: {**d, "rate_hz": '"100"'},
    lambda d: {**d, "rate_hz": "null"},
    lambda d: {**d, "rate_hz": "[100]"},
    lambda d: {**d, "rate_hz": "0"},
    lambda d: {**d, "rate_hz": "-100"},
    lambda d: {**d, "rate_hz": "NaN"},
    lambda d: {**d, "rate_hz": "Infinity"},
    lambda d: {**d, "rate_hz": "1e999"},
    lambda d: {**d, "rate_hz": "1e-300"},
    lambda d: {**d, "operator": "{not json"},
    lambda d: {**d, "seed": ""},
]


@st.composite
def mocap_mcap_bytes(draw: st.DrawFn) -> bytes:
    """A mocap MCAP file: valid, with broken arrays, broken records, or damaged bytes."""
    rate, poses, meta = draw(session_arrays())
    n = max((len(p) for p in poses.values()), default=0)
    objects: dict[str, list[Any]] = {}
    for name, arr in poses.items():
        rows = []
        for k, row in enumerate(arr):
            seen = not bool(np.isnan(row).any())
            rows.append({"frame": k, "t": k * 0.01, "pose": row.tolist() if seen else None,
                         "visible": seen})
        objects[name] = rows
    metadata: dict[str, str] | None = {"rate_hz": json.dumps(rate)}
    assert metadata is not None
    metadata.update({k: json.dumps(v) for k, v in meta.items()})
    schema = ("mocap.Pose", "jsonschema")
    encoding, prefix = "json", "/mocap/"
    for _ in range(draw(st.integers(0, 2))):
        op = draw(st.sampled_from(["message", "meta", "schema", "encoding", "topic", "extra"]))
        if op == "message" and objects and n:
            name = draw(st.sampled_from(sorted(objects)))
            if objects[name]:
                k = draw(st.integers(0, len(objects[name]) - 1))
                objects[name][k] = draw(st.sampled_from(MESSAGE_FAULTS))(objects[name][k])
        elif op == "meta":
            metadata = draw(st.sampled_from(META_FAULTS))(metadata or {})
        elif op == "schema":
            schema = draw(st.sampled_from([("", ""), ("other", "protobuf"), ("mocap.Pose", "x")]))
        elif op == "encoding":
            encoding = draw(st.sampled_from(["cdr", "protobuf", "", "JSON"]))
        elif op == "topic":
            prefix = draw(st.sampled_from(["/vicon/", "mocap/", "/mocap", "/mocap//", ""]))
        else:
            objects["/weird"] = [{"frame": 0, "pose": None}]
    raw = write_mcap_records(objects, metadata, schema, encoding, prefix)
    op = draw(st.sampled_from(["none"] * 5 + ["truncate", "flip", "garbage"]))
    if op == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif op == "flip":
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(raw) - 1))
            raw = raw[:i] + bytes([raw[i] ^ (1 << draw(st.integers(0, 7)))]) + raw[i + 1 :]
    elif op == "garbage":
        raw = draw(st.sampled_from([b"", b"\x89MCAP0\r\n", b"not mcap", raw[:8] + raw[:8]]))
    return raw


# -- Vicon CSV -----------------------------------------------------------------------------
def vicon_rows(session: MocapSession) -> list[list[str]]:
    """A Tracker CSV export of ``session`` as rows of cells."""
    import tempfile

    from hal.mocap.vicon_csv import write_vicon_csv

    with tempfile.TemporaryDirectory() as folder:
        text = write_vicon_csv(Path(folder) / "s.csv", session).read_text()
    return list(csv.reader(io.StringIO(text)))


BASE_CSV = vicon_rows(small_session(12))
CELLS = [
    "", " ", "abc", "1,2", "nan", "NaN", "inf", "-inf", "1e999", "1e-999", "0x10", "1_000",
    "٣", "1.5", "-0", "Frame", "RX", "mm", "deg", "m", "rad", "in", '"', "\x00", "1e308",
    "99999999999999999999", "-5", "0",
]


@st.composite
def vicon_csv_bytes(draw: st.DrawFn) -> bytes:
    """A Vicon Tracker CSV export with 0-4 faults in its header, units or rows."""
    rows = [list(r) for r in BASE_CSV]
    for _ in range(draw(st.integers(0, 4))):
        op = draw(
            st.sampled_from(
                ["cell", "header", "units", "ragged", "drop_row", "dup_row", "frame", "blank",
                 "swap", "scale"]
            )
        )
        if not rows:
            break
        if op == "cell":
            i = draw(st.integers(0, len(rows) - 1))
            if rows[i]:
                rows[i][draw(st.integers(0, len(rows[i]) - 1))] = draw(st.sampled_from(CELLS))
        elif op == "header":
            i = draw(st.integers(0, min(4, len(rows) - 1)))
            if rows[i]:
                j = draw(st.integers(0, len(rows[i]) - 1))
                rows[i][j] = draw(st.sampled_from([*CELLS, "Objects", "Trajectories", "Sub Frame"]))
        elif op == "units" and len(rows) > 4:
            rows[4] = [draw(st.sampled_from(["mm", "m", "rad", "deg", "cm", ""])) for _ in rows[4]]
        elif op == "ragged":
            i = draw(st.integers(0, len(rows) - 1))
            k = draw(st.integers(0, len(rows[i]) + 3))
            rows[i] = (rows[i] + ["1"] * 3)[:k]
        elif op == "drop_row":
            del rows[draw(st.integers(0, len(rows) - 1))]
        elif op == "dup_row":
            i = draw(st.integers(0, len(rows) - 1))
            rows.insert(draw(st.integers(0, len(rows))), list(rows[i]))
        elif op == "frame" and len(rows) > 5:
            i = draw(st.integers(5, len(rows) - 1))
            if rows[i]:
                rows[i][0] = draw(st.sampled_from(["0", "-3", "1", "1000000000000", "2", "x", ""]))
        elif op == "blank":
            rows.insert(draw(st.integers(0, len(rows))), [])
        elif op == "swap" and len(rows) > 6:
            i, j = draw(st.integers(5, len(rows) - 1)), draw(st.integers(5, len(rows) - 1))
            rows[i], rows[j] = rows[j], rows[i]
        elif op == "scale" and len(rows) > 5:
            i = draw(st.integers(5, len(rows) - 1))
            rows[i] = [c if k < 2 else _times(c, 1000.0) for k, c in enumerate(rows[i])]
    buf = io.StringIO()
    csv.writer(buf, lineterminator=draw(st.sampled_from(["\n", "\r\n", "\r"]))).writerows(rows)
    raw = buf.getvalue().encode(draw(st.sampled_from(["utf-8"] * 6 + ["utf-8-sig", "utf-16"])))
    op = draw(st.sampled_from(["none"] * 5 + ["truncate", "flip", "bytes"]))
    if op == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif op == "flip" and raw:
        i = draw(st.integers(0, len(raw) - 1))
        raw = raw[:i] + bytes([raw[i] ^ (1 << draw(st.integers(0, 7)))]) + raw[i + 1 :]
    elif op == "bytes":
        i = draw(st.integers(0, len(raw)))
        raw = raw[:i] + draw(st.sampled_from([b"\x00", b"\xff", b"\xc3(", b'"'])) + raw[i:]
    return raw


def _times(cell: str, factor: float) -> str:
    try:
        return repr(float(cell) * factor)
    except ValueError:
        return cell


# -- demonstrations --------------------------------------------------------------------------
def small_demo(n: int = 12) -> Demonstration:
    """A valid demonstration of ``n`` samples at 50 Hz, orientations from scipy's
    ``Rotation.random`` (seed 0)."""
    quat = Rotation.random(n, random_state=0).as_quat()
    return random_demonstration(n, orientation=quat, metadata={"task": "fuzz", "seed": 0})


def demo_messages(demo: Demonstration) -> dict[str, list[dict[str, Any]]]:
    """The three topics' message bodies, as :func:`hal.demonstration.write_demonstration`
    writes them."""
    out: dict[str, list[dict[str, Any]]] = {"ee_pose": [], "ee_velocity": [], "joint_states": []}
    for k in range(len(demo)):
        t = float(demo.t[k])
        p, o = demo.position[k].tolist(), demo.orientation[k].tolist()
        out["ee_pose"].append(
            {
                "timestamp": {"sec": 0, "nsec": 0},
                "frame_id": "base",
                "pose": {
                    "position": dict(zip("xyz", p)),
                    "orientation": dict(zip("xyzw", o)),
                },
            }
        )
        out["ee_velocity"].append(
            {"t": t, "linear": demo.linear_velocity[k].tolist(),
             "angular": demo.angular_velocity[k].tolist()}
        )
        out["joint_states"].append(
            {"t": t, "name": list(demo.joint_names), "position": demo.q[k].tolist(),
             "velocity": demo.dq[k].tolist()}
        )
    return out


def _set_in(body: Any, path: tuple[Any, ...], value: Any) -> Any:
    """``body`` with ``value`` at ``path``; unchanged when an earlier fault already made the
    path impossible (the message replaced by raw bytes, a field on it by a scalar)."""
    body = copy.deepcopy(body)
    node = body
    try:
        for p in path[:-1]:
            node = node[p]
        if not isinstance(node, (dict, list)):
            return body
        node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        return body
    return body


DEMO_FIELDS = {
    "ee_pose": [("pose", "position", "x"), ("pose", "orientation", "w"), ("pose",),
                ("pose", "position"), ("frame_id",)],
    "ee_velocity": [("linear",), ("angular",), ("linear", 0)],
    "joint_states": [("name",), ("position",), ("velocity",), ("position", 3)],
}
DEMO_VALUES = [
    None, "x", [], [1.0, 2.0], [[1.0]] * 3, {"a": 1}, float("nan"), float("inf"), 1e308,
    True, [float("nan")] * 7, [0.0] * 9, ["a"] * 7, 12,
]


@st.composite
def demonstration_bytes(draw: st.DrawFn) -> bytes:
    """A demonstration MCAP: valid, with broken messages/topics/times/metadata, or damaged."""
    from mcap.writer import Writer

    demo = small_demo(draw(st.integers(1, 15)))
    topics = demo_messages(demo)
    times = {name: [round(float(t) * 1e9) for t in demo.t] for name in topics}
    metadata: dict[str, str] | None = {k: json.dumps(v) for k, v in demo.metadata.items()}
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["field", "drop_topic", "drop_message", "time", "meta", "raw"]))
        topic = draw(st.sampled_from(sorted(topics)))
        msgs = topics[topic]
        if op == "field" and msgs:
            k = draw(st.integers(0, len(msgs) - 1))
            path = draw(st.sampled_from(DEMO_FIELDS[topic]))
            msgs[k] = _set_in(msgs[k], path, draw(st.sampled_from(DEMO_VALUES)))
        elif op == "drop_topic":
            topics[topic] = []
        elif op == "drop_message" and msgs:
            k = draw(st.integers(0, len(msgs) - 1))
            del msgs[k]
            del times[topic][k]
        elif op == "time" and times[topic]:
            k = draw(st.integers(0, len(times[topic]) - 1))
            times[topic][k] = draw(st.sampled_from([0, 2**63 - 1, 5, times[topic][0]]))
        elif op == "meta":
            metadata = draw(
                st.sampled_from([None, {}, {"task": "{not json"}, {"seed": ""}, {"x": "NaN"}])
            )
        elif op == "raw" and msgs:
            k = draw(st.integers(0, len(msgs) - 1))
            msgs[k] = draw(st.sampled_from([b"not json", b"\xff", b"[1, 2]", b"null", b"{}"]))
    with io.BytesIO() as stream:
        writer = Writer(stream)
        writer.start(profile="", library="fuzz")
        sid = writer.register_schema("x", "jsonschema", b"{}")
        for topic, msgs in topics.items():
            ch = writer.register_channel(f"/demo/{topic}", "json", sid)
            for body, ns in zip(msgs, times[topic]):
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
                writer.add_message(ch, ns, data, ns)
        if metadata is not None:
            writer.add_metadata("demonstration", metadata)
        writer.finish()
        raw = stream.getvalue()
    op = draw(st.sampled_from(["none"] * 4 + ["truncate", "flip"]))
    if op == "truncate":
        raw = raw[: draw(st.integers(0, len(raw)))]
    elif op == "flip":
        for _ in range(draw(st.integers(1, 6))):
            i = draw(st.integers(0, len(raw) - 1))
            raw = raw[:i] + bytes([raw[i] ^ (1 << draw(st.integers(0, 7)))]) + raw[i + 1 :]
    return raw


# -- teaching sessions -----------------------------------------------------------------------
TEACH_OBJECTS = ("body", "elbow_right", "wrist_right", "elbow_left", "wrist_left")


@st.composite
def shipped_session_faults(draw: st.DrawFn) -> MocapSession:
    """``tasks/sessions/grasp_bottle.mcap`` with 1-4 tracker faults: long dropouts,
    misdetection jumps (short and persistent), sign flips, NaN or inf cells, millimetres,
    a missing object, a truncated object, a wrong rate or broken scene metadata."""
    from hal.mocap.session import read_session

    base = read_session(TASKS / "sessions" / "grasp_bottle.mcap")
    poses = {k: v.copy() for k, v in base.poses.items()}
    meta = dict(base.metadata)
    rate = base.rate_hz
    n = len(base)
    for _ in range(draw(st.integers(1, 4))):
        name = draw(st.sampled_from(sorted(poses)))
        k = draw(st.integers(0, n - 1))
        length = draw(st.sampled_from([1, 5, 20, 60, 200]))
        op = draw(
            st.sampled_from(
                ["dropout", "jump", "flip", "cell", "mm", "drop", "truncate", "rate", "meta"]
            )
        )
        if op == "dropout":
            poses[name][k : k + length] = np.nan
        elif op == "jump":
            offset = draw(st.sampled_from([(0.3, 0, 0), (0, -0.5, 0.2), (0, 0, 2.0)]))
            poses[name][k : k + length, :3] += offset
        elif op == "flip":
            poses[name][k : k + length, 3:] *= -1.0
        elif op == "cell":
            poses[name][k, draw(st.integers(0, 6))] = draw(
                st.sampled_from([np.nan, np.inf, -np.inf, 1e308, 0.0, -1.0])
            )
        elif op == "mm":
            with np.errstate(over="ignore", invalid="ignore"):  # a 1e308 cell may overflow
                poses[name][:, :3] *= 1000.0
        elif op == "drop" and len(poses) > 1:
            del poses[name]
        elif op == "truncate":
            poses[name] = poses[name][: draw(st.integers(0, n))]
        elif op == "rate":
            rate = draw(st.sampled_from([50.0, 120.0, 1000.0, 10.0]))
        else:
            key = draw(st.sampled_from(["bottle", "glass", "start", "task", "time_scale"]))
            meta[key] = draw(st.sampled_from([None, "x", [0.0, 0.0], [9.0, 9.0, 9.0], 0.5]))
    return _unchecked(rate, poses, meta)


def _unchecked(rate: float, poses: dict[str, np.ndarray], meta: dict[str, Any]) -> MocapSession:
    """A session object that skips validation (so that the file holds the faults)."""
    session = object.__new__(MocapSession)
    session.source, session.rate_hz, session.poses, session.metadata = "fuzz", rate, poses, meta
    return session
