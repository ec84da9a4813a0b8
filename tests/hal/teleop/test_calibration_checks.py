"""Calibration checks its assumptions (straight, still, human-sized arms) and can be given
explicitly (METHOD §2, issue 13)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hal.mocap.session import MocapSession, read_session
from hal.sim.human_operator import HumanOperator, OperatorConfig, RobotReference
from hal.sim.operator.faults import TrackerFaults
from hal.teleop import Calibration, CalibrationError, calibrate
from hal.teleop.body_frame import elbow_object, wrist_object
from hal.teleop.simulated import record_simulated

SESSIONS = Path(__file__).resolve().parents[3] / "tasks" / "sessions"
CLEAN = OperatorConfig(faults=TrackerFaults.none())
FIELDS = ("t", "position", "orientation", "linear_velocity", "angular_velocity", "q", "dq")

#: what the code before the checks computed on the shipped sessions (issue 13 part 2)
SHIPPED: dict[str, dict[str, dict[str, object]]] = {
    "grasp_bottle-calibration.mcap": {
        "left": {
            "shoulder": [-0.16992651000150924, -0.05189774782427808, 0.06226193638581965],
            "misalignment": [
                -0.0310912099161376,
                -0.0110568384432414,
                0.009080863266390002,
                0.9994141388393142,
            ],
            "arm_length": 0.5767554887044877,
        },
        "right": {
            "shoulder": [0.17003245198767414, -0.051905504757303544, 0.061375155115162595],
            "misalignment": [
                -0.03370329713155518,
                -0.034344438375020936,
                0.012855599666120737,
                0.9987588702346483,
            ],
            "arm_length": 0.5666804484544562,
        },
    },
    "pour-calibration.mcap": {
        "left": {
            "shoulder": [-0.16999398998282994, -0.05223443513583002, 0.062087788137599804],
            "misalignment": [
                -0.018729857988667883,
                0.020802060011608708,
                0.03086724139910219,
                0.9991314628853438,
            ],
            "arm_length": 0.5598171338720944,
        },
        "right": {
            "shoulder": [0.17000185495973108, -0.05256798638977741, 0.06256377223155964],
            "misalignment": [
                -0.025238944400669865,
                -0.015525302863441412,
                -0.032810933132788406,
                0.9990222236384403,
            ],
            "arm_length": 0.5807789145162129,
        },
    },
    "reach_glass-calibration.mcap": {
        "left": {
            "shoulder": [-0.17006221216214862, -0.05148858547952165, 0.061698383738575044],
            "misalignment": [
                -0.008401378608144348,
                -0.03717108465492331,
                -0.013010441760007305,
                0.9991888989116465,
            ],
            "arm_length": 0.600173429243846,
        },
        "right": {
            "shoulder": [0.1700941160654267, -0.05294195310102552, 0.06236342957602779],
            "misalignment": [
                -0.0011687192696607795,
                -0.042427053038435865,
                0.01685430026958383,
                0.9989567116888325,
            ],
            "arm_length": 0.5731321133935122,
        },
    },
}


def straight_phase_session(
    reference: RobotReference,
    bend_deg: float = 0.0,
    swing_rad: float = 0.0,
    config: OperatorConfig = CLEAN,
) -> MocapSession:
    """The operator's calibration session with the straight phase redone: the elbows bent
    ``bend_deg`` (ramped in before the window) and the upper arms swinging ``swing_rad``
    forward and back at 0.5 Hz."""
    op = HumanOperator(reference, 0, config)
    session = op.calibration_session()
    t = session.times
    after = t >= session.metadata["calibration"]["shoulder"][1]  # arms down from here on
    q = np.zeros((int(after.sum()), 7))
    ramp = np.clip((t[after] - t[after][0]) / 0.3, 0.0, 1.0)
    q[:, 3] = math.radians(bend_deg) * ramp
    q[:, 1] = swing_rad * np.sin(math.pi * (t[after] - t[after][0]))
    body = session.object("body")[after]
    r_body = Rotation.from_quat(body[:, 3:])
    poses = {k: v.copy() for k, v in session.poses.items()}
    for side, arm in op.arms.items():
        for name, pose in zip((elbow_object(side), wrist_object(side)), arm.forward(q)):
            p = body[:, :3] + r_body.apply(pose[:, :3])
            poses[name][after] = np.hstack(
                [p, (r_body * Rotation.from_quat(pose[:, 3:])).as_quat()]
            )
    return MocapSession("bent-calibration.mcap", session.rate_hz, poses, session.metadata)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_sessions_calibrate_to_the_same_numbers_as_before_the_checks(name: str) -> None:
    cal = calibrate(read_session(SESSIONS / name))
    assert cal.to_dict() == SHIPPED[name]


@pytest.mark.parametrize("bend", [30.0, 46.0])
def test_bent_elbows_are_refused_naming_the_file_window_elbow_and_angle(
    reference: RobotReference, bend: float
) -> None:
    session = straight_phase_session(reference, bend_deg=bend)
    with pytest.raises(CalibrationError) as info:
        calibrate(session)
    message = str(info.value)
    assert message.startswith(
        "bent-calibration.mcap: straight window [7.30, 8.50] s: left arm: elbow 'elbow_left' bent "
    )
    assert "the arm must be held straight (max 15.0 deg)" in message
    # the elbow object sits 5 cm up the upper arm, so the angle at it reads a little low
    measured = float(message.split(" bent ")[1].split(" deg")[0])
    assert 0.8 * bend < measured <= bend


def test_a_slightly_bent_elbow_is_accepted_and_the_limit_is_a_parameter(
    reference: RobotReference,
) -> None:
    session = straight_phase_session(reference, bend_deg=10.0)
    calibrate(session)
    with pytest.raises(CalibrationError, match=r"bent 8\.\d deg .*\(max 5\.0 deg\)"):
        calibrate(session, max_elbow_bend_deg=5.0)


def test_a_moving_straight_window_is_refused_naming_the_object_and_speed(
    reference: RobotReference,
) -> None:
    session = straight_phase_session(reference, swing_rad=0.1)
    with pytest.raises(
        CalibrationError,
        match=r"^bent-calibration\.mcap: straight window \[7\.30, 8\.50\] s: left arm: object "
        r"'elbow_left' moved at 0\.\d+ m/s; the arm must be held still \(max 0\.05 m/s\)",
    ):
        calibrate(session)
    calibrate(session, max_still_speed=1.0)  # a parameter


def test_tracker_noise_is_not_taken_for_motion(reference: RobotReference) -> None:
    for seed in range(4):
        calibrate(HumanOperator(reference, seed, OperatorConfig()).calibration_session())


def test_a_too_short_arm_is_refused_naming_the_length_and_range(
    reference: RobotReference,
) -> None:
    child = OperatorConfig(upper=0.2, forearm=0.19, faults=TrackerFaults.none())
    session = HumanOperator(reference, 0, child).calibration_session()
    with pytest.raises(
        CalibrationError,
        match=r"operator0-calibration: straight window \[7\.30, 8\.50\] s: left arm: "
        r"shoulder-to-'wrist_left' length 0\.3\d\d m outside the human range \[0\.4, 0\.85\] m",
    ):
        calibrate(session)


def test_explicit_calibration_round_trips_through_a_mapping() -> None:
    cal = Calibration.explicit(
        shoulders={"left": (-0.17, -0.05, 0.06), "right": (0.17, -0.05, 0.06)},
        arm_lengths={"left": 0.57, "right": 0.58},
        misalignments={"right": (0.0, 0.0, math.sin(0.05), math.cos(0.05))},
    )
    assert cal["left"].misalignment.tolist() == [0.0, 0.0, 0.0, 1.0]  # default identity
    again = Calibration.from_dict(json.loads(json.dumps(cal.to_dict())))
    assert again.to_dict() == cal.to_dict()
    assert again["right"].arm_length == 0.58


@pytest.mark.parametrize("mode", ["cartesian", "joint_mapping"])
def test_an_explicit_calibration_teleoperates_exactly_like_the_measured_one(mode: str) -> None:
    measured = record_simulated("grasp_bottle", 3, mode=mode)
    explicit = Calibration.from_dict(json.loads(json.dumps(measured.calibration.to_dict())))
    given = record_simulated("grasp_bottle", 3, mode=mode, calibration=explicit)
    for name in FIELDS:
        np.testing.assert_array_equal(
            getattr(given.demonstration, name), getattr(measured.demonstration, name)
        )
    assert given.demonstration.metadata == measured.demonstration.metadata


GOOD = {"shoulder": [0.17, -0.05, 0.06], "arm_length": 0.57, "misalignment": [0, 0, 0, 1]}


@pytest.mark.parametrize(
    ("arm", "match"),
    [
        ({**GOOD, "arm_length": 0.3}, r"right\.arm_length: 0\.300 m outside the human range"),
        ({**GOOD, "arm_length": float("nan")}, r"right\.arm_length: not finite"),
        ({**GOOD, "shoulder": [0.1, 0.2]}, r"right\.shoulder: expected 3 element\(s\), got 2"),
        ({**GOOD, "shoulder": "up"}, r"right\.shoulder: expected 3 real number\(s\)"),
        ({**GOOD, "misalignment": [0, 0, 0, 2]}, r"right\.misalignment: not a unit quaternion"),
        ({**GOOD, "misalignment": [0, 0, 1]}, r"right\.misalignment: expected 4 element"),
        (
            {**GOOD, "shoulders": [0, 0, 0]},
            r"right\.shoulders: unknown key; allowed: .*"
            r"did you mean 'shoulder'\?",
        ),
        ({"shoulder": [0.17, -0.05, 0.06]}, r"right\.arm_length: missing"),
    ],
)
def test_bad_explicit_values_are_refused_naming_the_field(
    arm: dict[str, object], match: str
) -> None:
    with pytest.raises(CalibrationError, match=r"^task\.yaml: " + match):
        Calibration.from_dict({"right": arm}, source="task.yaml")


def test_an_unknown_side_is_refused_listing_the_sides() -> None:
    with pytest.raises(
        CalibrationError, match=r"unknown side 'rigth'; valid sides: left, right; did you mean"
    ):
        Calibration.from_dict({"rigth": GOOD})
    with pytest.raises(CalibrationError, match=r"expected a mapping of side"):
        Calibration.from_dict([])  # type: ignore[arg-type]
