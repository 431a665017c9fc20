"""CGNet in pure torch: transform -> backbone -> command encoder -> grasp RPN -> grasp head."""

from cgnet.model.cgnet import CGNet, scene_inputs
from cgnet.model.config import BG_CLASS, N_CLASSES, NT_CLASS, CGNetConfig, ConfigError

__all__ = ["BG_CLASS", "N_CLASSES", "NT_CLASS", "CGNet", "CGNetConfig", "ConfigError",
           "scene_inputs"]
