"""Fault scenarios of issue 6: each run ends in a named outcome with its log intact.

Every scenario runs the real pipeline (:func:`orchestrator.session.run_task`, an MCAP log
in ``tmp_path``); faults are injected by tick observers registered through ``on_loop``
(they run after each robot step, at a given phase and time of a state), by ``--set``
overrides, by a registered test skill type, or by editing a mocap session's arrays.
"Log intact" (:func:`_check_log`): the file has its summary (the ``mcap`` reader), the
``result`` metadata names the machine's outcome, and ``/task/transitions`` holds every
transition the machine made, in order.

| fault (issue 6, item 2) | test | outcome |
|---|---|---|
| bottle moved a little during the grasp, goal follows | ``test_bottle_moved_a_little_during_the_grasp_is_followed[follow]`` | ``done``, first attempt |
| the same move, ``follow: false`` | ``test_bottle_moved_a_little_during_the_grasp_is_followed[no_follow]`` | ``check_failed`` -> ``retry`` -> ``done`` |
| bottle moved away while the gripper closes, once | ``test_bottle_moved_while_the_gripper_closes_is_retried`` | ``check_failed`` -> ``retry`` -> ``done`` |
| ... at every attempt | ``test_bottle_moved_at_every_attempt_exhausts_the_retries`` | ``retries_exhausted`` -> ``failed`` |
| glass arm moved during the reach (only) | ``test_control_loop.py::test_reach_goal_follows_the_glass_when_the_left_arm_moves`` | ``done`` |
| glass arm moved during the reach and the pour | ``test_glass_arm_moved_during_reach_and_pour_is_followed_and_poured_into`` | ``done``, >= 100 ml poured |
| grasp closes on nothing | ``test_a_grasp_that_closes_on_nothing_fails_the_check`` | ``check_failed`` -> ``failed`` |
| skill returns NaN (a runner subclass) | ``test_control_loop.py::test_a_skill_returning_nan_stops_the_arm_with_skill_error`` | ``skill_error`` |
| skill returns NaN (a registered skill type, full run) | ``test_a_registered_skill_returning_nan_stops_safely`` | ``skill_error`` -> ``failed`` |
| command that would collide | ``test_a_motion_into_the_table_is_refused_with_outcome_collision`` | ``collision`` -> ``failed`` |
| velocity stream stops (control loop stalls) | ``test_a_stalled_velocity_stream_times_out_in_the_hal`` | HAL ``velocity_timeout`` event, ``done`` |
| mocap dropouts and jumps while teaching (grasp, reach, pour; edited arrays and ``faults.py``) | ``test_teaching_through_mocap_dropouts_and_jumps_records_a_demonstration`` | ``done``, demonstration written |
| mocap dropouts in the calibration recording | ``test_a_calibration_with_dropouts_fails_the_teaching_state_with_a_named_outcome`` | ``check_failed`` -> ``failed`` |
| a tracked object never visible in the session | ``test_a_session_whose_wrist_is_never_seen_is_refused_before_anything_moves`` | exit 2 before the run, no log |
| mocap session at 20, 30, 120, 250 Hz while teaching | ``test_a_session_at_another_tracker_rate_is_taught_in_real_time`` | ``done``, real-time demonstration |
| Ctrl-C while teaching (its own loop), promptly, before the demonstration is written | ``test_ctrl_c_while_teaching_stops_before_the_demonstration_is_written`` | ``interrupted`` -> ``failed``, nothing recorded |
| Ctrl-C (subprocess, SIGINT) | ``test_mcap_log.py::test_ctrl_c_finishes_a_valid_log_with_a_named_outcome`` | ``interrupted`` -> ``failed`` |
| Ctrl-C / SIGTERM in process, mid-pour | ``test_a_signal_in_the_middle_of_the_pour_finishes_the_log[SIGINT, SIGTERM]`` | ``interrupted`` -> ``failed`` |
| second Ctrl-C (the user insists) | ``test_a_second_ctrl_c_still_finishes_the_log`` | ``KeyboardInterrupt``, ``result.error`` |
| timeout, retries without a fault | ``test_control_loop.py`` (``test_a_timeout_...``, ``test_a_failed_grasp_...``) | ``timeout``, ``retries_exhausted`` |
"""

