"""Lesson 04's provided code: rewards and true dynamics agree with the envs, rollouts are deterministic
and honest about episode ends, the LQR expert balances, the Dyna Maze is a valid env, plots draw."""

import math

import matplotlib
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

matplotlib.use("Agg")

from labkit import mbrl
from labkit.mbrl import plots as mbrl_plots
from labkit.mbrl.dyna import DynaMazeEnv, greedy_path_length, shortest_path_length
from labkit.mbrl.experts import LQRExpert, discrete_lqr, state_from_obs
from labkit_hidden.mbrl_cases import step_errors
from labkit_hidden.mbrl_policy_grid import GRID, grid_obs, grid_policy


@pytest.fixture(scope="module")
def random_pendulum():
    return mbrl.rollout(mbrl.random_policy(seed=1), n_episodes=3, seed=5)


def test_pendulum_reward_is_the_envs_reward(random_pendulum):
    traj = random_pendulum
    got = mbrl.pendulum_reward(torch.as_tensor(traj.obs), torch.as_tensor(traj.actions)).numpy()
    np.testing.assert_allclose(got, traj.rewards, atol=2e-4)
    assert traj.rewards.std() > 1.0  # the comparison covers many different states


def test_pendulum_dynamics_is_the_envs_step(random_pendulum):
    traj = random_pendulum
    pred = mbrl.pendulum_dynamics(torch.as_tensor(traj.obs), torch.as_tensor(traj.actions)).numpy()
    np.testing.assert_allclose(pred, traj.next_obs, atol=2e-5)


def test_pendulum_dynamics_clips_speed_and_torque():
    obs = torch.as_tensor(mbrl.pendulum_obs([math.pi / 2], [7.99]))
    fast = mbrl.pendulum_dynamics(obs, torch.tensor([[2.0]]))
    assert fast[0, 2].item() == pytest.approx(8.0)  # clipped at max_speed
    huge, clipped = (
        mbrl.pendulum_dynamics(obs, torch.tensor([[50.0]])),
        mbrl.pendulum_dynamics(obs, torch.tensor([[2.0]])),
    )
    torch.testing.assert_close(huge, clipped)


def test_reward_is_batched_over_leading_dims():
    obs, act = torch.randn(4, 5, 3), torch.randn(4, 5, 1)
    assert mbrl.pendulum_reward(obs, act).shape == (4, 5)
    assert mbrl.pendulum_dynamics(obs, act).shape == (4, 5, 3)
    upright = torch.as_tensor(mbrl.pendulum_obs([0.0], [0.0]))
    assert mbrl.pendulum_reward(upright, torch.zeros(1, 1)).item() == 0.0


def test_evaluate_is_deterministic_and_seeded():
    a = mbrl.evaluate(mbrl.random_policy(seed=3), n_episodes=4)
    b = mbrl.evaluate(mbrl.random_policy(seed=3), n_episodes=4)
    c = mbrl.evaluate(mbrl.random_policy(seed=3), n_episodes=4, seed=123)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (4,) and not np.allclose(a, c)
    starts = mbrl.rollout(lambda o: np.zeros((len(o), 1)), n_episodes=3, seed=7, max_steps=1).obs[:, 0]
    assert len({tuple(s) for s in starts.round(6)}) == 3  # each episode has its own random start


def test_rollout_pads_ended_episodes_and_asks_only_running_ones():
    sizes = []

    def policy(obs):
        sizes.append(len(obs))
        return np.random.default_rng(len(sizes)).uniform(-1, 1, (len(obs), 1))

    traj = mbrl.rollout(policy, mbrl.MUJOCO_TASK, n_episodes=4, seed=0)
    lengths = traj.lengths
    assert traj.obs.shape == (4, lengths.max(), 9) and lengths.min() < lengths.max()
    assert sum(sizes) == lengths.sum()  # the policy saw each real step exactly once
    assert np.all(traj.rewards[~traj.alive] == 0) and np.all(traj.obs[~traj.alive] == 0)
    obs, act, nxt = traj.transitions()
    assert len(obs) == len(act) == len(nxt) == lengths.sum()
    np.testing.assert_array_equal(traj.next_obs[0, :-1][traj.alive[0, 1:]], traj.obs[0, 1:][traj.alive[0, 1:]])


def test_rollout_clips_actions_to_the_box():
    traj = mbrl.rollout(lambda o: np.full((len(o), 1), 10.0), n_episodes=1, max_steps=3)
    assert np.all(traj.actions == 2.0)


def test_collect_random_gives_exact_count_and_is_deterministic():
    o1, a1, n1 = mbrl.collect_random(n_steps=250, seed=2)
    o2, a2, n2 = mbrl.collect_random(n_steps=250, seed=2)
    assert o1.shape == (250, 3) and a1.shape == (250, 1) and n1.shape == (250, 3)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(a1, a2)
    assert np.abs(a1).max() <= 2.0 and a1.std() > 0.5


