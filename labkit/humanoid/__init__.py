"""The lesson-02 humanoid: a kid-size MuJoCo robot, its ZMP walking expert and playback tools.

Imports nothing from the grader: the grader uses these modules, never the reverse.
"""

from labkit.humanoid.expert import GaitConfig, WalkingExpert
from labkit.humanoid.robot import JOINT_NAMES, RIGHT_LEG_PLOT, RobotConfig, load_model
from labkit.humanoid.sim import FallLimits, Push, Rollout, Simulator, save_video

__all__ = [
    "GaitConfig",
    "WalkingExpert",
    "JOINT_NAMES",
    "RIGHT_LEG_PLOT",
    "RobotConfig",
    "load_model",
    "FallLimits",
    "Push",
    "Rollout",
    "Simulator",
    "save_video",
]
