"""The grader-drawn cases of lesson 04's exercises, run on the function passed in (the student's, when grading):
a planner on pendulum states and in closed-loop MPC (``planner_cases``), the MBRL loop with a feedback planner
(``loop_case``), DAgger on InvertedDoublePendulum with the LQR expert and a toppling one (``dagger_cases``), section 7's
distilled pendulum policy on the (θ, θ̇) grid (``distilled_grid``). Each draws its inputs from a numpy Generator and
returns plain data; spies are the caller's (``watch``). Nothing here plans, fits a model or imitates.
"""

from __future__ import annotations

import contextlib

import gymnasium as gym
import numpy as np
import torch

from labkit.mbrl.core import (
    MUJOCO_TASK,
    PENDULUM,
    action_bounds,
    pendulum_dynamics,
    pendulum_obs,
    pendulum_reward,
    rollout,
)
from labkit.mbrl.experts import LQRExpert, state_from_obs, toppling_expert
from labkit_hidden.mbrl_policy_grid import grid_obs
from labkit_hidden.mbrl_replay import mpc_rollout

CEM_WATCH = {"n_candidates": 40, "n_elites": 8, "n_iters": 3, "alpha": 0.2, "horizon": 6}  # planner_cases' spied run
PRICED = {"n_planning": 10, "alpha": 0.01, "max_episode_steps": 100}  # dyna_cases' run in the priced maze (γ = 0)
WANDER_STEPS = 300  # dyna_cases' ε = 1 episode: enough real actions to test that each is a fresh uniform draw
LOOP_EPISODE = 15  # loop_case: the loop's own env (mbrl.make_env) ends an episode after this many steps
OUT_OF_BOX = 7  # loop_case: the feedback planner's 1st, 8th, 15th, … call of the loop returns 3.0 (to be clipped to 2)


def _f32(x):
    return torch.as_tensor(x, dtype=torch.float32)


@contextlib.contextmanager
def _short_episodes(steps: int):
    """``mbrl.make_env`` makes envs whose episodes end after ``steps`` steps while the block runs (so a loop's resets
    after an episode end are exercised); other envs (``collect_random``, ``evaluate``) are unchanged."""
    import labkit.mbrl as package
    import labkit_hidden

    # in the kernel the probe's labkit is a fresh copy: the loop calls the notebook's (labkit_hidden.notebook_modules)
    packages = {id(m): m for m in (package, getattr(labkit_hidden, "notebook_modules", {}).get("labkit.mbrl")) if m}
    originals = {k: m.make_env for k, m in packages.items()}

    def shortened(original):  # ``original`` whose episodes end after ``steps`` steps unless the caller says otherwise
        def make_env(env_id=PENDULUM, seed=None, **kw):
            return original(env_id, seed, **{"max_episode_steps": steps, **kw})

        return make_env

    for k, m in packages.items():
        m.make_env = shortened(originals[k])
    try:
        yield
    finally:
        for k, m in packages.items():
            m.make_env = originals[k]


def _entered(contexts) -> contextlib.ExitStack:
    """One context that enters every one of ``contexts`` (the caller's spies) and leaves them in reverse order."""
    stack = contextlib.ExitStack()
    for c in contexts:
        stack.enter_context(c)
    return stack


