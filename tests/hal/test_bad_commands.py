"""Malformed commands to an arm are refused the one way: a ``CommandError`` naming the arm,
the argument and what is allowed, a ``command_rejected`` event, and the arm holds (even
if it was moving)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from hal.arm import ControlMode
from hal.events import EventKind
from hal.exceptions import CommandError, UnknownJointError, UnknownNameError
from hal.sim import SimBaxter, SimBaxterConfig
from hal.testing.contract import collect

ZEROS = [0.0] * 7


class ArrayLikeThing:
    """An object numpy turns into an array through ``__array__`` (whatever it returns)."""

    def __init__(self, array: object) -> None:
        self.array = array

    def __array__(self, dtype: object = None, copy: object = None) -> object:
        if isinstance(self.array, Exception):
            raise self.array
        return self.array


def _generator() -> Iterator[float]:
    return (0.0 for _ in range(7))


#: bad joint vectors and what the message says ({what}: the argument, as the message names it)
BAD_VECTORS: dict[str, tuple[Callable[[], object], str]] = {
    "string": (lambda: "0000000", r"{what} must be 7 real numbers: .*got '0000000' \(str\)"),
    "bytes": (lambda: b"\x00" * 7, r"{what} must be 7 real numbers: .*\(bytes\)"),
    "strings": (lambda: ["0.1"] * 7, r"{what} must be real numbers .*right_s0 is '0\.1' \(str\)"),
    "complex": (lambda: [0.1j] * 7, r"{what} must be real numbers .*right_s0 is 0\.1j \(complex\)"),
    "complex array": (
        lambda: np.full(7, 0.1 + 0.0j),
        r"{what} must be real numbers \(an array of integers or floats\), got an array of "
        r"dtype complex128",
    ),
    "generator": (_generator, r"{what} must be 7 real numbers: .*\(generator\)"),
    "set": (lambda: {0.0}, r"{what} must be 7 real numbers: .*\(set\)"),
    "masked array": (
        lambda: np.ma.array(np.zeros(7), mask=[False, True, *[False] * 5]),
        r"{what} must not be a masked array \(a masked entry is not a number\); allowed: 7 real",
    ),
    "masked array, nothing masked": (
        lambda: np.ma.array(np.zeros(7)),
        r"{what} must not be a masked array",
    ),
    "bool": (lambda: True, r"{what} must be 7 real numbers: .*got True \(bool\)"),
    "bools": (lambda: [True] * 7, r"{what} must be real numbers .*right_s0 is True \(bool\)"),
    "one bool": (
        lambda: [0.0, 0.0, False, 0.0, 0.0, 0.0, 0.0],
        r"{what} must be real numbers .*right_e0 is False \(bool\)",
    ),
    "bool array": (
        lambda: np.ones(7, dtype=bool),
        r"{what} must be real numbers \(an array of integers or floats\), got an array of "
        r"dtype bool",
    ),
    "None": (lambda: None, r"{what} must be 7 real numbers: .*got None \(NoneType\)"),
    "a None": (
        lambda: [*ZEROS[:6], None],
        r"{what} must be real numbers .*right_w2 is None \(NoneType\)",
    ),
    "scalar": (lambda: 0.5, r"{what} must be 7 real numbers: .*got 0\.5 \(float\)"),
    "numpy scalar": (lambda: np.float64(0.5), r"expected {what} with 7 elements .*got shape \(\)"),
    "nested list": (lambda: [ZEROS], r"expected {what} with 7 elements \(right_s0, .*\), got 1"),
    "nested in a list": (
        lambda: [[0.0], *ZEROS[1:]],
        r"{what} must be real numbers .*right_s0 is \[0\.0\] \(list\)",
    ),
    "(1, 7) array": (lambda: np.zeros((1, 7)), r"expected {what} with 7 elements .*shape \(1, 7\)"),
    "ragged": (lambda: [[0.0], [1.0, 2.0]], r"expected {what} with 7 elements .*got 2"),
    "short": (lambda: ZEROS[:6], r"expected {what} with 7 elements .*got 6"),
    "long array": (lambda: np.zeros(8), r"expected {what} with 7 elements .*got shape \(8,\)"),
    "empty": (lambda: [], r"expected {what} with 7 elements .*got 0"),
    "NaN": (lambda: [*ZEROS[:3], np.nan, *ZEROS[4:]], r"{what} must be finite .*for right_e1"),
    "inf array": (lambda: np.array([np.inf, *ZEROS[1:]]), r"{what} must be finite .*right_s0"),
    "int too large for a float": (
        lambda: [10**400, *ZEROS[1:]],
        r"{what} must be finite numbers; NaN or inf for right_s0",
    ),
    "__array__ of strings": (
        lambda: ArrayLikeThing(np.array(list("abcdefg"))),
        r"{what} must be real numbers .*got an array of dtype <U1",
    ),
    "__array__ of objects": (
        lambda: ArrayLikeThing(np.array([object()] * 7)),
        r"{what} must be real numbers .*got an array of dtype object",
    ),
    "__array__ of dates": (
        lambda: ArrayLikeThing(np.array(["2020-01-01"] * 7, dtype="datetime64[D]")),
        r"{what} must be real numbers .*got an array of dtype datetime64\[D\]",
    ),
    "__array__ of records": (
        lambda: ArrayLikeThing(np.zeros(7, dtype=[("a", float)])),
        r"{what} must be real numbers .*got an array of dtype \[\('a', '<f8'\)\]",
    ),
    "__array__ of complex": (
        lambda: ArrayLikeThing(np.zeros(7, dtype=complex)),
        r"{what} must be real numbers .*dtype complex128",
    ),
    "__array__ returning no array": (
        lambda: ArrayLikeThing(None),
        r"{what}: <.*ArrayLikeThing.* is not an array of real numbers",
    ),
    "__array__ raising": (
        lambda: ArrayLikeThing(ValueError("no numbers here")),
        r"{what}: <.*ArrayLikeThing.* is not an array of real numbers \(no numbers here\)",
    ),
    "unknown joint": (
        lambda: {"right_s0": 0.1, "right_e7": 0.0},
        r"right arm: {what}: unknown joint 'right_e7'; valid joints: right_e0, right_e1, "
        r"right_s0, right_s1, right_w0, right_w1, right_w2",
    ),
    "other arm's joint": (
        lambda: {"left_s0": 0.1},
        r"{what}: unknown joint 'left_s0'; valid joints: right_e0",
    ),
    "joint name not a string": (lambda: {0: 0.1}, r"{what}: unknown joint 0; valid joints: "),
    "joint named twice": (
        lambda: {"s0": 0.1, "right_s0": 0.2},
        r"{what} name right_s0 twice \(as 's0' and 'right_s0'\); name each joint once",
    ),
    "string value": (
        lambda: {"e1": "0.5"},
        r"{what} must be real numbers .*right_e1 is '0\.5' \(str\)",
    ),
    "bool value": (lambda: {"e1": True}, r"{what} must be real numbers .*right_e1 is True"),
    "None value": (lambda: {"e1": None}, r"right_e1 is None \(NoneType\)"),
    "list value": (lambda: {"e1": [0.5]}, r"right_e1 is \[0\.5\] \(list\)"),
    "NaN value": (lambda: {"e1": float("nan")}, r"{what} must be finite .*right_e1"),
}

COMMANDS: dict[str, tuple[str, Callable[[SimBaxter, Any], None]]] = {
    "set_joint_positions": (
        "joint positions",
        lambda robot, v: robot.arm("right").set_joint_positions(v),
    ),
    "set_joint_positions raw": (
        "joint positions",
        lambda robot, v: robot.arm("right").set_joint_positions(v, raw=True),
    ),
    "set_joint_velocities": (
        "joint velocities",
        lambda robot, v: robot.arm("right").set_joint_velocities(v),
    ),
    "teleport": ("teleport target", lambda robot, v: robot.teleport("right", v)),
}


def _moving_robot() -> SimBaxter:
    """A robot whose right arm is moving (under velocity control)."""
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    moving = np.zeros(7)
    moving[0] = 0.2
    moving[3] = -0.1
    arm = robot.arm("right")
    for _ in range(5):
        arm.set_joint_velocities(moving)
        robot.step()
    assert np.any(arm.state().dq != 0.0)
    return robot


def _assert_refused_and_held(robot: SimBaxter, err: CommandError, events: list) -> None:
    """``err`` was reported once as a ``command_rejected`` event of the right arm, and the
    arm holds: position mode, target where it is, no velocity, still after 200 steps."""
    arm = robot.sim_arm("right")
    rejected = [e for e in events if e.kind is EventKind.COMMAND_REJECTED]
    assert len(rejected) == 1
    assert rejected[0].source == "right" and rejected[0].message == str(err)
    assert str(err).startswith("right arm: ")
    assert arm.mode is ControlMode.POSITION
    assert np.array_equal(arm.target, arm.positions())
    assert not np.any(arm.velocity_command)
    held = arm.positions()
    for _ in range(200):
        robot.step()
        assert np.array_equal(arm.positions(), held)
    assert not np.any(arm.state().dq)


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize("bad", list(BAD_VECTORS))
def test_a_malformed_joint_command_is_rejected_and_the_arm_holds(command: str, bad: str) -> None:
    what, send = COMMANDS[command]
    make, message = BAD_VECTORS[bad]
    robot = _moving_robot()
    events = collect(robot)
    with pytest.raises(CommandError, match=message.format(what=what)) as info:
        send(robot, make())
    _assert_refused_and_held(robot, info.value, events)


@pytest.mark.parametrize(
    "ratio, shown",
    [
        pytest.param(0.0, r"got 0\.0 \(float\)", id="zero"),
        pytest.param(1.5, r"got 1\.5 \(float\)", id="above 1"),
        pytest.param(-0.3, r"got -0\.3 \(float\)", id="negative"),
        pytest.param(float("nan"), r"got nan \(float\)", id="NaN"),
        pytest.param(float("inf"), r"got inf \(float\)", id="inf"),
        pytest.param(True, r"got True \(bool\)", id="bool"),
        pytest.param(np.bool_(True), r"got (np\.)?True_? \(bool_?\)", id="numpy bool"),
        pytest.param("0.5", r"got '0\.5' \(str\)", id="string"),
        pytest.param(None, r"got None \(NoneType\)", id="None"),
        pytest.param(0.5j, r"got 0\.5j \(complex\)", id="complex"),
        pytest.param(np.array([0.5]), r"got array\(\[0\.5\]\) \(ndarray\)", id="array"),
        pytest.param([0.5], r"got \[0\.5\] \(list\)", id="list"),
    ],
)
def test_a_malformed_position_speed_is_rejected_and_the_arm_holds(
    ratio: object, shown: str
) -> None:
    robot = _moving_robot()
    arm = robot.sim_arm("right")
    events = collect(robot)
    message = r"right arm: position speed \(ratio\) must be a real number in \(0, 1\] "
    with pytest.raises(
        CommandError, match=message + r"\(a fraction of the velocity limits\), " + shown
    ) as info:
        arm.set_position_speed(ratio)  # type: ignore[arg-type]
    assert arm.position_speed == 0.3  # unchanged
    _assert_refused_and_held(robot, info.value, events)


@pytest.mark.parametrize("raw", ["yes", 1, None, 0.0, np.array([True])], ids=repr)
def test_a_raw_flag_that_is_not_a_bool_is_rejected_and_the_arm_holds(raw: object) -> None:
    robot = _moving_robot()
    events = collect(robot)
    target = robot.arm("right").positions() + 0.2
    with pytest.raises(
        CommandError, match=r"right arm: raw \(the position mode\) must be True or False, got "
    ) as info:
        robot.arm("right").set_joint_positions(target, raw=raw)  # type: ignore[arg-type]
    _assert_refused_and_held(robot, info.value, events)


def test_a_teleport_outside_the_joint_limits_is_rejected_and_the_arm_holds() -> None:
    robot = _moving_robot()
    events = collect(robot)
    arm = robot.arm("right")
    q = arm.positions()
    q[3] = arm.upper[3] + 0.5
    with pytest.raises(
        CommandError, match=r"right arm: teleport target outside the joint limits \(right_e1 "
    ) as info:
        robot.teleport("right", q)
    _assert_refused_and_held(robot, info.value, events)


def test_an_unknown_joint_after_a_position_target_stops_the_arm_short_of_it() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = robot.arm("right")
    events = collect(robot)
    start = arm.positions()
    arm.set_joint_positions(start + 0.3)
    for _ in range(20):
        robot.step()
    assert np.any(arm.positions() != start)  # on its way
    with pytest.raises(
        UnknownJointError, match=r"right arm: joint positions: unknown joint 'e7'"
    ) as info:
        arm.set_joint_positions({"e7": 0.0})
    _assert_refused_and_held(robot, info.value, events)
    assert np.all(np.abs(arm.positions() - start) < 0.3)  # never got there


def test_an_unknown_joint_is_both_a_command_error_and_an_unknown_name() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    with pytest.raises(UnknownNameError) as info:
        robot.arm("left").set_joint_velocities({"left_e9": 0.1})
    assert isinstance(info.value, CommandError) and isinstance(info.value, KeyError)
    assert str(info.value).endswith("; did you mean 'left_e1'?")


@pytest.mark.parametrize(
    "good",
    [
        [0.1] * 7,
        (0, 0, 0, 0, 0, 0, 1),
        np.full(7, 0.1, dtype=np.float32),
        np.arange(7, dtype=np.int64) * 0,
        np.full(7, 0.1)[::1],
        ArrayLikeThing(np.full(7, 0.1)),
        {"right_s0": 0.1, "e1": np.float32(0.2), "w2": 1},
    ],
    ids=["list", "tuple of ints", "float32", "int64", "view", "__array__", "mapping"],
)
def test_every_allowed_form_of_a_joint_command_is_taken(good: object) -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = robot.arm("right")
    events = collect(robot)
    arm.set_joint_velocities(good)  # type: ignore[arg-type]
    assert arm.mode is ControlMode.VELOCITY
    arm.set_joint_positions(good)  # type: ignore[arg-type]
    assert arm.mode is ControlMode.POSITION
    assert not any(e.kind is EventKind.COMMAND_REJECTED for e in events)


def test_a_partial_position_target_under_velocity_control_holds_the_other_joints() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = robot.arm("right")
    first = arm.positions()
    moving = np.zeros(7)
    moving[0] = 0.3
    for _ in range(50):
        arm.set_joint_velocities(moving)
        robot.step()
    here = arm.positions()
    assert here[0] != first[0]
    arm.set_joint_positions({"e1": here[3] + 0.1})  # not back to the stale target
    for _ in range(300):
        robot.step()
    expected = here.copy()
    expected[3] += 0.1
    assert np.allclose(arm.positions(), expected)


def test_a_malformed_configuration_for_kinematics_raises_without_commanding() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = robot.arm("right")
    events = collect(robot)
    arm.set_joint_velocities(np.full(7, 0.1))
    for query in (arm.forward_kinematics, arm.jacobian):
        with pytest.raises(CommandError, match=r"right arm: expected joint positions with 7"):
            query(q=[0.0] * 6)
        with pytest.raises(CommandError, match=r"right_s0 is '0' \(str\)"):
            query(q=["0"] * 7)
    assert arm.mode is ControlMode.VELOCITY  # a question, not a command: nothing refused
    assert not any(e.kind is EventKind.COMMAND_REJECTED for e in events)


def test_the_control_loops_command_takes_the_fast_path_unchanged() -> None:
    robot = SimBaxter(SimBaxterConfig(check_collisions=False))
    arm = robot.sim_arm("right")
    command = np.full(7, 0.1)
    arm.set_joint_velocities(command)
    command[0] = 5.0  # the arm keeps its own copy
    assert arm.velocity_command.tolist() == [0.1] * 7
