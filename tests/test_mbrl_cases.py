"""Lesson 04's grading cases and diagnoses (labkit_hidden.mbrl_cases, labkit_hidden.mbrl_diagnose): they run any
planner passed in, say what is wrong in the lesson's terms, and pass an honest run — checked here with stand-ins, no
notebook."""

import numpy as np
import torch

from labkit import mbrl
from labkit.mbrl.dyna import DynaMazeEnv
from labkit_hidden import mbrl_diagnose as diagnose
from labkit_hidden.mbrl_cases import planner_cases


def test_planner_cases_call_the_planner_with_the_true_dynamics_and_record_the_closed_loop():
    seen = []

    def hold(obs, dynamics, reward_fn, horizon, low, high, generator, n_candidates):
        seen.append((len(obs), horizon, n_candidates, dynamics is mbrl.pendulum_dynamics))
        return torch.full((len(obs), 1), 0.5)

    ev = planner_cases(hold, np.random.default_rng(0), n_candidates=7)
    assert seen[0] == (12, 15, 7, True) and len(seen) == 2 + 80
    assert ev["visited"].shape == (4, 80, 3) and ev["executed"].shape == (4, 80, 1)
    ok, why = diagnose.closed_loop(
        ev["starts"], ev["executed"].numpy(), ev["visited"].numpy(), ev["visited"].numpy(), ev["executed"].numpy()
    )
    assert ok, why
    moved = ev["visited"].numpy().copy()
    moved[0, 5, 2] += 0.5
    assert (
        "step 5" in diagnose.closed_loop(ev["starts"], ev["executed"].numpy(), moved, moved, ev["executed"].numpy())[1]
    )


def test_same_plans_names_the_state_that_depends_on_the_batch():
    states = mbrl.pendulum_obs(np.array([0.0, 1.0, 2.0]), np.zeros(3))
    a = np.array([[0.1], [0.2], [0.3]])
    assert diagnose.same_plans(a, a.copy(), states)[0]
    b = a.copy()
    b[2] = -1.0
    ok, why = diagnose.same_plans(a, b, states)
    assert not ok and why.startswith("state 2 (θ = 2.00 rad")


def test_dyna_diagnoses_pass_an_honest_q_and_name_the_numbers():
    Q0 = np.zeros((54, 4))
    Q0[3, 1] = 0.25
    assert diagnose.one_update(Q0, 0.25)[0] and not diagnose.one_update(Q0, 0.3)[0]
    assert "has 3 nonzero values" in diagnose.spreads(np.eye(54, 4) * [1, 1, 1, 0], 30)[1]
    env = DynaMazeEnv()
    ok, why = diagnose.near_shortest(np.zeros((54, 4)), np.full(15, 20), env)
    assert not ok and "None" in why


def test_feedback_and_evaluations_diagnoses():
    obs = mbrl.pendulum_obs(np.linspace(0, 3, 10), np.linspace(-1, 1, 10))
    act = np.clip(-1.0 * obs[:, 1:2] - 0.5 * obs[:, 2:3], -2, 2)
    act[4] = 2.0  # planned step 1 after the 4 random ones: the planner returned 3.0, clipped to the box
    assert diagnose.feedback_executed(obs, act, 4, [1.0, 0.5])[0]
    unclipped = act.copy()
    unclipped[4] = 3.0
    assert "clip to the action box" in diagnose.feedback_executed(obs, unclipped, 4, [1.0, 0.5])[1]
    assert "planned step 1" in diagnose.feedback_executed(obs, act + 1, 4, [1.0, 0.5])[1]
    plans = [[1, 1, 1]] * 3 + [[2, 1, 1]] * 4 + [[1, 5, 5]] + [[2, 5, 5]] * 4
    assert diagnose.evaluated_after_refits([4, 9], plans, 4, 9)[0]
    assert "(1, 1), (5, 5)" in diagnose.evaluated_after_refits([4, 9], plans[:7], 4, 9)[1]


