"""Joint-space variant: follows the Cartesian primitive early, ends at the joint goal."""

from __future__ import annotations

import numpy as np
import pytest

from skills import GMRDMP, SkillError
from skills.joint_space import JointSpaceGMRDMP

# a linear 4-joint "arm": x = A q, so J = A (3, 4), redundant
A = np.array([[1.0, 0.5, 0.0, 0.0], [0.0, 1.0, 0.0, 0.3], [0.0, 0.0, 1.0, 0.2]])


@pytest.fixture(scope="module")
def joint_skill(demos_pose) -> JointSpaceGMRDMP:
    T, Y = demos_pose
    prim = GMRDMP(n_components=5).imitate(T, Y[:, :, :3])
    return JointSpaceGMRDMP(prim, lambda q: A)


def test_reaches_the_joint_goal(joint_skill: JointSpaceGMRDMP) -> None:
    q_goal = np.array([0.3, -0.2, 0.1, 0.4])
    joint_skill.configure(start=np.zeros(4), goal=q_goal)
    for _ in range(800):
        out = joint_skill.step(dt=0.01)
        if out.done:
            break
    assert out.done
    np.testing.assert_allclose(out.pose, q_goal, atol=1e-3)


def test_follows_the_learned_cartesian_velocity_at_the_start(
    joint_skill: JointSpaceGMRDMP,
) -> None:
    joint_skill.configure(start=np.zeros(4), goal=np.zeros(4))
    for _ in range(10):
        out = joint_skill.step(dt=0.01)
    xdot_m = joint_skill.primitive.model_.predict_one(joint_skill.phase)
    assert np.linalg.norm(A @ out.twist - xdot_m) < 0.2 * np.linalg.norm(xdot_m) + 1e-3


def test_jacobian_of_the_wrong_shape_is_refused(joint_skill: JointSpaceGMRDMP) -> None:
    bad = JointSpaceGMRDMP(joint_skill.primitive, lambda q: np.eye(4))
    bad.configure(start=np.zeros(4), goal=np.zeros(4))
    with pytest.raises(SkillError, match=r"expected a jacobian of shape \(3, 4\), got \(4, 4\)"):
        bad.step(dt=0.01)
