"""Lesson 03 (maze DQN): the ``labkit/Maze-v0`` Gymnasium env and the mazes (``env``), figures (``plots``),
known policies as Q-networks and the mazes checks run on (``policies``: shortest paths, table look-ups,
``sample_mazes``), a watch over a DQN training run (``watch``: which steps of the loop happened).

Importing ``labkit.maze`` registers the env. Imports nothing from the grader.
"""
from labkit.maze.env import *  # noqa: F401,F403
from labkit.maze.env import ENV_ID, MazeEnv, MazeVectorEnv  # noqa: F401
from labkit.maze.policies import (known_policies, maze_label, perturbed_table, sample_mazes,  # noqa: F401
                                  shortest_path_table, table_net, tensor_input_net)
from labkit.maze.watch import TrainingWatch  # noqa: F401
