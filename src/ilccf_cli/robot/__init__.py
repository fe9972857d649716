"""Robot models: kinematics, Jacobians and rigid-body dynamics through pinocchio."""

from ilccf_cli.robot._model import Kinematics, Robot, load_model, perturbed_model

__all__ = ["Kinematics", "Robot", "load_model", "perturbed_model"]