# ruff: noqa: E501 (the table above: one fault per line)
from __future__ import annotations

import json
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from hal.demonstration import read_demonstration
from hal.events import EventKind
from hal.mocap.mcap_io import write_session_mcap
from hal.mocap.session import MocapSession, read_session
from hal.sim.operator.faults import TrackerFaults, apply_faults
from orchestrator.cli.run_task import main as run_task_main
from orchestrator.control_loop import ControlLoop, RunResult
from orchestrator.logging.log_reader import Record, RunLog, read_log
from orchestrator.machine import TransitionRecord
from orchestrator.schema.loader import load_task_file
from orchestrator.session import run_task
from skills import GMRDMP, SkillStep, register_skill, skill_types

TickObserver = Callable[[ControlLoop], None]


# -- the pipeline, observed ------------------------------------------------------------------
@dataclass
class Run:
    """One run of a task: its result, its log read back, the loop and the machine's record."""

    result: RunResult
    log: RunLog
    loop: ControlLoop
    transitions: list[TransitionRecord] = field(default_factory=list)

    @property
    def triggers(self) -> list[str]:
        return [f"{t.source}>{t.dest}:{t.trigger}" for t in self.transitions]

    def events(self, kind: EventKind) -> list[Record]:
        tag = f"[{kind.value}]"
        return [m for m in self.log.topic("/events") if m.data["message"].startswith(tag)]


