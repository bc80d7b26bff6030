"""The servo's pose spaces: planar motions add; spatial twists integrate on SO(3), against
Drake's rotation math, without drift, through pitch +-90 deg."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RollPitchYaw, RotationMatrix

from systems.pose_space import (
    PLANAR,
    SPATIAL,
    pose_space,
    quaternion_rotation_vector,
    roll_pitch_yaw,
    rotation_matrix,
    rotation_quaternion,
    rpy_quaternion,
)

angles = st.floats(-np.pi, np.pi, allow_nan=False)
vectors = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3)


def drake_matrix(q):
    return RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()


def test_planar_motions_add_and_differences_subtract():
    a, b = np.array([0.1, -0.2, 0.3]), np.array([0.15, -0.1, -0.2])
    assert np.array_equal(PLANAR.step(a, b - a), a + (b - a))
    assert np.array_equal(PLANAR.difference(a, b), b - a)
    poses = np.column_stack([a, b, 2 * b])
    assert np.array_equal(PLANAR.differences(poses), np.diff(poses, axis=1))
    assert pose_space(3) is PLANAR and pose_space(6) is SPATIAL
    with pytest.raises(ValueError, match="one of \\[3, 6\\]"):
        pose_space(4)


@settings(max_examples=60, deadline=None)
@given(vectors)
def test_exp_and_log_agree_with_drake_and_invert_each_other(vector):
    vector = np.array(vector)
    q = rotation_quaternion(vector)
    angle = np.linalg.norm(vector)
    # (An axis from a subnormal vector is not unit length to Drake: take any axis there.)
    axis = vector / angle if angle > 1e-100 else np.array([1.0, 0.0, 0.0])
    from pydrake.common.eigen_geometry import AngleAxis
    expected = RotationMatrix(AngleAxis(angle, axis)).matrix()
    assert np.allclose(rotation_matrix(q), expected, atol=1e-12)
    assert np.allclose(drake_matrix(q), expected, atol=1e-12)
    if angle < np.pi - 1e-6:  # log returns the shortest rotation
        assert np.allclose(quaternion_rotation_vector(q), vector, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles)
def test_roll_pitch_yaw_agrees_with_drake(roll, pitch, yaw):
    q = rpy_quaternion([roll, pitch, yaw])
    R = RollPitchYaw(roll, pitch, yaw).ToRotationMatrix().matrix()
    assert np.allclose(rotation_matrix(q), R, atol=1e-12)
    difference = roll_pitch_yaw(q) - RollPitchYaw(RotationMatrix(R)).vector()
    assert np.allclose(np.angle(np.exp(1j * difference)), 0.0, atol=1e-9)  # modulo 2 pi


@settings(max_examples=60, deadline=None)
@given(vectors, vectors, vectors)
def test_a_twist_takes_a_pose_to_another_and_back(position, rotation, twist_rotation):
    a = np.concatenate([position, rotation_quaternion(rotation)])
    twist = np.concatenate([[0.01, -0.02, 0.03], np.array(twist_rotation) / 3.0])
    b = SPATIAL.step(a, twist)
    assert np.isclose(np.linalg.norm(b[3:]), 1.0)
    # World frame: R_b = exp([w]) R_a.
    assert np.allclose(rotation_matrix(b[3:]),
                       rotation_matrix(rotation_quaternion(twist[3:])) @ rotation_matrix(a[3:]))
    assert np.allclose(SPATIAL.difference(a, b), twist, atol=1e-9)
    assert np.allclose(SPATIAL.step(a, SPATIAL.difference(a, b)), b, atol=1e-12)


def test_small_steps_integrate_without_drift_and_pass_pitch_90_deg():
    """10000 steps of 0.3 mrad about y: pitch from -1.5 to +1.5 rad through +-90 deg, the
    quaternion stays unit, and the sum of the steps is the rotation (no drift)."""
    pose = np.concatenate([[0.0, 0.0, 0.1], rpy_quaternion([0.2, -1.5, 0.4])])
    start = pose.copy()
    step = np.array([0.0, 0.0, 0.0, 0.0, 3e-4, 0.0])
    frame = RotationMatrix(RollPitchYaw(0.2, -1.5, 0.4))
    for _ in range(10000):
        pose = SPATIAL.step(pose, step)
    assert abs(np.linalg.norm(pose[3:]) - 1.0) < 1e-12
    expected = RotationMatrix.MakeYRotation(3.0).matrix() @ frame.matrix()
    assert np.allclose(rotation_matrix(pose[3:]), expected, atol=1e-10)
    assert np.allclose(SPATIAL.difference(start, pose)[3:], [0.0, 3.0, 0.0], atol=1e-9)
    through = SPATIAL.step(np.concatenate([[0, 0, 0], rpy_quaternion([0.0, 1.5, 0.0])]),
                           [0, 0, 0, 0, 0.1, 0])  # pitch 1.6 rad: beyond 90 deg
    assert np.allclose(rotation_matrix(through[3:]),
                       RotationMatrix.MakeYRotation(1.6).matrix(), atol=1e-12)


def test_spatial_poses_are_validated_and_read_as_roll_pitch_yaw():
    pose = SPATIAL.validated([0.1, 0.2, 0.3, 2.0, 0.0, 0.0, 0.0])
    assert np.allclose(pose[3:], [1, 0, 0, 0])
    assert np.allclose(SPATIAL.readable(np.concatenate([[1, 2, 3], rpy_quaternion(
        [0.1, -0.2, 0.3])])), [1, 2, 3, 0.1, -0.2, 0.3])
    for bad in ([0.0] * 6, [0, 0, 0, 0, 0, 0, 0], [0, 0, np.nan, 1, 0, 0, 0]):
        with pytest.raises(ValueError, match="spatial pose|quaternion"):
            SPATIAL.validated(bad)
    with pytest.raises(ValueError, match="planar pose must be 3"):
        PLANAR.validated([0.0] * 7)


def test_the_spatial_workspace_clamps_position_tilt_and_yaw_about_the_initial_pose():
    from systems.workspace import SpatialWorkspace, swing_twist

    down = rpy_quaternion([np.pi, 0.0, 0.0])  # the gripper pointing down
    space = SpatialWorkspace.of(([-0.5, -0.5, 0.0], [0.5, 0.5, 0.6], 0.3, -1.0, 1.0), down)
    inside = np.concatenate([[0.1, 0.2, 0.3], SPATIAL.step(
        np.concatenate([[0, 0, 0], down]), [0, 0, 0, 0.1, -0.1, 0.5])[3:]])
    assert space.contains(inside) and np.array_equal(space.clamp(inside, inside), inside)
    # A tilt of 0.5 rad about x after a yaw of 1.4: clamped to 0.3 about x, yaw 1.0.
    tilted = quaternion_product_of([0.5, 0.0, 0.0], [0.0, 0.0, 1.4], down)
    command = np.concatenate([[0.9, -0.2, -0.1], tilted])
    clamped = space.clamp(command, None)
    assert np.allclose(clamped[:3], [0.5, -0.2, 0.0]) and space.contains(clamped)
    swing, yaw = swing_twist(quaternion_product_of([0, 0, 0], [0, 0, 0], clamped[3:],
                                                   relative_to=down))
    assert np.allclose(swing, [0.3, 0.0, 0.0], atol=1e-9) and np.isclose(yaw, 1.0)
    assert SpatialWorkspace.of(None, down).contains(command)
    for bad in (([0, 0, 0], [1, 1, 1], 4.0), ([0, 0, 0], [1, 1, 1], 0.3, 1.0, -1.0),
                ([0, 0], [1, 1])):
        with pytest.raises(ValueError, match="spatial workspace"):
            SpatialWorkspace.of(bad, down)


def quaternion_product_of(swing, yaw, q, relative_to=None):
    """exp(swing) exp(yaw) q, or with ``relative_to``: q relative_to^-1."""
    from systems.pose_space import quaternion_product

    if relative_to is not None:
        return quaternion_product(q, relative_to * [1.0, -1.0, -1.0, -1.0])
    return quaternion_product(rotation_quaternion(swing),
                              quaternion_product(rotation_quaternion(yaw), q))
