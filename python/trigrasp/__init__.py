"""TriGrasp: learning to grasp unknown objects with a Robotiq 3-Finger gripper on a KUKA iiwa.

The simulation runs in the native core (``trigrasp._native``, built from the Rust crates);
this package adapts it to Python users: :mod:`trigrasp.kinematics` for the arm, and the
``trigrasp`` command line (:mod:`trigrasp.cli`).
"""

from trigrasp._native import (
    InternalError,
    InvalidInputError,
    JointLimitError,
    KinematicsError,
    NoFeasiblePsiError,
    ObjectError,
    OutOfReachError,
    SimulationError,
    SingularityError,
    TriGraspError,
)
from trigrasp._native import __version__ as __version__

__all__ = [
    "InternalError",
    "InvalidInputError",
    "JointLimitError",
    "KinematicsError",
    "NoFeasiblePsiError",
    "ObjectError",
    "OutOfReachError",
    "SimulationError",
    "SingularityError",
    "TriGraspError",
]
