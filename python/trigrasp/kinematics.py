"""Kinematics of the KUKA LBR iiwa 14 R820: forward and analytic inverse kinematics.

Everything is computed in the native core in float64; these functions add batching over numpy
arrays. A single input (a ``(7,)`` joint vector, a ``(4, 4)`` pose) gives a single output; a
stack (``(N, 7)``, ``(N, 4, 4)``) gives a stack. Errors are raised as
:class:`trigrasp.KinematicsError` subclasses whose message names the item, the quantity, its
value and what is allowed.

Conventions: standard DH parameters of SPEC section 2, angles in radians, lengths in metres,
poses are homogeneous 4x4 matrices of the tool in the robot base frame. A configuration set
``cs`` is the triple of signs ``(sign q2, sign q4, sign q6)`` with +1 for q >= 0, and ``psi``
is the arm angle (the rotation of the shoulder-elbow-wrist plane about the shoulder-wrist line,
0 where q3 = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trigrasp import _native
from trigrasp._native import InvalidInputError

Policy = Literal["midpoint", "nearest"]

#: Default singularity margin (rad): |q2|, |q4| and |q6| are kept at least this far from 0.
DEFAULT_SINGULARITY_MARGIN: float = float(np.deg2rad(1.0))


def _batch(value: ArrayLike, tail: tuple[int, ...], name: str) -> tuple[NDArray[np.float64], bool]:
    """Return ``value`` as a C-contiguous float64 stack of shape ``(N, *tail)``.

    The flag tells whether the input was a single item (so the caller un-stacks the result).
    """
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidInputError(f"invalid input: {name} is not a numeric array ({error})") from None
    if array.shape == tail:
        return array[np.newaxis], True
    if array.ndim == len(tail) + 1 and array.shape[1:] == tail:
        return array, False
    expected = ", ".join(str(d) for d in tail)
    raise InvalidInputError(
        f"invalid input: {name}.shape = {array.shape}; expected ({expected}) or (N, {expected})"
    )


def _broadcast(
    value: ArrayLike, count: int, tail: tuple[int, ...], name: str
) -> NDArray[np.float64]:
    """Stack ``value`` to ``(count, *tail)``, repeating a single item."""
    array, single = _batch(value, tail, name)
    if single and count != 1:
        array = np.repeat(array, count, axis=0)
    if array.shape[0] != count:
        raise InvalidInputError(
            f"invalid input: {name} has {array.shape[0]} items but the poses have {count}"
        )
    return np.ascontiguousarray(array)


@dataclass(frozen=True)
class Solution:
    """Result of :meth:`Arm.solve` (arrays stacked over the poses, or single items)."""

    joints: NDArray[np.float64]
    """Joints to command, shape (7,) or (N, 7)."""
    psi: NDArray[np.float64]
    """Arm angle of those joints."""
    cs: NDArray[np.float64]
    """Configuration set of those joints, signs, shape (3,) or (N, 3)."""
    previous_psi: NDArray[np.float64]
    """Arm angle of the previous joints."""
    psi_changed: NDArray[np.bool_]
    """Whether the arm angle (or the configuration set) had to change."""
    cs_switched: NDArray[np.bool_]
    """Whether the configuration set had to change."""


class Arm:
    """The iiwa 14 R820 with a tool on its flange.

    Args:
        tool_offset: distance from the flange to the tool point along the flange Z axis, m
            (default 0.150: the thesis's tool point, 0.276 m past the wrist centre).
        tool_rotation: rotation of the tool about its X axis, rad (thesis eq. 4.8.1).

    """

    def __init__(self, tool_offset: float = 0.150, tool_rotation: float = 0.0) -> None:
        self._arm = _native.Arm(tool_offset, tool_rotation)

    @property
    def joint_limits(self) -> NDArray[np.float64]:
        """Joint limits, shape (7, 2): lower and upper, rad."""
        return self._arm.joint_limits

    @property
    def max_joint_speed(self) -> NDArray[np.float64]:
        """Maximum joint speeds, rad/s."""
        return self._arm.max_joint_speed

    def home(self) -> NDArray[np.float64]:
        """Home joints: tool pointing down above the centre of the workspace."""
        return self._arm.home()

    def fk(self, joints: ArrayLike) -> NDArray[np.float64]:
        """Tool pose(s) of joint vector(s): (7,) -> (4, 4), (N, 7) -> (N, 4, 4)."""
        q, single = _batch(joints, (7,), "joints")
        poses = self._arm.fk(q)
        return poses[0] if single else poses

    def arm_angle(self, joints: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Configuration set(s) and arm angle(s) of joint vector(s)."""
        q, single = _batch(joints, (7,), "joints")
        cs, psi = self._arm.arm_angle(q)
        return (cs[0], psi[0]) if single else (cs, psi)

    def ik(
        self, pose: ArrayLike, cs: ArrayLike, psi: ArrayLike, check_limits: bool = True
    ) -> NDArray[np.float64]:
        """Joints for tool pose(s), configuration set(s) and arm angle(s).

        Raises :class:`trigrasp.OutOfReachError`, :class:`trigrasp.SingularityError` or
        (with ``check_limits``) :class:`trigrasp.JointLimitError` naming the item at fault.
        """
        poses, single = _batch(pose, (4, 4), "pose")
        n = poses.shape[0]
        sets = _broadcast(cs, n, (3,), "cs")
        angles = _broadcast(np.asarray(psi, dtype=np.float64).reshape(-1, 1), n, (1,), "psi")
        joints = self._arm.ik(poses, sets, np.ascontiguousarray(angles[:, 0]), check_limits)
        return joints[0] if single else joints

    def feasible_psi(
        self,
        pose: ArrayLike,
        cs: ArrayLike,
        joint_limit_margin: float = 0.0,
        singularity_margin: float = DEFAULT_SINGULARITY_MARGIN,
    ) -> NDArray[np.float64] | list[NDArray[np.float64]]:
        """Feasible arm-angle arcs: a (K, 2) array of [lower, upper] per pose.

        ``lower`` lies in [-pi, pi) and ``upper`` in (lower, lower + 2 pi]; an arc across pi
        has ``upper > pi``. An empty (0, 2) array means no arm angle keeps the joints inside
        their limits (shrunk by ``joint_limit_margin``) and |q2|, |q4|, |q6| at least
        ``singularity_margin`` from zero.
        """
        poses, single = _batch(pose, (4, 4), "pose")
        sets = _broadcast(cs, poses.shape[0], (3,), "cs")
        arcs = self._arm.feasible_psi(poses, sets, joint_limit_margin, singularity_margin)
        return arcs[0] if single else arcs

    def solve(
        self,
        pose: ArrayLike,
        previous: ArrayLike,
        policy: Policy = "midpoint",
        allow_cs_switch: bool = True,
        joint_limit_margin: float = 0.0,
        singularity_margin: float = DEFAULT_SINGULARITY_MARGIN,
    ) -> Solution:
        """Joints to command for tool pose(s), coming from ``previous`` joints.

        ``policy="midpoint"`` is the thesis's rule (middle of the feasible arc containing the
        previous arm angle); ``"nearest"`` keeps the previous arm angle when it is feasible and
        otherwise takes the nearest feasible one. With ``allow_cs_switch`` the other
        configuration sets are tried when the previous one has no feasible arm angle.
        """
        poses, single = _batch(pose, (4, 4), "pose")
        prev = _broadcast(previous, poses.shape[0], (7,), "previous")
        out = self._arm.solve(
            poses, prev, policy, allow_cs_switch, joint_limit_margin, singularity_margin
        )
        if single:
            out = {key: value[0] for key, value in out.items()}
        return Solution(**out)

    def ptp(
        self, start: ArrayLike, end: ArrayLike, rate_hz: float, speed_scale: float = 1.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Cubic PTP motion (thesis eq. 4.3.45) within the joint speed limits.

        Returns the sample times (M,) and the joints (M, 7), end point included.
        """
        start_q, _ = _batch(start, (7,), "start")
        end_q, _ = _batch(end, (7,), "end")
        return self._arm.ptp(start_q[0], end_q[0], float(rate_hz), float(speed_scale))


_DEFAULT = Arm()


def fk(joints: ArrayLike) -> NDArray[np.float64]:
    """Tool pose(s) of the default arm; see :meth:`Arm.fk`."""
    return _DEFAULT.fk(joints)


def ik(
    pose: ArrayLike, cs: ArrayLike, psi: ArrayLike, check_limits: bool = True
) -> NDArray[np.float64]:
    """Joints of the default arm; see :meth:`Arm.ik`."""
    return _DEFAULT.ik(pose, cs, psi, check_limits)


def arm_angle(joints: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Configuration set and arm angle; see :meth:`Arm.arm_angle`."""
    return _DEFAULT.arm_angle(joints)


def feasible_psi(
    pose: ArrayLike,
    cs: ArrayLike,
    joint_limit_margin: float = 0.0,
    singularity_margin: float = DEFAULT_SINGULARITY_MARGIN,
) -> NDArray[np.float64] | list[NDArray[np.float64]]:
    """Feasible arm-angle arcs of the default arm; see :meth:`Arm.feasible_psi`."""
    return _DEFAULT.feasible_psi(pose, cs, joint_limit_margin, singularity_margin)


def solve(
    pose: ArrayLike,
    previous: ArrayLike,
    policy: Policy = "midpoint",
    allow_cs_switch: bool = True,
    joint_limit_margin: float = 0.0,
    singularity_margin: float = DEFAULT_SINGULARITY_MARGIN,
) -> Solution:
    """Redundancy-resolved IK of the default arm; see :meth:`Arm.solve`."""
    return _DEFAULT.solve(
        pose, previous, policy, allow_cs_switch, joint_limit_margin, singularity_margin
    )


def tool_down_pose(x: float, y: float, z: float, yaw: float = 0.0) -> NDArray[np.float64]:
    """A tool pose pointing straight down at (x, y, z), turned by ``yaw`` about base Z.

    Yaw 0 is the orientation the arm reaches in its own vertical plane with q1 = q3 = q5 =
    q7 = 0 (the down-pointing tool turned half a turn about base Y).
    """
    return _native.tool_down_pose(float(x), float(y), float(z), float(yaw))