def test_discrete_lqr_scalar_closed_form():
    K, P = discrete_lqr(np.eye(1), np.eye(1), np.eye(1), np.eye(1))
    golden = (1 + math.sqrt(5)) / 2  # P = 1 + P - P²/(1 + P)  =>  P² = P + 1
    assert P[0, 0] == pytest.approx(golden, rel=1e-8) and K[0, 0] == pytest.approx(golden / (1 + golden), rel=1e-8)


@pytest.mark.parametrize("env_id,best", [("InvertedPendulum-v5", 1000.0), ("InvertedDoublePendulum-v5", 9300.0)])
def test_lqr_expert_balances_and_random_does_not(env_id, best):
    expert = LQRExpert(env_id)
    assert expert.closed_loop_spectral_radius() < 1.0
    returns = mbrl.evaluate(expert, env_id, n_episodes=3)
    assert returns.min() >= best
    assert mbrl.evaluate(mbrl.random_policy(env_id), env_id, n_episodes=3).max() < 0.1 * best


def test_state_from_obs_recovers_the_mujoco_state():
    env = mbrl.make_env(mbrl.MUJOCO_TASK, seed=4)
    obs = None
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
    data = env.unwrapped.data
    np.testing.assert_allclose(
        state_from_obs(mbrl.MUJOCO_TASK, obs[None])[0], np.concatenate([data.qpos, data.qvel]), atol=1e-9
    )
    with pytest.raises(ValueError):
        state_from_obs("Hopper-v5", obs[None])


def test_step_errors_tell_which_steps_a_policy_drove():
    expert = LQRExpert(mbrl.MUJOCO_TASK)
    traj = mbrl.rollout(expert, mbrl.MUJOCO_TASK, 1, seed=3, max_steps=20)
    obs = traj.obs[traj.alive]
    assert step_errors(mbrl.MUJOCO_TASK, expert, obs).max() < 1e-6  # MuJoCo replays the expert's steps exactly
    assert step_errors(mbrl.MUJOCO_TASK, lambda o: np.ones((len(o), 1), np.float32), obs).min() > 1e-3
    assert step_errors(mbrl.MUJOCO_TASK, expert, obs[:1]).shape == (0,)


def test_policy_grid_interpolates_a_table_of_actions():
    obs = grid_obs()
    assert obs.shape == (GRID[0] * GRID[1], 3) and obs.dtype == np.float32
    states = mbrl.pendulum_obs(np.linspace(-4, 4, 50), np.linspace(-10, 10, 50))
    speed = grid_policy(obs[:, 2])  # linear in θ̇: bilinear interpolation is exact, θ̇ clipped to the grid's ±8
    np.testing.assert_allclose(speed(states)[:, 0], np.clip(states[:, 2], -8, 8), atol=1e-4)
    assert speed(states).shape == (50, 1) and speed(states).dtype == np.float32
    np.testing.assert_allclose(grid_policy(obs[:, 0])(obs)[:, 0], obs[:, 0], atol=1e-4)  # cos θ at the grid's nodes


def test_normalized_return():
    assert mbrl.normalized_return([-100, -300], expert_return=-200, random_return=-1200) == pytest.approx(1.0)
    assert mbrl.normalized_return([-1200], expert_return=-200, random_return=-1200) == pytest.approx(0.0)


def test_numpy_policy_matches_the_torch_module():
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(3, 16),
        torch.nn.Tanh(),
        torch.nn.Linear(16, 8),
        torch.nn.SiLU(),
        torch.nn.Linear(8, 8),
        torch.nn.ReLU(),
        torch.nn.Linear(8, 1),
    )
    obs = np.random.default_rng(0).normal(size=(5, 3)).astype(np.float32)
    fast = mbrl.numpy_policy(net)
    with torch.no_grad():
        np.testing.assert_allclose(fast(obs), net(torch.as_tensor(obs)).numpy(), rtol=1e-5, atol=1e-6)
        net[0].weight.add_(1.0)  # a copy: later changes to net do not leak in
    assert not np.allclose(fast(obs), net(torch.as_tensor(obs)).detach().numpy())
    with pytest.raises(TypeError):
        mbrl.numpy_policy(torch.nn.Sequential(torch.nn.Linear(3, 1), torch.nn.Sigmoid()))


def test_time_per_action_measures_something():
    t = mbrl.time_per_action(lambda o: np.zeros((len(o), 1)), np.zeros(3), repeats=5)
    assert 0 < t < 0.1


def test_dyna_maze_env_and_shortest_path():
    env = DynaMazeEnv()
    check_env(env)
    assert shortest_path_length(env) == 14  # Sutton & Barto, Example 8.1
    assert greedy_path_length(np.zeros((54, 4)), env) is None
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, _ = env.step(3)  # left from the west wall: stay
    assert obs == env.index((2, 0)) and reward == 0.0 and not terminated


def test_greedy_path_follows_a_value_table():
    env = DynaMazeEnv()
    # Q from BFS distances to the goal: the greedy policy then walks a shortest path.
    dist = {}
    for r in range(env.height):
        for c in range(env.width):
            if env.grid[r, c]:
                dist[(r, c)] = shortest_path_length(DynaMazeEnv(start=(r, c)))
    Q = np.full((54, 4), -1e9)
    for cell in dist:
        for a in range(4):
            Q[env.index(cell), a] = -dist[env.move(cell, a)]
    assert greedy_path_length(Q, env) == 14


