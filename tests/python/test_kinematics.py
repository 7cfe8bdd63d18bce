"""trigrasp.kinematics: the Python face of the native arm kinematics."""

import threading

import numpy as np
import pytest

import trigrasp
from trigrasp import kinematics as k


def random_joints(rng: np.random.Generator, n: int) -> np.ndarray:
    limits = k.Arm().joint_limits
    return rng.uniform(limits[:, 0], limits[:, 1], size=(n, 7))


def test_fk_matches_the_external_reference(flange_reference):
    q = flange_reference[:, :7]
    arm = k.Arm(tool_offset=0.0)  # the reference gives flange poses
    poses = arm.fk(q)
    assert poses.shape == (1000, 4, 4)
    np.testing.assert_allclose(poses[:, :3, 3], flange_reference[:, 7:10], atol=1e-12)
    np.testing.assert_allclose(
        poses[:, :3, :3].reshape(-1, 9), flange_reference[:, 10:], atol=1e-12
    )


def test_single_and_batched_shapes(rng):
    q = random_joints(rng, 5)
    poses = k.fk(q)
    assert poses.shape == (5, 4, 4)
    assert k.fk(q[0]).shape == (4, 4)
    np.testing.assert_array_equal(k.fk(q[0]), poses[0])
    cs, psi = k.arm_angle(q)
    assert cs.shape == (5, 3) and psi.shape == (5,)
    cs0, psi0 = k.arm_angle(q[0])
    assert cs0.shape == (3,) and np.isscalar(psi0) or np.ndim(psi0) == 0


def test_ik_round_trip_batched(rng):
    q = random_joints(rng, 2000)
    poses = k.fk(q)
    cs, psi = k.arm_angle(q)
    back = k.ik(poses, cs, psi)
    assert np.max(np.abs(back - q)) < 1e-9
    np.testing.assert_allclose(k.fk(back), poses, atol=1e-10)


def test_feasible_psi_contains_own_arm_angle(rng):
    q = random_joints(rng, 200)
    # Keep away from the singularity margin so the joints' own psi must be feasible.
    q[:, [1, 3, 5]] = np.sign(q[:, [1, 3, 5]]) * np.maximum(np.abs(q[:, [1, 3, 5]]), 0.05)
    poses = k.fk(q)
    cs, psi = k.arm_angle(q)
    arcs = k.feasible_psi(poses, cs)
    assert len(arcs) == 200
    for arc_set, p in zip(arcs, psi, strict=True):
        assert arc_set.ndim == 2 and arc_set.shape[1] == 2
        inside = [((p - lo) % (2 * np.pi)) <= hi - lo for lo, hi in arc_set]
        assert any(inside)


def test_solve_reaches_pose_inside_limits():
    arm = k.Arm()
    home = arm.home()
    targets = np.stack(
        [
            k.tool_down_pose(x, y, 0.2, yaw)
            for x in (0.5, 0.6, 0.7)
            for y in (-0.2, 0.2)
            for yaw in (0, 1)
        ]
    )
    sol = arm.solve(targets, home)
    assert sol.joints.shape == (12, 7)
    np.testing.assert_allclose(arm.fk(sol.joints), targets, atol=1e-10)
    limits = arm.joint_limits
    assert np.all(sol.joints >= limits[:, 0]) and np.all(sol.joints <= limits[:, 1])
    nearest = arm.solve(targets[0], home, policy="nearest")
    assert nearest.joints.shape == (7,)
    assert bool(nearest.psi_changed) is False  # home's arm angle (0) is feasible there


def test_ptp_respects_speed_limits():
    arm = k.Arm()
    start = arm.home()
    end = start + np.array([0.5, -0.2, 0.3, 0.2, -0.4, 0.1, 1.0])
    t, q = arm.ptp(start, end, rate_hz=500.0)
    assert t[0] == 0.0 and q.shape == (t.size, 7)
    np.testing.assert_array_equal(q[0], start)
    np.testing.assert_allclose(q[-1], end, atol=0)
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= arm.max_joint_speed * 1.0001)


def test_errors_are_typed_and_name_the_problem():
    pose = k.tool_down_pose(1.5, 0.0, 0.2)
    with pytest.raises(trigrasp.OutOfReachError, match="out of reach"):
        k.ik(pose, (1, -1, 1), 0.0)
    with pytest.raises(trigrasp.InvalidInputError, match=r"joints\.shape"):
        k.fk(np.zeros(6))
    with pytest.raises(trigrasp.InvalidInputError, match=r"pose\.shape"):
        k.ik(np.eye(3), (1, 1, 1), 0.0)
    with pytest.raises(trigrasp.InvalidInputError, match=r"joints\[2\]"):
        k.fk([0, 0, np.nan, 0, 0, 0, 0])
    bad = k.tool_down_pose(0.6, 0.0, 0.3)
    bad[0, 0] *= 1.1
    with pytest.raises(trigrasp.InvalidInputError, match="orthonormal"):
        k.ik(bad, (1, -1, 1), 0.0)
    with pytest.raises(trigrasp.InvalidInputError, match=r"cs\.shoulder"):
        k.ik(k.tool_down_pose(0.6, 0.0, 0.3), (0, -1, 1), 0.0)
    with pytest.raises(trigrasp.InvalidInputError, match="policy"):
        k.solve(k.tool_down_pose(0.6, 0.0, 0.3), k.Arm().home(), policy="fastest")
    with pytest.raises(trigrasp.InvalidInputError, match="not a numeric array"):
        k.fk("seven joints")
    with pytest.raises(trigrasp.InvalidInputError, match="tool.offset_z"):
        k.Arm(tool_offset=float("inf"))
    # The batch names the failing item.
    poses = np.stack([k.tool_down_pose(0.6, 0, 0.3), k.tool_down_pose(2.0, 0, 0.3)])
    with pytest.raises(trigrasp.OutOfReachError, match="item 1"):
        k.ik(poses, (1, -1, 1), [0.0, 0.0])
    # Every kinematic error is also a ValueError, for callers that catch broadly.
    assert issubclass(trigrasp.JointLimitError, ValueError)


def test_singular_arm_angle_is_an_error_not_nan():
    q = np.array([0.4, 0.0, 0.3, -1.0, 0.2, 0.8, 0.1])
    cs, psi = k.arm_angle(q)
    with pytest.raises(trigrasp.SingularityError, match="shoulder singularity"):
        k.ik(k.fk(q), cs, psi)


def test_batch_releases_the_gil(rng):
    # Two threads computing at once must both finish with correct results.
    q = random_joints(rng, 20_000)
    results = {}

    def work(name: str) -> None:
        results[name] = k.fk(q)

    threads = [threading.Thread(target=work, args=(n,)) for n in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    np.testing.assert_array_equal(results["a"], results["b"])