def planner_cases(planner, rng, spy=None, **kwargs) -> dict:
    """The cases a pendulum planner ``planner(obs, dynamics, reward_fn, horizon=15, low=…, high=…, generator=…,
    **kwargs)`` is judged on, drawn from the numpy Generator ``rng``: its first actions on 12 random states
    (``actions``) and on the same batch reversed (``reversed``), and closed-loop MPC for 80 steps from 4 hanging starts
    (``visited``, ``executed``), all with the true dynamics; run k's generator is seeded ``seed + k`` (the batches:
    k = 0, MPC step t: k = t + 1). With ``spy``: once more from the first 3 states with the dynamics
    ``spy(pendulum_dynamics, starts)`` and the settings ``CEM_WATCH`` (k = 10 000); ``.evidence()`` comes back as
    ``spy``."""
    states = pendulum_obs(rng.uniform(-np.pi, np.pi, 12), rng.uniform(-3, 3, 12))
    starts = pendulum_obs(np.pi + rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.5, 0.5, 4))  # hanging: must swing up
    seed = int(rng.integers(0, 2**31))
    low, high = action_bounds()

    def run(s, k=0, dyn=pendulum_dynamics, **kw):
        return planner(
            torch.as_tensor(s),
            dyn,
            pendulum_reward,
            low=low,
            high=high,
            generator=torch.Generator().manual_seed(seed + k),
            **{"horizon": 15, **kwargs, **kw},
        )

    def planned(s, t):  # MPC step t's plan
        return run(s.numpy(), t + 1)

    out = {"states": states, "starts": starts, "seed": seed}
    with torch.inference_mode():
        out["actions"] = run(states)
        out["reversed"] = run(states[::-1].copy())
        out["visited"], out["executed"] = mpc_rollout(planned, starts, 80)
        if spy is not None:
            watched = spy(pendulum_dynamics, torch.as_tensor(states[:3]))
            run(states[:3], 10_000, dyn=watched, **CEM_WATCH)
            out["spy"] = watched.evidence()
    return out


def loop_case(mbrl_loop, config, rng, watch=(), note=list) -> dict:
    """The case an MBRL loop ``mbrl_loop(planner, cfg, seed, eval_at, n_eval)`` is judged on, drawn from ``rng``: a
    model-free feedback planner a = clip(−k1 · sin θ − k2 · θ̇, −2, 2) (gains ``gains``; every ``OUT_OF_BOX``-th
    call of the loop, from the first, it returns 3.0, outside the action box), ``config(n_random=…,
    n_steps=n_random + 40, refit_every=10, fit_steps_first=300, fit_steps=50, batch_size=64)`` with n_random in
    15..29 but never a multiple of 10 (so (n − n_random) % 10 and n % 10 differ), evaluations at n_random and
    n_random + 40 with 2 episodes; the loop's env (``mbrl.make_env``) ends its episodes after ``LOOP_EPISODE`` steps, so
    the resets with seed + 1_000_000 + k happen; run inside the contexts ``watch`` (spies).
    Each planner call records ``[batch size, *note()]`` in ``plans``. Returns D (``obs``, ``actions``, ``next_obs``),
    the returned model's predictions on D (``fit``), its ``id`` (``model``), the curve's steps (``curve_steps``)."""
    k1 = float(rng.uniform(0.5, 2.0))
    k2 = float(rng.uniform(0.2, 1.0))
    plans = []

    def feedback(obs, model):  # model-free; notes what ``note`` says about the model when asked
        plans.append([int(len(obs)), *note()])
        singles = sum(p[0] == 1 for p in plans)  # the loop's own calls (evaluations plan for 2 episodes at once)
        if len(obs) == 1 and singles % OUT_OF_BOX == 1:
            return torch.full((1, 1), 3.0)  # outside the action box: the loop must clip it
        return (-k1 * obs[:, 1:2] - k2 * obs[:, 2:3]).clamp(-2, 2)

    n_random = int(rng.choice([k for k in range(15, 30) if k % 10]))
    seed = int(rng.integers(0, 10_000))
    cfg = config(
        n_random=n_random, n_steps=n_random + 40, refit_every=10, fit_steps_first=300, fit_steps=50, batch_size=64
    )
    with _entered(watch), _short_episodes(LOOP_EPISODE):
        out = mbrl_loop(feedback, cfg, seed=seed, eval_at=(n_random, n_random + 40), n_eval=2)
    with torch.no_grad():
        fit = out["model"](_f32(out["obs"]), _f32(out["actions"]))
    return {
        "gains": [k1, k2],
        "n_random": n_random,
        "seed": seed,
        "obs": out["obs"],
        "actions": out["actions"],
        "next_obs": out["next_obs"],
        "fit": fit,
        "curve_steps": [int(c[0]) for c in out["curve"]],
        "plans": plans,
        "model": id(out["model"]),
    }