def test_plots_draw_titled_figures():
    x, ys = [0, 100, 200], np.array([[-900, -300, -150], [-1000, -250, -160]])
    figs = [
        mbrl_plots.plot_learning_curves({"CEM": (x, ys)}, target=-200, reference={"expert": -140}),
        mbrl_plots.plot_prediction_error([1, 10], {"MLP": np.array([[0.01, 0.2], [0.02, 0.3]])}),
        mbrl_plots.plot_open_loop(np.zeros((10, 3)), {"model": np.ones((10, 3))}),
        mbrl_plots.plot_imitation_curves({"BC": ([200, 400], [[0.3, 0.8]]), "DAgger": ([100, 200], [[0.5, 0.95]])}),
        mbrl_plots.plot_compounding_error(np.random.randn(2, 20, 3), np.random.randn(2, 20, 3)),
        mbrl_plots.plot_dyna({"n=0": np.array([[100, 50, 20], [90, 40, 14]])}, optimum=14),
    ]
    for fig in figs:
        titles = [ax.get_title() for ax in fig.axes] + [fig._suptitle.get_text() if fig._suptitle else ""]
        assert any(titles)
    assert len(figs[0].axes[0].containers) == 1  # one errorbar container per method
    matplotlib.pyplot.close("all")


def test_benchmark_loads_only_definition_cells_of_the_solution():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "mbrl.py"
    spec = importlib.util.spec_from_file_location("benchmark_mbrl", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench._definitions_only("def f(x):\n    return x\nA = dict(h=15, n=2)\nB = (1, 2)")
    assert not bench._definitions_only("A = 1\nprint(A)")
    assert not bench._definitions_only("runs = train(model)")
    if not bench.NOTEBOOK.exists():
        pytest.skip("no solution notebook")
    ns = bench.load_solution()
    for name in (
        "normalization_stats",
        "DynamicsModel",
        "open_loop_rollout",
        "random_shooting",
        "cem",
        "mbrl_loop",
        "dyna_q",
        "dagger",
        "expert",
        "CEM_PLANNER",
        "MBRLConfig",
    ):
        assert name in ns, name
    assert "runs" not in ns and "bc_curve" not in ns  # experiment cells are not run


def test_mpc_rollout_and_replay_agree_with_the_true_dynamics():
    from labkit_hidden.mbrl_replay import mpc_rollout, replay

    starts = mbrl.pendulum_obs(np.array([np.pi, 0.3]), np.array([0.0, -1.0]))
    visited, executed = mpc_rollout(lambda s, t: torch.full((len(s), 1), 3.0 * (-1) ** t, dtype=s.dtype), starts, 5)
    assert visited.shape == (2, 5, 3) and executed.shape == (2, 5, 1) and float(executed.abs().max()) == 2.0  # clipped
    off, total = replay(starts, executed.numpy(), visited.numpy())
    want = mbrl.pendulum_reward(visited.float(), executed.float()).numpy().sum(1)
    assert off is None and np.allclose(total, want, atol=1e-4)
    moved = visited.numpy().copy()
    moved[1, 3, 2] += 0.1
    assert replay(starts, executed.numpy(), moved)[0] == 3


def test_first_action_fit_recovers_mean_and_std_per_iteration_and_start():
    from labkit_hidden.mbrl_replay import first_action_fit

    rng, n, iters, starts = np.random.default_rng(0), 20, 2, 3
    eps = [rng.normal(size=n) for _ in range(iters)]
    true = rng.uniform(0.1, 0.5, (iters, starts, 2))
    rows, acts = [], []
    for i in range(iters):
        for b in range(starts):  # interleaved per iteration, as a batched planner queries them
            rows += [b] * n
            acts += list(true[i, b, 0] + true[i, b, 1] * eps[i])
    fit, why = first_action_fit(rows, np.array(acts)[:, None], lambda: eps, n, iters, starts)
    assert why == "" and np.allclose(fit, true)
    assert first_action_fit(rows[:-1], np.array(acts)[:-1, None], lambda: eps, n, iters, starts)[0] is None
    shuffled = [e[::-1] for e in eps]
    assert "not mean + std" in first_action_fit(rows, np.array(acts)[:, None], lambda: shuffled, n, iters, starts)[1]


def test_toppling_expert_ends_episodes_early_and_uneven_seed_finds_uneven_lengths():
    from labkit.mbrl.experts import toppling_expert
    from labkit_hidden.mbrl_cases import uneven_seed

    expert = toppling_expert(0.8)
    seed = uneven_seed(expert, mbrl.MUJOCO_TASK, 3, range(20), max_steps=30)
    lengths = mbrl.rollout(expert, mbrl.MUJOCO_TASK, 3, seed=seed, max_steps=30).lengths
    assert len(set(lengths.tolist())) > 1 and lengths.min() < 30
