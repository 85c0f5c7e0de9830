"""Lesson 04 (model-based RL and DAgger): envs, rewards, rollouts (``core``), the LQR expert
(``experts``), the Dyna maze (``dyna``), figures (``plots``). Imports nothing from the grader.
"""

from labkit.mbrl.core import *
from labkit.mbrl.core import _as_numpy
