"""Robot models: kinematics, Jacobians and rigid-body dynamics through pinocchio."""

from ilccf_cli.robot._limits import Admissibility, JointLimits, admissibility, limit_checks
from ilccf_cli.robot._model import Kinematics, Robot, load_model, perturbed_model

__all__ = [
    "Admissibility",
    "JointLimits",
    "Kinematics",
    "Robot",
    "admissibility",
    "limit_checks",
    "load_model",
    "perturbed_model",
]
