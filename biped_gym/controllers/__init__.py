"""The paper's controller: preview control → ZMP MPC → whole-body QP, as ``WBCPolicy``."""

from biped_gym.controllers.controller import ControllerConfig, WBCController
from biped_gym.controllers.policy import WBCPolicy

__all__ = ["ControllerConfig", "WBCController", "WBCPolicy"]
