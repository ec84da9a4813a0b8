"""Fuzzed mocap files: the readers raise only MocapError, and what they accept is usable."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import event, given

from hal.exceptions import MocapError
from hal.mocap import ReplaySource, read_session, write_session_mcap, write_vicon_csv
from hal.mocap.session import MAX_POSITION_M, QUATERNION_NORM_TOLERANCE, MocapSession
from orchestrator.cli.run_task import main
from orchestrator.logging.log_reader import read_log

from .strategies import (
    examples,
    mocap_mcap_bytes,
    read_or_refused,
    session_arrays,
    shipped_session_faults,
    vicon_csv_bytes,
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz_mocap")


def _usable(session: MocapSession) -> None:
    """What a session promises: a finite positive rate, (T, 7) arrays of metres and unit
    quaternions where seen, NaN rows where not; it replays frame by frame."""
    assert np.isfinite(session.rate_hz) and session.rate_hz > 0
    n = len(session)
    for name in session.objects:
        arr = session.poses[name]
        assert arr.shape == (n, 7)
        seen = session.visible(name)
        assert seen.any()
        good = arr[seen]
        assert np.isfinite(good).all()
        assert np.abs(good[:, :3]).max() <= MAX_POSITION_M
        norms = np.linalg.norm(good[:, 3:], axis=1)
        assert np.all(np.abs(norms - 1.0) <= QUATERNION_NORM_TOLERANCE)
    frames = list(ReplaySource(session).frames())
    assert len(frames) == n


def _read(path: Path, raw: bytes) -> None:
    session = read_or_refused(path, raw, read_session, MocapError)
    if session is not None:
        _usable(session)


@examples(200)
@given(raw=mocap_mcap_bytes())
def test_mcap_sessions_read_or_raise_mocap_error(folder: Path, raw: bytes) -> None:
    _read(folder / "session.mcap", raw)


@examples(200)
@given(raw=vicon_csv_bytes())
def test_vicon_csv_sessions_read_or_raise_mocap_error(folder: Path, raw: bytes) -> None:
    _read(folder / "session.csv", raw)


@examples(150)
@given(arrays=session_arrays())
def test_a_session_is_validated_when_built_and_round_trips_through_both_formats(
    folder: Path, arrays: tuple[float, dict[str, np.ndarray], dict[str, Any]]
) -> None:
    rate, poses, meta = arrays
    try:
        session = MocapSession("fuzz", rate, poses, meta)
    except MocapError as err:
        assert str(err).startswith("fuzz: "), err
        event("MocapError")
        return
    event("valid")
    _usable(session)
    back = read_session(write_session_mcap(folder / "rt.mcap", session))
    assert back.rate_hz == session.rate_hz and back.metadata == session.metadata
    for name in session.objects:
        np.testing.assert_array_equal(back.poses[name], session.poses[name])
    csv = read_session(write_vicon_csv(folder / "rt.csv", session))
    for name in session.objects:
        a, b = csv.poses[name], session.poses[name]
        np.testing.assert_array_equal(np.isnan(a[:, 0]), np.isnan(b[:, 0]))
        np.testing.assert_allclose(a[:, :3], b[:, :3], atol=1e-9, equal_nan=True)


TEACH = Path(__file__).resolve().parents[2] / "tasks" / "teach_grasp.yaml"


@examples(12)
@given(session=shipped_session_faults())
def test_teaching_from_a_faulty_session_ends_in_a_named_outcome_or_invalid_input(
    folder: Path, session: MocapSession, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    path, log, demo = folder / "teach.mcap", folder / "run.mcap", folder / "demo.mcap"
    for old in (log, demo):
        old.unlink(missing_ok=True)
    try:
        write_session_mcap(path, session)
    except (ValueError, IndexError):  # the writer cannot write it (ragged arrays)
        return
    args = [str(TEACH), "--quiet", "--log", str(log), "--set", f"robot.mocap.session={path}"]
    code = main([*args, "--set", f"states.teach.teach.record={demo}"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 1, 2), err
    event({0: "recorded", 1: "failure outcome", 2: "invalid input"}[code])
    if code == 2:
        assert len(err.strip().splitlines()) == 1, err
        assert not log.exists()
        return
    run = read_log(log)
    assert run.complete and run.transitions
    assert run.result["outcome"] == ("done" if code == 0 else "failed")
    assert run.transitions[-1]["trigger"] in ("succeeded", "check_failed", "timeout")
    if code == 0:
        assert demo.exists()
