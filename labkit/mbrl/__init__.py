"""Lesson 04 (model-based RL and DAgger): envs, rewards, rollouts (``core``), the LQR expert
(``experts``, with ``step_errors``: which steps of a run a policy drove), the Dyna maze (``dyna``), a pendulum
policy as a table of actions on a (θ, θ̇) grid (``policy_grid``), figures (``plots``). Imports nothing from the grader.
"""
from labkit.mbrl.core import *  # noqa: F401,F403
from labkit.mbrl.core import _as_numpy  # noqa: F401
