"""The paper's controller: preview control → ZMP MPC → whole-body QP, as ``WBCPolicy``."""

from biped_gym.controllers.config import ControllerConfig, load_controller_config
from biped_gym.controllers.controller import WBCController
from biped_gym.controllers.policy import WBCPolicy

__all__ = ["ControllerConfig", "WBCController", "WBCPolicy", "load_controller_config"]
