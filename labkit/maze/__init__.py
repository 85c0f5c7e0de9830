"""Lesson 03 (maze DQN): the ``labkit/Maze-v0`` Gymnasium env and the mazes (``env``), figures (``plots``),
policies as Q-networks (``policies``: shortest paths, table look-ups), a watch over a DQN training run (``watch``:
which steps of the loop happened).

Importing ``labkit.maze`` registers the env. Imports nothing from the grader.
"""

from labkit.maze.env import *
from labkit.maze.env import ENV_ID, MazeEnv, MazeVectorEnv
from labkit.maze.policies import shortest_path_table, table_net, tensor_input_net
from labkit.maze.watch import TrainingWatch