def dyna_cases(dyna_q, rng) -> dict:
    """The runs a Dyna-Q ``dyna_q(env, n_planning, n_episodes, seed, alpha=…)`` is judged on, in the Dyna Maze from a
    start cell drawn from ``rng`` (with a drawn alpha and seed): one episode without planning (``Q0``, that alpha),
    2 episodes with 50 planning steps (``Q2``) and 15 (``Q``, ``steps``); then one episode in a ``PricedMazeEnv`` with
    drawn ``prices`` and γ = 0 (settings ``PRICED``): its ``priced_Q``, the real steps ``visits`` [s, a] the env saw
    and the ``priced_steps`` dyna_q returned; last two episodes with ε = 1, no planning and seed 0, each cut at
    ``WANDER_STEPS``: the actions the env saw (``wander``)."""
    from labkit.mbrl.dyna import DynaMazeEnv, PricedMazeEnv

    alpha = float(rng.uniform(0.1, 0.5))
    seed = int(rng.integers(0, 10_000))
    start = [(2, 0), (5, 0), (0, 0), (5, 3), (3, 4)][int(rng.integers(0, 5))]

    def run(n_planning, n_episodes, **kw):
        return dyna_q(DynaMazeEnv(start=start), n_planning=n_planning, n_episodes=n_episodes, seed=seed, **kw)

    Q0, _ = run(0, 1, alpha=alpha)
    Q2, _ = run(50, 2)
    Q, steps = run(50, 15)
    prices = rng.uniform(1, 2, (DynaMazeEnv().observation_space.n, 4))
    priced = PricedMazeEnv(prices, start=start, max_episode_steps=PRICED["max_episode_steps"])
    Qp, priced_steps = dyna_q(
        priced, n_planning=PRICED["n_planning"], n_episodes=1, alpha=PRICED["alpha"], gamma=0.0, seed=seed
    )
    wander = PricedMazeEnv(prices, start=start, max_episode_steps=WANDER_STEPS)  # ε = 1: every action explores
    dyna_q(wander, n_planning=0, n_episodes=2, epsilon=1.0, seed=0)  # seed 0, fixed: the notebook's first seed
    return {
        "start": list(start),
        "alpha": alpha,
        "seed": seed,
        "Q0": Q0,
        "Q2": Q2,
        "Q": Q,
        "steps": steps,
        "prices": prices,
        "priced_Q": Qp,
        "visits": [list(v) for v in priced.visits],
        "priced_steps": priced_steps,
        "wander": [int(a) for _, a in wander.visits],
    }