def test_priced_maze_reads_update_counts_and_counts_within_tells_uniform_from_frequency_weighted():
    from labkit.grader.authoring.stats import counts_within
    from labkit.mbrl.dyna import PricedMazeEnv, planning_replays, uniform_replays

    prices, rng = np.random.default_rng(0).uniform(1, 2, (54, 4)), np.random.default_rng(1)
    for weighted in (False, True):  # a planner that replays uniformly over distinct pairs, or one entry per visit
        env, Q, seen = PricedMazeEnv(prices, max_episode_steps=100), np.zeros((54, 4)), []
        s, _ = env.reset(seed=0)
        for t in range(100):
            a = 1 if t % 3 else 2  # mostly into the wall below the start: one pair visited again and again
            s2, r, *_ = env.step(a)
            Q[s, a] += 0.01 * (r - Q[s, a])
            if weighted or (s, a) not in seen:
                seen.append((s, a))
            for _ in range(10):
                ps, pa = seen[rng.integers(len(seen))]
                Q[ps, pa] += 0.01 * (prices[ps, pa] - Q[ps, pa])
            s = s2
        picks = planning_replays(Q, env.visits, prices, 0.01)
        assert picks.sum() == 1000 and picks.min() >= 0
        ok, worst, z = counts_within(picks, *uniform_replays(env.visits, 10, (54, 4)))
        assert ok != weighted, (weighted, worst, z)


def test_step_count_and_beta_mixture_diagnoses():
    from labkit.mbrl.experts import LQRExpert

    assert diagnose.counted_steps([100], 100)[0]
    ok, why = diagnose.counted_steps([101], 100)
    assert not ok and "100 real steps" in why and "[101]" in why
    lqr, rng = LQRExpert(mbrl.MUJOCO_TASK), np.random.default_rng(0)

    def other(o):  # (a learner that is not the expert)
        return np.clip(lqr(o) + 0.3, -1, 1).astype(np.float32)

    def half(o):
        return np.where(rng.random((len(o), 1)) < 0.5, lqr(o), other(o)).astype(np.float32)

    def seg(policy):  # the states of one rollout
        t = mbrl.rollout(policy, mbrl.MUJOCO_TASK, 1, seed=3, max_steps=40)
        return t.obs[t.alive]

    assert diagnose.expert_mixed(seg(half), lqr)[0]
    ok, why = diagnose.expert_mixed(seg(lqr), lqr)
    assert not ok and "expected about half" in why


def test_explores_tells_fresh_uniform_actions_from_sticky_or_skewed_ones():
    from labkit.grader.authoring.stats import counts_within

    rng = np.random.default_rng(0)
    assert diagnose.explores(rng.integers(0, 4, 600), counts_within)[0]
    ok, why = diagnose.explores(np.repeat(rng.integers(0, 4, 60), 10), counts_within)  # each draw kept 10 steps
    assert not ok and int(why.split("the previous action repeated ")[1].split()[0]) >= 540
    assert not diagnose.explores(rng.choice(4, 600, p=[0.7, 0.1, 0.1, 0.1]), counts_within)[0]
    assert not diagnose.explores([0, 1, 2], counts_within)[0]


def test_round_starts_finds_each_rounds_episodes_from_seed_plus_1000_r():
    from labkit.mbrl.experts import LQRExpert

    lqr = LQRExpert(mbrl.MUJOCO_TASK)

    def run(step):  # 3 rounds of 2 LQR episodes, round r rolled out from seed 5 + step·r
        trajs = [mbrl.rollout(lqr, mbrl.MUJOCO_TASK, 2, seed=5 + step * r, max_steps=10) for r in range(3)]
        obs = [t.obs[t.alive] for t in trajs]
        return np.concatenate(obs), list(np.cumsum([len(o) for o in obs]))

    assert diagnose.round_starts(*run(1000), 5, 2) == (True, "")
    ok, why = diagnose.round_starts(*run(1001), 5, 2)
    assert not ok and why.startswith("round 1's states do not include the start of its episode 0")