def _check_log(path: Path, result: RunResult, transitions: list[TransitionRecord]) -> RunLog:
    """The log is finished and complete: summary, result metadata, every transition."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        logged = [
            json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/task/transitions"])
        ]
    assert meta["result"]["outcome"] == result.outcome  # strings as they are in metadata
    outcome = read_log(path).result
    assert outcome["outcome"] == result.outcome
    assert outcome["success"] is result.success
    assert outcome["reason"] == result.reason
    expected = [(t.source, t.dest, t.trigger, t.reason) for t in transitions]
    assert [(t["source"], t["dest"], t["trigger"], t["reason"]) for t in logged] == expected
    run = read_log(path)
    assert run.complete
    return run


def _run(
    task: Path,
    tmp_path: Path,
    overrides: Sequence[str] = (),
    observers: Sequence[TickObserver] = (),
    seed: int | None = None,
) -> Run:
    """``run_task`` with tick observers (after the logger's) and the log checked."""
    loaded = load_task_file(task, list(overrides))
    transitions: list[TransitionRecord] = []
    loops: list[ControlLoop] = []

    def on_loop(loop: ControlLoop) -> None:
        loops.append(loop)
        loop.machine.subscribe(transitions.append)
        for observer in observers:
            loop.subscribe_tick(observer)

    path = tmp_path / "run.mcap"
    result, log_path = run_task(loaded, seed=seed, log_path=path, on_loop=on_loop)
    assert log_path == path
    return Run(result, _check_log(path, result, transitions), loops[0], transitions)


def _in(loop: ControlLoop, state: str, phase: str) -> float | None:
    """Seconds since ``state`` entered ``phase`` (None: elsewhere)."""
    active = loop.active
    if active is None or active.name != state or active.phase != phase:
        return None
    return loop.robot.time - active.phase_started


def _shift_bottle(loop: ControlLoop, delta: Sequence[float]) -> None:
    world = loop.robot.world
    pose = world.pose("bottle")
    pose[:3, 3] += np.asarray(delta, dtype=float)
    world.set_pose("bottle", pose)  # type: ignore[attr-defined]


# -- the bottle moves during the grasp ------------------------------------------------------
@pytest.mark.parametrize("follow", [True, False], ids=["follow", "no_follow"])
def test_bottle_moved_a_little_during_the_grasp_is_followed(
    pour_task: Path, tmp_path: Path, follow: bool
) -> None:
    # 3 cm toward +y over one second of the motion: more than the gripper's 2.5 cm
    # radial tolerance, so only a goal that follows the bottle grasps it the first time
    def push(loop: ControlLoop) -> None:
        t = _in(loop, "grasp_bottle", "move")
        if t is not None and 0.5 <= t < 1.5 and loop.attempts["grasp_bottle"] == 1:
            _shift_bottle(loop, (0.0, 0.03 * loop.robot.dt, 0.0))

    grasped: list[np.ndarray] = []
    loop_grasps = _on_grasp(grasped)
    overrides = [f"states.grasp_bottle.goal.follow={str(follow).lower()}"]
    run = _run(pour_task, tmp_path, overrides, [push, loop_grasps])
    assert run.result.outcome == "done", run.result
    if follow:
        assert run.triggers == [
            "grasp_bottle>reach_glass:succeeded",
            "reach_glass>pour:succeeded",
            "pour>done:succeeded",
        ]
    else:
        assert run.triggers[:2] == [
            "grasp_bottle>grasp_bottle:check_failed",
            "grasp_bottle>reach_glass:succeeded",
        ]
        assert run.transitions[0].attempt == 2
        assert len(run.events(EventKind.GRIPPER)) >= 4  # open, close (empty), open, close
    # the bottle was grasped where it had been moved to, 3 cm from where it stood
    assert len(grasped) == 1
    assert grasped[0][1] == pytest.approx(-0.40 + 0.03, abs=2e-3)


def _on_grasp(out: list[np.ndarray]) -> TickObserver:
    """Observer that records the bottle's position when the right gripper grasps it."""

    def observe(loop: ControlLoop) -> None:
        if loop.robot.grippers["right"].holding == "bottle" and not out:
            out.append(loop.robot.world.pose("bottle")[:3, 3].copy())

    return observe


def _pull_away_while_closing(times: int, dy: float = 0.06) -> TickObserver:
    """Observer moving the bottle ``dy`` m away as the gripper starts closing, ``times``
    times (the first tick of the exit phase, before the fingers reach it)."""
    done: set[int] = set()

    def pull(loop: ControlLoop) -> None:
        attempt = loop.attempts["grasp_bottle"]
        if _in(loop, "grasp_bottle", "exit") is not None and attempt not in done:
            if len(done) < times and loop.robot.grippers["right"].holding is None:
                done.add(attempt)
                _shift_bottle(loop, (0.0, dy, 0.0))

    return pull


def test_bottle_moved_while_the_gripper_closes_is_retried(pour_task: Path, tmp_path: Path) -> None:
    grasped: list[np.ndarray] = []
    run = _run(pour_task, tmp_path, observers=[_pull_away_while_closing(1), _on_grasp(grasped)])
    assert run.triggers == [
        "grasp_bottle>grasp_bottle:check_failed",
        "grasp_bottle>reach_glass:succeeded",
        "reach_glass>pour:succeeded",
        "pour>done:succeeded",
    ]
    assert "does not hold 'bottle'" in run.transitions[0].reason
    assert [t["attempt"] for t in run.log.transitions[:2]] == [2, 1]
    assert any("closed on nothing" in m.data["message"] for m in run.events(EventKind.GRIPPER))
    assert grasped[0][1] == pytest.approx(-0.40 + 0.06, abs=1e-6)  # the retry found it
    assert run.result.success and run.log.result["poured_ml"] >= 100


def test_bottle_moved_at_every_attempt_exhausts_the_retries(
    pour_task: Path, tmp_path: Path
) -> None:
    run = _run(pour_task, tmp_path, observers=[_pull_away_while_closing(2)])
    assert run.triggers == [
        "grasp_bottle>grasp_bottle:check_failed",
        "grasp_bottle>failed:retries_exhausted",
    ]
    assert run.result.outcome == "failed" and not run.result.success
    assert "no retries left (1)" in run.result.reason
    assert run.log.result["states"] == ["grasp_bottle", "grasp_bottle"]


# -- the glass arm moves during the reach and the pour ----------------------------------------
def test_glass_arm_moved_during_reach_and_pour_is_followed_and_poured_into(
    pour_task: Path, tmp_path: Path
) -> None:
    # 3 cm toward +x during the first second of the reach, 2 cm toward +y during the
    # first second of the pour (the bottle is tilting); the left arm is then left alone
    moves = {"reach_glass": (0.03, 0.0, 0.0), "pour": (0.0, 0.02, 0.0)}
    ends: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def move_glass(loop: ControlLoop) -> None:
        for state, v in moves.items():
            t = _in(loop, state, "move")
            if t is not None and t < 1.0:
                twist = np.array([*v, 0.0, 0.0, 0.0])
                left = loop.robot.arm("left")
                left.set_joint_velocities(loop.iks["left"].joint_velocities(twist, loop.robot.dt))
        if _in(loop, "pour", "dwell") is not None:
            r = loop.resolver
            ends["dwell"] = (r.gripper_pose("left")[:3, 3].copy(), r.gripper_pose("right"))

    start = None

    def first(loop: ControlLoop) -> None:
        nonlocal start
        if start is None:
            start = loop.resolver.gripper_pose("left")[:3, 3].copy()

    run = _run(pour_task, tmp_path, observers=[first, move_glass])
    assert run.result.outcome == "done", run.result
    assert start is not None
    left, right = ends["dwell"]
    moved = left - start
    assert moved[0] > 0.025 and moved[1] > 0.015
    # the pour's goal followed the glass: the right gripper at left + the file's offset
    assert np.linalg.norm(right[:3, 3] - (left + [0.0, -0.10, 0.15])) < 0.01
    assert run.result.figures["poured_ml"] >= 100 and run.result.figures["spilled_ml"] <= 0.05 * 200
    # the glass arm's own stream stopped: the HAL timed it out (logged), twice
    timeouts = [m for m in run.events(EventKind.VELOCITY_TIMEOUT) if m.data["name"] == "left"]
    assert len(timeouts) == 2


# -- a grasp that closes on nothing -------------------------------------------------------------
def test_a_grasp_that_closes_on_nothing_fails_the_check(pour_task: Path, tmp_path: Path) -> None:
    # the bottle is taken off the table (2 m away) at the last moment; the file maps
    # check_failed straight to the failure final
    overrides = ["states.grasp_bottle.retries=0", "states.grasp_bottle.on.check_failed=failed"]

    run = _run(pour_task, tmp_path, overrides, [_pull_away_while_closing(1, 2.0)])
    assert run.triggers == ["grasp_bottle>failed:check_failed"]
    assert run.result.reason == "the right gripper does not hold 'bottle' (it holds nothing)"
    closed = [m.data["message"] for m in run.events(EventKind.GRIPPER)]
    assert closed[-1] == "[gripper] right gripper closed on nothing"
    assert run.loop.robot.grippers["right"].width == 0.0


# -- a skill that returns NaN --------------------------------------------------------------
class NaNAfterSteps(GMRDMP):
    """A GMR-DMP that returns NaN from its ``nan_after``-th step of each motion on."""

    def __init__(
        self,
        nan_after: int = 100,
        n_components: int | str = 6,
        schedule: str = "parabolic",
        random_state: int = 0,
    ) -> None:
        super().__init__(n_components=n_components, schedule=schedule, random_state=random_state)
        self.nan_after = nan_after
        self.steps = 0

    def get_params(self) -> dict[str, Any]:
        return {
            "nan_after": self.nan_after,
            "n_components": self.n_components,
            "schedule": self.schedule,
            "random_state": self.random_state,
        }

    def configure(self, start: Any = None, goal: Any = None) -> None:
        super().configure(start=start, goal=goal)
        if start is not None:
            self.steps = 0

    def step(self, y: Any = None, dt: float | None = None) -> SkillStep:
        out = super().step(y=y, dt=dt)
        self.steps += 1
        if self.steps < self.nan_after:
            return out
        return SkillStep(np.full_like(out.pose, np.nan), out.twist * np.nan, out.phase, False)


if "test_nan_after" not in skill_types():  # the module may be imported twice (--pdb, reruns)
    register_skill("test_nan_after")(NaNAfterSteps)


def _spy_commands(out: list[np.ndarray]) -> Callable[[ControlLoop], None]:
    """``on_loop`` hook recording every joint command sent to either arm (a spy)."""

    def hook(loop: ControlLoop) -> None:
        for arm in loop.robot.arms.values():
            for name in ("set_joint_velocities", "set_joint_positions"):
                real = getattr(arm, name)

                def spy(q: Any, *args: Any, _real: Any = real, **kw: Any) -> None:
                    out.append(np.array(q, dtype=float))
                    _real(q, *args, **kw)

                setattr(arm, name, spy)

    return hook


def test_a_registered_skill_returning_nan_stops_safely(pour_task: Path, tmp_path: Path) -> None:
    # the reach's skill turns NaN 1.2 s into the motion, with the bottle in hand
    overrides = [
        "skills.reach_nan={type: test_nan_after, demos: [demos/reach_glass/*.mcap],"
        " params: {nan_after: 120, n_components: 6}}",
        "states.reach_glass.skill=reach_nan",
    ]
    commands: list[np.ndarray] = []
    loaded = load_task_file(pour_task, overrides)
    transitions: list[TransitionRecord] = []
    loops: list[ControlLoop] = []

    def on_loop(loop: ControlLoop) -> None:
        loops.append(loop)
        loop.machine.subscribe(transitions.append)
        _spy_commands(commands)(loop)

    result, path = run_task(loaded, log_path=tmp_path / "run.mcap", on_loop=on_loop)
    assert path is not None
    log = _check_log(path, result, transitions)
    assert [t.trigger for t in transitions] == ["succeeded", "skill_error"]
    assert transitions[-1].source == "reach_glass" and transitions[-1].dest == "failed"
    assert transitions[-1].time_in_state == pytest.approx(1.2 + 0.01, abs=0.02)
    assert result.reason == "skill 'reach_nan' returned NaN or inf"
    assert log.attachments["skills/reach_nan.json"]
    # no NaN ever reached the HAL: every command finite, none rejected, none logged
    assert len(commands) > 100 and all(np.isfinite(c).all() for c in commands)
    assert EventKind.COMMAND_REJECTED not in loops[0].robot.events.counts
    cmd = [[j["velocity"] for j in m.data["joints"]] for m in log.topic("/robot/joint_commands")]
    assert np.isfinite(np.asarray(cmd, dtype=float)).all()
    # both arms stopped: nothing moves any more, the bottle is still held
    robot = loops[0].robot
    q0 = {s: robot.arm(s).state().q.copy() for s in robot.arms}
    for _ in range(50):
        robot.step()
    for side in robot.arms:
        np.testing.assert_allclose(robot.arm(side).state().q, q0[side], atol=1e-9)
    assert robot.grippers["right"].holding == "bottle"


# -- a command that would collide ---------------------------------------------------------
def _collision_recorder(collided: list[bool]) -> Callable[[ControlLoop], None]:
    """A tick observer appending whether the robot is in collision after each tick."""

    def check(loop: ControlLoop) -> None:
        checker = loop.robot.collisions  # type: ignore[attr-defined]
        collided.append(bool(checker.in_collision(loop.robot.q)))  # type: ignore[attr-defined]

    return check


def test_a_motion_into_the_table_is_refused_with_outcome_collision(
    pour_task: Path, tmp_path: Path
) -> None:
    # a grasp goal 20 cm below the bottle's centre: inside the workspace box, under the
    # table's top; the HAL refuses the step that would collide and the state fails
    collided: list[bool] = []
    check = _collision_recorder(collided)

    # (the skills' obstacle avoidance off: the HAL's own refusal is what is tested)
    overrides = ["states.grasp_bottle.goal.offset=[0, 0, -0.2]", "robot.avoid_obstacles=false"]
    run = _run(pour_task, tmp_path, overrides, [check])
    assert run.triggers == ["grasp_bottle>failed:collision"]
    assert run.result.reason == "the right arm's motion was refused (collision)"
    refused = run.events(EventKind.COLLISION_REFUSED)
    assert refused and "with table" in refused[0].data["message"]
    assert refused[0].t == pytest.approx(run.transitions[0].time, abs=0.011)
    assert collided and not any(collided)  # never in collision, not even for a step


def test_with_obstacle_avoidance_a_motion_into_the_table_slides_on_it_never_into_it(
    pour_task: Path, tmp_path: Path
) -> None:
    # the same goal under the table's top: the skill's steps are made safe near the table
    # (slid along it), so nothing is refused; the gripper cannot follow its reference
    # under the top and the tracking monitor ends the state
    collided: list[bool] = []
    check = _collision_recorder(collided)

    overrides = ["states.grasp_bottle.goal.offset=[0, 0, -0.2]"]
    run = _run(pour_task, tmp_path, overrides, [check])
    assert run.triggers == ["grasp_bottle>failed:tracking_error"]
    assert not run.events(EventKind.COLLISION_REFUSED)
    assert collided and not any(collided)


# -- a velocity stream that stops ------------------------------------------------------------
def test_a_stalled_velocity_stream_times_out_in_the_hal(pour_task: Path, tmp_path: Path) -> None:
    # the framework's loop stalls for 0.35 s mid-reach while the robot keeps running:
    # the right arm's last velocity command times out after 0.2 s and the arm stops
    stall: dict[str, Any] = {}

    def freeze(loop: ControlLoop) -> None:
        t = _in(loop, "reach_glass", "move")
        if t is None or t < 1.0 or stall:
            return
        robot = loop.robot
        stall["start"] = robot.time
        qs, events = [], []
        for _ in range(35):  # the loop does not see these steps: their snapshots say
            snapshot = robot.step()
            events += [e for e in snapshot.events if e.kind is EventKind.VELOCITY_TIMEOUT]
            qs.append(robot.arm("right").state().q.copy())
        stall["qs"], stall["events"] = np.array(qs), events

    run = _run(pour_task, tmp_path, observers=[freeze])
    assert run.result.outcome == "done", run.result
    events = [e for e in stall["events"] if e.source == "right"]
    assert len(events) == 1
    assert events[0].time - stall["start"] == pytest.approx(0.2, abs=0.011)
    assert "no velocity command for more than 0.2 s" in events[0].message
    qs = stall["qs"]
    assert np.abs(np.diff(qs[:15], axis=0)).max() > 1e-4  # moving on the last command
    np.testing.assert_array_equal(qs[22:], np.broadcast_to(qs[22], qs[22:].shape))  # stopped


# -- mocap faults while teaching -------------------------------------------------------------
TASKS = Path(__file__).resolve().parents[2] / "tasks"


TEACH_FILES = {
    "grasp_bottle": "teach_grasp.yaml",
    "reach_glass": "teach_reach.yaml",
    "pour": "teach_pour.yaml",
}


def _teach(
    tmp_path: Path,
    session: MocapSession,
    observers: Sequence[TickObserver] = (),
    task: str = "grasp_bottle",
) -> Run:
    """``tasks/teach_<task>.yaml`` on ``session`` (the shipped calibration), demo in tmp."""
    path = write_session_mcap(tmp_path / "session.mcap", session)
    overrides = [
        f"robot.mocap.session={path}",
        f"states.teach.teach.record={tmp_path / 'demo.mcap'}",
    ]
    return _run(TASKS / TEACH_FILES[task], tmp_path, overrides, observers)


def _shipped_session(task: str = "grasp_bottle") -> MocapSession:
    return read_session(TASKS / "sessions" / f"{task}.mcap")


def _edited(session: MocapSession) -> MocapSession:
    """Long dropouts and misdetections (up to 15 frames: each one is rejected)."""
    wrist, elbow = session.poses["wrist_right"], session.poses["elbow_right"]
    wrist[100:130] = np.nan  # 0.3 s without the wrist
    elbow[150:185] = np.nan
    wrist[200:204, :3] += (0.4, 0.0, 0.0)  # 4 frames 40 cm off
    wrist[300:315, :3] += (0.0, -0.3, 0.3)  # 15 frames
    wrist[350:360, 3:] *= -1.0  # sign flips
    session.poses["body"][20:60] = np.nan
    return session


def _faulty(session: MocapSession) -> MocapSession:
    """``hal.sim.operator.faults`` at ten times the simulated tracker's fault rates."""
    faults = TrackerFaults(0.0, 0.0, 3.0, 12, 1.5, 4, (0.25, 0.5), 0.2, 10)
    rng = np.random.default_rng(6)
    for name in session.objects:
        session.poses[name] = apply_faults(session.poses[name], faults, session.rate_hz, rng)
    return session


def _joint_recorder(out: list[np.ndarray]) -> TickObserver:
    return lambda loop: out.append(
        np.concatenate([loop.robot.arm(s).state().q for s in ("left", "right")])
    )


@pytest.mark.parametrize(
    ("inject", "task"),
    [
        (_edited, "grasp_bottle"),
        (_edited, "reach_glass"),
        (_edited, "pour"),
        (_faulty, "grasp_bottle"),
    ],
    ids=["edited-grasp", "edited-reach", "edited-pour", "fault_model-grasp"],
)
def test_teaching_through_mocap_dropouts_and_jumps_records_a_demonstration(
    tmp_path: Path, inject: Callable[[MocapSession], MocapSession], task: str
) -> None:
    clean_q: list[np.ndarray] = []
    clean = _teach(tmp_path / "clean", _shipped_session(task), [_joint_recorder(clean_q)], task)
    qs: list[np.ndarray] = []
    run = _teach(tmp_path, inject(_shipped_session(task)), [_joint_recorder(qs)], task)
    assert run.triggers == ["teach>done:succeeded"], run.result
    assert clean.triggers == run.triggers
    demo = read_demonstration(tmp_path / "demo.mcap")
    reference = read_demonstration(tmp_path / "clean" / "demo.mcap")
    assert abs(len(demo) - len(reference)) <= 1
    assert sum(demo.metadata["rejected_samples"].values()) > sum(  # type: ignore[union-attr]
        reference.metadata["rejected_samples"].values()  # type: ignore[union-attr]
    )
    # the robot never jumped nor left its limits (every 100 Hz step, both arms)
    robot = run.loop.robot
    lower = np.concatenate([robot.arm(s).lower for s in ("left", "right")])
    upper = np.concatenate([robot.arm(s).upper for s in ("left", "right")])
    vmax = np.concatenate([robot.arm(s).velocity_limit for s in ("left", "right")])
    q = np.array(qs)
    assert np.all(q >= lower) and np.all(q <= upper)
    assert np.all(np.abs(np.diff(q, axis=0)) <= vmax * robot.dt + 1e-9)
    speed = np.linalg.norm(np.diff(demo.position, axis=0), axis=1) / 0.02
    assert speed.max() < 0.8  # m/s
    n = min(len(demo), len(reference))
    # hold-last lag: a 0.3 s dropout of the wrist at up to 0.25 m/s
    assert np.linalg.norm(demo.position[:n] - reference.position[:n], axis=1).max() < 0.08
    assert run.log.counts()["/robot/joint_states"] > 200  # the teaching run is logged


def test_a_calibration_with_dropouts_fails_the_teaching_state_with_a_named_outcome(
    tmp_path: Path,
) -> None:
    calibration = read_session(TASKS / "sessions" / "grasp_bottle-calibration.mcap")
    n = len(calibration)
    calibration.poses["elbow_right"][n // 10 :] = np.nan  # lost after the first tenth
    cal = write_session_mcap(tmp_path / "cal.mcap", calibration)
    run = _run(
        TASKS / "teach_grasp.yaml",
        tmp_path,
        [f"robot.mocap.calibration={cal}", f"states.teach.teach.record={tmp_path}/demo.mcap"],
    )
    assert run.triggers == ["teach>failed:check_failed"]
    assert run.result.reason.startswith("teaching failed: ")
    assert "'elbow_right'" in run.result.reason and "seen in only" in run.result.reason
    assert not (tmp_path / "demo.mcap").exists()
    assert run.log.counts()["/robot/joint_states"] == 0  # failed before anything moved


def _resampled(session: MocapSession, rate_hz: float) -> MocapSession:
    """``session`` as a tracker at ``rate_hz`` would have recorded it (nearest frames)."""
    duration = (len(session) - 1) / session.rate_hz
    n = int(duration * rate_hz + 1e-9) + 1
    idx = np.round(np.arange(n) / rate_hz * session.rate_hz).astype(int)
    idx = np.minimum(idx, len(session) - 1)
    poses = {k: v[idx] for k, v in session.poses.items()}
    return MocapSession(session.source, rate_hz, poses, dict(session.metadata))


@pytest.mark.parametrize("rate_hz", [20.0, 30.0, 120.0, 250.0])
def test_a_session_at_another_tracker_rate_is_taught_in_real_time(
    tmp_path: Path, rate_hz: float
) -> None:
    # frames are fed by their time stamps: before, 120 Hz replayed 20 % slow and a
    # tracker below 25 Hz fed no frame at all (the teaching state never ended)
    shipped = _shipped_session()
    run = _teach(tmp_path, _resampled(shipped, rate_hz))
    assert run.triggers == ["teach>done:succeeded"], run.result
    demo = read_demonstration(tmp_path / "demo.mcap")
    assert demo.t[-1] == pytest.approx((len(shipped) - 1) / shipped.rate_hz, abs=0.05)


def test_a_session_whose_wrist_is_never_seen_is_refused_before_anything_moves(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the scene comes from the session (scene_from_session): it is read at set-up
    session = _shipped_session()
    session.poses["wrist_right"][:] = np.nan
    path = write_session_mcap(tmp_path / "session.mcap", session)
    log = tmp_path / "run.mcap"
    args = [str(TASKS / "teach_grasp.yaml"), "--log", str(log), "--quiet"]
    assert run_task_main([*args, "--set", f"robot.mocap.session={path}"]) == 2
    err = capsys.readouterr().err
    assert "object 'wrist_right' is never visible" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not log.exists()


# -- Ctrl-C (in process; the subprocess test is test_mcap_log.py's) ----------------------------
def _signal_at(state: str, phase: str, after: float, *signums: int) -> TickObserver:
    sent: list[float] = []

    def send(loop: ControlLoop) -> None:
        t = _in(loop, state, phase)
        if t is not None and t >= after and not sent:
            sent.append(loop.robot.time)
            for signum in signums:
                signal.raise_signal(signum)

    return send


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_in_the_middle_of_the_pour_finishes_the_log(
    pour_task: Path, tmp_path: Path, signum: int
) -> None:
    before = signal.getsignal(signum)
    run = _run(pour_task, tmp_path, observers=[_signal_at("pour", "dwell", 1.0, signum)])
    assert signal.getsignal(signum) is before  # the handler is restored
    name = signal.Signals(signum).name
    assert run.triggers[-1] == "pour>failed:interrupted"
    assert run.result.reason == f"interrupted by {name}"
    assert run.log.result["outcome"] == "failed" and run.log.result["success"] is False
    assert run.transitions[-1].time_in_state == pytest.approx(run.transitions[-1].time - 6.0, abs=4)
    # both arms stopped, the bottle still in hand
    robot = run.loop.robot
    q0 = {s: robot.arm(s).state().q.copy() for s in robot.arms}
    for _ in range(30):
        robot.step()
    assert all(np.allclose(robot.arm(s).state().q, q0[s], atol=1e-9) for s in robot.arms)
    assert robot.grippers["right"].holding == "bottle"


def test_ctrl_c_while_teaching_stops_before_the_demonstration_is_written(tmp_path: Path) -> None:
    run = _teach(tmp_path, _shipped_session(), [_signal_at("teach", "teach", 1.0, signal.SIGINT)])
    assert run.triggers == ["teach>failed:interrupted"]
    assert not (tmp_path / "demo.mcap").exists()
    assert run.transitions[0].time_in_state < 1.1
    assert run.result.reason == "interrupted by SIGINT; nothing recorded"


def test_a_second_ctrl_c_still_finishes_the_log(tmp_path: Path) -> None:
    # two signals while teaching: the second raises KeyboardInterrupt out of the run
    session = write_session_mcap(tmp_path / "session.mcap", _shipped_session())
    overrides = [f"robot.mocap.session={session}", f"states.teach.teach.record={tmp_path}/d.mcap"]
    loaded = load_task_file(TASKS / "teach_grasp.yaml", overrides)
    twice = _signal_at("teach", "teach", 1.0, signal.SIGINT, signal.SIGINT)
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        run_task(loaded, log_path=path, on_loop=lambda loop: loop.subscribe_tick(twice))
    log = read_log(path)
    assert log.complete
    assert log.result["error"].startswith("KeyboardInterrupt")
    assert log.result["success"] is False
    assert not (tmp_path / "d.mcap").exists()
