"""TriGrasp: learning to grasp unknown objects with a Robotiq 3-Finger gripper on a KUKA iiwa.

The simulation runs in the native core (``trigrasp._native``, built from the Rust crates);
this package adapts it to Python users: :mod:`trigrasp.kinematics` for the arm,
:mod:`trigrasp.env` for the Gymnasium environments (``trigrasp/Grasp-v0``, registered on
import), :mod:`trigrasp.sb3` for Stable-Baselines3, :mod:`trigrasp.training` for training
agents, :mod:`trigrasp.evaluation` for evaluating policies, and the ``trigrasp`` command line
(:mod:`trigrasp.cli`).
"""

from trigrasp._native import (
    InternalError,
    InvalidInputError,
    JointLimitError,
    KinematicsError,
    NoFeasiblePsiError,
    ObjectError,
    OutOfReachError,
    PolicyFileError,
    SimulationError,
    SingularityError,
    TriGraspError,
)
from trigrasp._native import __version__ as __version__
from trigrasp.env import register as _register

_register()

__all__ = [
    "InternalError",
    "InvalidInputError",
    "JointLimitError",
    "KinematicsError",
    "NoFeasiblePsiError",
    "ObjectError",
    "OutOfReachError",
    "PolicyFileError",
    "SimulationError",
    "SingularityError",
    "TriGraspError",
]
