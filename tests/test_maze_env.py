"""The maze env of lesson 03: Gymnasium API, the seed's rules (with the documented wall reward),
the loss rule, the random-maze generator, determinism, and the vector env agreeing with MazeEnv."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from labkit.maze import (
    DOWN,
    LEFT,
    MAZE_7X7,
    MAZE_10X10,
    RIGHT,
    UP,
    MazeEnv,
    MazeVectorEnv,
    is_solvable,
    parse_maze,
    random_maze,
)


@pytest.mark.parametrize("maze", ["7x7", "10x10", random_maze(5, 8, seed=3)])
def test_passes_gymnasium_env_checker(maze):
    env = gym.make("labkit/Maze-v0", maze=maze, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)


def test_make_and_make_vec_by_id():
    assert isinstance(gym.make("labkit.maze:labkit/Maze-v0").unwrapped, MazeEnv)
    envs = gym.make_vec("labkit/Maze-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    assert isinstance(envs, MazeVectorEnv) and obs.shape == (3, 49)


def test_shipped_mazes_are_the_seeds_and_solvable():
    assert MAZE_7X7.shape == (7, 7) and MAZE_10X10.shape == (10, 10)
    assert "".join(map(str, MAZE_7X7[2])) == "0001110"
    assert "".join(map(str, MAZE_10X10[7])) == "1111110000"
    assert is_solvable(MAZE_7X7) and is_solvable(MAZE_10X10)


def test_observation_is_the_flat_maze_with_the_rat_at_one_half():
    env = MazeEnv("7x7")
    obs, info = env.reset(options={"start": (3, 2)})
    expected = MAZE_7X7.astype(np.float32)
    expected[3, 2] = 0.5
    np.testing.assert_array_equal(obs, expected.ravel())
    assert obs.dtype == np.float32 and info["agent"] == (3, 2)


def test_reward_rules():
    env = MazeEnv("7x7")
    env.reset(options={"start": (0, 0)})
    # off the grid, off the grid, into the wall at (0, 1): -0.75 each, the rat stays
    for action in (LEFT, UP, RIGHT):
        obs, reward, terminated, truncated, info = env.step(action)
        assert reward == -0.75 and info["agent"] == (0, 0) and not terminated and not truncated
    assert env.step(DOWN)[1] == -0.04  # a fresh cell
    assert env.step(UP)[1] == -0.25  # back onto the start cell, already visited
    # a wall bump from a visited cell is still -0.75 (the original's bug charged -0.25)
    assert env.step(UP)[1] == -0.75
    env.reset(options={"start": (6, 5)})
    _, reward, terminated, _, info = env.step(RIGHT)
    assert reward == 1.0 and terminated and info["status"] == "win"
    with pytest.raises(RuntimeError):
        env.step(LEFT)


def test_episode_is_lost_once_total_reward_drops_below_minus_half_the_cells():
    env = MazeEnv("7x7")  # 49 cells: lost once the total < -24.5, i.e. at the 33rd wall bump
    env.reset(options={"start": (0, 0)})
    for bump in range(1, 34):
        _, _, terminated, _, info = env.step(LEFT)
        assert terminated == (bump == 33), bump
    assert info["status"] == "lose" and info["total_reward"] == pytest.approx(-24.75)


def test_valid_actions_and_action_mask():
    env = MazeEnv("7x7")
    _, info = env.reset(options={"start": (0, 0)})
    assert env.valid_actions() == [DOWN] and info["action_mask"].tolist() == [0, 0, 0, 1]
    assert env.valid_actions((1, 1)) == [LEFT, RIGHT]


@pytest.mark.parametrize("start", [(0, 1), (6, 6), (7, 0)])
def test_reset_rejects_walls_the_target_and_cells_outside(start):
    with pytest.raises(ValueError):
        MazeEnv("7x7").reset(options={"start": start})


def test_same_seed_same_episode():
    def episode(seed):
        env = MazeEnv("10x10")
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace = [obs]
        for _ in range(40):
            obs, reward, terminated, _, _ = env.step(env.action_space.sample())
            trace += [obs, np.array([reward])]
            if terminated:
                break
        return np.concatenate(trace)

    np.testing.assert_array_equal(episode(7), episode(7))
    starts = {MazeEnv("10x10").reset(seed=s)[1]["agent"] for s in range(10)}
    assert len(starts) > 1  # the start is random, not fixed


@pytest.mark.parametrize("shape", [(5, 5), (7, 7), (10, 10), (6, 9)])
def test_random_mazes_are_solvable_seeded_and_varied(shape):
    mazes = [random_maze(*shape, seed=seed) for seed in range(20)]
    for maze in mazes:
        assert maze.shape == shape and maze[-1, -1] == 1 and maze[0, 0] == 1
        assert is_solvable(maze)
        assert 0.15 <= 1 - maze.mean() <= 0.3
    np.testing.assert_array_equal(random_maze(*shape, seed=4), mazes[4])
    assert len({maze.tobytes() for maze in mazes}) == 20


def test_is_solvable_detects_cut_off_cells():
    assert not is_solvable(parse_maze("101 / 001 / 111"))  # (0, 0) is walled in
    with pytest.raises(ValueError):
        MazeEnv(parse_maze("11 / 10"))  # the target must be free


def test_vector_env_follows_the_same_rules_as_maze_env():
    n_envs, maze = 6, MAZE_10X10
    venv = MazeVectorEnv(n_envs, maze)
    obs, _ = venv.reset(seed=1)
    singles = [MazeEnv(maze) for _ in range(n_envs)]
    for i, env in enumerate(singles):
        env.reset(options={"start": tuple(venv.agent[i])})
    rng = np.random.default_rng(0)
    n_finished = 0
    for _ in range(400):
        actions = rng.integers(4, size=n_envs)
        obs, rewards, terminated, truncated, info = venv.step(actions)
        for i, env in enumerate(singles):
            s_obs, s_reward, s_terminated, _, s_info = env.step(int(actions[i]))
            assert rewards[i] == pytest.approx(s_reward) and terminated[i] == s_terminated
            if s_terminated:
                np.testing.assert_array_equal(info["final_obs"][i], s_obs)
                assert info["status"][i] == s_info["status"]
                n_finished += 1
                env.reset(options={"start": tuple(venv.agent[i])})
            np.testing.assert_array_equal(obs[i], env.observation_of(env.agent))
            assert np.flatnonzero(info["action_mask"][i]).tolist() == env.valid_actions()
    assert n_finished > 0 and not truncated.any()


def test_vector_env_reset_on_given_starts():
    env = MazeEnv("7x7")
    venv = MazeVectorEnv(len(env.free_cells), "7x7")
    obs, _ = venv.reset(options={"starts": env.free_cells})
    np.testing.assert_array_equal(obs, np.stack([env.observation_of(c) for c in env.free_cells]))


def test_render_and_plots():
    pytest.importorskip("matplotlib")
    from labkit.maze.plots import plot_curves, plot_paths, plot_q_values

    env = MazeEnv("7x7", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # walls, free, rat, cheese drawn
    fig = plot_q_values("7x7", [(0, 0), (3, 3), (6, 5)], np.random.default_rng(0).normal(size=(3, 4)))
    assert len(fig.axes) == 4
    assert len(plot_paths("7x7", [[(6, 4), (6, 5), (6, 6)], [(0, 0), (1, 0)]]).axes) == 2
    curves = {"dqn": [(np.arange(5), np.linspace(0, 1, 5))] * 2, "no target": (np.arange(3), np.ones(3))}
    assert len(plot_curves(curves).axes[0].lines) >= 3


@pytest.mark.parametrize("maze", [MAZE_7X7, MAZE_10X10, random_maze(6, 9, seed=2)])
def test_shortest_path_policy_wins_from_every_cell_along_a_shortest_path(maze):
    """labkit.maze.policies (what lesson 03's public and hidden q4 checks feed greedy_wins): the greedy move
    of shortest_path_table reaches the cheese in the fewest moves, as table_net and as a NumPy-fed net."""
    torch = pytest.importorskip("torch")
    from labkit.maze import shortest_path_table, table_net, tensor_input_net

    table, env = shortest_path_table(maze), MazeEnv(maze)
    net, wrapped = table_net(table), tensor_input_net(table_net(table))
    for cell in env.free_cells:
        obs, _ = env.reset(options={"start": cell})
        expected = torch.as_tensor(table[cell], dtype=torch.float32)
        assert torch.equal(net(obs[None])[0], expected) and torch.equal(wrapped(obs[None])[0], expected)
        moves, terminated, info = 0, False, {}
        while not terminated:
            _, _, terminated, _, info = env.step(int(np.argmax(table[env.agent])))
            moves += 1
        assert info["status"] == "win" and moves == 1 - table[cell].max(), (
            cell
        )  # the table holds the next cell's distance