def dagger_cases(dagger, rng, watch=()) -> dict:
    """The cases a DAgger ``dagger(expert, policy, env_id, n_rounds, rollouts_per_round, rollout_steps,
    beta_rampdown, fit_steps, seed)`` is judged on, drawn from the numpy Generator ``rng``. The LQR expert on
    InvertedDoublePendulum-v5 (3 rounds of 2 rollouts ≤ 40 steps, β_rampdown = 2, 150 fit steps; a 9-32-1 tanh MLP
    made after ``torch.manual_seed(seed)``; inside the contexts ``watch``): ``obs``, ``actions``,
    ``labels``, the policy's actions on ``obs`` (``fit``) and on the states of 2 LQR test episodes (``test_obs``,
    ``on_test``), its ``id`` (``policy``). A toppling expert (gain ``push``): one round of 3 rollouts ≤ 30 steps from
    ``push_seed``, a seed whose episodes end at different steps, so the rollout pads them: its ``obs`` (``push_obs``)
    and its ``on_round`` calls (``rounds``: [r, labels so far, policy is the one passed]; None when dagger takes no
    on_round)."""
    task = MUJOCO_TASK

    def mlp(h):
        return torch.nn.Sequential(torch.nn.Linear(9, h), torch.nn.Tanh(), torch.nn.Linear(h, 1))

    lqr = LQRExpert(task)
    seed = int(rng.integers(0, 10_000))
    torch.manual_seed(seed)
    net = mlp(32)
    with _entered(watch):
        out = dagger(
            lqr,
            net,
            task,
            n_rounds=3,
            rollouts_per_round=2,
            rollout_steps=40,
            beta_rampdown=2,
            fit_steps=150,
            seed=seed,
        )
    push = float(rng.uniform(0.6, 1.0))
    push_seed = uneven_seed(toppling_expert(push), task, 3, rng.integers(0, 10_000, 20), max_steps=30)
    rounds = []  # on_round(r, labels so far, policy): what the notebook's section 7 draws its curves with
    small = mlp(8)

    def report(*a, **kw):
        rounds.append(
            [x if isinstance(x, (int, np.integer)) else repr(x)[:40] for x in a[:2]] + [len(a) > 2 and a[2] is small]
        )

    pushed_run = {
        "n_rounds": 1,
        "rollouts_per_round": 3,
        "rollout_steps": 30,
        "beta_rampdown": 1,
        "fit_steps": 2,
        "seed": push_seed,
    }
    try:
        pushed = dagger(toppling_expert(push), small, task, **pushed_run, on_round=report)
    except TypeError as exc:  # a dagger without the card's on_round argument: judged without it
        if "on_round" not in str(exc):
            raise
        pushed = dagger(toppling_expert(push), small, task, **pushed_run)
        rounds = None
    test = rollout(lqr, task, 2, seed=int(rng.integers(0, 10_000)), max_steps=40)
    with torch.no_grad():
        fit = net(torch.as_tensor(np.asarray(out["obs"], dtype=np.float32), dtype=torch.float32))
        on_test = net(torch.as_tensor(test.obs[test.alive]))
    return {
        "seed": seed,
        "obs": out["obs"],
        "actions": out["actions"],
        "labels": [int(x) for x in out["labels"]],
        "push": push,
        "push_seed": push_seed,
        "push_obs": pushed["obs"],
        "rounds": rounds,
        "fit": fit,
        "policy": id(net),
        "test_obs": test.obs[test.alive],
        "on_test": on_test,
    }


def distilled_grid(dagger, expert, make_policy, n_rounds: int, fit_steps: int):
    """Section 7's DAgger run for seed 0 on Pendulum-v1 (``torch.manual_seed(0)``, ``make_policy()``, 2 rollouts of
    50 steps a round, β_rampdown = 2), its policy exported on the grid: ``policy(grid_obs())``, a tensor."""
    torch.manual_seed(0)
    policy = make_policy()
    dagger(
        expert,
        policy,
        PENDULUM,
        n_rounds,
        rollouts_per_round=2,
        rollout_steps=50,
        beta_rampdown=2,
        fit_steps=fit_steps,
        seed=0,
    )
    with torch.no_grad():
        return policy(torch.as_tensor(grid_obs()))


# --- which steps a policy drove; seeds whose episodes end unevenly ------------------------------------------
def step_errors(env_id: str, policy, obs: np.ndarray) -> np.ndarray:
    """Did ``policy`` drive this run? For consecutive observations ``obs[t] → obs[t + 1]`` of one episode, the
    env is set to ``obs[t]``'s state and stepped with ``policy(obs[t])``: the max abs difference to ``obs[t + 1]``
    per step, shape (len(obs) − 1,). MuJoCo is deterministic, so it is ~0 exactly where ``policy`` acted."""
    env = gym.make(env_id)
    env.reset(seed=0)
    nq = env.unwrapped.model.nq
    errors = []
    for t in range(len(obs) - 1):
        x = state_from_obs(env_id, obs[t : t + 1])[0]
        env.unwrapped.set_state(x[:nq], x[nq:])
        errors.append(float(np.abs(env.step(policy(obs[t : t + 1])[0])[0] - obs[t + 1]).max()))
    env.close()
    return np.asarray(errors)


def uneven_seed(policy, env_id: str, n_episodes: int, seeds, max_steps: int) -> int:
    """The first of ``seeds`` whose ``n_episodes`` episodes of ``policy`` (``rollout``) end at different steps;
    the last seed if none does."""
    from labkit.mbrl.core import rollout

    for seed in seeds:
        if len(set(rollout(policy, env_id, n_episodes, seed=int(seed), max_steps=max_steps).lengths)) > 1:
            break
    return int(seed)
