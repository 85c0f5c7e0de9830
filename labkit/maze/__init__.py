"""Lesson 03 (maze DQN): the ``labkit/Maze-v0`` Gymnasium env and the mazes (``env``), figures (``plots``),
known policies as Q-networks (``policies``: shortest paths, table look-ups).

Importing ``labkit.maze`` registers the env. Imports nothing from the grader.
"""
from labkit.maze.env import *  # noqa: F401,F403
from labkit.maze.env import ENV_ID, MazeEnv, MazeVectorEnv  # noqa: F401
from labkit.maze.policies import known_policies, perturbed_table, shortest_path_table, table_net, tensor_input_net  # noqa: F401
